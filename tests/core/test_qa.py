"""QA checks (scanrig.rigging.qa): a correct rig passes clean, each kind of error gets its code and
names the landmarks to check, and the warnings survive a rig.json round trip.

The rigs here do not come from the pipeline: the bundled sample scan with its reference
joints, reference regions (its labels) and landmarks on its surface, then edited.
"""
from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from helpers import SAMPLE, cylinder

from scanrig.errors import RigFileError
from scanrig.frame import Frame
from scanrig.io.mesh import load_mesh
from scanrig.io.rigfile import load_rig, save_rig
from scanrig.rig import Landmark, Rig, Skin
from scanrig.rigging import qa
from scanrig.rigging.qa import (
    QAWarning,
    check_landmarks,
    check_proposed,
    check_rig,
    winding_numbers,
    with_warnings,
)
from scanrig.skeleton_def import BONE_TAIL, JOINT_NAMES, LANDMARK_NAMES

#: the sample's truth regions -> scanrig's bone regions
_REGION = {"torso_upper": "uppertrunk", "torso_lower": "lowertrunk", "pelvis": "hips"}
_IX = {n: i for i, n in enumerate(JOINT_NAMES)}


def _tails(joints: np.ndarray, landmarks: dict) -> np.ndarray:
    pos = {n: joints[i] for i, n in enumerate(JOINT_NAMES)}
    pos.update({n: lm.position for n, lm in landmarks.items()})
    return np.stack([pos[BONE_TAIL[n]] for n in JOINT_NAMES])


@pytest.fixture(scope="module")
def reference_rig() -> Rig:
    """The sample scan rigged on its reference joints and reference regions, with all 23
    landmarks on its surface where an operator would put them (manual, confidence 1)."""
    truth = json.loads(SAMPLE.with_name(SAMPLE.stem + ".truth.json").read_text())
    assert truth["units"] == "mm" and truth["up"] == "z" and truth["spec"]["yaw_deg"] == 0
    frame = Frame(rotation=np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]]), scale=1e-3,
                  units="mm", up="z")                      # facing -Y, Z up -> internal
    v, f = load_mesh(SAMPLE)
    V = frame.to_internal(v)
    T = {n: frame.to_internal(np.asarray(p, float)) for n, p in truth["joints"].items()}
    H = float(V[:, 1].max() - V[:, 1].min())
    up = np.array([0.0, 1.0, 0.0])

    def near(p, *, level: float | None = None):
        """The scan vertex nearest p (at the height ``level``, within 5 mm, if given)."""
        d = np.linalg.norm(V - p, axis=1)
        if level is not None:
            d[np.abs(V[:, 1] - level) > 0.005] = np.inf
        return V[int(np.argmin(d))]

    lm = {"head_top": near(T["head_top"]), "neck": near(T["neck"] + [0, 0, 0.1]),
          "chest": near(T["uppertrunk"] + [0, 0, 0.2]),
          "waist": near(T["lowertrunk"] + [0, 0, 0.2]),
          "crotch": near(0.5 * (T["left_thigh"] + T["right_thigh"]) - 0.06 * H * up)}
    for s, sign in (("left", 1.0), ("right", -1.0)):
        out = np.array([sign, 0.0, 0.0])
        hand, elbow = T[f"{s}_hand"], T[f"{s}_lowerarm"]
        lm.update({
            f"{s}_armpit": near(T[f"{s}_upperarm"] - 0.07 * H * up - 0.02 * H * out),
            f"{s}_acromion": near(T[f"{s}_upperarm"] + 0.08 * H * up),
            f"{s}_elbow": near(elbow), f"{s}_wrist": near(hand),
            f"{s}_fingertip": near(hand + 0.19 * (hand - elbow) / np.linalg.norm(hand - elbow)),
            f"{s}_hip": near(T[f"{s}_thigh"] + 0.2 * out, level=T[f"{s}_thigh"][1]),
            f"{s}_knee": near(T[f"{s}_calf"] + [0, 0, 0.2], level=T[f"{s}_calf"][1]),
            f"{s}_ankle": near(T[f"{s}_foot"]), f"{s}_toe": near(T[f"{s}_toe"])})
    assert set(lm) == set(LANDMARK_NAMES)
    landmarks = {n: Landmark(p, "manual", 1.0) for n, p in lm.items()}
    J = np.stack([T[n] for n in JOINT_NAMES])
    labels = np.load(SAMPLE.with_name(SAMPLE.stem + ".labels.npy"))
    names = [_REGION.get(n, n) for n in truth["regions"]]
    region = np.array([_IX[n] for n in names], dtype=np.int16)[labels]
    n = len(V)
    bones = np.zeros((n, 4), dtype=np.int16)
    bones[:, 0] = region
    weights = np.zeros((n, 4), dtype=np.float32)
    weights[:, 0] = 1.0
    zeros = np.zeros(n, dtype=np.float32)
    skin = Skin(region=region, bones=bones, weights=weights, u=zeros, r=zeros, theta=zeros)
    return Rig(frame=frame, vertices=V, faces=f, kept=np.ones(n, bool), joints=J,
               tails=_tails(J, landmarks), landmarks=landmarks, planes=(), skin=skin,
               source_file=str(SAMPLE), source_sha256="0" * 64)


def _moved(rig: Rig, shifts: dict[str, np.ndarray]) -> Rig:
    J = np.array(rig.joints)
    for name, d in shifts.items():
        J[_IX[name]] += d
    return replace(rig, joints=J, tails=_tails(J, rig.landmarks))


def _codes(warnings) -> set[str]:
    return {w.code for w in warnings}


def test_reference_rig_passes_clean(reference_rig):
    assert check_rig(reference_rig) == ()


def test_one_arm_shifted_gets_the_symmetry_warning_naming_that_arm(reference_rig):
    # elbow and wrist slid 8 cm down the forearm: they stay inside the arm
    J = reference_rig.joints
    down_arm = J[_IX["left_hand"]] - J[_IX["left_lowerarm"]]
    down_arm /= np.linalg.norm(down_arm)
    rig = _moved(reference_rig, {"left_lowerarm": 0.08 * down_arm,
                                 "left_hand": 0.08 * down_arm})
    got = check_rig(rig)
    assert _codes(got) == {"asymmetric_bones", "joint_off_landmark"}
    symmetry = [w for w in got if w.code == "asymmetric_bones"]
    bones = {w.message.split(" differ")[0].split()[-1] for w in symmetry}
    assert bones == {"upperarm", "hand"}              # the forearm moved whole: same length
    for w in symmetry:
        assert {"left_elbow", "left_wrist"} & set(w.landmarks)
        assert all(n in LANDMARK_NAMES for n in w.landmarks)
    # and each moved joint is now away from the landmark that marks its level
    assert [w.landmarks for w in got if w.code == "joint_off_landmark"] == [
        ("left_elbow",), ("left_wrist",)]


def test_a_joint_outside_the_body_is_flagged(reference_rig):
    rig = _moved(reference_rig, {"left_calf": np.array([0.0, 0.0, 0.12])})   # in front of the knee
    got = check_rig(rig)
    assert _codes(got) == {"joint_outside"}
    assert [w.landmarks for w in got] == [("left_knee",)]
    assert "left_calf" in got[0].message


def test_a_hinge_joint_off_its_limbs_axis_is_flagged(reference_rig):
    # 4 cm forwards: still inside the knee (radius 55 mm), but at its front
    got = check_rig(_moved(reference_rig, {"left_calf": np.array([0.0, 0.0, 0.04])}))
    assert [(w.code, w.landmarks) for w in got] == [("joint_off_axis", ("left_knee",))]


def test_a_bent_spine_is_flagged(reference_rig):
    rig = _moved(reference_rig, {"uppertrunk": np.array([0.06, 0.0, 0.0])})  # 6 cm sideways
    got = check_rig(rig)
    assert _codes(got) == {"spine_bent"}
    assert ("chest",) in [w.landmarks for w in got]


def test_a_knee_above_its_landmark_is_flagged(reference_rig):
    # both knees 6 cm up: symmetric, so only the landmarks say so (no population range of
    # shank / thigh: it would flag correct rigs of unusual bodies)
    up = np.array([0.0, 0.06, 0.0])
    got = check_rig(_moved(reference_rig, {"left_calf": up, "right_calf": up}))
    assert _codes(got) == {"joint_off_landmark"}
    level = [w for w in got if w.code == "joint_off_landmark"]
    assert [w.landmarks for w in level] == [("left_knee",), ("right_knee",)]
    assert "up the limb from the level of left_knee" in level[0].message


def test_a_tilted_pelvis_and_a_long_neck_are_flagged(reference_rig):
    got = check_rig(_moved(reference_rig, {"left_thigh": np.array([0.0, 0.0, 0.07])}))
    assert ("pelvis_tilted", ("left_hip", "right_hip", "crotch")) in [
        (w.code, w.landmarks) for w in got]
    assert "differ in depth" in [w for w in got if w.code == "pelvis_tilted"][0].message
    got = check_rig(_moved(reference_rig, {"head": np.array([0.0, 0.10, 0.0])}))
    assert [(w.code, w.landmarks) for w in got] == [("joint_height", ("neck", "head_top")),
                                                    ("spine_length", ("neck", "head_top"))]


def test_hip_joints_below_the_crotch_are_flagged(reference_rig):
    down = np.array([0.0, -0.15, 0.0])          # the crotch is 0.06 H (10 cm) below them
    rig = _moved(reference_rig, {"left_thigh": down, "right_thigh": down})
    got = [w for w in check_rig(rig) if w.code == "crotch_height"]
    assert len(got) == 1 and "below the crotch" in got[0].message
    assert got[0].landmarks == ("crotch", "left_hip", "right_hip")


def test_a_limb_joint_on_the_trunk_is_flagged(reference_rig):
    # the left elbow pulled onto the side of the trunk: inside the body, off its limb
    J = reference_rig.joints
    target = J[_IX["lowertrunk"]] + np.array([0.10, 0.12, 0.0])
    rig = _moved(reference_rig, {"left_lowerarm": target - J[_IX["left_lowerarm"]]})
    got = check_rig(rig)
    chain = [w for w in got if w.code == "limb_chain"]
    assert [w.landmarks for w in chain] == [("left_elbow",)]


def test_an_empty_region_is_flagged(reference_rig):
    region = np.array(reference_rig.skin.region)
    region[region == _IX["left_calf"]] = _IX["left_thigh"]
    rig = replace(reference_rig, skin=replace(reference_rig.skin, region=region))
    got = [w for w in check_rig(rig) if w.code == "region_size"]
    # the calf's surface went to the thigh: the calf is empty, the thigh (16 %) still human
    assert [w.landmarks for w in got] == [("left_knee", "left_ankle")]
    assert "left calf region holds 0.0 %" in got[0].message


def _as_detected(rig: Rig, scores: dict[str, float]) -> Rig:
    """``rig`` with these landmarks marked as detected (source auto) with these scores."""
    lms = dict(rig.landmarks)
    for name, score in scores.items():
        lms[name] = Landmark(lms[name].position, "auto", score)
    return replace(rig, landmarks=lms)


def test_calibrated_confidence_warns_exactly_where_an_error_is_likely(reference_rig):
    scores = {"left_knee": 0.02, "right_knee": 0.5, "left_elbow": 0.45, "chest": 0.02,
              "waist": 0.02, "neck": 0.6}
    rig = _as_detected(reference_rig, scores)
    p = qa.error_probabilities(rig)
    assert set(p) == set(scores)                  # manual landmarks are not doubted
    assert all(0.0 < v < 1.0 for v in p.values())
    got = [w for w in check_rig(rig) if w.code == "low_confidence"]
    assert [w.landmarks for w in got] == [(n,) for n in sorted(p) if p[n] > qa.ERROR_PROBABILITY]
    # a waist scored 0.02 is likely wrong (P 0.56).  (A chest scored 0.02 was too, until the
    # refit on the rigs of the chest on the acromions: its score weighs -0.13 per unit of
    # log-odds, its profile cue half what it did, and its P here is 0.17, under the cut)
    assert ("waist",) in [w.landmarks for w in got]
    for w in got:
        assert "likely misplaced" in w.message and "30 mm" in w.message
    # a manual landmark with the same position and score has no probability and no warning
    lms = dict(rig.landmarks)
    lms["chest"] = Landmark(lms["chest"].position, "manual", 0.02)
    assert "chest" not in qa.error_probabilities(replace(rig, landmarks=lms))


def test_a_lower_detector_score_means_a_likelier_error(reference_rig):
    # the detector's score is evidence: on the same body, a knee and a chest scored 0.05 are
    # likelier wrong than scored 0.6 (a refit that breaks this says the score misleads)
    low = qa.error_probabilities(_as_detected(reference_rig, {"left_knee": 0.05, "chest": 0.05}))
    high = qa.error_probabilities(_as_detected(reference_rig, {"left_knee": 0.6, "chest": 0.6}))
    assert low["left_knee"] > high["left_knee"] and low["chest"] > high["chest"]


def test_unusual_proportions_raise_the_doubt_on_detected_heights(reference_rig):
    # the crotch landmark 0.1 H low makes the leg's share of the stature 6 sds off the
    # population's (ANSUR II): the knee and hip heights that are shares of the leg are doubted
    H = float(np.ptp(reference_rig.vertices[:, 1]))
    rig = _as_detected(reference_rig, {"left_knee": 0.45, "left_hip": 0.6})
    lms = dict(rig.landmarks)
    lms["crotch"] = Landmark(lms["crotch"].position - [0.0, 0.1 * H, 0.0], "manual", 1.0)
    ordinary = qa.landmark_evidence(rig)
    unusual = qa.landmark_evidence(replace(rig, landmarks=lms))
    z = qa.EVIDENCE.index("proportion_z")
    assert ordinary["left_knee"][z] < 2.0 and unusual["left_knee"][z] == 6.0
    assert (qa.error_probabilities(replace(rig, landmarks=lms))["left_knee"]
            > qa.error_probabilities(rig)["left_knee"])


def test_the_arm_bends_at_its_reference_elbow(reference_rig):
    # the sample's arms hang flexed: the knot of their centre lines' two-line fit is within
    # a bin and a half of the reference elbow, and the angle well above the cut
    bends = qa.arm_bends(reference_rig)
    assert set(bends) == {"left", "right"}
    for apex, joint, angle in bends.values():
        assert angle > 2 * qa.BEND_MIN_ANGLE
        assert abs(apex - joint) < 1.5 * qa.BEND_STEP
        assert 0.4 < joint < 0.6


def _elbows_down(rig: Rig, metres: float) -> Rig:
    """Both elbow joints moved ``metres`` towards their wrists (the arms' regions as they
    were: their union, which the bend is measured on, does not depend on the elbow)."""
    J = rig.joints
    return _moved(rig, {f"{s}_lowerarm": metres * (J[_IX[f"{s}_hand"]] - J[_IX[f"{s}_lowerarm"]])
                        / np.linalg.norm(J[_IX[f"{s}_hand"]] - J[_IX[f"{s}_lowerarm"]])
                        for s in ("left", "right")})


def test_both_elbows_away_from_the_bend_raise_the_doubt(reference_rig):
    # both elbow joints 60 mm down the arm, as detection once placed them on held-out
    # adult_male scans: symmetric, so no asymmetry, but away from where the arms bend.  How
    # much the doubt rises is the fit's (a refit that lowers it says the cue misleads)
    rig = _as_detected(reference_rig, {"left_elbow": 0.5, "right_elbow": 0.5})
    moved = _elbows_down(rig, 0.06)
    b = qa.EVIDENCE.index("bend_offset")
    before, after = qa.landmark_evidence(rig), qa.landmark_evidence(moved)
    p_before, p_after = qa.error_probabilities(rig), qa.error_probabilities(moved)
    for name in ("left_elbow", "right_elbow"):
        assert before[name][b] < 1.0 < 2.0 < after[name][b]
        assert p_after[name] > p_before[name]
    assert not qa.doubted_landmarks(check_rig(rig)) & {"left_elbow", "right_elbow"}
    # the other landmarks carry no bend evidence
    assert all(e[b] == 0.0 for n, e in after.items() if not n.endswith("_elbow"))


def test_doubted_landmarks_are_those_the_confidence_warnings_name():
    ws = (QAWarning("low_confidence", "m", ("left_knee",)),
          QAWarning("asymmetric_bones", "m", ("left_hip", "right_hip")),
          QAWarning("low_confidence", "m", ("chest",)))
    assert qa.doubted_landmarks(ws) == {"left_knee", "chest"}
    assert qa.doubted_landmarks(()) == frozenset()


def test_a_knee_moved_60mm_is_warned_naming_the_knee(reference_rig):
    # the left knee landmark 60 mm down its leg and the knee joint with it (as the pipeline
    # places the joint at its landmark): the leg's bones now differ from the right leg's
    J = reference_rig.joints
    down = J[_IX["left_foot"]] - J[_IX["left_calf"]]
    down = 0.06 * down / np.linalg.norm(down)
    lms = dict(reference_rig.landmarks)
    lms["left_knee"] = Landmark(lms["left_knee"].position + down, "manual", 1.0)
    rig = _moved(replace(reference_rig, landmarks=lms), {"left_calf": down})
    got = check_rig(rig)
    assert got, "a knee 60 mm off carries a warning"
    assert {"asymmetric_bones"} <= _codes(got)
    assert all("left_knee" in w.landmarks for w in got if w.code == "asymmetric_bones")
    # thigh 60 mm longer, shank 60 mm shorter, the leg as long as the right one: the knees
    # split their legs differently, and that names the knees alone
    (split,) = [w for w in got if w.code == "limb_split"]
    assert split.landmarks == ("left_knee", "right_knee") and "knees" in split.message
    assert not [w for w in got if w.code == "joint_off_landmark"]   # joint and landmark agree


def test_a_hand_against_the_hip_does_not_take_the_hip_joint_off_its_leg(reference_rig):
    # arms hanging against the body: the surface nearest the hip joint is the hand's
    region = np.array(reference_rig.skin.region)
    hip = reference_rig.joints[_IX["left_thigh"]]
    near = np.linalg.norm(reference_rig.vertices - hip, axis=1)
    region[near < np.sort(near)[200]] = _IX["left_hand"]
    rig = replace(reference_rig, skin=replace(reference_rig.skin, region=region))
    assert not [w for w in check_rig(rig) if w.code == "limb_chain"]
    # but the hip joint moved into the other leg is off its limb
    J = reference_rig.joints
    into = J[_IX["right_thigh"]] - J[_IX["left_thigh"]] + np.array([0.0, -0.12, 0.0])
    got = [w for w in check_rig(_moved(reference_rig, {"left_thigh": into}))
           if w.code == "limb_chain"]
    assert [w.landmarks for w in got] == [("left_hip", "crotch")]


def test_missing_landmarks():
    assert check_landmarks({}) == ()
    (w,) = check_landmarks({"left_fingertip": "no left arm found", "crotch": "legs join"})
    assert w.code == "missing_landmarks"
    assert w.landmarks == ("crotch", "left_fingertip")
    assert "no left arm found" in str(w)


def test_warning_value():
    w = QAWarning("spine_bent", "the spine bends", ("chest",))
    assert str(w) == "the spine bends"
    assert w.to_json() == {"code": "spine_bent", "message": "the spine bends",
                           "landmarks": ["chest"]}
    with pytest.raises(AttributeError):
        w.code = "x"
    assert set(qa.CODES) >= {"asymmetric_bones", "joint_outside", "spine_bent",
                             "missing_landmarks", "low_confidence", "region_size", "limb_chain"}


def test_winding_number_of_a_cylinder():
    V, F = cylinder(0.1, 0.0, 1.0, n_around=48, n_along=20)
    pts = np.array([[0.0, 0.5, 0.0], [0.05, 0.9, 0.0], [0.3, 0.5, 0.0], [0.0, 1.2, 0.0]])
    w = np.abs(winding_numbers(V, F, pts))          # the helper's faces point inwards
    np.testing.assert_allclose(w, [1.0, 1.0, 0.0, 0.0], atol=0.02)
    # open at both ends (a scan's soles and scalp): still above one half inside
    Vo, Fo = cylinder(0.1, 0.0, 1.0, n_around=48, n_along=20, capped=False)
    wo = np.abs(winding_numbers(Vo, Fo, pts[:2]))
    assert np.all(wo > 0.5) and np.all(wo < 0.99)
    # the far field by cells agrees with the exact sum (a point 3 m away sees a tiny angle)
    assert abs(winding_numbers(V, F, [[3.0, 0.5, 0.0]])[0]) < 1e-3


def test_warnings_round_trip_through_rig_json(reference_rig, tmp_path):
    bent = with_warnings(_moved(reference_rig, {"uppertrunk": np.array([0.06, 0.0, 0.0])}))
    assert bent.warnings and all(isinstance(w, QAWarning) for w in bent.warnings)
    paths = save_rig(bent, tmp_path, name="bent")
    doc = json.loads(paths["rig"].read_text())
    assert doc["version"] == 1
    assert doc["warnings"] == [w.to_json() for w in bent.warnings]
    assert load_rig(paths["rig"]).warnings == bent.warnings
    # a version 1 file from before warnings existed reads with none
    del doc["warnings"]
    paths["rig"].write_text(json.dumps(doc))
    assert load_rig(paths["rig"]).warnings == ()
    for bad, match in (({"code": "x"}, "warning 0 must hold"),
                       ({"code": "x", "message": "m", "landmarks": ["elbow"]}, "unknown landmarks"),
                       ("x", "warning 0 must hold")):
        doc["warnings"] = [bad]
        paths["rig"].write_text(json.dumps(doc))
        with pytest.raises(RigFileError, match=match):
            load_rig(paths["rig"])
    doc["warnings"] = {"code": "x"}
    paths["rig"].write_text(json.dumps(doc))
    with pytest.raises(RigFileError, match="warnings must be a list"):
        load_rig(paths["rig"])


def test_a_good_detected_rig_of_a_held_out_kind_carries_no_warning():
    # male_coarse_25k_floor: 25K triangles, a floor plate, a scan the calibrated confidences
    # were not fitted on (scripts/fit_qa_confidence.py's split).  Detection rigs it with every
    # joint under 25 mm (14 mm at this commit; male_legs_together was the example until
    # detection's uppertrunk moved to 30 mm there); a QA that warns on it is a false alarm.
    # Detection's chest is often 30-100 mm off, so a low cut may doubt it; nothing else may.
    from helpers import SHARED_SCANS, skip_without_shared
    from scanrig.bench import joint_errors
    from scanrig.jobs import open_scan
    from scanrig.rigging.pipeline import landmarks_from_model, make_rig, solve_rig
    scan = SHARED_SCANS / "male_coarse_25k_floor.ply"
    skip_without_shared(scan)
    model = open_scan(scan)
    state, _, _ = solve_rig(model, landmarks_from_model(model, None))
    rig = make_rig(model, state)
    truth = json.loads(scan.with_name(scan.stem + ".truth.json").read_text())
    assert max(joint_errors(rig, truth).values()) < 25.0, "detection changed: pick a good rig"
    got = check_rig(rig)
    assert not [w for w in got if w.code != "low_confidence"]
    assert qa.doubted_landmarks(got) <= {"chest"}
    # at this commit nothing at all: a good rig of a shared scan carries no warning
    assert got == (), [str(w) for w in got]


def _surface_point(rig: Rig, target: np.ndarray, *, level: float) -> np.ndarray:
    """The scan vertex nearest ``target`` within 5 mm of the height ``level``."""
    V = rig.vertices
    d = np.linalg.norm(V - target, axis=1)
    d[np.abs(V[:, 1] - level) > 0.005] = np.inf
    return V[int(np.argmin(d))]


def test_a_hip_landmark_moved_8cm_round_to_the_front_is_named(reference_rig):
    # the left hip landmark slid some 8 cm along the surface from the side of the hips to
    # their front, at its own height: the hip joint's height and the bones' lengths barely
    # change, but the landmark no longer marks the outside of the pelvis
    p = reference_rig.landmarks["left_hip"].position
    moved = _surface_point(reference_rig, p + np.array([-0.05, 0.0, 0.08]), level=p[1])
    assert 0.06 < np.linalg.norm(moved - p) < 0.10
    lms = dict(reference_rig.landmarks)
    lms["left_hip"] = Landmark(moved, "manual", 1.0)
    got = check_rig(replace(reference_rig, landmarks=lms))
    assert [(w.code, w.landmarks) for w in got] == [("hip_off_side", ("left_hip",))]
    # the right hip, where it belongs, is not named
    assert "right_hip" not in str(got[0])


def test_a_hip_moved_8cm_up_its_side_tilts_the_pelvis_and_names_that_hip(reference_rig):
    # landmark and joint 8 cm up the side of the hips, as the pipeline moves the joint with
    # its landmark's height: still on the outside of the pelvis, so only the left/right
    # checks can see it, and they must name the left hip (not the knees)
    p = reference_rig.landmarks["left_hip"].position
    up = _surface_point(reference_rig, p + np.array([0.0, 0.08, 0.0]), level=p[1] + 0.08)
    lms = dict(reference_rig.landmarks)
    lms["left_hip"] = Landmark(up, "manual", 1.0)
    rig = _moved(replace(reference_rig, landmarks=lms),
                 {"left_thigh": np.array([0.0, up[1] - p[1], 0.0])})
    got = check_rig(rig)
    assert {"pelvis_tilted", "asymmetric_bones"} <= _codes(got)
    assert not [w for w in got if w.code in ("hip_off_side", "limb_split")]
    assert all("left_hip" in w.landmarks for w in got)


def test_tolerances_grow_with_the_measurements_own_uncertainty():
    # 3 sds of the anatomy's and the measurement's spread: a forearm (placed on thin, soft
    # sections) is allowed more than a thigh of the same length, and a noisier measurement
    # more than a precise one
    assert qa.asymmetry_tolerance("lowerarm", 0.30) > qa.asymmetry_tolerance("thigh", 0.30)
    assert qa.asymmetry_tolerance("thigh", 0.4, sd=0.02) > qa.asymmetry_tolerance("thigh", 0.4)
    # with no measurement error only the anatomy is left: 3 x 2.5 % of the bone
    assert qa.asymmetry_tolerance("thigh", 0.4, sd=0.0) == pytest.approx(0.03)
    assert qa.hip_level_tolerance(sd=0.0) == pytest.approx(3 * qa.LEG_LENGTH_INEQUALITY)


def _chest_up(rig: Rig, metres: float) -> Rig:
    """The chest landmark moved ``metres`` up, onto the nearest vertex of the trunk's front."""
    lms = dict(rig.landmarks)
    chest = lms["chest"]
    target = chest.position + [0.0, metres, 0.0]
    V = rig.vertices[np.asarray(rig.kept, bool)]
    p = V[int(np.argmin(np.linalg.norm(V - target, axis=1)))]
    lms["chest"] = Landmark(p, chest.source, chest.confidence)
    return replace(rig, landmarks=lms)


def test_a_chest_above_the_chests_contour_is_doubted(reference_rig):
    # the sample's reference chest landmark is near its pectoral contour (0.025 H above
    # its most forward point): not doubted; moved 8 cm up the front (the upper chest, under
    # the neck) it is 0.03 H further above the contour and doubted at the same score.  (The
    # operator's chest is higher than detection's, which is at most 0.021 H above the
    # contour on right chests; at a score of 0.5 this one is doubted too: P 0.39)
    rig = _as_detected(reference_rig, {"chest": 0.8})
    c = qa.EVIDENCE.index("chest_profile")
    before = qa.landmark_evidence(rig)["chest"][c]
    assert before < 3.0
    assert "chest" not in qa.doubted_landmarks(check_rig(rig))
    moved = _chest_up(rig, 0.08)
    assert qa.landmark_evidence(moved)["chest"][c] > before + 3.0
    assert qa.error_probabilities(moved)["chest"] > qa.ERROR_PROBABILITY
    assert "chest" in qa.doubted_landmarks(check_rig(moved))
    # only the chest carries the evidence
    assert all(e[c] == 0.0 for n, e in qa.landmark_evidence(moved).items() if n != "chest")



def test_a_neck_joint_up_the_throat_is_flagged_naming_the_neck(reference_rig):
    # the reference neck joint (the neck's base) is below the neck's narrowest section; the
    # same joint raised 8 cm is above it, and warned
    H = float(np.ptp(reference_rig.vertices[:, 1]))
    before = qa.neck_above_narrowest(reference_rig)
    assert before < 0.0
    assert not any("narrowest" in w.message for w in check_rig(reference_rig))
    up = np.array([0.0, 0.08, 0.0])
    rig = _moved(reference_rig, {"neck": up})
    assert qa.neck_above_narrowest(rig) == pytest.approx(before + 0.08 / H, abs=1e-9)
    got = [w for w in check_rig(rig) if "narrowest" in w.message]
    assert [(w.code, w.landmarks) for w in got] == [("joint_height", ("neck",))]


def test_a_waist_joint_off_the_level_the_crotch_and_head_predict_is_doubted(reference_rig):
    # the sample's reference waist joint is within 0.01 H of WAIST_SHARE of crotch -> head
    # top; the same joint 0.03 H lower (its landmark at a wrong share of crotch -> armpits)
    # is 3 units off that level, and the same score is doubted more
    H = float(np.ptp(reference_rig.vertices[:, 1]))
    rig = _as_detected(reference_rig, {"waist": 0.5})
    c = qa.EVIDENCE.index("waist_level")
    before = qa.landmark_evidence(rig)["waist"][c]
    assert before < 1.0
    low = _moved(rig, {"lowertrunk": np.array([0.0, -0.03 * H, 0.0])})
    after = qa.landmark_evidence(low)["waist"][c]
    # |d - 3| for the reference's signed offset d, whose size is ``before``
    assert min(abs(after - abs(before - 3.0)), abs(after - before - 3.0)) < 1e-6
    assert after > 2.0
    assert qa.error_probabilities(low)["waist"] > qa.error_probabilities(rig)["waist"]
    # only the waist carries the evidence, and it is capped
    assert all(e[c] == 0.0 for n, e in qa.landmark_evidence(low).items() if n != "waist")
    far = _moved(rig, {"lowertrunk": np.array([0.0, -0.2 * H, 0.0])})
    assert qa.landmark_evidence(far)["waist"][c] == qa.WAIST_CAP


def test_a_shared_tree_changes_no_finding_and_a_wrong_one_is_not_used(reference_rig):
    from scipy.spatial import cKDTree
    rig = _moved(reference_rig, {"left_lowerarm": np.array([0.0, 0.0, 0.3])})
    kept = rig.vertices[np.asarray(rig.kept)]
    found = []
    for tree in (None, cKDTree(kept), cKDTree(kept[::2]), cKDTree(kept + 0.5)):
        qa._CACHE.clear()                          # the products are built with this tree
        found.append(check_rig(rig, tree=tree))
    qa._CACHE.clear()
    assert found[0], "the moved elbow should be flagged"
    assert all(f == found[0] for f in found[1:])


def _with_landmark(rig: Rig, name: str, position: np.ndarray) -> Rig:
    """The rig with one landmark moved (manual) and the bone tails following it."""
    lms = dict(rig.landmarks)
    lms[name] = Landmark(np.asarray(position, float), "manual", 1.0)
    return replace(rig, landmarks=lms, tails=_tails(rig.joints, lms))


def test_a_head_top_moved_down_the_side_of_the_head_is_named(reference_rig):
    # head_top slid some 8 cm along the surface from the crown to the side of the head: the
    # joints do not move (the head joint is the neck's top), but the head's bone now points
    # sideways; the landmark is 30+ mm below the head's highest point (allowed HEAD_TOP_ARC's
    # drop on a crown of half the head's breadth, about 14 mm here)
    p = reference_rig.landmarks["head_top"].position
    moved = _surface_point(reference_rig, p + np.array([0.08, -0.04, 0.0]), level=p[1] - 0.04)
    assert 0.06 < np.linalg.norm(moved - p) < 0.10
    got = check_rig(_with_landmark(reference_rig, "head_top", moved))
    assert [(w.code, w.landmarks) for w in got] == [("tip_off_end", ("head_top",))]
    # 1 cm down the crown is a click on the top of the skull, not flagged
    near_top = _surface_point(reference_rig, p + np.array([0.03, 0.0, 0.0]), level=p[1] - 0.005)
    assert check_rig(_with_landmark(reference_rig, "head_top", near_top)) == ()


def test_a_fingertip_moved_back_along_the_hand_is_named(reference_rig):
    # the left fingertip moved 6 cm back towards the wrist along the hand's bone, onto the
    # surface of the fingers: the hand's bone is 6 cm short of the hand's end (allowed
    # FINGERTIP_SEGMENT x H + TIP_PLAY, about 30 mm)
    J = reference_rig.joints
    wrist = J[_IX["left_hand"]]
    tip = reference_rig.landmarks["left_fingertip"].position
    back = tip + 0.06 * (wrist - tip) / np.linalg.norm(wrist - tip)
    moved = _surface_point(reference_rig, back, level=back[1])
    got = check_rig(_with_landmark(reference_rig, "left_fingertip", moved))
    tips = [w for w in got if w.code == "tip_off_end"]
    assert [w.landmarks for w in tips] == [("left_fingertip",)]
    # the hands' lengths differ too: the symmetry check names both sides, as it must
    assert _codes(got) <= {"tip_off_end", "asymmetric_bones"}
    # 1 cm back is still the finger's end segment: no tip_off_end
    back = tip + 0.01 * (wrist - tip) / np.linalg.norm(wrist - tip)
    close = _surface_point(reference_rig, back, level=back[1])
    assert "tip_off_end" not in _codes(check_rig(_with_landmark(reference_rig,
                                                                "left_fingertip", close)))


def test_elbows_and_wrists_are_not_doubted_for_the_trunks_proportions(reference_rig):
    # detection finds the elbow and the wrist along the arm's own trace, not at a share of
    # the trunk: armpits 0.05 H higher make the trunk's share of the stature 3.3 sds longer
    # (the sample's is 1.1 sds long already), which is evidence about the chest and the
    # waist (shares of it) but not about them
    H = float(np.ptp(reference_rig.vertices[:, 1]))
    names = ("left_elbow", "right_wrist", "chest", "waist")
    rig = _as_detected(reference_rig, dict.fromkeys(names, 0.5))
    lms = dict(rig.landmarks)
    for side in ("left", "right"):
        pit = lms[f"{side}_armpit"]
        lms[f"{side}_armpit"] = Landmark(pit.position + [0.0, 0.05 * H, 0.0], "manual", 1.0)
    z = qa.EVIDENCE.index("proportion_z")
    before, after = qa.landmark_evidence(rig), qa.landmark_evidence(replace(rig, landmarks=lms))
    for name in ("left_elbow", "right_wrist"):
        assert before[name][z] == after[name][z] == 0.0
    for name in ("chest", "waist"):
        assert after[name][z] > before[name][z] + 3.0


def _fit_script():
    import importlib.util
    import sys
    path = Path(__file__).resolve().parents[2] / "scripts" / "fit_qa_confidence.py"
    spec = importlib.util.spec_from_file_location("fit_qa_confidence", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("fit_qa_confidence", module)
    spec.loader.exec_module(module)
    return module


def test_the_warning_cut_puts_recall_first_then_the_fewest_false_alarms():
    # scripts/fit_qa_confidence.choose_cut on 20 good rigs (two with a landmark at P 0.12,
    # one at 0.22) and one bad rig warned only by a landmark at P 0.42: cuts 0.05-0.10 warn
    # 3 of 20 good rigs (over 10 %), 0.15-0.20 one (5 %), 0.25-0.40 none, and every cut up to
    # 0.40 warns the bad rig.  The rule takes 0.25: a lower cut warns no more bad rigs, only
    # more good ones; a higher one (0.45) misses the bad rig
    fit = _fit_script()
    good = [{"all_max": 10.0, "eval_max": 10.0, "warnings": []} for _ in range(20)]
    bad = {"all_max": 80.0, "eval_max": 80.0, "warnings": []}
    rigs = good + [bad]
    probs = {r: {"knee": 0.01} for r in range(20)}
    probs[0] = {"knee": 0.12}
    probs[1] = {"chest": 0.12}
    probs[2] = {"waist": 0.22}
    probs[20] = {"knee": 0.42}
    cut, table = fit.choose_cut(rigs, probs)
    assert cut == pytest.approx(0.25)
    rates = {round(c, 2): (fa, rec) for c, fa, rec in table}
    assert rates[0.10] == (pytest.approx(0.15), 1.0) and rates[0.20] == (0.05, 1.0)
    assert rates[0.45] == (0.0, 0.0)
    # the bad rig warned by a shape check: every admissible cut warns it, so the one with
    # the fewest false alarms, and of those the lowest, 0.25 again
    bad["warnings"] = [{"code": "asymmetric_bones"}]
    assert fit.choose_cut(rigs, probs)[0] == pytest.approx(0.25)


def test_a_hand_cut_across_its_palm_is_flagged_naming_that_hand(reference_rig):
    # the scanner's volume cropping a hand: the left hand's faces beyond the middle of its
    # palm (half way from the wrist joint to the fingertip) removed, its rim left open
    rig = reference_rig
    wrist = rig.joints[_IX["left_hand"]]
    tip = rig.landmarks["left_fingertip"].position
    axis = (tip - wrist) / np.linalg.norm(tip - wrist)
    beyond = (rig.vertices - wrist) @ axis > 0.5 * np.linalg.norm(tip - wrist)
    beyond &= np.linalg.norm(rig.vertices - wrist, axis=1) < 0.3
    cut = replace(rig, faces=rig.faces[~beyond[rig.faces].any(axis=1)])
    found = [w for w in check_rig(cut) if w.code == "hand_cropped"]
    assert [w.landmarks for w in found] == [("left_wrist", "left_fingertip")]
    assert "hand_cropped" not in _codes(check_rig(rig))


def test_a_rim_right_round_a_tube_is_found_at_its_distance_and_a_side_hole_is_not():
    from scanrig.rigging.boundary import boundary_loops

    V, F = cylinder(0.04, 0.0, 0.4, n_along=41)            # rings every 10 mm
    y = V[F].mean(axis=1)[:, 1]
    band = F[~((y > 0.25) & (y < 0.27))]                   # a band lost right round it
    loops = boundary_loops(V, band)
    far = qa.cut_rims(V, loops, [0.0, 0.20, 0.0], [0.0, 1.0, 0.0], 0.1, 0.06)
    assert far == pytest.approx(0.05)                      # rims at 0.25 and 0.27
    assert qa.cut_rims(V, loops, [0.0, 0.28, 0.0], [0.0, 1.0, 0.0], 0.1, 0.06) == \
        pytest.approx(0.01)
    assert qa.cut_rims(V, loops, [0.0, 0.20, 0.0], [0.0, 1.0, 0.0], 0.04, 0.06) is None
    assert qa.cut_rims(V, loops, [0.0, 0.20, 0.0], [0.0, 1.0, 0.0], 0.1, 0.03) is None
    # a hole in the tube's side: its rim does not go round the axis
    c = V[F].mean(axis=1)
    side = F[~((np.abs(c[:, 1] - 0.26) < 0.03) & (c[:, 0] > 0.02))]
    assert qa.cut_rims(V, boundary_loops(V, side), [0.0, 0.20, 0.0], [0.0, 1.0, 0.0],
                       0.1, 0.06) is None


def test_an_elbow_beside_a_band_lost_round_its_arm_is_flagged(reference_rig):
    # a band 15 mm wide lost right round the left arm, square to it, 10 mm below the elbow
    # joint (a seam between two sensors' fields); a hole of the same size in the arm's side
    # is not such a band
    rig = reference_rig
    elbow = rig.joints[_IX["left_lowerarm"]]
    axis = rig.joints[_IX["left_hand"]] - rig.joints[_IX["left_upperarm"]]
    axis /= np.linalg.norm(axis)
    d = rig.vertices - elbow
    t = d @ axis
    off = np.linalg.norm(d - np.outer(t, axis), axis=1)
    gone = (np.abs(t - 0.01) < 0.0075) & (off < 0.1)
    manual = replace(rig, faces=rig.faces[~gone[rig.faces].any(axis=1)])
    # the operator's elbows are theirs; a detected one is read on the band's cut sections
    assert "limb_cut" not in _codes(check_rig(manual))
    detected = {n: replace(lm, source="auto") for n, lm in rig.landmarks.items()}
    rig = replace(rig, landmarks=detected)
    cut = replace(manual, landmarks=detected)
    found = [w for w in check_rig(cut) if w.code == "limb_cut"]
    assert [w.landmarks for w in found] == [("left_elbow",)]
    assert "limb_cut" not in _codes(check_rig(rig))
    outer = np.flatnonzero(gone)[np.argmax(off[gone])]       # the arm's outer side
    hole = np.linalg.norm(rig.vertices - rig.vertices[outer], axis=1) < 0.015
    holed = replace(rig, faces=rig.faces[~hole[rig.faces].any(axis=1)])
    assert "limb_cut" not in _codes(check_rig(holed))


def test_an_arm_proposed_unseen_is_named_and_one_placed_is_not():
    arm = ("armpit", "acromion", "elbow", "wrist", "fingertip")
    missing = {f"left_{a}": "left arm touches the torso" for a in arm}
    at = np.zeros(3)
    lms = {f"left_{a}": Landmark(at, "auto", 0.1) for a in arm}
    lms["right_armpit"] = Landmark(at, "auto", 0.05)          # seen: its cues disagree
    (w,) = check_proposed(missing, lms)
    assert w.code == "arm_proposed" and w.landmarks == tuple(f"left_{a}" for a in arm)
    assert qa.doubted_landmarks([w]) == frozenset(w.landmarks)      # drawn red
    assert "left_armpit is proposed, not seen" in w.message
    # the operator placed the armpit and the fingertip (the arm found from those hints): no
    # warning; the armpit alone, the rest is still the proposal's, named; the elbow they
    # placed is not named
    placed = Landmark(at, "manual", 1.0)
    assert check_proposed(missing, {**lms, "left_armpit": placed,
                                    "left_fingertip": placed}) == ()
    (w,) = check_proposed(missing, {**lms, "left_armpit": placed})
    assert w.landmarks == tuple(f"left_{a}" for a in arm[1:])
    assert "place left_fingertip too" in w.message
    (w,) = check_proposed(missing, {**lms, "left_elbow": Landmark(at, "manual", 1.0)})
    assert "left_elbow" not in w.landmarks
    assert check_proposed({}, lms) == ()
