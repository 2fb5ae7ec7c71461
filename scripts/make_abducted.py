#!/usr/bin/env python3
"""Held-out test scans with the arms raised sideways: the shared reference scans posed with
more shoulder abduction, with their truth carried along.

    python3 scripts/make_abducted.py OUT_DIR [--degrees 20,40] [SCAN.ply ...]

The reference scans hold their arms 6-30 degrees from the trunk, or stretched sideways
(tall_muscular_tpose, 88); scanners' own protocols ask for anything between.  Each scan is
rigged automatically (``scanrig.jobs.rig_scan``) and posed by linear blend skinning with its
own weights: each upper arm, with its forearm and hand, turned outwards about the body's
forward axis through the rig's shoulder joint (``upperarm``) by each of ``--degrees``.  The
truth's arm joints (upper arm, forearm, hand) turn with it, rigidly about the same point.
The posed scan is written as binary PLY in metres, Y up, internal frame; NAME.truth.json
(the same frame and units) and NAME.labels.npy (the source's, per vertex) beside it.  The
skin's blend about the armpit is the rig's own, so the surface there is LBS's, not a
scanned pose's.  Nothing here is committed data: regenerate.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
SHARED = ROOT.parent / "shared"
sys.path.insert(0, str(ROOT / "scripts"))

from make_heldout import write_ply  # noqa: E402

#: the joints that turn with each arm (the truth's and the rig's)
ARM = ("upperarm", "lowerarm", "hand")


def turn_about_z(angle: float) -> np.ndarray:
    """A 3x3 rotation about the internal frame's forward axis (+Z) by ``angle`` radians."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def abducted(scan: Path, degrees: float, out: Path, rig=None):
    """Write ``scan`` posed with both arms ``degrees`` further from the trunk as
    ``out/NAME_abdDEG.ply`` with its truth and labels; returns the rig used (to reuse)."""
    from scanrig.jobs import rig_scan
    from scanrig.skeleton_def import JOINT_NAMES

    truth = json.loads(scan.with_name(scan.stem + ".truth.json").read_text())
    labels = np.load(scan.with_name(scan.stem + ".labels.npy"))
    rig = rig if rig is not None else rig_scan(scan)
    n_j = len(JOINT_NAMES)
    mats = np.tile(np.eye(4), (n_j, 1, 1))
    turned = {}
    for side, sign in (("left", 1.0), ("right", -1.0)):
        c = rig.joint(f"{side}_upperarm")
        R = turn_about_z(sign * np.radians(degrees))
        M = np.eye(4)
        M[:3, :3] = R
        M[:3, 3] = c - R @ c
        for j in ARM:
            mats[JOINT_NAMES.index(f"{side}_{j}")] = M
        turned[side] = M
    V = rig.vertices
    Vh = np.concatenate([V, np.ones((len(V), 1))], axis=1)
    w = rig.skin.weights.astype(np.float64)
    b = rig.skin.bones.astype(np.int64)
    posed = np.einsum("nk,nkij,nj->ni", w, mats[b][:, :, :3, :], Vh)
    posed[~rig.kept] = V[~rig.kept]
    name = f"{scan.stem}_abd{int(round(degrees))}"
    frame = rig.frame
    joints = {}
    for k, p in truth["joints"].items():
        q = frame.to_internal(np.asarray(p, float))
        side = k.split("_")[0]
        if side in turned and k.split("_", 1)[1] in ARM:
            q = (turned[side] @ np.r_[q, 1.0])[:3]
        joints[k] = [float(x) for x in q]
    out.mkdir(parents=True, exist_ok=True)
    write_ply(out / f"{name}.ply", posed, np.asarray(rig.faces))
    t = dict(truth, name=name, units="m", up="y", joints=joints,
             height=float(truth["height"]) / {"mm": 1000.0, "cm": 100.0, "m": 1.0}[truth["units"]],
             abducted_deg=float(degrees))
    (out / f"{name}.truth.json").write_text(json.dumps(t))
    np.save(out / f"{name}.labels.npy", labels)
    return rig


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("out", type=Path)
    ap.add_argument("scans", nargs="*", type=Path)
    ap.add_argument("--degrees", default="20,40")
    args = ap.parse_args(argv)
    scans = args.scans or [p for p in sorted((SHARED / "scans").glob("*.ply"))
                           if json.loads(p.with_name(p.stem + ".truth.json").read_text())
                           ["spec"].get("arm_deg") not in (None,) and
                           json.loads(p.with_name(p.stem + ".truth.json").read_text())
                           ["spec"]["arm_deg"] < 45]
    for scan in scans:
        rig = None
        for deg in (float(d) for d in args.degrees.split(",")):
            rig = abducted(scan, deg, args.out, rig)
            print(f"{scan.stem} +{deg:g} degrees", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
