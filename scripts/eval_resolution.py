#!/usr/bin/env python3
"""One body at several resolutions: do the automatic joints agree?

    python3 scripts/eval_resolution.py [SCAN.ply] [--counts 15000,30000,100000] [--landmarks]

Decimates the scan (default ../shared/scans/adult_male_dense.ply, 394K triangles) with
fast_simplification to each count, rigs every version automatically (as ``scanrig rig``
does) and prints, per version, each joint's distance to the full mesh's joint (in the
scan's own frame and units, as mm) and to the reference joint, then the largest distance
per joint over the versions.  Issue 9's goal: every joint within 10 mm.  With
``--landmarks``, also the detected landmarks that moved more than 5 mm (the usual cause of
a joint that moves: which landmark, and along which axis, in the scan's frame).
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import fast_simplification
import numpy as np

ROOT = Path(__file__).resolve().parent.parent
SHARED = ROOT.parent / "shared"
sys.path.insert(0, str(ROOT))

from scanrig.frame import UNIT_METRES  # noqa: E402
from scanrig.io.mesh import load_mesh  # noqa: E402
from scanrig.rigging.pipeline import (build_scan_model, landmarks_from_model, make_rig,  # noqa: E402
                                      solve_rig)
from scanrig.skeleton_def import JOINT_NAMES  # noqa: E402

#: millimetres per unit of a scan
MM = {units: 1000.0 * metres for units, metres in UNIT_METRES.items()}


def joints_at(v: np.ndarray, f: np.ndarray, units: str) -> tuple[np.ndarray, dict]:
    """(19, 3) automatic joints and name -> (3,) landmark, in the scan's own frame, in mm."""
    model = build_scan_model(v, f)
    if model.missing:
        raise RuntimeError(f"incomplete: {', '.join(sorted(model.missing))}")
    landmarks = landmarks_from_model(model)
    state, _, _ = solve_rig(model, landmarks)
    rig = make_rig(model, state, qa=False)
    lms = {n: model.frame.to_source(lm.position) * MM[units] for n, lm in landmarks.items()}
    return np.array([model.frame.to_source(j) for j in rig.joints]) * MM[units], lms


def main(argv: list[str]) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     epilog="The joints are compared in the scan's own frame "
                                            "and units, as mm.")
    parser.add_argument("scan", nargs="?", type=Path,
                        default=SHARED / "scans" / "adult_male_dense.ply",
                        help="the body (default ../shared/scans/adult_male_dense.ply); its "
                             "NAME.truth.json must be beside it")
    parser.add_argument("--counts", default="15000,30000,100000",
                        help="triangle counts to decimate to, comma-separated")
    parser.add_argument("--landmarks", action="store_true",
                        help="also print the detected landmarks that moved more than 5 mm")
    args = parser.parse_args(argv)
    try:
        counts = [int(c) for c in args.counts.split(",")]
    except ValueError:
        parser.error(f"--counts: comma-separated whole numbers, got {args.counts!r}")
    scan, show_landmarks = args.scan, args.landmarks
    if not scan.with_name(scan.stem + ".truth.json").is_file():
        parser.error(f"no reference joints beside {scan} ({scan.stem}.truth.json)")
    truth = json.loads(scan.with_name(scan.stem + ".truth.json").read_text())
    units = truth["units"]
    ref = np.array([truth["joints"][n] for n in JOINT_NAMES], float) * MM[units]
    v, f = load_mesh(scan)
    full, full_lms = joints_at(v, f, units)
    print(f"{scan.stem}: {len(f)} triangles, joints vs reference median "
          f"{np.median(np.linalg.norm(full - ref, axis=1)):.1f} mm")
    worst = np.zeros(len(JOINT_NAMES))
    for n in counts:
        sv, sf = fast_simplification.simplify(v.astype(np.float32), f.astype(np.int32),
                                              target_count=n)
        J, lms = joints_at(np.asarray(sv, float), np.asarray(sf, np.int64), units)
        d = np.linalg.norm(J - full, axis=1)
        worst = np.maximum(worst, d)
        k = int(np.argmax(d))
        print(f"  {len(sf):7d} triangles: to the full mesh's joints median {np.median(d):5.1f}"
              f"  max {d.max():5.1f} mm ({JOINT_NAMES[k]});  to the reference median "
              f"{np.median(np.linalg.norm(J - ref, axis=1)):5.1f}")
        if show_landmarks:
            moved = {n: lms[n] - full_lms[n] for n in lms if n in full_lms}
            for n, dv in sorted(moved.items(), key=lambda x: -np.linalg.norm(x[1])):
                if np.linalg.norm(dv) > 5.0:
                    print(f"      {n:15s} moved {np.linalg.norm(dv):5.1f} mm  "
                          f"(dx, dy, dz) = ({dv[0]:+.1f}, {dv[1]:+.1f}, {dv[2]:+.1f})")
    print("largest distance to the full mesh's joint over the versions (mm):")
    for name, w in sorted(zip(JOINT_NAMES, worst), key=lambda x: -x[1]):
        print(f"  {name:15s} {w:6.1f}")


if __name__ == "__main__":
    main(sys.argv[1:])
