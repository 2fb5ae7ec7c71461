"""Landmarks drive the rig (issue 8): a scan detection cannot read opens and is finished by
placing what is missing, and where a landmark is clicked around a limb does not move its
joint.  (Every shared scan rigged from operator landmarks: test_accuracy.py.)"""
import json
import subprocess
import sys

import numpy as np
import pytest

from helpers import SHARED, SHARED_SCANS, needs_shared, truth_for
from scanrig.bench import EVAL_JOINTS, joint_errors
from scanrig.session import RigSession
from scanrig.skeleton_def import JOINT_NAMES

MAKE_LANDMARKS = SHARED / "tools" / "make_landmarks.py"


def operator_landmarks(scan, tmp_path):
    """The 23 landmarks where an operator clicks them (../shared/tools), as a file."""
    out = tmp_path / f"{scan.stem}.landmarks.json"
    subprocess.run([sys.executable, str(MAKE_LANDMARKS), str(scan), str(out)], check=True,
                   capture_output=True)
    return out


@needs_shared
@pytest.mark.parametrize("name", ["female_arms_touching", "female_in_parts_30k",
                                  "male_coarse_25k_floor"])
def test_a_scan_opens_and_placing_its_missing_landmarks_completes_it(name, tmp_path):
    scan = SHARED_SCANS / f"{name}.ply"
    lm = json.loads(operator_landmarks(scan, tmp_path).read_text())["landmarks"]
    s = RigSession.open(scan)
    # whatever detection found, the operator can take any landmark away and place it again
    for n in ("crotch", "left_armpit", "right_fingertip"):
        if n not in s.missing:
            s.apply_landmarks({n: None})
    assert not s.complete and s.rig is None and s.joints == {}
    assert {"crotch", "left_armpit", "right_fingertip"} <= set(s.missing)
    assert all(isinstance(r, str) and r for r in s.missing.values())
    assert [w.code for w in s.warnings] == ["missing_landmarks"]
    placed = 0
    while s.next_missing() is not None:
        n = s.next_missing()
        s.move_landmark(n, lm[n]["position"])
        placed += 1
        assert s.undo_label == f"place {n}"
    assert s.complete and not s.missing
    errs = joint_errors(s.rig, truth_for(scan))
    assert max(errs[j] for j in EVAL_JOINTS) <= 50.0, errs
    # each placement is one undo step: undoing the last one makes the rig incomplete again
    s.undo()
    assert not s.complete and len(s.missing) == 1
    s.redo()
    assert s.complete
    paths = s.save(tmp_path / "out")
    again = RigSession.open(paths["rig"])
    np.testing.assert_allclose(again.rig.joints, s.rig.joints, atol=1e-6)


def _ring(session, name, k=4):
    """Points on the surface around the landmark's limb at its height: front, back and the
    two sides of the contour the landmark lies on."""
    body = session.model.body
    p = session.landmark_info[name].position
    sec = body.horizontal(p[1], p, max_radius=0.12)
    q = np.asarray(sec.points)
    c = np.asarray(sec.centre)
    picks = [q[np.argmax(q[:, 2])], q[np.argmin(q[:, 2])], q[np.argmax(q[:, 0])],
             q[np.argmin(q[:, 0])]]
    assert np.ptp(np.array(picks)[:, [0, 2]], axis=0).min() > 0.03   # really around the limb
    return picks, c


@pytest.mark.parametrize("landmark,joint", [("left_elbow", "left_lowerarm"),
                                            ("left_knee", "left_calf"), ("neck", "neck")])
def test_clicks_anywhere_around_a_limb_give_the_same_joint(opened_sample, landmark, joint):
    s = opened_sample
    picks, _ = _ring(s, landmark)
    got = []
    for p in picks:
        s.move_landmark(landmark, p, internal=True)
        got.append(s.rig.joints[JOINT_NAMES.index(joint)].copy())
    got = np.array(got)
    spread = np.linalg.norm(got - got.mean(axis=0), axis=1).max()
    assert spread <= 0.005, (landmark, spread)


@pytest.fixture(scope="module")
def opened_sample(tmp_path_factory):
    """adult_male when ../shared is here (the scan the issue names), else the sample."""
    from helpers import SAMPLE
    src = SHARED_SCANS / "adult_male.ply"
    src = src if src.is_file() else SAMPLE
    dst = tmp_path_factory.mktemp("clicks") / src.name
    dst.write_bytes(src.read_bytes())
    return RigSession.open(dst)


@needs_shared
def test_the_cli_advice_to_give_landmarks_works(tmp_path):
    """A scan whose automatic rig is refused names --landmarks; following that advice rigs it."""
    scan = SHARED_SCANS / "female_arms_touching.ply"
    s = RigSession.open(scan)
    lm_file = operator_landmarks(scan, tmp_path)
    if s.missing:
        r = subprocess.run([sys.executable, "-m", "scanrig", "rig", str(scan), "-o",
                            str(tmp_path / "a")], capture_output=True, text=True)
        assert r.returncode == 2 and "--landmarks" in r.stderr
        assert not (tmp_path / "a" / "female_arms_touching.rig.json").exists()
    r = subprocess.run([sys.executable, "-m", "scanrig", "rig", str(scan), "--landmarks",
                        str(lm_file), "-o", str(tmp_path / "b")], capture_output=True, text=True)
    assert r.returncode in (0, 3), r.stderr          # 3 only under --strict; not given here
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "b" / "female_arms_touching.rig.json").is_file()


def test_the_hip_joints_take_their_breadth_mostly_from_the_shoulders(opened_sample):
    """The hip rule's frame half-breadth is (1 - s) of the hip landmarks' half-distance plus
    s of the shoulder joints': hip landmarks moved 20 mm out each (fat over the
    trochanters) move the hip joints out by the hip offset's lateral fraction of (1 - s) of
    that, and nothing else changes their breadth."""
    from scanrig.rigging.skeleton import CONSTANTS, place_joints
    s = opened_sample
    L = {k: np.array(v.position) for k, v in s.landmark_info.items()}
    body = s.model.body
    before = place_joints(L, body)
    wider = dict(L)
    wider["left_hip"] = L["left_hip"] + [0.02, 0.0, 0.0]
    wider["right_hip"] = L["right_hip"] - [0.02, 0.0, 0.0]
    after = place_joints(wider, body)
    lat = CONSTANTS.offset("hip")[0] * (1.0 - CONSTANTS.hip_frame_shoulders) * 0.02
    assert 0.0 < lat < 0.004
    for side, sign in (("left", 1.0), ("right", -1.0)):
        i = JOINT_NAMES.index(f"{side}_thigh")
        assert sign * (after[i][0] - before[i][0]) == pytest.approx(lat, abs=1e-9)
    # the arms' joints, which set the rest of the breadth, do not move
    for j in ("left_upperarm", "right_upperarm"):
        np.testing.assert_array_equal(after[JOINT_NAMES.index(j)], before[JOINT_NAMES.index(j)])
