#!/usr/bin/env python3
"""Fit the joint offsets of scanrig.rigging.skeleton (JointConstants.offsets) and report accuracy.

The landmarks are where an operator clicks them (../shared/tools/make_landmarks.py); each
joint rule gives a base point (a section centre, a thigh axis, a shoulder cap...) and the
offset of the reference joint from it is measured in units of the section's own width,
the stature and the section's depth (see skeleton.place_joints).  The fitted value of each
kind is the median over the TRAIN scans (both sides pooled, lateral mirrored); joints that
depend on other joints (pelvis, spine, clavicles) are refitted until nothing changes.

The hip joints' lateral place is a fraction of a frame half-breadth that mixes the hip
landmarks' half-distance with the shoulder joints' (skeleton.hip_base): the shoulders' share
(JointConstants.hip_frame_shoulders) is b / (a + b) of the least-squares fit, on the same
scans and sides, of the reference hip joint's distance from the hip landmarks' midline as
a * hips + b * shoulders (no intercept; the shoulder joints as the rules place them).

    python3 scripts/fit_joint_offsets.py          # fit on TRAIN, report TRAIN and TEST

It prints the offsets as a Python literal for JointConstants.offsets, then the accuracy with
those offsets on the scans fitted on and on the scans left out.
"""
from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from eval_joints import EVAL, SHARED, TRUNK  # noqa: E402
from eval_joints import load_scan as load

from scanrig.rigging.skeleton import CONSTANTS, OFFSET_KINDS, place_joints  # noqa: E402
from scanrig.skeleton_def import JOINT_NAMES  # noqa: E402

#: the ten plain reference scans (../shared/README.md's first table): fitted on
TRAIN = ("adult_male", "adult_female", "child", "older_heavy_female", "tall_muscular_tpose",
         "thin_female_metres_yup", "male_floor_outliers_yaw30", "female_arms_close",
         "adult_male_dense", "male_hair_hole_seams")


def hip_frame_share(data, constants) -> float:
    """The shoulder joints' share of the hip joints' frame breadth (see the module
    docstring)."""
    rows, target = [], []
    left, right = JOINT_NAMES.index("left_upperarm"), JOINT_NAMES.index("right_upperarm")
    for ns, body, lm, ref in data:
        J = place_joints(lm, body, constants=constants)
        mid = 0.5 * (lm["left_hip"][0] + lm["right_hip"][0])
        shoulders = 0.5 * abs(J[left][0] - J[right][0])
        for side in ("left", "right"):
            if f"{side}_thigh" in ref:
                rows.append([abs(lm[f"{side}_hip"][0] - mid), shoulders])
                target.append(abs(ref[f"{side}_thigh"][0] - mid))
    (a, b), *_ = np.linalg.lstsq(np.array(rows), np.array(target), rcond=None)
    return round(float(b / (a + b)), 3)


def fit(data, constants):
    above = [(ref["neck"][1] - 0.5 * (lm["left_acromion"][1] + lm["right_acromion"][1]))
             / body.height for ns, body, lm, ref in data]
    constants = dataclasses.replace(constants,
                                    neck_above_acromion=round(float(np.median(above)), 4))
    for _ in range(4):
        constants = dataclasses.replace(constants,
                                        hip_frame_shoulders=hip_frame_share(data, constants))
        samples: dict[str, list[np.ndarray]] = {k: [] for k in OFFSET_KINDS}
        for ns, body, lm, ref in data:
            rec: dict = {}
            place_joints(lm, body, constants=constants, record=rec)
            for name, (kind, base, scale, sign) in rec.items():
                if name not in ref:
                    continue
                o = (ref[name] - base) / np.maximum(scale, 1e-9)
                o[0] = o[0] * sign if sign else 0.0
                samples[kind].append(o)
        offsets = tuple((k, tuple(round(float(x), 4) for x in np.median(samples[k], axis=0)))
                        for k in OFFSET_KINDS if samples[k])
        constants = dataclasses.replace(constants, offsets=offsets)
    return constants


def report(label, data, names, constants):
    ev_all, tr_all = [], []
    for (ns, body, lm, ref), name in zip(data, names):
        J = place_joints(lm, body, constants=constants)
        mm = 1000.0
        e = {n: float(np.linalg.norm(J[i] - ref[n]) * mm) for i, n in enumerate(JOINT_NAMES)
             if n in ref}
        ev = [e[j] for j in EVAL]
        ev_all += ev
        tr_all += [e[j] for j in TRUNK]
        print(f"  {name:28s} median {np.median(ev):5.1f}  max {max(ev):6.1f} "
              f"({max(EVAL, key=lambda j: e[j])})  trunk median {np.median([e[j] for j in TRUNK]):5.1f}")
    print(f"{label}: evaluated joints median {np.median(ev_all):.1f} p95 "
          f"{np.percentile(ev_all, 95):.1f} max {max(ev_all):.1f} mm; trunk joints median "
          f"{np.median(tr_all):.1f} mm")


def main() -> None:
    scans = sorted((SHARED / "scans").glob("*.ply"))
    train = [s for s in scans if s.stem in TRAIN]
    test = [s for s in scans if s.stem not in TRAIN] + [SHARED / "sample" / "sample_person.ply"]
    dtrain = [load(s) for s in train]
    constants = fit(dtrain, CONSTANTS)
    print(f"neck_above_acromion = {constants.neck_above_acromion}")
    print(f"hip_frame_shoulders = {constants.hip_frame_shoulders}")
    print("offsets = (")
    for k, v in constants.offsets:
        print(f"    ({k!r}, {v}),")
    print(")")
    report("TRAIN (fitted on)", dtrain, [s.stem for s in train], constants)
    dtest = [load(s) for s in test]
    report("TEST (left out)", dtest, [s.stem for s in test], constants)


if __name__ == "__main__":
    main()
