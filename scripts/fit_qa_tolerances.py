#!/usr/bin/env python3
"""Fit the measurement part of the QA's left/right tolerances on the training scans' rigs.

    python3 scripts/eval_qa.py --keep-rigs /tmp/qa_rigs          # rigs every scan (minutes)
    python3 scripts/fit_qa_tolerances.py /tmp/qa_rigs

A left/right check compares two measurements of the rig, each with its own error: the joints
at a bone's ends, the hip landmarks' heights.  Its tolerance is ``QA_Z`` (3) standard
deviations of the difference, where the variance is the anatomy's (from the literature, in
``core/rigging/qa.py``) plus the measurement's.  The measurement's part is what this script
fits: on the rigs ``eval_qa.py`` made of the TRAIN scans (``fit_qa_confidence.TRAIN_SOURCES``,
every other scan of each table of ../shared/scans/README.md, and the variants made from them)
that were not broken on purpose, i.e. the rig by detection and the rig from the operator's 23
landmarks (``make_landmarks.py``), whose reference skeletons are mirror images:

- ``BONE_LENGTH_SD[bone]``: the RMS of left length - right length, per paired bone (m);
- ``SPLIT_SD[joint]``: the RMS of the split at a knee, elbow or wrist
  (``qa.LIMB_SPLITS``: the upper bone's left - right difference less the lower bone's);
- ``HIP_LEVEL_SD``: the RMS of left hip joint height - right hip joint height on the
  operator's rigs alone (m).  Detection places both hips at one height by construction, so
  its rigs would only lower the figure; the operator's spread is the one to allow for.
- ``WAIST_SHARE``: the mean share of the crotch landmark -> head_top landmark height at
  which the reference waist (lowertrunk) joint is, on the same rigs (detection's and the
  operator's); the calibrated confidences' ``waist_level`` evidence is how far a rig's waist
  joint is from that height.  Printed with its sd, as a share and in 0.01 x the stature, on
  the training and the held-out rigs, and the same for the share of crotch -> armpits (the
  proportion detection places the waist by) for comparison.

It prints the values to paste into ``core/rigging/qa.py``, then how many unbroken rigs each
tolerance, so fitted, flags on the training part and on the held-out part (every other scan
and its variants, the sample), and how many of those are right (every joint under 25 mm: a
flag on one is a false alarm).
"""
from __future__ import annotations

import argparse
import pickle
import sys
from pathlib import Path

import numpy as np
from fit_qa_confidence import split_of

from scanrig.bench import joint_errors
from scanrig.skeleton_def import JOINT_INDEX

#: a rig whose every joint is this close (mm) is right: a flag on it is a false alarm
GOOD_MM = 25.0


def source_of(truth: dict, name: str) -> str:
    """The shared scan a rig's scan was made from (as eval_qa.source_of)."""
    spec = truth.get("spec", {})
    return (spec.get("variant", {}).get("of") or truth.get("heldout", {}).get("from")
            or truth.get("name") or name)


def waist_shares(rig, truth: dict) -> dict[str, float]:
    """The reference waist joint's height as shares of crotch -> head_top and of crotch ->
    the armpits' mean (the rig's landmarks), and those spans over the stature."""
    from scanrig.rigging import qa
    lm = rig.landmarks
    H = qa._mesh_products(rig).stature
    ref = float(rig.frame.to_internal(np.asarray(truth["joints"]["lowertrunk"], float))[1])
    crotch, top = float(lm["crotch"].position[1]), float(lm["head_top"].position[1])
    pits = 0.5 * float(lm["left_armpit"].position[1] + lm["right_armpit"].position[1])
    return {"waist_top": (ref - crotch) / (top - crotch), "span_top": (top - crotch) / H,
            "waist_pits": (ref - crotch) / (pits - crotch), "span_pits": (pits - crotch) / H}


def measures(rig) -> dict[str, float]:
    """Left - right, per paired bone (``bone``) and for the hip joints' height (``hip_dy``)."""
    from scanrig.rigging import qa
    out = {b: qa._bone_length(rig, f"left_{b}") - qa._bone_length(rig, f"right_{b}")
           for b in qa.PAIRED_BONES}
    for joint, (a, b, _) in qa.LIMB_SPLITS.items():
        out[f"split_{joint}"] = out[a] - out[b]
    out["hip_dy"] = float(rig.joints[JOINT_INDEX["left_thigh"], 1]
                          - rig.joints[JOINT_INDEX["right_thigh"], 1])
    out["_lengths"] = {b: max(qa._bone_length(rig, f"left_{b}"),
                              qa._bone_length(rig, f"right_{b}")) for b in qa.PAIRED_BONES}
    return out


def load(folder: Path) -> list[dict]:
    """One row per unbroken rig: scan, kind ("auto..." or "given"), split, measures."""
    rows = []
    for path in sorted(folder.glob("*.rigs.pkl")):
        with open(path, "rb") as fh:
            kept = pickle.load(fh)
        split = split_of(source_of(kept["truth"], kept["name"]))
        for kind, rig in kept["rigs"]:
            if kind.startswith("broken"):
                continue
            good = max(joint_errors(rig, kept["truth"]).values()) < GOOD_MM
            rows.append({"scan": kept["name"], "kind": kind, "split": split, "good": good,
                         **measures(rig), **waist_shares(rig, kept["truth"])})
    return rows


def rms(values) -> float:
    v = np.asarray(list(values), dtype=float)
    return float(np.sqrt(np.mean(v ** 2))) if v.size else float("nan")


def main(argv: list[str] | None = None) -> int:
    from scanrig.rigging import qa
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("rigs", type=Path, help="eval_qa.py --keep-rigs's folder")
    args = ap.parse_args(argv)
    rows = load(args.rigs)
    train = [r for r in rows if r["split"] == "train"]
    test = [r for r in rows if r["split"] == "test"]
    print(f"{len(rows)} unbroken rigs: {len(train)} of the training scans, {len(test)} held out")
    sd = {b: round(rms(r[b] for r in train), 4) for b in qa.PAIRED_BONES}
    operator = [r for r in train if r["kind"] == "given"]
    hip_sd = round(rms(r["hip_dy"] for r in operator), 4)
    split_sd = {j: round(rms(r[f"split_{j}"] for r in train), 4) for j in qa.LIMB_SPLITS}
    print("\npaste into core/rigging/qa.py:")
    print("BONE_LENGTH_SD: dict[str, float] = {")
    for b, v in sd.items():
        print(f'    "{b}": {v},')
    print("}")
    print("SPLIT_SD: dict[str, float] = {"
          + ", ".join(f'"{j}": {v}' for j, v in split_sd.items()) + "}")
    print(f"HIP_LEVEL_SD = {hip_sd}")
    waist_share = round(float(np.mean([r["waist_top"] for r in train])), 4)
    print(f"WAIST_SHARE = {waist_share}")
    print("\nthe reference waist joint's height, as a share of the rig's crotch -> head_top "
          "(WAIST_SHARE) and of crotch -> armpits: mean, sd, and the sd of the height it "
          "predicts, in 0.01 x the stature (the training share's mean for both parts)")
    for key, span in (("waist_top", "span_top"), ("waist_pits", "span_pits")):
        mean = float(np.mean([r[key] for r in train]))
        for part, sel in (("train", train), ("test", test)):
            v = np.array([r[key] for r in sel])
            res = np.array([(r[key] - mean) * r[span] for r in sel]) * 100
            print(f"  {key:10s} {part:5s}: {len(sel)} rigs, mean {v.mean():.4f}, sd "
                  f"{v.std():.4f}; residual RMS {rms(res):.2f}, largest {np.abs(res).max():.2f}")

    print(f"\nunbroken rigs flagged with those values, as 'flagged of rigs (of them right: "
          f"every joint < {GOOD_MM:.0f} mm, a false alarm)':")
    for b in qa.PAIRED_BONES:
        for part, sel in (("train", train), ("test", test)):
            tol = [qa.asymmetry_tolerance(b, r["_lengths"][b], sd=sd[b]) for r in sel]
            hit = [r for r, t in zip(sel, tol) if abs(r[b]) > t]
            worst = max(abs(r[b]) / t for r, t in zip(sel, tol)) if sel else float("nan")
            print(f"  {b:9s} {part:5s}: {len(hit)} of {len(sel)} ({sum(r['good'] for r in hit)}"
                  f" of {sum(r['good'] for r in sel)}; largest |diff| / tolerance {worst:.2f})")
    for joint, (a, b, _) in qa.LIMB_SPLITS.items():
        for part, sel in (("train", train), ("test", test)):
            tol = [qa.split_tolerance(joint, r["_lengths"][a], r["_lengths"][b],
                                      sd=split_sd[joint]) for r in sel]
            hit = [r for r, t in zip(sel, tol) if abs(r[f"split_{joint}"]) > t]
            worst = max(abs(r[f"split_{joint}"]) / t for r, t in zip(sel, tol))
            print(f"  {joint} split {part:5s}: {len(hit)} of {len(sel)} "
                  f"({sum(r['good'] for r in hit)} of {sum(r['good'] for r in sel)}; largest "
                  f"|split| / tolerance {worst:.2f})")
    for part, sel in (("train", train), ("test", test)):
        tol = qa.hip_level_tolerance(sd=hip_sd)
        hit = [r for r in sel if abs(r["hip_dy"]) > tol]
        big = max((abs(r["hip_dy"]) for r in sel), default=float("nan"))
        print(f"  hip height {part:5s}: {len(hit)} of {len(sel)} ({sum(r['good'] for r in hit)}"
              f" of {sum(r['good'] for r in sel)}; tolerance {tol * 1000:.0f} mm, largest "
              f"{big * 1000:.0f} mm)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
