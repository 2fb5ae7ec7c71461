#!/usr/bin/env python3
"""Fit the heights of the landmarks without a sharp surface cue, on the body's own segments.

Usage: scripts/fit_landmark_heights.py

The waist and chest are clicked at the heights of the lumbar and thoracic spine joints, the
neck at the base of the neck, the hip at the hip joint, the knee at the knee joint
(make_landmarks.py).  None has a sharp cue on a horizontal slice, so each is placed at a
fixed share of a segment that detection measures on the body itself:

- hip    : share of the crotch height (above 1: the hip joint is above the crotch)
- knee   : share of the crotch height (the leg's own length, floor to crotch), and share of
           the stature (measured better on these bodies: detection uses it, and the leg's
           share as a second cue whose disagreement lowers the knee's confidence)
- ankle  : share of the crotch height
- waist  : share of crotch -> armpit (the trunk below the arms); also printed: its share
           of crotch -> acromion, which measures better but moved the lowertrunk joint
           further off (see landmarks.CHEST_ON_TORSO), so detection does not use it
- chest  : share of crotch -> acromion (the torso up to the shoulders' top), which
           detection uses, and of crotch -> armpit, its fallback when no acromion is found
- neck   : share of armpit -> head top

The acromion (the top of the shoulder, found from the shoulder's own cap) is a sharper
height than the armpit of an arm lying against the trunk, whose notch can fade over 10 cm
(heavy_female_thighs_touch: the detected armpits 54-62 mm below the operator's, and the
chest on crotch -> armpit 93 mm low).

Fitted (least squares of the share) on the FIT scans, the first ten reference scans of
../shared/scans (the MakeHuman bodies with ordinary proportions), and evaluated on the
others (the ten with unusual proportions and the sample): prints each share and the
median / max height error on both sets.  The values printed are the constants in
scanrig/landmarks.py.
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from eval_landmarks import _make_landmarks_module, default_scans, detect  # noqa: E402

FIT = ("adult_male", "adult_female", "child", "older_heavy_female", "tall_muscular_tpose",
       "thin_female_metres_yup", "male_floor_outliers_yaw30", "female_arms_close",
       "adult_male_dense", "male_hair_hole_seams")
#: (landmark, segment start, segment end): "floor", "crotch", "armpit", "acromion" (the
#: detected acromions' mean height), "top" (the stature)
SEGMENTS = [("hip", "floor", "crotch"), ("knee", "floor", "crotch"), ("knee", "floor", "top"),
            ("ankle", "floor", "crotch"), ("waist", "crotch", "acromion"),
            ("waist", "crotch", "armpit"), ("chest", "crotch", "acromion"),
            ("chest", "crotch", "armpit"), ("neck", "armpit", "top")]


def measure() -> dict:
    """scan -> {"floor", "crotch", "armpit", "acromion", "top", and each landmark's clicked
    height}."""
    ml = _make_landmarks_module()
    out = {}
    for path in default_scans():
        ns, a, _ = detect(path)
        acro = [a.landmarks[f"{sd}_acromion"].position[1] for sd in ("left", "right")
                if not isinstance(a, Exception) and f"{sd}_acromion" in a.landmarks]
        if isinstance(a, Exception) or "crotch" not in a.landmarks or not a.armpit_y \
                or not acro:
            print(f"{path.stem}: skipped (crotch, armpits or acromions missing)")
            continue
        ref = ml.landmarks(str(path))
        y = lambda n: float(ns.frame.to_internal(np.asarray(ref[n]["position"]))[1])  # noqa
        row = {"floor": 0.0, "crotch": a.crotch_y,
               "armpit": float(np.mean(list(a.armpit_y.values()))),
               "acromion": float(np.mean(acro)),
               "top": float(ns.vertices[ns.kept][:, 1].max())}
        row.update({"hip": 0.5 * (y("left_hip") + y("right_hip")),
                    "knee": 0.5 * (y("left_knee") + y("right_knee")),
                    "ankle": 0.5 * (y("left_ankle") + y("right_ankle")),
                    "waist": y("waist"), "chest": y("chest"), "neck": y("neck")})
        out[path.stem] = row
    return out


def main() -> int:
    rows = measure()
    fit = [r for n, r in rows.items() if n in FIT]
    rest = [r for n, r in rows.items() if n not in FIT]
    print(f"fitted on {len(fit)} scans: {', '.join(n for n in rows if n in FIT)}")
    print(f"evaluated on {len(rest)}: {', '.join(n for n in rows if n not in FIT)}")
    # how far a body's segments are from the fit set's proportions: the confidence of a
    # height placed by a share falls as its segment's proportion of the stature departs
    for a, b in sorted({(a, b) for _, a, b in SEGMENTS if b != "top" or a != "floor"}):
        prop = np.array([(r[b] - r[a]) / r["top"] for r in fit])
        print(f"segment {a}->{b}: {prop.mean():.3f} +- {prop.std(ddof=1):.3f} of the stature")
    for name, a, b in SEGMENTS:
        share = lambda r: (r[name] - r[a]) / (r[b] - r[a])  # noqa: E731
        k = float(np.mean([share(r) for r in fit]))
        err = lambda rs: np.abs([r[a] + k * (r[b] - r[a]) - r[name] for r in rs]) * 1000  # noqa
        ef, er = err(fit), err(rest)
        print(f"{name:6s} share of {a}->{b}: {k:.3f}   fit median {np.median(ef):5.1f} max "
              f"{ef.max():5.1f} mm   held out median {np.median(er):5.1f} max {er.max():5.1f} mm")
    return 0


if __name__ == "__main__":
    sys.exit(main())
