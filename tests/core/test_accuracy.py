"""Joint accuracy on every shared scan, pinned to the committed baseline.

tests/data/accuracy_baseline.json holds what scripts/accuracy_baseline.py measured, per scan:
the automatic rig and the rig from operator-placed landmarks.  Each test allows a small
margin over its scan's own figure (a 3x regression of any rule fails), and holds every scan
that meets the goals (every evaluated joint within 50 mm) to the goals as well.  Scans that
miss a goal are named by the baseline itself, with their measured figures.
"""
import json
import subprocess
import sys

import numpy as np
import pytest
from helpers import ROOT, SHARED, needs_shared, shared_scan_paths, truth_for

from scanrig.bench import EVAL_JOINTS, joint_errors
from scanrig.frame import UNIT_METRES
from scanrig.jobs import open_scan, rig_scan
from scanrig.rigging.pipeline import landmarks_from_model, make_rig, solve_rig
from scanrig.skeleton_def import JOINT_INDEX

BASELINE = json.loads((ROOT / "tests" / "data" / "accuracy_baseline.json").read_text())
TRUNK = ("lowertrunk", "uppertrunk", "left_shoulder", "right_shoulder")
GOAL_MAX_MM = 50.0
#: the head bone's end against the truth's head_top: 3-38 mm measured on the 20 scans
#: (median 9), 51-77 on the four open crowns when the tail was head_top itself
HEAD_TAIL_MAX_MM = 45.0
#: the head's region against the reference labels, since the head's plane runs under the jaw
#: (mapping.head_plane): of the reference head's vertices 0.989-0.998 in ours on the 20
#: scans, 0.990-0.999 on 28 held-out variants (the plane through the head joint: 0.775-0.929,
#: the jaw in the neck); of our neck region's vertices 0.78-0.93 in the reference neck
#: (0.19-0.46: a neck 2-4 times the reference's)
HEAD_RECALL_MIN = 0.97
NECK_PRECISION_MIN = 0.70


def _check(errs, base):
    ev = [errs[j] for j in EVAL_JOINTS]
    med, mx = float(np.median(ev)), float(max(ev))
    trunk = float(np.median([errs[j] for j in TRUNK]))
    assert med <= 1.25 * base["median_mm"] + 2.0, (med, base)
    assert mx <= 1.25 * base["max_mm"] + 5.0, (mx, base, {k: round(v) for k, v in errs.items()})
    assert trunk <= 1.25 * base["trunk_median_mm"] + 3.0, (trunk, base)
    if base["max_mm"] < GOAL_MAX_MM - 1.0:          # meets the goal with room to spare
        assert mx <= GOAL_MAX_MM, (mx, {k: round(v) for k, v in errs.items() if v > 50})


@needs_shared
@pytest.mark.parametrize("scan", shared_scan_paths(), ids=lambda p: p.stem)
def test_the_automatic_rig_holds_its_measured_accuracy(scan):
    base = BASELINE[scan.stem]["auto"]
    model = open_scan(scan)
    truth = truth_for(scan)
    assert model.frame.units == truth["units"]
    assert model.frame.up.lstrip("-") == truth["up"]
    if "incomplete" in base:
        pytest.xfail(f"detection leaves landmarks for the operator on this scan: {base}")
    assert not model.missing, model.missing
    state, _, _ = solve_rig(model, landmarks_from_model(model))
    rig = make_rig(model, state, qa=False)
    kept = rig.kept
    np.testing.assert_allclose(rig.skin.weights[kept].sum(axis=1), 1.0, atol=1e-5)
    assert np.all(rig.skin.region[kept] >= 0)
    assert np.all(np.bincount(rig.skin.region[kept], minlength=19) > 0)
    _check(joint_errors(rig, truth), base)
    scale_mm = 1000.0 * UNIT_METRES[truth["units"]]
    head_tail = rig.frame.to_source(rig.tails[JOINT_INDEX["head"]])
    head_mm = np.linalg.norm(head_tail - np.asarray(truth["joints"]["head_top"])) * scale_mm
    assert head_mm <= HEAD_TAIL_MAX_MM, head_mm
    assert state.planes["head"].kind == "jaw"
    labels = np.load(scan.with_name(scan.stem + ".labels.npy"))
    reference = np.array(truth["regions"] + [""])[np.where(labels >= 0, labels, -1)]
    ours = rig.skin.region
    head_recall = np.mean(ours[reference == "head"] == JOINT_INDEX["head"])
    neck_precision = np.mean(reference[ours == JOINT_INDEX["neck"]] == "neck")
    assert head_recall >= HEAD_RECALL_MIN, head_recall
    assert neck_precision >= NECK_PRECISION_MIN, neck_precision


@needs_shared
@pytest.mark.parametrize("scan", shared_scan_paths(), ids=lambda p: p.stem)
def test_operator_landmarks_hold_their_measured_accuracy(scan, tmp_path):
    base = BASELINE[scan.stem]["operator"]
    out = tmp_path / "lm.json"
    subprocess.run([sys.executable, str(SHARED / "tools" / "make_landmarks.py"), str(scan),
                    str(out)], check=True, capture_output=True)
    rig = rig_scan(scan, landmarks=out)
    _check(joint_errors(rig, truth_for(scan)), base)


def test_the_baseline_covers_every_shared_scan():
    names = {p.stem for p in shared_scan_paths()}
    assert names <= set(BASELINE), names - set(BASELINE)
