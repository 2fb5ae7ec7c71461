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


def test_detected_landmarks_follow_the_landmark_they_read(sample_model):
    """Detection puts the hips at a share of the crotch's height, the waist and neck at
    shares of segments to the armpits, the chest to the acromions.  Moving the crotch by
    hand moves the detected hips, waist and chest by those rules (the hip joints with
    them), not the neck; a hip placed by hand stays; undo and reset give detection's own
    landmarks back, bit for bit.  Moving an armpit moves the waist and the neck only."""
    from helpers import SAMPLE

    from scanrig.rigging.landmarks import HIP_ON_LEG, followed_landmarks
    from scanrig.rigging.pipeline import landmarks_from_model

    s = RigSession(sample_model, landmarks_from_model(sample_model), scan_path=SAMPLE)
    det = {n: lm.position.copy() for n, lm in s.landmark_info.items()}
    joints = s.rig.joints.copy()
    c = det["crotch"]
    # a surface point 2-3 cm above the crotch near the midline (what an operator drags to)
    V = sample_model.scan.vertices[sample_model.scan.kept]
    band = V[(np.abs(V[:, 0] - c[0]) < 0.01) & (V[:, 1] > c[1] + 0.02) & (V[:, 1] < c[1] + 0.03)]
    up = band[np.argmin(np.linalg.norm(band - c, axis=1))]
    ch = s.move_landmark("crotch", up, internal=True)
    # the chest's 0.28 of the crotch's move may leave the same point most forward
    assert {"crotch", "left_hip", "right_hip", "waist"} <= ch.landmarks <= \
        {"crotch", "left_hip", "right_hip", "waist", "chest"}
    dy = s.landmark_info["crotch"].position[1] - c[1]
    assert dy > 0.015
    spacing = s.model.analysis.segmentation.slices.spacing
    # the rule from the crotch where it was (detection's own heights are the slices', a few
    # mm from its landmarks': the hips 6-9 mm apart on the sample)
    was = followed_landmarks(s.model.analysis, det, ("left_hip", "right_hip"))
    for side in ("left", "right"):
        hip = s.landmark_info[f"{side}_hip"]
        assert hip.source == "auto"
        assert abs(hip.position[1] - was[f"{side}_hip"][1] - HIP_ON_LEG * dy) <= spacing
        i = JOINT_NAMES.index(f"{side}_thigh")
        assert s.rig.joints[i][1] - joints[i][1] > 0.5 * HIP_ON_LEG * dy
    assert np.array_equal(s.landmark_info["neck"].position, det["neck"])
    s.undo()
    assert all(np.array_equal(s.landmark_info[n].position, p) for n, p in det.items())
    s.move_landmark("left_hip", det["left_hip"] + np.array([0.01, 0.0, 0.0]), internal=True)
    placed = s.landmark_info["left_hip"].position.copy()
    s.move_landmark("crotch", up, internal=True)
    assert np.array_equal(s.landmark_info["left_hip"].position, placed)
    assert not np.array_equal(s.landmark_info["right_hip"].position, det["right_hip"])
    s.reset_landmark("crotch")
    assert np.array_equal(s.landmark_info["right_hip"].position, det["right_hip"])
    assert np.array_equal(s.landmark_info["waist"].position, det["waist"])
    ch = s.move_landmark("left_armpit", det["left_armpit"] - np.array([0.0, 0.05, 0.0]),
                         internal=True)                  # down the gap beside the trunk
    assert det["left_armpit"][1] - s.landmark_info["left_armpit"].position[1] > 0.03
    # (the waist, the most forward point 3 cm up or down, may stay on the same point)
    assert {"left_armpit", "neck"} <= ch.landmarks <= {"left_armpit", "waist", "neck"}
    # a landmark file (scanrig rig --landmarks) is the same: a given crotch moves the hips
    given = landmarks_from_model(sample_model, {"crotch": up})
    assert given["crotch"].source == "manual"
    for side in ("left", "right"):
        assert given[f"{side}_hip"].source == "auto"
        assert given[f"{side}_hip"].position[1] > det[f"{side}_hip"][1] + 0.01
