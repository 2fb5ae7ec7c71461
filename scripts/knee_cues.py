#!/usr/bin/env python3
"""The knee's two height cues against the operator's knee, on the detected rigs.

Usage: python3 scripts/knee_cues.py RIGS_DIR

RIGS_DIR is what ``scripts/eval_qa.py --keep-rigs`` wrote (NAME.rigs.pkl: each scan's
rigs and truth).  Detection puts the knee landmark at ``KNEE_ON_STATURE`` of the stature
(the stature cue) and checks it against ``KNEE_ON_LEG`` of the crotch's height (the leg
cue); their disagreement lowers the knee's score (scanrig.rigging.landmarks).  For every
scan's detected rig ("auto"), both knees, this prints each cue's height error against the
operator's knee click (its "given" rig; make_landmarks.py from the truth), per split of
``fit_qa_confidence.TRAIN_SOURCES``:

- the errors of the stature cue, the leg cue and of blends ``(1 - w) stature + w leg``:
  w = 0 (detection), w = the inverse-variance weight of the training errors (the spreads
  alone), and w = the least-squares weight on the training errors (their covariance too);
- per source scan, both cues' mean errors and their disagreement in 0.02 H (the unit of the
  knee's score), with the knee joint's height error.

Heights are above the kept body's lowest point; H is the kept body's height.
"""
from __future__ import annotations

import argparse
import pickle
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

from eval_qa import source_of
from fit_qa_confidence import split_of

from scanrig.rigging.landmarks import KNEE_ON_LEG, KNEE_ON_STATURE
from scanrig.skeleton_def import JOINT_INDEX


def knee_rows(rigs_dir: Path) -> list[dict]:
    """One row per detected knee: its scan, split and the heights (m) the cues use."""
    rows = []
    for path in sorted(rigs_dir.glob("*.rigs.pkl")):
        with open(path, "rb") as fh:
            kept = pickle.load(fh)
        rigs = dict(kept["rigs"])
        auto, given = rigs.get("auto"), rigs.get("given")
        if auto is None or given is None:
            continue
        y = auto.vertices[auto.kept, 1]
        floor, H = float(y.min()), float(np.ptp(y))
        source = source_of(kept["truth"], kept["name"])
        crotch = float(auto.landmarks["crotch"].position[1]) - floor
        for side in ("left", "right"):
            if auto.landmarks[f"{side}_knee"].source != "auto":
                continue
            true = auto.frame.to_internal(np.asarray(kept["truth"]["joints"][f"{side}_calf"]))
            rows.append({
                "name": kept["name"], "source": source, "split": split_of(source), "H": H,
                "stature_cue": KNEE_ON_STATURE * H, "leg_cue": KNEE_ON_LEG * crotch,
                "click": float(given.landmarks[f"{side}_knee"].position[1]) - floor,
                "joint_error": float(auto.joints[JOINT_INDEX[f"{side}_calf"], 1] - true[1])})
    return rows


def _stats(e: np.ndarray) -> str:
    a = np.abs(e)
    return (f"rms {np.sqrt(np.mean(e ** 2)):5.1f}  median {np.median(a):5.1f}  "
            f"p95 {np.percentile(a, 95):5.1f}  max {a.max():5.1f} mm")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("rigs", type=Path, help="eval_qa.py --keep-rigs's folder")
    args = ap.parse_args(argv)
    rows = knee_rows(args.rigs)
    if not rows:
        print(f"no detected knees with an operator's rig in {args.rigs}")
        return 1
    es = {sp: np.array([(r["stature_cue"] - r["click"]) * 1000 for r in rows
                        if r["split"] == sp]) for sp in ("train", "test")}
    el = {sp: np.array([(r["leg_cue"] - r["click"]) * 1000 for r in rows
                        if r["split"] == sp]) for sp in ("train", "test")}
    s, g = es["train"], el["train"]                      # stature cue, leg cue
    w_iv = float(np.var(s) / (np.var(s) + np.var(g)))
    d = g - s
    w_ls = float(-(s @ d) / (d @ d))                         # argmin |s + w d|
    print(f"knee cues: {KNEE_ON_STATURE} H (stature) and {KNEE_ON_LEG} x crotch (leg); "
          f"weights from the training knees: inverse-variance {w_iv:.2f}, least-squares "
          f"{w_ls:.2f} (correlation of the two errors {np.corrcoef(s, g)[0, 1]:.2f})")
    for sp in ("train", "test"):
        print(f"{sp}: {len(es[sp])} knees; height error against the operator's knee")
        print(f"  stature cue (w = 0, detection)   {_stats(es[sp])}")
        print(f"  leg cue (w = 1)                  {_stats(el[sp])}")
        for what, w in (("inverse-variance", w_iv), ("least-squares", w_ls)):
            print(f"  w = {w:5.2f} ({what + ')':17s}  {_stats((1 - w) * es[sp] + w * el[sp])}")
    by = defaultdict(list)
    for r in rows:
        by[r["source"]].append(r)
    print("\nsource                         split  stature  leg  disagreement  knee joint y "
          "(mm, mm, 0.02 H, mm; means over its detected knees)")
    for src, rs in sorted(by.items()):
        m = {k: float(np.mean([r[k] for r in rs])) for k in ("stature_cue", "leg_cue", "click",
                                                             "joint_error", "H")}
        print(f"{src:30s} {rs[0]['split']:5s} {(m['stature_cue'] - m['click']) * 1000:7.1f} "
              f"{(m['leg_cue'] - m['click']) * 1000:6.1f} "
              f"{(m['leg_cue'] - m['stature_cue']) / (0.02 * m['H']):8.2f} "
              f"{m['joint_error'] * 1000:12.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
