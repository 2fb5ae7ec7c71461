#!/usr/bin/env python3
"""Joint accuracy of the landmark-driven skeleton, with operator-placed or detected landmarks.

For every scan in ../shared/scans (and the sample), the 23 landmarks come from
../shared/tools/make_landmarks.py (where an operator clicks them), or with ``--auto`` from
detection (the whole automatic pipeline, as ``scanrig rig`` runs it, units and up axis
detected too); the joints are compared with the reference joints.  Prints per-scan median /
max over the evaluated joints, the scans left incomplete, and a per-joint summary.

    python3 scripts/eval_joints.py [--auto] [SCAN.ply ...]
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
SHARED = ROOT.parent / "shared"
sys.path.insert(0, str(ROOT))

from scanrig.frame import UNIT_METRES  # noqa: E402
from scanrig.io.mesh import load_mesh  # noqa: E402
from scanrig.rigging.normalize import normalize_scan  # noqa: E402
from scanrig.rigging.sections import BodySurface  # noqa: E402
from scanrig.rigging.skeleton import place_joints  # noqa: E402
from scanrig.rigging.slicing import unique_edges  # noqa: E402
from scanrig.skeleton_def import JOINT_NAMES  # noqa: E402

EVAL = tuple(f"{s}_{p}" for s in ("left", "right")
             for p in ("upperarm", "lowerarm", "hand", "thigh", "calf", "foot")) + (
    "hips", "neck", "head")
TRUNK = ("lowertrunk", "uppertrunk", "left_shoulder", "right_shoulder")


def operator_landmarks(scan: Path) -> dict:
    with tempfile.TemporaryDirectory() as d:
        out = Path(d) / "lm.json"
        subprocess.run([sys.executable, str(SHARED / "tools" / "make_landmarks.py"), str(scan),
                        str(out)], check=True, capture_output=True)
        return {k: np.asarray(v["position"], float)
                for k, v in json.loads(out.read_text())["landmarks"].items()}


def load_scan(scan: Path):
    """(normalised scan, BodySurface, operator landmarks, reference joints), the last two
    name -> (3,) in the internal frame."""
    truth = json.loads(scan.with_name(scan.stem + ".truth.json").read_text())
    v, f = load_mesh(scan)
    ns = normalize_scan(v, f, units=truth["units"], up=truth["up"])
    faces = ns.faces[ns.kept[ns.faces].all(axis=1)]
    body = BodySurface.build(ns.vertices, faces, unique_edges(faces), ns.height)
    lm = {k: ns.frame.to_internal(p) for k, p in operator_landmarks(scan).items()}
    ref = {n: ns.frame.to_internal(np.asarray(truth["joints"][n], float))
           for n in JOINT_NAMES if n in truth["joints"]}
    return ns, body, lm, ref


def evaluate(scan: Path) -> dict[str, float]:
    """Joint -> error (mm) of the rig from operator landmarks."""
    _, body, lm, ref = load_scan(scan)
    J = place_joints(lm, body)
    return {n: float(np.linalg.norm(J[i] - ref[n]) * 1000.0)
            for i, n in enumerate(JOINT_NAMES) if n in ref}


def evaluate_auto(scan: Path) -> dict[str, float]:
    from scanrig.jobs import open_scan
    from scanrig.rigging.pipeline import landmarks_from_model, make_rig, solve_rig
    truth = json.loads(scan.with_name(scan.stem + ".truth.json").read_text())
    model = open_scan(scan)
    if model.missing:
        raise RuntimeError(f"incomplete: {', '.join(sorted(model.missing))}")
    state, _, _ = solve_rig(model, landmarks_from_model(model))
    rig = make_rig(model, state)
    mm = 1000.0 * UNIT_METRES[truth["units"]]
    out = {n: float(np.linalg.norm(model.frame.to_source(rig.joints[i])
                                   - np.asarray(truth["joints"][n])) * mm)
           for i, n in enumerate(JOINT_NAMES) if n in truth["joints"]}
    out["_warnings"] = len(rig.warnings)
    return out


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--auto", action="store_true",
                    help="landmarks from detection (the whole automatic pipeline) instead of "
                         "where an operator clicks them")
    ap.add_argument("scans", nargs="*", type=Path,
                    help="scans with NAME.truth.json beside them (default: ../shared/scans "
                         "and the sample)")
    args = ap.parse_args(argv)
    auto = args.auto
    scans = args.scans or sorted((SHARED / "scans").glob("*.ply")) + [
        SHARED / "sample" / "sample_person.ply"]
    per_joint: dict[str, list[float]] = {}
    allev = []
    for scan in scans:
        try:
            e = evaluate_auto(scan) if auto else evaluate(scan)
        except Exception as exc:          # report and go on: this is a measuring script
            print(f"{scan.stem:28s} FAILED {type(exc).__name__}: {exc}")
            continue
        ev = [e[j] for j in EVAL]
        allev += ev
        worst = max(EVAL, key=lambda j: e[j])
        tr = [e[j] for j in TRUNK]
        warn = f"  warnings {e.pop('_warnings')}" if "_warnings" in e else ""
        print(f"{scan.stem:28s} median {np.median(ev):6.1f}  max {max(ev):6.1f} ({worst})"
              f"  trunk median {np.median(tr):6.1f}{warn}")
        for j, x in e.items():
            per_joint.setdefault(j, []).append(x)
    if not allev:
        print("no scan was evaluated", file=sys.stderr)
        return 1
    print(f"\nall evaluated joints: median {np.median(allev):.1f} p95 "
          f"{np.percentile(allev, 95):.1f} max {max(allev):.1f} mm")
    for j in JOINT_NAMES:
        if j in per_joint:
            x = per_joint[j]
            print(f"  {j:15s} median {np.median(x):6.1f}  max {max(x):6.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
