"""The whole pipeline on the bundled sample and on the reference scans in ../shared."""
import numpy as np
import pytest
from helpers import SAMPLE, needs_shared, shared_scan_paths, truth_for

from scanrig.bench import EVAL_JOINTS, joint_errors, manual_accuracy
from scanrig.frame import Frame
from scanrig.jobs import open_scan
from scanrig.rigging.normalize import normalize_scan
from scanrig.rigging.pipeline import landmarks_from_model, make_rig, solve_rig
from scanrig.skeleton_def import JOINT_NAMES, JOINT_PARENT_INDEX, LANDMARK_NAMES


def check_rig_invariants(rig):
    kept = rig.kept
    assert np.all(rig.skin.region[kept] >= 0), "a kept body vertex has no region"
    np.testing.assert_allclose(rig.skin.weights[kept].sum(axis=1), 1.0, atol=1e-5)
    assert np.all(rig.skin.weights >= 0)
    assert np.all(rig.skin.weights[~kept] == 0)
    counts = np.bincount(rig.skin.region[kept], minlength=19)
    assert np.all(counts > 0), f"empty regions: {[JOINT_NAMES[i] for i in np.flatnonzero(counts == 0)]}"
    assert set(rig.landmarks) == set(LANDMARK_NAMES)
    for n, lm in rig.landmarks.items():
        assert 0.0 <= lm.confidence <= 1.0, n
    assert np.all(np.isfinite(rig.joints))
    assert JOINT_PARENT_INDEX[0] == -1 and all(p < i for i, p in enumerate(JOINT_PARENT_INDEX))


def test_sample_rigs_with_every_invariant(sample_rig):
    check_rig_invariants(sample_rig)
    # the landmarks lie on the surface: within a few mm of a scan vertex
    from scipy.spatial import cKDTree
    tree = cKDTree(sample_rig.vertices[sample_rig.kept])
    d, _ = tree.query(np.stack([l.position for l in sample_rig.landmarks.values()]))
    assert d.max() < 0.02


def test_sample_joints_near_its_reference(sample_rig):
    truth = truth_for(SAMPLE)
    errs = joint_errors(sample_rig, truth)
    ev = [errs[j] for j in EVAL_JOINTS]
    assert np.median(ev) <= 25.0 and max(ev) <= 50.0, errs


def test_left_is_the_subjects_left_and_feet_on_the_floor(sample_rig):
    j = {n: sample_rig.joints[i] for i, n in enumerate(JOINT_NAMES)}
    assert j["left_hand"][0] > 0 > j["right_hand"][0]
    assert j["left_foot"][1] < j["left_calf"][1] < j["left_thigh"][1] < j["neck"][1]
    assert abs(sample_rig.vertices[sample_rig.kept, 1].min()) < 1e-9
    # toes point forward (+Z)
    assert sample_rig.landmarks["left_toe"].position[2] > j["left_foot"][2]


@needs_shared
def test_manual_landmarks_pull_the_joints_to_the_reference():
    errs = []
    for scan in shared_scan_paths()[:4]:
        model = open_scan(scan)
        errs += list(manual_accuracy(model, truth_for(scan)).values())
    assert np.median(errs) <= 15.0, errs


def _procedural_person_frame(v, rot, scale, offset):
    return (v @ rot.T) * scale + offset


@pytest.mark.parametrize("up,units,yaw", [("z", "mm", 0.0), ("y", "m", 40.0), ("-z", "cm", 200.0),
                                          ("x", "mm", 90.0)])
def test_normalisation_recovers_units_up_and_facing(sample_rig, up, units, yaw):
    """The sample, re-exported in another frame, normalises back to the same internal frame."""
    V = sample_rig.vertices             # internal: metres, Y up, facing +Z
    a = np.radians(yaw)
    ry = np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])
    to_up = {"y": np.eye(3), "z": np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]]),
             "-z": np.array([[1, 0, 0], [0, 0, 1], [0, -1, 0]]),
             "x": np.array([[0, 1, 0], [-1, 0, 0], [0, 0, 1]])}[up]
    scale = {"mm": 1000.0, "cm": 100.0, "m": 1.0}[units]
    src = ((V @ ry.T) @ to_up.T) * scale + np.array([123.0, -45.0, 6.0])
    ns = normalize_scan(src, sample_rig.faces)
    assert ns.frame.units == units
    assert ns.frame.up == up
    back = ns.vertices[ns.kept]
    ref = V[sample_rig.kept]
    # same body up to a horizontal shift: compare centred coordinates
    np.testing.assert_allclose(back - back.mean(0), ref - ref.mean(0), atol=2e-3)


def test_frame_round_trip_is_exact():
    rng = np.random.default_rng(1)
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    if np.linalg.det(q) < 0:
        q[:, 0] *= -1
    f = Frame(rotation=q, scale=0.001, offset=rng.normal(size=3), units="mm", up="z")
    p = rng.normal(size=(50, 3)) * 1000
    np.testing.assert_allclose(f.to_source(f.to_internal(p)), p, atol=1e-9)
    g = Frame.from_dict(f.to_dict())
    np.testing.assert_allclose(g.to_internal(p), f.to_internal(p))


@needs_shared
def test_floor_plate_joined_to_the_feet_is_dropped():
    """The floor plate of the yaw-30 scan welded to a foot by one triangle: one piece with
    the body, still found as the thin wide layer under the ankles and dropped."""
    from scanrig.io.mesh import load_mesh
    from scanrig.rigging.normalize import mesh_components
    from scanrig.rigging.pipeline import build_scan_model
    scan = shared_scan_paths()[[p.stem for p in shared_scan_paths()].index("male_floor_outliers_yaw30")]
    v, f = load_mesh(scan)
    comp = mesh_components(len(v), f)
    plate, body = np.flatnonzero(comp == 1), np.flatnonzero(comp == 0)
    low = body[np.argmin(v[body, 2])]
    a, b = plate[np.argsort(np.linalg.norm(v[plate] - v[low], axis=1))[:2]]
    fused = np.vstack([f, [[low, a, b]]])
    assert np.bincount(mesh_components(len(v), fused))[0] == len(body) + len(plate)
    model = build_scan_model(v, fused)
    assert abs(model.scan.dropped["floor"] - len(plate)) <= 0.05 * len(plate)
    state, _, _ = solve_rig(model, landmarks_from_model(model))
    errs = joint_errors(make_rig(model, state), truth_for(scan))
    assert max(errs[j] for j in EVAL_JOINTS) <= 50.0


@pytest.mark.parametrize("degrees", [-10.0, 20.0, 35.0])
def test_arms_reposed_by_the_rig_itself_still_rig_accurately(sample_rig, degrees):
    """The sample with both upper arms turned about the forward axis by its own rig (LBS),
    from 15 to 60 degrees off vertical: the re-rigged joints stay near the re-posed
    reference joints."""
    from scanrig.geometry import vertex_normals
    from scanrig.motion.skinning import SkinBinding, global_transforms
    from scanrig.quaternion import from_axis_angle
    from scanrig.rigging.pipeline import build_scan_model
    rig = sample_rig
    truth = truth_for(SAMPLE)
    ref = {n: rig.frame.to_internal(np.asarray(p, float)) for n, p in truth["joints"].items()}
    k = rig.kept
    bind = SkinBinding.build(rig.vertices[k], vertex_normals(rig.vertices, rig.faces)[k],
                             rig.skin.bones[k], rig.skin.weights[k])
    q = np.zeros((1, 19, 4))
    q[..., 3] = 1.0
    for side, sign in (("left", 1.0), ("right", -1.0)):
        q[0, JOINT_NAMES.index(f"{side}_upperarm")] = from_axis_angle(
            np.array([0.0, 0.0, 1.0]), np.radians(degrees) * sign)
    mats = global_transforms(rig.joints, np.array(JOINT_PARENT_INDEX), q, rig.joints[:1])[0]
    posed = bind.lbs(mats)[0]
    for side in ("left", "right"):
        m = mats[JOINT_NAMES.index(f"{side}_upperarm")]
        for j in (f"{side}_lowerarm", f"{side}_hand"):
            ref[j] = (m @ np.r_[ref[j], 1.0])[:3]
    faces = np.searchsorted(np.flatnonzero(k), rig.faces[k[rig.faces].all(axis=1)])
    model = build_scan_model(posed, faces)          # already metres, Y up
    state, _, _ = solve_rig(model, landmarks_from_model(model))
    got = make_rig(model, state)
    errs = {j: 1000 * np.linalg.norm(got.frame.to_source(got.joints[JOINT_NAMES.index(j)]) - ref[j])
            for j in EVAL_JOINTS}
    assert max(errs.values()) <= 50.0, {j: round(e) for j, e in errs.items() if e > 50}
    assert np.median(list(errs.values())) <= 25.0


@pytest.mark.parametrize("pose", [{"left": 90.0}, {"left": 150.0}, {"left": 160.0, "right": 160.0}])
def test_a_body_with_raised_arms_opens(sample_rig, pose):
    """The sample with an arm held out, an arm overhead, or both hands above the head
    (re-posed by its own rig) is a body: it opens, where the top of the scan is a hand and
    one side has no arm below the shoulders.  What detection cannot place is missing, for
    the operator; the rest of the body checks still refuse what is not a body (the
    corpus tests)."""
    from scanrig.geometry import kept_faces, vertex_normals
    from scanrig.motion.skinning import SkinBinding, global_transforms
    from scanrig.quaternion import from_axis_angle
    from scanrig.rigging.pipeline import build_scan_model
    rig = sample_rig
    k = rig.kept
    bind = SkinBinding.build(rig.vertices[k], vertex_normals(rig.vertices, rig.faces)[k],
                             rig.skin.bones[k], rig.skin.weights[k])
    q = np.zeros((1, 19, 4))
    q[..., 3] = 1.0
    for side, degrees in pose.items():
        sign = 1.0 if side == "left" else -1.0
        q[0, JOINT_NAMES.index(f"{side}_upperarm")] = from_axis_angle(
            np.array([0.0, 0.0, 1.0]), np.radians(degrees) * sign)
    mats = global_transforms(rig.joints, np.array(JOINT_PARENT_INDEX), q, rig.joints[:1])[0]
    posed = bind.lbs(mats)[0]
    hand = posed[rig.skin.region[k] == JOINT_NAMES.index("left_hand")]
    head_top = rig.landmarks["head_top"].position[1]
    assert pose["left"] < 120 or hand[:, 1].max() > head_top + 0.1     # the hand is the top
    model = build_scan_model(posed, kept_faces(rig.faces, k))
    assert model.scan.kept.sum() > 0.95 * len(posed)
    assert set(model.missing) | set(model.auto_landmarks) == set(LANDMARK_NAMES)
    assert not set(model.missing) & set(model.auto_landmarks)
