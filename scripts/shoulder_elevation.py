#!/usr/bin/env python3
"""Measure skeleton.JointConstants.shoulder_cap_elevation and report the shoulders it gives.

The shoulder joint of an arm not raised past RAISED_DEG sits a side cap inside the outermost
point of the shoulder at the joint's height (skeleton.shoulder_joint).  The cap was set on
the ten plain reference scans (TRAIN, as scripts/fit_joint_offsets.py fits on), whose arms
hang a little out from the trunk; an arm raised further has its side cap over the cosine
ratio from that elevation.  The elevation is the median, over TRAIN's arms below RAISED_DEG,
of the upper arm's angle from hanging (acromion -> elbow) with make_landmarks.py's
landmarks (where an operator clicks them).

    python3 scripts/shoulder_elevation.py [--heldout DIR ...]

Prints the elevation measured, then the upper-arm joint's error (mm; median / max) on
TRAIN, on the other shared scans (TEST) and on each --heldout folder (make_abducted.py's
or make_heldout.py's scans with truth), binned by elevation, with the committed constant
and with no cap correction (the rule before it), each from make_landmarks.py's landmarks.
"""
from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from eval_joints import operator_landmarks  # noqa: E402
from fit_joint_offsets import SHARED, TRAIN  # noqa: E402

from scanrig.io.mesh import load_mesh  # noqa: E402
from scanrig.rigging import skeleton  # noqa: E402
from scanrig.rigging.pipeline import build_scan_model, landmarks_from_model  # noqa: E402
from scanrig.skeleton_def import JOINT_NAMES  # noqa: E402

BINS = (0, 25, 30, 35, 40, 45, 50)


def operator_arms(scan: Path) -> list[tuple[float, float, float]]:
    """(elevation, error with the committed constant, error with no correction), mm, per
    arm below RAISED_DEG, from make_landmarks.py's landmarks."""
    truth = json.loads(scan.with_name(scan.stem + ".truth.json").read_text())
    model = build_scan_model(*load_mesh(scan))
    given = {n: model.frame.to_internal(p) for n, p in operator_landmarks(scan).items()}
    lms = landmarks_from_model(model, given)
    L = {n: lm.position for n, lm in lms.items()}
    joints = {key: skeleton.place_joints(L, model.body, constants=c) for key, c in (
        ("now", skeleton.CONSTANTS),
        ("before", replace(skeleton.CONSTANTS, shoulder_cap_elevation=90.0)))}
    rows = []
    for side in ("left", "right"):
        phi = skeleton.upper_arm_elevation(L, side)
        if phi > skeleton.RAISED_DEG:
            continue
        ref = model.frame.to_internal(np.asarray(truth["joints"][f"{side}_upperarm"], float))
        i = JOINT_NAMES.index(f"{side}_upperarm")
        rows.append((phi, *(1e3 * float(np.linalg.norm(joints[k][i] - ref))
                            for k in ("now", "before"))))
    return rows


def report(name: str, rows: list[tuple[float, float, float]]) -> None:
    print(f"{name}: {len(rows)} arms")
    for lo, hi in zip(BINS[:-1], BINS[1:]):
        r = np.array([x for x in rows if lo <= x[0] < hi])
        if len(r):
            print(f"  elevation {lo:2d}-{hi:2d}: {len(r):3d} arms, now {np.median(r[:, 1]):5.1f} / "
                  f"{r[:, 1].max():5.1f} mm, no correction {np.median(r[:, 2]):5.1f} / "
                  f"{r[:, 2].max():5.1f}")


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--heldout", nargs="*", type=Path, default=[])
    args = ap.parse_args(argv)
    scans = sorted((SHARED / "scans").glob("*.ply"))
    per = {s.stem: operator_arms(s) for s in scans}
    train = [x for n in TRAIN for x in per[n]]
    measured = float(np.median([x[0] for x in train]))
    print(f"upper-arm elevation, median of TRAIN's {len(train)} arms below "
          f"{skeleton.RAISED_DEG:g} degrees: {measured:.1f} degrees "
          f"(committed: {skeleton.CONSTANTS.shoulder_cap_elevation:g})")
    report("TRAIN", train)
    report("TEST (the other shared scans)", [x for n, r in per.items() if n not in TRAIN
                                             for x in r])
    for d in args.heldout:
        report(str(d), [x for s in sorted(d.glob("*.ply")) for x in operator_arms(s)])
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
