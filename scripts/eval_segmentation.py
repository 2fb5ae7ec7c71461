#!/usr/bin/env python3
"""The rig's trunk/arm segmentation against the reference labels of ../shared/scans.

Reads the outputs ``scanrig rig -o DIR`` wrote (``NAME.skin.npz``'s per-vertex ``region``)
and compares them with ``NAME.labels.npy`` (an index into ``NAME.truth.json``'s
``regions``).  Per scan it prints:

- ``trunk->arm``: the share of truth-trunk vertices (torso_upper, torso_lower, pelvis) the
  rig gives to an arm region (upper arm, lower arm, hand), in per cent;
- ``arm->trunk``: the share of truth-arm vertices (upperarm, lowerarm, hand) the rig gives
  to the trunk (hips, lowertrunk, uppertrunk, neck);
- ``low``: of the truth-trunk vertices 15 cm or more below the reference shoulder (upper
  arm) joints, how many the rig gives to an arm region, and their number; then the mean
  weight of the arm's bones (clavicle, upper arm, forearm, hand) on them, and on those of
  them the rig gives to its trunk regions.

The clavicle regions (``*_shoulder``) are left out on both sides: the reference's shoulder
labels and the rig's clavicle regions are not the same thing.

    python3 scripts/eval_segmentation.py DIR [--scans SCANS] [--json OUT]
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
SHARED = ROOT.parent / "shared"
sys.path.insert(0, str(ROOT))

from scanrig.frame import UNIT_METRES  # noqa: E402
from scanrig.io.mesh import load_mesh  # noqa: E402
from scanrig.skeleton_def import JOINT_NAMES  # noqa: E402

TRUTH_TRUNK = ("torso_upper", "torso_lower", "pelvis")
TRUTH_ARM = tuple(f"{s}_{p}" for s in ("left", "right") for p in ("upperarm", "lowerarm", "hand"))
RIG_TRUNK = ("hips", "lowertrunk", "uppertrunk", "neck")
RIG_ARM = TRUTH_ARM
AXIS = {"x": 0, "y": 1, "z": 2}


def scan_figures(name: str, out_dir: Path, scans: Path = SHARED / "scans") -> dict:
    """Trunk->arm, arm->trunk and the low trunk's figures of one scan's rig."""
    truth = json.loads((scans / f"{name}.truth.json").read_text())
    labels = np.load(scans / f"{name}.labels.npy")
    skin = np.load(out_dir / f"{name}.skin.npz")
    region = skin["region"]
    names = truth["regions"]
    t_trunk = np.isin(labels, [names.index(r) for r in TRUTH_TRUNK])
    t_arm = np.isin(labels, [names.index(r) for r in TRUTH_ARM])
    r_trunk = np.isin(region, [JOINT_NAMES.index(r) for r in RIG_TRUNK])
    r_arm = np.isin(region, [JOINT_NAMES.index(r) for r in RIG_ARM])
    # the band below the shoulders, in the scan's own frame and units
    vertices, _ = load_mesh(scans / f"{name}.ply")
    up = truth["up"]
    axis = AXIS[up.lstrip("-")]
    sign = -1.0 if up.startswith("-") else 1.0
    h = sign * vertices[:, axis]
    shoulder = np.mean([sign * truth["joints"][f"{s}_upperarm"][axis] for s in ("left", "right")])
    low = t_trunk & (h <= shoulder - 0.15 / UNIT_METRES[truth["units"]])
    arm_bones = [JOINT_NAMES.index(f"{s}_{p}") for s in ("left", "right")
                 for p in ("shoulder", "upperarm", "lowerarm", "hand")]
    w = (skin["weights"] * np.isin(skin["bones"], arm_bones)).sum(axis=1)
    return {"trunk_to_arm": 100.0 * float((t_trunk & r_arm).sum()) / max(int(t_trunk.sum()), 1),
            "arm_to_trunk": 100.0 * float((t_arm & r_trunk).sum()) / max(int(t_arm.sum()), 1),
            "low_in_arm": int((low & r_arm).sum()), "low": int(low.sum()),
            "low_arm_weight": float(w[low].mean()) if low.any() else 0.0,
            "low_trunk_arm_weight": float(w[low & r_trunk].mean()) if (low & r_trunk).any()
            else 0.0}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("dir", type=Path, help="output folder of scanrig rig -o DIR")
    ap.add_argument("--json", type=Path, help="write the figures here too")
    ap.add_argument("--scans", type=Path, default=SHARED / "scans",
                    help="the scans with NAME.truth.json and NAME.labels.npy (default: "
                         "../shared/scans; e.g. scripts/make_heldout.py's variants)")
    a = ap.parse_args()
    out = {}
    print(f"{'scan':28s} {'trunk->arm %':>12s} {'arm->trunk %':>12s} {'low in arm':>12s} "
          f"{'arm w':>6s} {'(trunk)':>7s}")
    for truth in sorted(a.scans.glob("*.truth.json")):
        name = truth.name[:-len(".truth.json")]
        if not (a.dir / f"{name}.skin.npz").exists():
            print(f"{name:28s} (no rig)")
            continue
        f = out[name] = scan_figures(name, a.dir, a.scans)
        print(f"{name:28s} {f['trunk_to_arm']:12.2f} {f['arm_to_trunk']:12.2f} "
              f"{f['low_in_arm']:6d}/{f['low']:<5d} {f['low_arm_weight']:6.3f} "
              f"{f['low_trunk_arm_weight']:7.3f}")
    if a.json:
        a.json.write_text(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
