#!/usr/bin/env python3
"""Fit scanrig.rigging.landmarks.WRIST_RISE and report the wrists it gives.

Detection puts an arm's wrist where its section sizes (smoothed over three sections) have
risen WRIST_RISE above the forearm's narrowest, on the hand's side (landmarks.
_wrist_on_trace).  For each candidate rise the scans are rigged automatically, as
``scanrig rig`` rigs them, and each hand joint (the wrist's joint) is compared with the
reference one along the forearm (the reference lower arm -> hand direction: the error the
rise moves; positive towards the elbow).  The fitted rise is the candidate with the
smallest median absolute error along the forearm over the TRAIN scans (the ten plain
reference scans, as scripts/fit_joint_offsets.py fits on); the lower rise on a tie.

    python3 scripts/fit_wrist_rise.py [--heldout DIR ...]

Prints, per candidate, the median / max absolute error along the forearm and the median
signed one on TRAIN, on the other shared scans (TEST) and on the scans of each --heldout
folder (make_heldout.py's variants), then the fitted value.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from fit_joint_offsets import SHARED, TRAIN  # noqa: E402

from scanrig.io.mesh import load_mesh  # noqa: E402
from scanrig.rigging import landmarks  # noqa: E402
from scanrig.rigging.pipeline import build_scan_model, landmarks_from_model, solve_rig  # noqa: E402
from scanrig.skeleton_def import JOINT_NAMES  # noqa: E402

CANDIDATES = tuple(round(0.01 * k, 2) for k in range(11))


def along_forearm_errors(scan: Path, rises) -> dict[float, list[float]]:
    """Rise -> the hand joints' signed errors along the forearm (mm), both arms."""
    truth = json.loads(scan.with_name(scan.stem + ".truth.json").read_text())
    v, f = load_mesh(scan)
    out: dict[float, list[float]] = {}
    committed = landmarks.WRIST_RISE
    try:
        for rise in rises:
            landmarks.WRIST_RISE = rise
            model = build_scan_model(v, f)
            lms = landmarks_from_model(model, propose_unseen_arms=True)
            if any(n not in lms for n in ("left_wrist", "right_wrist")):
                out[rise] = []
                continue
            state, _, _ = solve_rig(model, lms, weights=False)
            errs = []
            for side in ("left", "right"):
                hand = model.frame.to_internal(
                    np.asarray(truth["joints"][f"{side}_hand"], float))
                elbow = model.frame.to_internal(
                    np.asarray(truth["joints"][f"{side}_lowerarm"], float))
                d = (elbow - hand) / np.linalg.norm(elbow - hand)
                got = state.joints[JOINT_NAMES.index(f"{side}_hand")]
                errs.append(1e3 * float((got - hand) @ d))      # the internal frame is in m
            out[rise] = errs
    finally:
        landmarks.WRIST_RISE = committed           # the module as committed, for callers
    return out


def summary(per_scan: dict[str, dict[float, list[float]]], rise: float) -> str:
    e = np.array([x for r in per_scan.values() for x in r.get(rise, [])])
    if not len(e):
        return "no arms"
    return (f"|err| median {np.median(np.abs(e)):5.1f} max {np.abs(e).max():5.1f}, "
            f"signed median {np.median(e):+5.1f} mm ({len(e)} hands)")


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--heldout", type=Path, nargs="*", default=[],
                    help="folders of held-out variants (make_heldout.py) to report on")
    args = ap.parse_args(argv)
    scans = sorted((SHARED / "scans").glob("*.ply"))
    groups = {"TRAIN": [s for s in scans if s.stem in TRAIN],
              "TEST": [s for s in scans if s.stem not in TRAIN]}
    for d in args.heldout:
        groups[str(d)] = sorted(d.glob("*.ply"))
    measured: dict[str, dict[str, dict[float, list[float]]]] = {}
    for name, paths in groups.items():
        measured[name] = {}
        for p in paths:
            try:
                measured[name][p.stem] = along_forearm_errors(p, CANDIDATES)
            except Exception as exc:       # a scan detection refuses: reported, not fitted
                print(f"{name}: {p.stem}: {type(exc).__name__}: {exc}", file=sys.stderr)
    train = measured["TRAIN"]

    def score(rise: float) -> float:
        e = [abs(x) for r in train.values() for x in r.get(rise, [])]
        return float(np.median(e)) if e else float("inf")

    best = min(CANDIDATES, key=lambda r: (round(score(r), 3), r))
    for rise in CANDIDATES:
        print(f"WRIST_RISE {rise:.2f}" + ("  <- fitted" if rise == best else ""))
        for name in measured:
            print(f"  {name:28s} {summary(measured[name], rise)}")
    print(f"\nWRIST_RISE = {best}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
