"""Traits of real scanner exports the reference scans lack, built at test time from the
bundled sample or a shared scan (scripts/make_stress.py makes them for the stress table): an
unwelded triangle soup with mixed windings, a hand cut off by the scanner's volume, an arm the
mesh joins to the waist, a body tilted sideways."""
import numpy as np
import pytest
from corpus import remove_vertices
from helpers import SAMPLE, SHARED_SCANS, needs_shared, truth_for

from scanrig.errors import ScanError
from scanrig.io.mesh import load_mesh
from scanrig.rigging.normalize import (
    ARM_SIDE_RATIO,
    arm_side_ratio,
    detect_units,
    lean,
    normalize_scan,
    side_reach_ratio,
)
from scanrig.rigging.pipeline import build_scan_model, landmarks_from_model, make_rig, solve_rig
from scanrig.rigging.slicing import mesh_edges, orientation_flips
from scanrig.skeleton_def import JOINT_NAMES


def test_a_triangle_soup_with_mixed_windings_rigs_as_the_welded_scan(sample_model, sample_rig):
    V, F = load_mesh(SAMPLE)
    rng = np.random.default_rng(9)
    soup = V[F].reshape(-1, 3)                      # every triangle its own three vertices
    sf = np.arange(len(soup)).reshape(-1, 3)
    turned = rng.random(len(sf)) < 0.3
    sf[turned] = sf[turned][:, ::-1]
    model = build_scan_model(soup, sf)
    assert not model.missing
    # the same body: one piece, the same stature and landmarks (the repeated corners stay
    # the body's vertices, so that each gets skin weights; detection leaves them out, as on
    # no edge: the head top, a weighted mean of the highest vertices, moved 5 mm when it
    # counted each corner's copies; every landmark now under 0.1 mm)
    assert abs(model.scan.height - sample_model.scan.height) < 1e-9
    for name, lm in sample_model.auto_landmarks.items():
        got = model.auto_landmarks[name]
        assert np.linalg.norm(got.position - lm.position) < 1e-3, name
    # one outward winding, so the QA's winding numbers (joints inside the body) hold
    _, fe = mesh_edges(model.body_faces)
    assert not orientation_flips(model.scan.vertices, model.body_faces, fe).any()
    state, _, _ = solve_rig(model, landmarks_from_model(model))
    rig = make_rig(model, state)
    assert sorted(w.code for w in rig.warnings) == sorted(w.code for w in sample_rig.warnings)
    assert np.abs(rig.joints - sample_rig.joints).max() < 2e-3
    # every corner of the soup is skinned
    assert rig.kept.all() and np.allclose(rig.skin.weights.sum(axis=1), 1.0, atol=1e-5)


@needs_shared
def test_a_triangle_soup_of_arms_against_the_trunk_finds_them_as_the_welded_scan():
    """The arms of female_arms_touching are found along the surface, by a walk over the
    mesh's edges from the crotch.  Exported as a triangle soup (make_stress.py's soup_ply of
    seed 31337's heldout_25 was refused, both arms missing) the walk had started from a
    repeat of the crotch's vertex, which the welded faces leave on no edge.  Detection now
    leaves such vertices out, and the soup's arm landmarks are the welded scan's."""
    ns = normalize_scan(*load_mesh(SHARED_SCANS / "female_arms_touching.ply"))
    faces = ns.faces[ns.kept[ns.faces].all(axis=1)]
    welded = build_scan_model(ns.vertices, faces, units="m", up="y")
    soup = ns.vertices[faces].reshape(-1, 3)[::-1]       # the copies first, in reverse
    model = build_scan_model(soup, np.arange(len(soup))[::-1].reshape(-1, 3), units="m",
                             up="y")
    assert not welded.missing and not model.missing
    for side in ("left", "right"):
        for a in ("armpit", "elbow", "wrist", "fingertip"):
            name = f"{side}_{a}"
            assert np.linalg.norm(model.auto_landmarks[name].position
                                  - welded.auto_landmarks[name].position) < 1e-3, name


def test_side_reach_ratio_is_the_median_slab_ratio():
    y = np.repeat(np.arange(10) + 0.5, 2)
    both = np.column_stack([np.tile([1.0, -1.0], 10), y, np.zeros(20)])
    assert side_reach_ratio(both, 0.0, 0.0, 10.0, slabs=10) == 1.0
    half = np.column_stack([np.where(both[:, 0] < 0, -0.5, 1.0), y, np.zeros(20)])
    assert side_reach_ratio(half, 0.0, 0.0, 10.0, slabs=10) == 0.5
    # a hand reaching twice as far in three slabs of ten does not move the median
    hand = np.column_stack([np.where((both[:, 0] > 0) & (y < 3), 2.0, both[:, 0]), y,
                            np.zeros(20)])
    assert side_reach_ratio(hand, 0.0, 0.0, 10.0, slabs=10) == 1.0
    assert side_reach_ratio(both[both[:, 0] > 0], 0.0, 0.0, 10.0, slabs=10) == 0.0


def test_a_hand_cropped_by_the_scanner_is_still_a_body():
    V, F = load_mesh(SAMPLE)
    regions = truth_for(SAMPLE)["regions"]
    labels = np.load(SAMPLE.with_name("sample_person.labels.npy"))
    V2, F2 = remove_vertices(V, F, labels == regions.index("left_hand"))
    scan = normalize_scan(V2, F2)              # check_body does not refuse it
    assert arm_side_ratio(scan) > ARM_SIDE_RATIO
    # and one arm missing, hand to shoulder, still is refused
    arm = np.isin(labels, [regions.index(r) for r in ("left_upperarm", "left_lowerarm",
                                                      "left_hand")])
    with pytest.raises(ScanError, match="no left arm"):
        normalize_scan(*remove_vertices(V, F, arm))


def _make_stress():
    """scripts/make_stress.py as a module (its crop_hand makes the stress table's crops)."""
    import importlib.util
    from pathlib import Path
    path = Path(__file__).resolve().parents[2] / "scripts" / "make_stress.py"
    spec = importlib.util.spec_from_file_location("make_stress", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _seam_banded(name: str, fraction: float, width: float = 0.01):
    """(Scan, V, F) of shared scan ``name`` with the faces within ``width`` / 2 x H of the
    level ``fraction`` x H above its lowest point deleted (scripts/eval_seam_bands.py's
    band)."""
    ms = _make_stress()
    s = ms.Scan(SHARED_SCANS / f"{name}.ply")
    h = s.height_of(s.V)
    gone = np.abs(h - (h.min() + fraction * s.H)) < 0.5 * width * s.H
    V, F, _ = ms.compact(s.V, s.F[~gone[s.F].any(axis=1)], s.labels)
    return s, V, F


def _banded_rig_errors(name: str, bone: str, fraction: float, width: float) -> dict:
    """The automatic rig's joint errors (mm) on shared scan ``name`` with make_stress.py's
    band_gap round ``bone``, ``width`` x H wide at ``fraction`` along it."""
    from scanrig.bench import joint_errors

    ms = _make_stress()
    s = ms.Scan(SHARED_SCANS / f"{name}.ply")
    V, F, _ = ms.band_gap(s.V, s.F, s.labels, s.J, bone, fraction, width * s.H, s.H)
    model = build_scan_model(V, F)
    assert not model.missing
    state, _, _ = solve_rig(model, landmarks_from_model(model))
    return joint_errors(make_rig(model, state), s.truth)


@needs_shared
def test_a_hole_across_the_hand_does_not_lose_the_arm():
    """A hole 0.03 H across (make_stress.py's delete_balls, as its hole_random makes them) in
    the middle of tall_thin_male's left hand: the arm's trace from the fingertip lost the
    arm at the hole and stopped 11 sections up, a quarter of the way to the armpit, and the
    elbow and wrist were read on the hand (joints 496 and 191 mm off).  A trace that rises
    less than half way to the armpit is not taken; the arm is traced by the mesh's
    connectivity instead (measured 8 and 6 mm)."""
    from scanrig.bench import joint_errors
    from scanrig.skeleton_def import JOINT_INDEX

    ms = _make_stress()
    s = ms.Scan(SHARED_SCANS / "tall_thin_male.ply")
    centre = s.V[s.labels == JOINT_INDEX["left_hand"]].mean(axis=0)
    V, F, _ = ms.delete_balls(s, [centre], 0.015 * s.H)
    model = build_scan_model(V, F)
    assert not model.missing
    state, _, _ = solve_rig(model, landmarks_from_model(model))
    errors = joint_errors(make_rig(model, state), s.truth)
    assert max(errors[j] for j in ("left_upperarm", "left_lowerarm", "left_hand")) < 25.0


@needs_shared
@pytest.mark.parametrize("name, side, width", [("adult_male", "left", 0.02),
                                               ("female_arms_touching", "left", 0.02),
                                               ("tall_muscular_tpose", "right", 0.025),
                                               ("short_adult", "left", 0.025)])
def test_a_band_lost_round_a_forearm_keeps_the_arm_and_its_hand(name, side, width):
    """make_stress.py's band_gap: a band ``width`` x H wide lost right round the middle of a
    forearm, so the hand and half the forearm are a piece of their own (as a seam between
    two sensors' fields can leave).  Detection left all that arm's landmarks missing (the
    trace from the fingertip ended at the gap; an arm against the body, found along the
    surface, never reached the piece), or read them on the half arm, and the hand's
    vertices went to the forearm's region.  The traces now step across the gap
    (``trace_limb``'s bridge), an arm along the surface starts from the piece apart, and the
    simplified mesh joins the piece to the forearm at their rims.  Measured (hanging,
    against the hip, T-pose, 1.26 m): the arm's joints at most 8.3, 14.3, 15 and 25 mm
    off; adult_male's hand region holds 99.8 % of the reference hand."""
    from scanrig.bench import joint_errors
    from scanrig.skeleton_def import JOINT_INDEX

    ms = _make_stress()
    s = ms.Scan(SHARED_SCANS / f"{name}.ply")
    V, F, labels = ms.band_gap(s.V, s.F, s.labels, s.J, f"{side}_lowerarm", 0.5, width * s.H,
                               s.H)
    model = build_scan_model(V, F)
    assert not model.missing
    state, _, _ = solve_rig(model, landmarks_from_model(model))
    rig = make_rig(model, state)
    errors = joint_errors(rig, s.truth)
    assert max(errors[f"{side}_{j}"] for j in ("upperarm", "lowerarm", "hand")) < 40.0
    if name == "adult_male":
        hand = labels == JOINT_INDEX[f"{side}_hand"]
        assert np.mean(rig.skin.region[hand] == JOINT_INDEX[f"{side}_hand"]) > 0.95
        assert not rig.warnings


@needs_shared
@pytest.mark.parametrize("name, side, fraction, width",
                         [("adult_male", "left", 0.3, 0.025),
                          ("male_coarse_25k_floor", "right", 0.3, 0.025),
                          ("male_hair_hole_seams", "left", 0.2, 0.025),
                          ("female_arms_touching", "left", 0.3, 0.015)])
def test_a_band_lost_round_a_forearm_near_the_elbow_keeps_the_armpit(name, side, fraction,
                                                                     width):
    """make_stress.py's band_gap, ``width`` x H wide, ``fraction`` of the way from elbow to
    wrist.
    The forearm slants forward there, so the horizontal planes meet the two rims side by
    side, 8 cm apart, with no plane empty between them; the hanging arm's walk down from the
    armpit ended at the band, and the piece below it, long enough to pass for an arm, was
    taken for the whole arm: the armpit at the band, the arm's joints 108-229 mm off.  A
    walk too short for an arm is tried again across one band (``_track``'s bridge: a gap
    as high as SPECK_GAP plus the arm's width, the piece up to 45 degrees aside, never where
    the trunk covers the arm: female_arms_touching's forearm, against the hip below the
    band, would otherwise be walked across the hip for an arm of its own, 208 mm off).
    Measured: the arm's joints at most 5.6, 3.6, 8.0 and 9.7 mm off."""
    errors = _banded_rig_errors(name, f"{side}_lowerarm", fraction, width)
    assert max(errors[f"{side}_{j}"] for j in ("upperarm", "lowerarm", "hand")) < 25.0


@needs_shared
@pytest.mark.parametrize("name", ["short_adult", "male_legs_together"])
def test_a_band_lost_round_an_upper_arm_at_the_shoulder_keeps_the_arm_on_its_arm(name):
    """make_stress.py's band_gap, 0.025 H wide, 0.2 of the way down the left upper arm: the
    whole arm below is a piece of its own.  The hanging arm's trace from the fingertip up to
    the armpit the slices found is run again up to the top of the notch above it; past the
    band that second trace turned down the trunk's side, to the other foot, and the elbow,
    wrist and acromion were read on it (the shoulder joint 1.0-1.4 m off).  A second trace
    that ends lower than the first is not taken.  Measured: the arm's joints at most 16.9
    and 12.7 mm off."""
    errors = _banded_rig_errors(name, "left_upperarm", 0.2, 0.025)
    assert max(errors[f"left_{j}"] for j in ("upperarm", "lowerarm", "hand")) < 30.0


@needs_shared
@pytest.mark.parametrize("name, width", [("adult_male", 0.015), ("male_legs_together", 0.025),
                                         ("older_heavy_female", 0.015)])
def test_a_band_lost_round_an_upper_arm_at_the_armpit_keeps_the_trace_off_the_trunk(name,
                                                                                     width):
    """band_gap 0.2 of the way down the right upper arm (the left on older_heavy_female):
    its cylinder also takes the trunk's side beside the armpit, and a plane tilted across
    the band cuts what is left of that side, a piece of its own.  The arm's trace stepped
    onto it and walked round the back of the trunk (the elbow 306, 306 and 128 mm off).  Kept
    to the arm's mesh piece it ends at the band, just under the armpit.  Measured: the arm's
    joints at most 6.5, 11 and 15 mm off."""
    side = "left" if name == "older_heavy_female" else "right"
    errors = _banded_rig_errors(name, f"{side}_upperarm", 0.2, width)
    assert max(errors[f"{side}_{j}"] for j in ("upperarm", "lowerarm", "hand")) < 30.0


@needs_shared
@pytest.mark.parametrize("name", ["adult_male", "male_legs_together"])
def test_a_band_lost_round_a_shin_keeps_the_legs(name):
    """make_stress.py's band_gap round the middle of the left shin, 0.03 H wide.  Square to
    the slanted shin it spans more of the slices' planes than its width (13 planes, 6.5 cm,
    at 0.025 H on adult_male): the leg walk from the floor ended after 8 planes without the
    leg, and every leg landmark and the crotch were missing ("the two legs never join").
    The walk now steps over as many planes as SPECK_GAP and the leg's width span.
    Measured: the left leg's joints at most 16.7 and 15.0 mm off."""
    errors = _banded_rig_errors(name, "left_calf", 0.5, 0.03)
    assert max(errors[f"left_{j}"] for j in ("thigh", "calf", "foot")) < 40.0


@needs_shared
@pytest.mark.parametrize("name, side", [("tall_muscular_tpose", "right"), ("adult_male", "left")])
def test_a_hand_cropped_across_its_palm_has_its_wrist_at_the_wrist(name, side):
    """make_stress.py's crop_hand (the palm cut across 0.05 H past the wrist joint): the
    wrist joint was read up the forearm (147 and 42 mm off); traced again from the forearm
    it is at the wrist (measured 17.3 and 4.8 mm), with a lower confidence, the fingertip
    on the cut, and the QA's hand_cropped warning naming both."""
    from scanrig.bench import joint_errors
    from scanrig.rigging.landmarks import ARM_CONFIDENCE, CROPPED_WRIST_CONFIDENCE

    ms = _make_stress()
    s = ms.Scan(SHARED_SCANS / f"{name}.ply")
    V, F, _ = ms.crop_hand(s.V, s.F, s.labels, s.J, side, s.H)
    model = build_scan_model(V, F)
    assert not model.missing
    state, _, _ = solve_rig(model, landmarks_from_model(model))
    rig = make_rig(model, state)
    assert joint_errors(rig, s.truth)[f"{side}_hand"] < 30.0
    assert [w.landmarks for w in rig.warnings if w.code == "hand_cropped"] == \
        [(f"{side}_wrist", f"{side}_fingertip")]
    wrist = model.auto_landmarks[f"{side}_wrist"]
    assert wrist.confidence <= CROPPED_WRIST_CONFIDENCE * ARM_CONFIDENCE["wrist"]
    # the fingertip is the end of what was scanned: on the cut, within an edge of its plane
    axis = s.J[f"{side}_hand"] - s.J[f"{side}_lowerarm"]
    axis /= np.linalg.norm(axis)
    cut = s.J[f"{side}_hand"] + axis * 0.05 * s.H
    tip = model.frame.to_source(model.auto_landmarks[f"{side}_fingertip"].position)
    assert -5.0 * s.mm < (tip - cut) @ axis <= 1e-9


#: the arms' joints, clavicle to hand
_ARM_JOINTS = tuple(f"{s}_{p}" for s in ("left", "right")
                    for p in ("shoulder", "upperarm", "lowerarm", "hand"))


def _arms_touching(k):
    """female_arms_touching scaled by ``k`` along the internal frame's axes (as
    make_heldout.py's variants are): its normalised scan, truth and scan model."""
    scan = SHARED_SCANS / "female_arms_touching.ply"
    ns = normalize_scan(*load_mesh(scan))
    model = build_scan_model(ns.vertices * np.asarray(k), ns.faces, units="m", up="y")
    return ns, truth_for(scan), model


def _joint_error(ns, truth, k, model, rig, name) -> float:
    """How far (m) ``rig``'s joint ``name`` is from the scaled scan's truth."""
    ref = ns.frame.to_internal(np.asarray(truth["joints"][name], float)) * np.asarray(k)
    return float(np.linalg.norm(model.frame.to_source(rig.joints[JOINT_NAMES.index(name)])
                                - ref))


@needs_shared
def test_an_arm_the_mesh_joins_to_the_waist_is_completed_from_the_other():
    """female_arms_touching made 8 % narrower and 9 % taller (as make_heldout.py's seed 7
    variant 05): the right arm's own trace stops at the elbow, which the mesh joins to the
    waist; the left arm, found along the surface, mirrored, completes it above there."""
    k = (0.917, 1.092, 0.920)
    ns, truth, model = _arms_touching(k)
    assert not model.missing
    assert model.auto_landmarks["right_fingertip"].confidence < \
        model.auto_landmarks["left_fingertip"].confidence      # the mirror is a weaker cue
    state, _, _ = solve_rig(model, landmarks_from_model(model))
    rig = make_rig(model, state)
    for name in ("right_upperarm", "right_lowerarm", "right_hand"):
        assert _joint_error(ns, truth, k, model, rig, name) < 0.03, name   # 14, 10, 6 mm


@needs_shared
def test_an_arm_trace_that_ran_on_across_the_trunk_and_down_a_leg_is_cut_where_it_joined():
    """female_arms_touching made 3 % wider, 11 % shorter and 7 % deeper (make_heldout.py's
    seed 1 variant 05): each arm's trace from the fingertip climbs the forearm and upper arm
    (sections 0.05-0.09 m) to the armpit, where the section doubles under the merge ratio;
    it ran on across the trunk, down the other side and a leg to the floor, and, ending
    lower than it started, was taken for no arm (both arms missing).  Cut where it joined
    the trunk it rose as an arm does, and both arms are found along the surface."""
    k = (1.031, 0.891, 1.068)
    ns, truth, model = _arms_touching(k)
    assert not model.missing
    state, _, _ = solve_rig(model, landmarks_from_model(model))
    rig = make_rig(model, state)
    for name in _ARM_JOINTS:                        # measured 4, 11, 10, 2, 4, 12, 10, 2 mm
        assert _joint_error(ns, truth, k, model, rig, name) < 0.03, name


@needs_shared
def test_arms_nothing_sees_leave_the_trunk_are_proposed_for_a_rig_made_with_no_operator():
    """female_arms_touching made 15 % narrower (make_heldout.py's seed 5 variant 05): the
    mesh joins each arm to the trunk from the forearm up, so each trace from a fingertip
    stops at the hip and neither the slices, the surface nor the other arm see an armpit.
    The window leaves both arms for the operator (missing); a rig made with no operator
    (``propose_unseen_arms``, as ``rig_scan`` makes) has them proposed from armpits at the
    trunk's share, and its QA says so for each arm.  On seed 7's variant 25 the left arm's
    trace from the fingertip stepped, under the armpit, from the arm onto the trunk's side
    (its centre 88 mm across the arm's axis in one 10 mm step) and went on to the chest: the
    arm was proposed 214 mm off.  The arm ends before that section, and the proposal is
    within 25 mm (measured 10, 13 and 3 mm), still named as proposed."""
    from scanrig.rigging.landmarks import ARM_LANDMARKS, PROPOSED_ARM_CONFIDENCE

    arm = {f"{s}_{a}" for s in ("left", "right") for a in ARM_LANDMARKS}
    k = (0.850, 1.026, 1.003)
    ns, truth, model = _arms_touching(k)
    assert set(model.missing) == arm
    assert not arm & set(landmarks_from_model(model))
    lms = landmarks_from_model(model, propose_unseen_arms=True)
    assert arm <= set(lms) and all(lms[n].source == "auto" for n in arm)
    assert all(lms[f"{s}_armpit"].confidence <= PROPOSED_ARM_CONFIDENCE for s in ("left", "right"))
    state, _, _ = solve_rig(model, lms)
    rig = make_rig(model, state)
    proposed = [w for w in rig.warnings if w.code == "arm_proposed"]
    assert [w.landmarks[0] for w in proposed] == ["left_armpit", "right_armpit"]
    assert set(proposed[0].landmarks) == {f"left_{a}" for a in ARM_LANDMARKS}
    for name in _ARM_JOINTS:                        # measured 12, 13, 10, 7, 12, 12, 11, 6 mm
        assert _joint_error(ns, truth, k, model, rig, name) < 0.03, name
    # seed 7's variant 25: the trace that stepped onto the trunk's side ends before it
    k = (0.868, 0.925, 1.170)
    ns, truth, model = _arms_touching(k)
    state, _, _ = solve_rig(model, landmarks_from_model(model, propose_unseen_arms=True))
    rig = make_rig(model, state)
    for name in ("left_upperarm", "left_lowerarm", "left_hand"):     # were 214, 61, 2 mm
        assert _joint_error(ns, truth, k, model, rig, name) < 0.025, name
    assert any(w.code == "arm_proposed" and "left_armpit" in w.landmarks
               for w in rig.warnings)


@needs_shared
@pytest.mark.parametrize("k", [(0.926, 1.153, 1.106), (0.886, 1.024, 1.186)],
                         ids=["seed123_05", "seed5150_25"])
def test_an_arm_trace_that_joins_the_trunk_far_below_the_armpits_is_an_elbows_contact(k):
    """female_arms_touching re-proportioned as make_heldout.py's seed 123 variant 05 and seed
    5150 variant 25: the left arm's surface trace rises past the hand and joins the trunk at
    the elbow, 0.11 H below the trunk's share of the armpits (every other arm found along the
    surface joins within 0.036 H of it).  Taken for the armpit, it put the left forearm 119
    and 116 mm off (and the right one, mirrored from it, 117 on the second).  As a trace
    that stopped at a contact, both arms are proposed (a rig with no operator) and every arm
    joint is within 30 mm (measured 8-17 and 2-17 mm), each arm named as proposed."""
    ns, truth, model = _arms_touching(k)
    assert {"left_armpit", "right_armpit"} <= set(model.missing)    # the window: two clicks
    state, _, _ = solve_rig(model, landmarks_from_model(model, propose_unseen_arms=True))
    rig = make_rig(model, state)
    for name in _ARM_JOINTS:
        assert _joint_error(ns, truth, k, model, rig, name) < 0.03, name
    assert sorted(w.landmarks[0] for w in rig.warnings if w.code == "arm_proposed") == \
        ["left_armpit", "right_armpit"]


def test_units_read_the_tallest_and_shortest_people_one_way():
    # up to the tallest person measured (2.72 m) in each unit, and nothing between units
    assert [detect_units(h) for h in (2720.0, 272.0, 2.72)] == ["mm", "cm", "m"]
    assert [detect_units(h) for h in (500.0, 50.0, 0.5)] == ["mm", "cm", "m"]
    for h in (3.0, 40.0, 300.0, 450.0, 3000.0):
        with pytest.raises(ScanError, match="not a person"):
            detect_units(h)


def test_lean_is_the_slope_of_the_legs_middle():
    # two legs (x -0.1 .. -0.02 and 0.02 .. 0.1 at the floor) in every 0.02 H slab of the
    # band, sheared by 0.07 (4 degrees); above the band an arm reaching far to one side
    H = 1.6
    y = (np.arange(12) + 0.5) * 0.02 * H
    xs = np.array([-0.1, -0.02, 0.02, 0.1])
    legs = np.array([[x + 0.07 * yy, yy, 0.0] for yy in y for x in xs])
    arm = np.array([[0.5, 0.9, 0.0], [0.45, 0.6, 0.0]])
    np.testing.assert_allclose(lean(np.vstack([legs, arm]), H), 0.07, atol=1e-12)
    upright = legs - np.outer(legs[:, 1], [0.07, 0.0, 0.0])
    np.testing.assert_allclose(lean(upright, H), 0.0, atol=1e-12)
    assert lean(legs[:8], H) == 0.0                 # two slabs: no line
    # a band lost right round the legs at the top of the band leaves a slab with one
    # vertex of one leg: it does not span the legs, and the line goes on without it
    dense = np.array([[x + 0.07 * yy, yy, 0.0] for yy in y[y < 0.24 * H]
                      for x in np.r_[np.linspace(-0.1, -0.02, 10), np.linspace(0.02, 0.1, 10)]])
    rim = np.array([[0.1 + 0.07 * 0.245 * H, 0.245 * H, 0.0]])
    np.testing.assert_allclose(lean(np.vstack([dense, rim]), H), 0.07, atol=1e-12)


@needs_shared
def test_an_arms_touching_body_tilted_sideways_is_a_body():
    """female_arms_touching tilted 5 degrees to its left (make_stress.py's tilt trait, which
    it refused as 'no left arm' when the midline was the feet's vertical)."""
    ns = normalize_scan(*load_mesh(SHARED_SCANS / "female_arms_touching.ply"))
    a = np.radians(5.0)
    R = np.array([[np.cos(a), -np.sin(a), 0.0], [np.sin(a), np.cos(a), 0.0], [0, 0, 1.0]])
    tilted = normalize_scan(ns.vertices @ R.T, ns.faces, units="m", up="y")
    assert abs(lean(tilted.vertices[tilted.kept], tilted.height) + np.tan(a)) < 0.02
    assert arm_side_ratio(tilted) > 0.8                  # measured 0.89 on the stress scan


def _operator_clicks(scan) -> dict:
    """The 23 landmarks where an operator clicks them (../shared/tools/make_landmarks.py),
    in the scan's own frame."""
    import json
    import subprocess
    import sys

    from helpers import SHARED
    out = subprocess.run([sys.executable, str(SHARED / "tools" / "make_landmarks.py"),
                          str(scan)], check=True, capture_output=True, text=True).stdout
    return {n: np.asarray(v["position"], float) for n, v in json.loads(out)["landmarks"].items()}


@needs_shared
def test_arms_the_mesh_joins_to_the_trunk_all_along_are_found_from_four_clicks():
    """female_arms_touching made 13 % narrower, 7 % shorter and 17 % deeper (make_heldout.py's
    seed 7 variant 25): both arms lie against the trunk from the armpit to the hand, and
    neither the slices, the surface nor the other arm find them.  Placing the two armpits
    and fingertips, detection proposes the rest of each arm from them (and the neck, chest
    and waist that read the armpits): four clicks, not ten, rig it, and undoing a click
    takes back what it proposed."""
    from scanrig.rigging.landmarks import ARM_LANDMARKS
    from scanrig.session import RigSession

    scan = SHARED_SCANS / "female_arms_touching.ply"
    truth = truth_for(scan)
    ns = normalize_scan(*load_mesh(scan))
    k = np.array([0.868, 0.925, 1.170])
    model = build_scan_model(ns.vertices * k, ns.faces, units="m", up="y")
    arm = {f"{s}_{a}" for s in ("left", "right") for a in ARM_LANDMARKS}
    assert set(model.missing) == arm
    clicks = {n: model.frame.to_internal(ns.frame.to_internal(p) * k)
              for n, p in _operator_clicks(scan).items()}
    s = RigSession(model, landmarks_from_model(model), scan_path=scan)
    assert s.next_missing() == "left_armpit"
    for n in ("left_armpit", "right_armpit", "left_fingertip"):
        s.move_landmark(n, clicks[n], internal=True)
    left = {f"left_{a}" for a in ("acromion", "elbow", "wrist")}
    assert set(s.missing) == {f"right_{a}" for a in ARM_LANDMARKS if a != "armpit"}
    assert all(s.landmark_info[n].source == "auto" for n in left)
    s.move_landmark("right_fingertip", clicks["right_fingertip"], internal=True)
    assert s.complete
    for name in ("left_upperarm", "left_lowerarm", "left_hand", "right_upperarm",
                 "right_lowerarm", "right_hand"):
        ref = ns.frame.to_internal(np.asarray(truth["joints"][name], float)) * k
        got = model.frame.to_source(s.rig.joints[JOINT_NAMES.index(name)])
        assert np.linalg.norm(got - ref) < 0.04, name      # measured 10, 17, 2, 9, 12, 25 mm
    # moving a hint once the rig exists moves what reads it, without detecting again
    import scanrig.rigging.pipeline as pipeline
    calls = []
    real = pipeline.detect_landmarks
    pipeline.detect_landmarks = lambda *a, **k: calls.append(1) or real(*a, **k)
    try:
        pit = s.landmark_info["left_armpit"].position
        s.move_landmark("left_armpit", pit - np.array([0.0, 0.01, 0.0]), internal=True)
        s.undo()
    finally:
        pipeline.detect_landmarks = real
    assert calls == []
    # a proposed elbow dragged, then reset, goes back to the proposal, not to missing
    proposed = s.landmark_info["left_elbow"].position.copy()
    s.move_landmark("left_elbow", proposed + np.array([0.0, 0.02, 0.0]), internal=True)
    s.reset_landmark("left_elbow")
    assert s.complete and s.landmark_info["left_elbow"].source == "auto"
    np.testing.assert_array_equal(s.landmark_info["left_elbow"].position, proposed)
    s.undo()
    s.undo()
    s.undo()
    assert set(s.missing) == {f"right_{a}" for a in ARM_LANDMARKS if a != "armpit"}
    s.redo()
    assert s.complete


@needs_shared
def test_an_arm_proposed_with_no_operator_follows_its_armpit_and_fingertip_once_both_are_placed():
    """Seed 7's variant 25 (as above), rigged with no operator: its left arm is proposed,
    and said so.  Opened in the window on those landmarks (as its rig.json
    opens), the operator places that arm's armpit and fingertip where they are.  Moving
    them detects nothing (a drag's steps stay fast), and the arm is still warned until both
    are placed; then ``propose_arms`` (the window calls it when such a drag ends) finds the
    rest of the arm from them, one undo step, and the arm is right and no longer warned."""
    from scanrig.session import RigSession

    k = np.array([0.868, 0.925, 1.170])
    ns, truth, model = _arms_touching(k)
    scan = SHARED_SCANS / "female_arms_touching.ply"
    clicks = {n: model.frame.to_internal(ns.frame.to_internal(p) * k)
              for n, p in _operator_clicks(scan).items()}
    s = RigSession(model, landmarks_from_model(model, propose_unseen_arms=True),
                   scan_path=scan)

    def left_proposed():
        return [w for w in s.warnings if w.code == "arm_proposed" and
                w.landmarks[0].startswith("left_")]

    assert s.complete and left_proposed()
    assert s.propose_arms() is None                       # nothing placed: nothing to do
    s.move_landmark("left_armpit", clicks["left_armpit"], internal=True)
    assert s.propose_arms() is None                       # the fingertip not placed yet
    assert "left_fingertip" in left_proposed()[0].landmarks
    s.move_landmark("left_fingertip", clicks["left_fingertip"], internal=True)
    stale = {n: s.landmark_info[n].position.copy()
             for n in ("left_acromion", "left_elbow", "left_wrist")}
    assert s.propose_arms() is not None and s.undo_label == "propose the left arm"   # 0.35 s
    assert not left_proposed()
    assert all(s.landmark_info[n].source == "auto" for n in stale)
    for name in ("left_upperarm", "left_lowerarm", "left_hand"):
        assert _joint_error(ns, truth, k, model, s.rig, name) < 0.04, name
    assert s.propose_arms() is None                       # proposed already
    s.undo()
    for n, p in stale.items():
        np.testing.assert_array_equal(s.landmark_info[n].position, p)


@needs_shared
def test_a_reset_in_a_rig_made_with_no_operator_goes_back_to_its_proposed_arm():
    """The same rig, opened as its rig.json opens (the landmarks ``scanrig rig`` saved, its
    left arm proposed unseen).  An operator moves that arm's elbow, then resets it: the
    elbow goes back to the proposal, and the rig stays whole and warned.  (A reset used to
    ask detection alone, which misses that arm: the elbow went missing and the rig with it.)
    In a session on the scan itself, as the window opens one, the arm stays the
    operator's: its landmarks are missing, and a reset of one placed there leaves it so; and
    in a rig whose arms were found from two clicks, a reset of a clicked armpit leaves it
    missing."""
    from scanrig.session import RigSession

    k = np.array([0.868, 0.925, 1.170])
    ns, truth, model = _arms_touching(k)
    scan = SHARED_SCANS / "female_arms_touching.ply"
    proposed = landmarks_from_model(model, propose_unseen_arms=True)
    s = RigSession(model, proposed, scan_path=scan)
    elbow = proposed["left_elbow"].position
    s.move_landmark("left_elbow", elbow + np.array([0.0, 0.05, 0.0]), internal=True)
    assert s.landmark_info["left_elbow"].source == "manual"
    s.reset_landmark("left_elbow")
    assert s.complete and s.landmark_info["left_elbow"].source == "auto"
    np.testing.assert_array_equal(s.landmark_info["left_elbow"].position, elbow)
    assert any(w.code == "arm_proposed" and "left_elbow" in w.landmarks for w in s.warnings)
    s.undo()
    assert s.landmark_info["left_elbow"].source == "manual"

    window = RigSession(model, landmarks_from_model(model), scan_path=scan)
    assert "left_elbow" in window.missing
    window.move_landmark("left_elbow", elbow, internal=True)
    window.reset_landmark("left_elbow")
    assert "left_elbow" in window.missing
    # nor in a rig whose arms were found from two clicks (its rig.json): those armpits are
    # the operator's, and a reset of one leaves it missing, not proposed at the trunk's share
    clicks = {n: model.frame.to_internal(ns.frame.to_internal(p) * k)
              for n, p in _operator_clicks(scan).items()}
    hints = {n: clicks[n] for s_ in ("left", "right") for n in (f"{s_}_armpit", f"{s_}_fingertip")}
    clicked = RigSession(model, landmarks_from_model(model, hints), scan_path=scan)
    assert clicked.complete and clicked.landmark_info["left_elbow"].source == "auto"
    clicked.reset_landmark("left_armpit")
    assert "left_armpit" in clicked.missing and not clicked.complete


@needs_shared
def test_the_window_proposes_on_request_the_arms_a_rig_made_with_no_operator_proposes():
    """Seed 5's variant 05 (both arms joined to the trunk from the forearm up), opened as
    the window opens a scan: both arms missing.  ``propose_unseen_arms`` (the window's
    Edit > Propose missing arms) puts in one undo step the landmarks ``scanrig rig``'s rig
    has (``landmarks_from_model(..., propose_unseen_arms=True)``), bit for bit, warned as
    proposed; then nothing is left to propose.  A proposed elbow moved and reset goes back
    to the proposal; undo takes the proposal back whole.  A scan whose arms detection finds
    has nothing to propose."""
    from scanrig.rigging.landmarks import ARM_LANDMARKS
    from scanrig.session import RigSession

    k = (0.850, 1.026, 1.003)
    ns, truth, model = _arms_touching(k)
    scan = SHARED_SCANS / "female_arms_touching.ply"
    s = RigSession(model, landmarks_from_model(model), scan_path=scan)
    assert not s.complete and s.unproposed_arms == ("left", "right")
    change = s.propose_unseen_arms()
    assert change is not None and s.undo_label == "propose the left and right arms"
    cli = landmarks_from_model(model, propose_unseen_arms=True)
    assert s.complete and set(s.landmark_info) == set(cli)
    for n, lm in cli.items():
        np.testing.assert_array_equal(s.landmark_info[n].position, lm.position, err_msg=n)
        assert s.landmark_info[n].source == lm.source == "auto"
    assert [w.landmarks[0] for w in s.warnings if w.code == "arm_proposed"] == \
        ["left_armpit", "right_armpit"]
    assert s.unproposed_arms == () and s.propose_unseen_arms() is None
    # an autosave says so (its landmarks are detection's), and a restore proposes again
    edits = s.edits()
    assert edits["landmarks"] == {} and edits["proposed_arms"] == ["left", "right"]
    restored = RigSession(model, landmarks_from_model(model), scan_path=scan)
    restored.apply_edits(edits)
    assert restored.complete and restored.undo_label == "set landmarks"
    for n, lm in cli.items():
        np.testing.assert_array_equal(restored.landmark_info[n].position, lm.position)
    assert "proposed_arms" not in RigSession(model, cli, scan_path=scan).edits()
    elbow = cli["left_elbow"].position
    s.move_landmark("left_elbow", elbow + np.array([0.0, 0.05, 0.0]), internal=True)
    s.reset_landmark("left_elbow")
    assert s.complete
    np.testing.assert_array_equal(s.landmark_info["left_elbow"].position, elbow)
    for _ in range(3):
        s.undo()
    assert not s.complete and s.unproposed_arms == ("left", "right")
    assert not {f"{sd}_{a}" for sd in ("left", "right") for a in ARM_LANDMARKS} & \
        set(s.landmark_info)
    sample = RigSession.open(SAMPLE)
    assert sample.unproposed_arms == () and sample.propose_unseen_arms() is None


@needs_shared
def test_a_landmark_file_with_the_armpits_and_fingertips_rigs_such_a_scan():
    """The same from the command line's side: rig_scan with a landmark file holding only
    the four hints (and nothing else) completes the rig."""
    from scanrig.rigging.pipeline import hinted_arms

    scan = SHARED_SCANS / "female_arms_touching.ply"
    ns = normalize_scan(*load_mesh(scan))
    k = np.array([0.868, 0.925, 1.170])
    model = build_scan_model(ns.vertices * k, ns.faces, units="m", up="y")
    clicks = {n: model.frame.to_internal(ns.frame.to_internal(p) * k)
              for n, p in _operator_clicks(scan).items()}
    hints = {n: clicks[n] for n in ("left_armpit", "right_armpit", "left_fingertip",
                                    "right_fingertip")}
    assert hinted_arms(model, hints) == ("left", "right")
    assert hinted_arms(model, {n: hints[n] for n in ("left_armpit", "left_fingertip")}) == \
        ("left",)
    lms = landmarks_from_model(model, hints)
    assert all(lms[n].source == "manual" for n in hints)
    assert {n for n, lm in lms.items() if lm.source == "auto"} >= \
        {f"{s}_{a}" for s in ("left", "right") for a in ("acromion", "elbow", "wrist")}
    rig = make_rig(model, solve_rig(model, lms)[0])
    assert np.isfinite(rig.joints).all()
    # a scan whose arms detection finds takes no hints: its landmarks are detection's
    sample = build_scan_model(*load_mesh(SAMPLE))
    assert hinted_arms(sample, hints) == ()


@needs_shared
def test_an_arm_whose_own_piece_ends_well_below_the_armpit_is_traced_over_every_piece():
    """eval_seam_bands.py's band at 0.65 H on tall_thin_male: right round the arms, above
    the elbows.  Kept to the forearm's mesh piece, each arm's trace (its sections oblique to
    the arm there) stops at the band, 30 cm under the armpit; that trace is not taken
    (PIECE_KEPT_REACH) and the trace over every piece stands, as before the pieces were
    looked at.  Measured: the arms' joints at most 41 mm off (825 mm when the
    kept trace stood)."""
    from scanrig.bench import joint_errors

    s, V, F = _seam_banded("tall_thin_male", 0.65)
    model = build_scan_model(V, F)
    assert not model.missing
    errors = joint_errors(make_rig(model, solve_rig(model, landmarks_from_model(model))[0]),
                          s.truth)
    assert max(errors[f"{side}_{j}"] for side in ("left", "right")
               for j in ("upperarm", "lowerarm", "hand")) < 60.0


@needs_shared
def test_a_seam_band_round_the_whole_body_at_the_elbows_is_warned():
    """scripts/eval_seam_bands.py's band: the faces within 0.005 H of the level 0.65 H above
    the floor deleted, right round the whole body (a ring scanner's seam between two sensors'
    fields), on adult_male: at the elbows.  The band cuts the arms' cross-sections, their
    centres bend there, and both elbow joints come out 68 mm off, below the band; before
    the QA's limb_cut no check said so.  Now each elbow is warned by name."""
    from scanrig.bench import joint_errors

    s, V, F = _seam_banded("adult_male", 0.65)
    model = build_scan_model(V, F)
    assert not model.missing
    state, _, _ = solve_rig(model, landmarks_from_model(model))
    rig = make_rig(model, state)
    cut = sorted(w.landmarks for w in rig.warnings if w.code == "limb_cut")
    assert cut == [("left_elbow",), ("right_elbow",)]
    errors = joint_errors(rig, s.truth)
    assert max(errors["left_lowerarm"], errors["right_lowerarm"]) < 100.0


@needs_shared
def test_a_seam_band_at_the_shoulders_does_not_refuse_the_scan():
    """A band 0.01 H high lost right round the whole body at 0.75 H cuts
    male_floor_outliers_yaw30 into four pieces: the head and shoulders (the largest, wider
    than tall), the trunk with the legs, and each arm.  The up axis was read on the largest
    piece alone (its depth axis), the pieces near it were measured by that piece's height
    along it (306 mm: 15 mm, nearer than the band), and the scan was refused as "305.8 units
    tall: not a person".  The pieces are now measured by the largest piece's longest extent,
    and read again once the whole body gives another up axis.  Measured: every evaluated
    joint within 28 mm (the neck's); the chest's joint, under the band, 95 mm off, and
    the QA says so (spine_bent)."""
    from scanrig.bench import EVAL_JOINTS, joint_errors

    s, V, F = _seam_banded("male_floor_outliers_yaw30", 0.75)
    model = build_scan_model(V, F)
    assert model.body.height == pytest.approx(s.H / 1000.0, rel=0.02)
    assert not model.missing
    state, _, _ = solve_rig(model, landmarks_from_model(model))
    rig = make_rig(model, state)
    errors = joint_errors(rig, s.truth)
    assert max(errors[j] for j in EVAL_JOINTS) < 40.0
    assert "spine_bent" in {w.code for w in rig.warnings}


@needs_shared
def test_a_wider_seam_band_at_the_shoulders_still_opens():
    """The same band 0.02 H high (34 mm): wider than 5 % of the head-and-shoulders piece
    (22 mm), so that measure alone left the trunk apart and the scan refused as "302 units
    tall".  A piece within SPECK_GAP (in the units the pieces' whole extent suggests) is the
    body's, as normalisation keeps it.  The scan opens with the whole body's stature; its
    rig is far off (the arms read through the band) and says so."""
    s, V, F = _seam_banded("male_floor_outliers_yaw30", 0.75, 0.02)
    model = build_scan_model(V, F)
    assert model.body.height == pytest.approx(s.H / 1000.0, rel=0.02)
    assert not model.missing
    state, _, _ = solve_rig(model, landmarks_from_model(model))
    assert len(make_rig(model, state).warnings) >= 3


@needs_shared
def test_an_arm_raised_past_the_side_caps_elevation_has_the_cap_over_the_cosine_ratio():
    """thin_female_metres_yup's upper arms are 36-40 degrees from hanging (make_landmarks.py's
    acromion -> elbow), past ``shoulder_cap_elevation`` (25.8, the plain scans' median): the
    outermost point at the joint's height is the upper arm's top, a tilted cylinder's side.
    With the side cap over the cosine ratio both shoulder joints are within 13 mm (measured
    8 and 11); with the cap as it was, neither (14 and 19).  adult_male's arms, at the cap's own
    elevation, move by under half a millimetre."""
    from dataclasses import replace

    from scanrig.rigging import skeleton

    before = replace(skeleton.CONSTANTS, shoulder_cap_elevation=90.0)
    for name, lo, hi in (("thin_female_metres_yup", 30.0, 45.0), ("adult_male", 24.0, 28.0)):
        scan = SHARED_SCANS / f"{name}.ply"
        model = build_scan_model(*load_mesh(scan))
        truth = truth_for(scan)
        lms = landmarks_from_model(model, {n: model.frame.to_internal(p)
                                           for n, p in _operator_clicks(scan).items()})
        L = {n: lm.position for n, lm in lms.items()}
        now = skeleton.place_joints(L, model.body)
        old = skeleton.place_joints(L, model.body, constants=before)
        for side in ("left", "right"):
            assert lo < skeleton.upper_arm_elevation(L, side) < hi
            i = JOINT_NAMES.index(f"{side}_upperarm")
            ref = model.frame.to_internal(np.asarray(truth["joints"][f"{side}_upperarm"], float))
            if name == "adult_male":
                assert np.linalg.norm(now[i] - old[i]) < 5e-4
            else:
                assert np.linalg.norm(now[i] - ref) < 0.013, side
                assert np.linalg.norm(old[i] - ref) > 0.013, side
