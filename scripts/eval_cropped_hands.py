#!/usr/bin/env python3
"""Hands the scanner's volume cropped: how far off are their wrists?

    python3 scripts/eval_cropped_hands.py [SCAN.ply ...] [--sides left,right] [--past 0.05]
                                          [--json OUT]

Crops each hand of each scan given (default ../shared/scans/*.ply) as make_stress.py's
``crop_hand`` does (across the palm, 0.05 H past the wrist joint, or ``--past`` H), rigs the
cropped scan automatically (as ``scanrig rig`` does) and prints, per hand: the wrist
(``*_hand``) and elbow (``*_lowerarm``) joints' distance to the truth (mm, the scan's
frame), the wrist landmark's confidence, whether the QA warned ``hand_cropped``, and the
largest move of any other joint (but that arm's elbow) from the uncropped scan's rig.  It
also prints where a second cue would put the wrist: the rig's elbow joint plus the upper
arm's length (shoulder -> elbow joint) times FOREARM_ON_UPPER_ARM, towards the rig's wrist
joint.  Then the median, p90 and max of each over the hands.  Nothing is fitted here.
"""
from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
SHARED = ROOT.parent / "shared"
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "scripts"))

from make_stress import Scan, crop_hand  # noqa: E402

from scanrig.bench import joint_errors  # noqa: E402
from scanrig.errors import ScanRigError  # noqa: E402
from scanrig.rigging.pipeline import (  # noqa: E402
    build_scan_model,  # noqa: E402
    landmarks_from_model,
    make_rig,
    solve_rig,
)
from scanrig.skeleton_def import JOINT_INDEX  # noqa: E402

#: the forearm's length (elbow -> wrist joint) over the upper arm's (shoulder -> elbow):
#: Drillis & Contini's 0.146 H over 0.186 H
FOREARM_ON_UPPER_ARM = 0.146 / 0.186


def rig_of(V: np.ndarray, F: np.ndarray):
    """The automatic rig of a mesh (with the QA), as ``scanrig rig`` makes it."""
    model = build_scan_model(V, F)
    lms = landmarks_from_model(model)
    state, _, _ = solve_rig(model, lms)
    return make_rig(model, state), lms


def ratio_error(rig, truth: dict, side: str) -> float:
    """Distance (mm) to the truth of the wrist put at the forearm's share of the upper arm."""
    J = rig.joints
    sh, el, wr = (J[JOINT_INDEX[f"{side}_{n}"]] for n in ("upperarm", "lowerarm", "hand"))
    d = (wr - el) / np.linalg.norm(wr - el)
    guess = el + d * FOREARM_ON_UPPER_ARM * np.linalg.norm(el - sh)
    one = replace_joint(rig, JOINT_INDEX[f"{side}_hand"], guess)
    return joint_errors(one, truth)[f"{side}_hand"]


def replace_joint(rig, i: int, p: np.ndarray):
    """The rig with joint ``i`` at ``p`` (for measuring a guess with joint_errors)."""
    J = np.array(rig.joints)
    J[i] = p
    return replace(rig, joints=J)


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("scans", nargs="*", type=Path,
                    default=sorted((SHARED / "scans").glob("*.ply")),
                    help="scans with NAME.truth.json beside them (default the shared scans)")
    ap.add_argument("--sides", default="left,right", help="hands to crop (default both)")
    ap.add_argument("--past", type=float, default=0.05,
                    help="where the cut is, past the wrist joint (x stature; default 0.05)")
    ap.add_argument("--json", type=Path, help="write the rows to this file too")
    args = ap.parse_args(argv)
    rows = []
    print(f"{'scan':44s} {'side':5s} {'wrist':>6s} {'elbow':>6s} {'conf':>5s} "
          f"{'warned':>6s} {'other':>6s} {'ratio':>6s}")
    for path in args.scans:
        s = Scan(path)
        try:
            whole, _ = rig_of(s.V, s.F)
        except ScanRigError as exc:
            print(f"{path.stem}: not rigged uncropped ({exc})")
            continue
        e_whole = joint_errors(whole, s.truth)
        for side in args.sides.split(","):
            V, F, _ = crop_hand(s.V, s.F, s.labels, s.J, side, s.H, args.past)
            try:
                rig, lms = rig_of(V, F)
            except ScanRigError as exc:
                print(f"{path.stem} {side}: not rigged ({exc})")
                continue
            e = joint_errors(rig, s.truth)
            moved = max(float(np.linalg.norm(rig.frame.to_source(rig.joints[i])
                                             - whole.frame.to_source(whole.joints[i]))) / s.mm
                        for n, i in JOINT_INDEX.items()
                        if n not in (f"{side}_hand", f"{side}_lowerarm"))
            row = {"scan": path.stem, "side": side, "wrist": e[f"{side}_hand"],
                   "elbow": e[f"{side}_lowerarm"],
                   "wrist_uncropped": e_whole[f"{side}_hand"],
                   "confidence": float(lms[f"{side}_wrist"].confidence),
                   "warned": any(w.code == "hand_cropped" for w in rig.warnings),
                   "other_moved": moved, "ratio": ratio_error(rig, s.truth, side),
                   "errors": e}
            rows.append(row)
            print(f"{path.stem:44s} {side:5s} {row['wrist']:6.1f} {row['elbow']:6.1f} "
                  f"{row['confidence']:5.2f} {str(row['warned']):>6s} {moved:6.1f} "
                  f"{row['ratio']:6.1f}", flush=True)
    if rows:
        for key in ("wrist", "elbow", "other_moved", "ratio", "wrist_uncropped"):
            v = np.array([r[key] for r in rows])
            print(f"{key:16s} median {np.median(v):6.1f}  p90 {np.percentile(v, 90):6.1f}  "
                  f"max {v.max():6.1f} mm")
        print(f"warned hand_cropped: {sum(r['warned'] for r in rows)} of {len(rows)}")
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
