"""Skinning: transforms, LBS against hand-computed values, DQS on a twisted cylinder, volumes."""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from scanrig import quaternion as quat
from scanrig.motion.skinning import (
    CHUNK,
    SkinBinding,
    SkinningError,
    SkinningPlan,
    benchmark_skinning,
    closed_volume,
    global_transforms,
    limb_volume_change,
    skin_dqs,
    skin_lbs,
    tiled_skin,
)
from scanrig.skeleton_def import JOINT_PARENT_INDEX

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from rigs_for_tests import mannequin_rig  # noqa: E402


def _translation(t) -> np.ndarray:
    m = np.eye(4)
    m[:3, 3] = t
    return m


def _rotation_z90() -> np.ndarray:
    m = np.eye(4)
    m[:3, :3] = [[0, -1, 0], [1, 0, 0], [0, 0, 1]]
    return m


# ------------------------------------------------------------------ global transforms
def test_global_transforms_of_a_two_joint_chain() -> None:
    rest = np.array([[0.0, 0, 0], [1.0, 0, 0]])
    rot = np.array([[quat.from_axis_angle([0, 0, 1], np.pi / 2), quat.IDENTITY]])
    m = global_transforms(rest, [-1, 0], rot, np.array([[0.0, 0.0, 0.0]]))
    assert m.shape == (1, 2, 4, 4)
    # a vertex at x = 2 bound to the child turns with the root about the origin
    np.testing.assert_allclose(m[0, 1] @ [2, 0, 0, 1], [0, 2, 0, 1], atol=1e-12)
    # identity pose with the root moved: pure translation by (root - rest root)
    m2 = global_transforms(rest, [-1, 0], np.tile(quat.IDENTITY, (2, 1)), np.array([0, 5.0, 0]))
    np.testing.assert_allclose(m2[1], _translation([0, 5, 0]), atol=1e-12)


def test_global_transforms_refuse_bad_shapes() -> None:
    with pytest.raises(SkinningError, match="rotations"):
        global_transforms(np.zeros((2, 3)), [-1, 0], np.zeros((1, 3, 4)), np.zeros((1, 3)))


# ------------------------------------------------------------------------------ LBS
def test_lbs_one_vertex_two_bones_by_hand() -> None:
    mats = np.stack([_translation([0, 1, 0]), _rotation_z90()])
    v, n = skin_lbs(np.array([[1.0, 0, 0]]), np.array([[1.0, 0, 0]]),
                    np.array([[0, 1]]), np.array([[0.25, 0.75]]), mats)
    # 0.25 * (1, 1, 0) + 0.75 * (0, 1, 0)
    np.testing.assert_allclose(v, [[0.25, 1.0, 0.0]], atol=1e-6)
    expected = np.array([0.25, 0.75, 0.0]) / np.linalg.norm([0.25, 0.75, 0.0])
    np.testing.assert_allclose(n, [expected], atol=1e-6)
    assert v.dtype == np.float32 and n.dtype == np.float32


def test_lbs_and_dqs_agree_on_rigid_vertices_and_keep_order() -> None:
    rng = np.random.default_rng(3)
    n = 500
    verts = rng.normal(size=(n, 3))
    normals = verts / np.linalg.norm(verts, axis=1, keepdims=True)
    bones = rng.integers(0, 5, size=(n, 1))
    mats = np.stack([np.eye(4)] * 5)
    for j in range(5):
        mats[j, :3, :3] = quat.to_matrix(quat.normalize(rng.normal(size=4)))
        mats[j, :3, 3] = rng.normal(size=3)
    expected = np.einsum("nab,nb->na", mats[bones[:, 0], :3, :3], verts) + mats[bones[:, 0], :3, 3]
    for skin in (skin_lbs, skin_dqs):
        v, nn = skin(verts, normals, bones, np.ones((n, 1)), mats)
        np.testing.assert_allclose(v, expected, atol=1e-5)
        np.testing.assert_allclose(np.linalg.norm(nn, axis=1), 1.0, atol=1e-5)


def test_binding_ignores_influence_order_and_zero_weights() -> None:
    mats = np.stack([_translation([0, 1, 0]), _rotation_z90(), _translation([5, 0, 0])])
    v = np.array([[1.0, 0, 0], [1.0, 0, 0]])
    a = SkinBinding.build(v, v, np.array([[0, 1, 2], [1, 2, 0]]),
                          np.array([[0.25, 0.75, 0.0], [0.75, 0.0, 0.25]]), n_joints=3)
    pos, _ = a.lbs(mats)
    np.testing.assert_allclose(pos, [[0.25, 1, 0], [0.25, 1, 0]], atol=1e-6)


def test_skinning_refuses_bad_bones() -> None:
    with pytest.raises(SkinningError, match="bone indices"):
        skin_lbs(np.zeros((1, 3)), np.zeros((1, 3)), np.array([[7]]), np.ones((1, 1)),
                 np.stack([np.eye(4)] * 2))
    with pytest.raises(SkinningError, match="non-negative"):
        skin_lbs(np.zeros((1, 3)), np.zeros((1, 3)), np.array([[0]]), -np.ones((1, 1)),
                 np.stack([np.eye(4)] * 2))


# ---------------------------------------------------------------- twisted cylinder
def _cylinder(length=2.0, radius=0.2, rings=81, segments=48):
    """A closed cylinder along X from -length/2 to +length/2, outward faces."""
    x = np.linspace(-length / 2, length / 2, rings)
    a = np.linspace(0, 2 * np.pi, segments, endpoint=False)
    ring = np.stack([np.zeros_like(a), radius * np.cos(a), radius * np.sin(a)], axis=1)
    verts = np.concatenate([ring + [xi, 0, 0] for xi in x] +
                           [[[x[0], 0, 0]], [[x[-1], 0, 0]]])
    faces = []
    for r in range(rings - 1):
        for s in range(segments):
            a0, a1 = r * segments + s, r * segments + (s + 1) % segments
            b0, b1 = a0 + segments, a1 + segments
            faces += [[a0, a1, b1], [a0, b1, b0]]
    c0, c1 = rings * segments, rings * segments + 1
    last = (rings - 1) * segments
    for s in range(segments):
        faces.append([c0, (s + 1) % segments, s])
        faces.append([c1, last + s, last + (s + 1) % segments])
    faces = np.array(faces)
    normals = verts * [0, 1, 1]
    normals[np.linalg.norm(normals, axis=1) < 1e-9] = [1, 0, 0]
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    return verts, faces, normals


def _twist(angle_deg: float):
    verts, faces, normals = _cylinder()
    t = np.clip((verts[:, 0] + 0.4) / 0.8, 0, 1)
    w1 = t * t * (3 - 2 * t)                       # smooth blend over the middle 0.8
    bones = np.tile([0, 1], (len(verts), 1))
    weights = np.stack([1 - w1, w1], axis=1)
    rest = np.array([[-1.0, 0, 0], [0.0, 0, 0]])
    rot = np.array([[quat.IDENTITY, quat.from_axis_angle([1, 0, 0], np.radians(angle_deg))]])
    mats = global_transforms(rest, [-1, 0], rot, np.array([[-1.0, 0, 0]]))[0]
    return verts, faces, normals, bones, weights, mats


def test_closed_cylinder_volume_is_its_formula() -> None:
    verts, faces, _ = _cylinder(segments=256)
    assert closed_volume(verts, faces) == pytest.approx(np.pi * 0.2 ** 2 * 2.0, rel=1e-3)


@pytest.mark.parametrize("angle", [90.0, 135.0, 180.0])
def test_dqs_keeps_a_twisted_cylinders_volume_where_lbs_loses_it(angle: float) -> None:
    verts, faces, normals, bones, weights, mats = _twist(angle)
    rest_volume = closed_volume(verts, faces)
    lbs, _ = skin_lbs(verts, normals, bones, weights, mats)
    dqs, _ = skin_dqs(verts, normals, bones, weights, mats)
    lbs_change = closed_volume(lbs, faces) / rest_volume - 1
    dqs_change = closed_volume(dqs, faces) / rest_volume - 1
    assert abs(dqs_change) < 0.05
    assert lbs_change < -0.05 and abs(lbs_change) > 2 * abs(dqs_change)


def test_dqs_twist_keeps_the_radius_in_the_middle() -> None:
    verts, faces, normals, bones, weights, mats = _twist(180.0)
    mid = np.abs(verts[:, 0]) < 1e-9
    lbs, _ = skin_lbs(verts, normals, bones, weights, mats)
    dqs, _ = skin_dqs(verts, normals, bones, weights, mats)
    radius = lambda v: np.linalg.norm(v[mid][:, 1:], axis=1)   # noqa: E731
    np.testing.assert_allclose(radius(dqs), 0.2, atol=1e-5)    # a pure rotation about x
    assert radius(lbs).max() < 0.02                            # LBS: the candy wrapper


# -------------------------------------------------------------------- limb volumes
def test_limb_volume_change_zero_at_rest_and_follows_a_collapse() -> None:
    verts, faces, normals, bones, weights, mats = _twist(180.0)
    region = np.where(verts[:, 0] < 0, 0, 1)
    lbs, _ = skin_lbs(verts, normals, bones, weights, mats)
    changes = limb_volume_change(verts, [verts, lbs], faces, region, names=("a", "b"))
    assert set(changes) == {"a", "b"}
    np.testing.assert_allclose([changes["a"][0], changes["b"][0]], 0.0, atol=1e-12)
    assert changes["a"][1] < -0.03 and changes["b"][1] < -0.03
    # each half closed up at the cut has about half the cylinder's volume
    half = limb_volume_change(verts, [verts * [1, 2, 2]], faces, region, names=("a", "b"))
    np.testing.assert_allclose([half["a"][0], half["b"][0]], 3.0, rtol=1e-9)


def test_limb_volume_change_is_translation_invariant() -> None:
    verts, faces, _ = _cylinder(rings=11, segments=12)
    region = np.where(verts[:, 0] < 0.3, 0, 1)
    ch = limb_volume_change(verts, [verts + [3, -2, 7]], faces, region, names=("a", "b"))
    np.testing.assert_allclose([ch["a"][0], ch["b"][0]], 0.0, atol=1e-9)


def test_benchmark_times_the_playback_plan_on_the_rigs_own_skin() -> None:
    rig = mannequin_rig()
    r = benchmark_skinning(rig, n_vertices=3000, n_frames=3)
    kept = rig.kept
    nonzero = np.count_nonzero(rig.skin.weights[kept] > 0, axis=1)
    reps = -(-3000 // int(kept.sum()))
    expected = np.concatenate([nonzero] * reps)[:3000]
    assert r["n_vertices"] == 3000
    assert r["mean_influences"] == pytest.approx(expected.mean())
    sets = {tuple(sorted(b[w > 0])) for b, w in zip(rig.skin.bones[kept], rig.skin.weights[kept])}
    assert r["n_bone_sets"] == len(sets)       # the real skin's bone sets
    assert len(sets) <= r["n_chunks"] <= len(sets) + 3000 // CHUNK
    assert "SkinningPlan.apply" in r["function"]
    for key in ("lbs_ms", "lbs_cpu_ms", "lbs_input_order_ms", "lbs_first_frame_ms", "dqs_ms",
                "bind_ms", "lbs_oneshot_ms"):
        assert np.isfinite(r[key]) and r[key] > 0


def test_tiled_skin_repeats_the_kept_vertices_shifted() -> None:
    rig = mannequin_rig()
    kept = rig.kept
    n = int(kept.sum())
    v, nrm, b, w = tiled_skin(rig, 2 * n + 5)
    assert len(v) == len(nrm) == len(b) == len(w) == 2 * n + 5
    np.testing.assert_allclose(v[:n], rig.vertices[kept])
    np.testing.assert_allclose(v[n:2 * n], rig.vertices[kept] + [1e-3, 0, 0])
    np.testing.assert_array_equal(b[2 * n:], rig.skin.bones[kept][:5])
    np.testing.assert_allclose(np.linalg.norm(nrm, axis=1), 1.0, atol=1e-9)


# ------------------------------------------------------------------- skinning plan
def _previous_lbs(vertices, normals, bones, weights, matrices):
    """The LBS this project shipped before SkinningPlan (kept here as the reference): every
    vertex blends all its k slots, ``(n, 4k) @ (4k, 3)`` per bone-slot group, float32."""
    v = np.asarray(vertices, np.float32)
    nrm = np.asarray(normals, np.float32)
    b = np.asarray(bones).astype(np.int64)
    w = np.asarray(weights, np.float32).copy()
    total = w.sum(axis=1)
    b[total == 0, 0] = 0
    w[total == 0, 0] = 1.0
    w /= w.sum(axis=1, keepdims=True)
    k = b.shape[1]
    n = len(v)
    full = np.ascontiguousarray(matrices[:, :3, :].transpose(0, 2, 1), dtype=np.float32)
    vh = np.concatenate([v, np.ones((n, 1), np.float32)], axis=1)
    pos_terms = (w[:, :, None] * vh[:, None, :]).reshape(n, 4 * k)
    normal_terms = (w[:, :, None] * nrm[:, None, :]).reshape(n, 3 * k)
    pos = np.einsum("nc,ncd->nd", pos_terms, full[b].reshape(n, 4 * k, 3))
    out_n = np.einsum("nc,ncd->nd", normal_terms, full[b][:, :, :3].reshape(n, 3 * k, 3))
    out_n /= np.sqrt(np.maximum(np.einsum("ij,ij->i", out_n, out_n), 1e-30))[:, None]
    return pos, out_n


def _random_skin(n: int, k: int, seed: int, n_joints: int = 19):
    """Vertices with 1..k non-zero influences (some repeated bones, some all-zero rows) and
    random rigid frame matrices."""
    rng = np.random.default_rng(seed)
    v = rng.normal(size=(n, 3))
    nrm = rng.normal(size=(n, 3))
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    bones = rng.integers(0, n_joints, size=(n, k))
    bones[: n // 10, 1:] = bones[: n // 10, :1]                  # the same bone twice
    weights = rng.random((n, k)) * (rng.random((n, k)) < 0.6)
    weights[:, 0] += 0.01
    weights[n // 10: n // 10 + 7] = 0.0                           # bound rigidly to bone 0
    rest = rng.normal(size=(n_joints, 3))
    parents = [-1] + [int(rng.integers(0, j)) for j in range(1, n_joints)]
    rot = quat.normalize(rng.normal(size=(n_joints, 4)))
    return v, nrm, bones, weights, global_transforms(rest, parents, rot, rng.normal(size=3))


def _random_frame(rig, seed: int, root_shift=(0.0, 0.0, 0.0)) -> np.ndarray:
    """(19, 4, 4) skinning matrices of ``rig`` with every joint turned at random (rotation
    vectors of sd 0.4 as quaternion parts) and the root moved by ``root_shift``."""
    rot = quat.normalize(np.concatenate([0.4 * np.random.default_rng(seed).normal(size=(19, 3)),
                                         np.ones((19, 1))], axis=1))
    return global_transforms(rig.joints, JOINT_PARENT_INDEX, rot,
                             rig.joints[0] + np.asarray(root_shift, float))


def _matches_previous_lbs(plan, v, nrm, bones, weights, mats):
    """The plan's input-order frame against the reference LBS of the same skin."""
    want_v, want_n = _previous_lbs(v, nrm, bones, weights, mats)
    got_v, got_n = plan.apply(mats)
    np.testing.assert_allclose(got_v, want_v, atol=2e-5)
    np.testing.assert_allclose(got_n, want_n, atol=2e-5)
    return got_v, got_n


@pytest.mark.parametrize("n, k, seed", [(5000, 4, 0), (20000, 2, 1), (300, 3, 2)])
def test_plan_gives_the_previous_lbs_output(n: int, k: int, seed: int) -> None:
    v, nrm, bones, weights, mats = _random_skin(n, k, seed)
    plan = SkinningPlan.from_skin(bones, weights, v, nrm)
    got_v, got_n = _matches_previous_lbs(plan, v, nrm, bones, weights, mats)
    assert got_v.dtype == np.float32 and got_n.dtype == np.float32


def test_plan_on_a_real_rigs_skin_matches_the_previous_lbs_and_reuses_buffers() -> None:
    rig = mannequin_rig()
    v, nrm, bones, weights = tiled_skin(rig, 20000)
    plan = SkinningPlan.from_skin(bones, weights, v, nrm)
    k = [len(gb) for gb in plan.group_bones]
    assert plan.n_groups > 5 and k[0] == 1 and k == sorted(k)    # single bones first
    out = plan.allocate()
    rng = np.random.default_rng(5)
    for _ in range(3):
        rot = quat.normalize(np.concatenate([0.4 * rng.normal(size=(19, 3)), np.ones((19, 1))],
                                            axis=1))
        mats = global_transforms(rig.joints, JOINT_PARENT_INDEX, rot, rig.joints[0] + [0, 0, 1])
        got = plan.apply(mats, out=out)
        assert got[0] is out[0] and got[1] is out[1]
        want_v, want_n = _previous_lbs(v, nrm, bones, weights, mats)
        np.testing.assert_allclose(out[0], want_v, atol=2e-5)
        np.testing.assert_allclose(out[1], want_n, atol=2e-5)


def test_plan_renormalises_single_bone_normals_when_a_matrix_scales() -> None:
    v, nrm, bones, weights, mats = _random_skin(2000, 2, 3)
    mats = mats.copy()
    mats[:, :3, :3] *= 1.5                         # no longer rigid
    got_v, got_n = SkinningPlan.from_skin(bones, weights, v, nrm).apply(mats)
    want_v, want_n = _previous_lbs(v, nrm, bones, weights, mats)
    np.testing.assert_allclose(got_v, want_v, atol=5e-5)
    np.testing.assert_allclose(np.linalg.norm(got_n, axis=1), 1.0, atol=1e-5)
    np.testing.assert_allclose(got_n, want_n, atol=2e-5)


@pytest.mark.parametrize("n", [10, 3 * CHUNK + 5])  # one chunk, several
def test_a_normal_blended_to_zero_is_zero_not_nan(n: int) -> None:
    """Two bones half a turn apart about x, equal weights: the normal (0, 0, 1) blends to
    exactly nothing; LBS returns it as zeros, and the normals weighted 0.8 / 0.2 unit."""
    v = np.random.default_rng(4).normal(size=(n, 3))
    nrm = np.tile([0.0, 0.0, 1.0], (n, 1))
    bones = np.tile([0, 1], (n, 1))
    weights = np.tile([0.5, 0.5], (n, 1))
    weights[n // 2:] = [0.8, 0.2]
    mats = np.tile(np.eye(4), (2, 1, 1))
    mats[1, :3, :3] = np.diag([1.0, -1.0, -1.0])
    got_v, got_n = skin_lbs(v, nrm, bones, weights, mats)
    assert np.all(np.isfinite(got_n))
    np.testing.assert_array_equal(got_n[:n // 2], 0.0)
    np.testing.assert_allclose(got_n[n // 2:], np.tile([0.0, 0.0, 1.0], (n - n // 2, 1)),
                               atol=1e-6)
    np.testing.assert_allclose(got_v[:n // 2, 0], v[:n // 2, 0], atol=1e-5)


def test_plan_groups_by_non_zero_influences_whatever_their_order() -> None:
    v = np.zeros((128, 3))
    bones = np.tile([[3, 1, 7]], (len(v), 1))
    bones[1::2] = [1, 3, 0]                        # same set {1, 3}, other order, bone 0 unused
    weights = np.tile([[0.5, 0.5, 0.0]], (len(v), 1))
    plan = SkinningPlan.from_skin(bones, weights, v, v + [0, 1, 0])
    assert plan.n_groups == 1 and plan.n_bone_sets == 1
    assert plan.group_bones[0].tolist() == [1, 3]
    assert plan.chunks.tolist() == [[0, 128, 2, 1, 3]]
    np.testing.assert_array_equal(plan.weights, 0.5)


def test_plan_refuses_bad_input_and_outputs() -> None:
    v, nrm, bones, weights, mats = _random_skin(100, 2, 4)
    plan = SkinningPlan.from_skin(bones, weights, v, nrm)
    with pytest.raises(SkinningError, match=r"expected one frame of matrices \(19, 4, 4\)"):
        plan.apply(mats[:5])
    with pytest.raises(SkinningError, match="C-contiguous"):
        plan.apply(mats, out=(np.empty((100, 3)), np.empty((100, 3))))
    with pytest.raises(SkinningError, match="C-contiguous"):
        plan.apply(mats, out=(np.empty((3, 100), np.float32).T, np.empty((100, 3), np.float32)))
    with pytest.raises(SkinningError, match="vertices"):
        SkinningPlan.from_skin(bones, weights, v[:5], nrm)
    with pytest.raises(SkinningError, match="one shape"):
        SkinningPlan.from_skin(bones, weights[:, :1], v, nrm)


def test_limb_volume_change_is_nan_for_a_region_without_volume() -> None:
    """An open flat patch has no volume to change: NaN, not a huge ratio."""
    verts, faces, _ = _cylinder(rings=11, segments=12)
    region = np.zeros(len(verts), dtype=int)
    region[np.isclose(verts[:, 0], verts[:, 0].min())] = 1   # the flat end disc
    ch = limb_volume_change(verts, [verts * 1.1], faces, region, names=("body", "patch"))
    assert np.isnan(ch["patch"][0])
    assert ch["body"][0] == pytest.approx(1.1 ** 3 - 1, rel=0.05)


def test_a_large_bone_set_is_posed_in_chunks_of_at_most_chunk_vertices() -> None:
    v, nrm, bones, weights, mats = _random_skin(60000, 1, 6, n_joints=2)
    plan = SkinningPlan.from_skin(bones, weights, v, nrm, n_joints=2)
    assert plan.n_bone_sets == 2 and plan.n_groups == 2
    lengths = plan.chunks[:, 1] - plan.chunks[:, 0]
    assert lengths.max() <= CHUNK and lengths.sum() == len(v)
    assert plan.chunks[1:, 0].tolist() == plan.chunks[:-1, 1].tolist()   # contiguous
    _matches_previous_lbs(plan, v, nrm, bones, weights, mats)


def test_plan_of_an_empty_skin_poses_nothing() -> None:
    plan = SkinningPlan.from_skin(np.zeros((0, 2), int), np.zeros((0, 2)), np.zeros((0, 3)),
                                  np.zeros((0, 3)))
    v, n = plan.apply(np.tile(np.eye(4), (19, 1, 1)))
    assert v.shape == (0, 3) and n.shape == (0, 3) and plan.n_groups == 0


def test_plan_equals_a_float64_dense_lbs_on_a_real_rig() -> None:
    """Against LBS written from its definition: each vertex's dense weight row (19,) blends
    the 4x4 matrices in float64, then moves the point and the normal."""
    rig = mannequin_rig()
    v, nrm, bones, weights = tiled_skin(rig, 30000)
    dense = np.zeros((len(v), 19))
    np.add.at(dense, (np.repeat(np.arange(len(v)), bones.shape[1]), bones.reshape(-1)),
              weights.reshape(-1))
    dense /= dense.sum(axis=1, keepdims=True)
    plan = SkinningPlan.from_skin(bones, weights, v, nrm)
    rng = np.random.default_rng(11)
    for _ in range(2):
        rot = quat.normalize(np.concatenate([0.5 * rng.normal(size=(19, 3)), np.ones((19, 1))],
                                            axis=1))
        mats = global_transforms(rig.joints, JOINT_PARENT_INDEX, rot, rig.joints[0] + [0.2, 0, 0])
        blend = np.einsum("nj,jab->nab", dense, mats)
        want_v = np.einsum("nab,nb->na", blend[:, :3, :3], v) + blend[:, :3, 3]
        want_n = np.einsum("nab,nb->na", blend[:, :3, :3], nrm)
        want_n /= np.linalg.norm(want_n, axis=1, keepdims=True)
        got_v, got_n = plan.apply(mats)
        np.testing.assert_allclose(got_v, want_v, atol=1e-5)
        np.testing.assert_allclose(got_n, want_n, atol=1e-5)


@pytest.mark.parametrize("n_vertices", [20003, 3001])
def test_plan_order_frames_are_the_input_order_frames_permuted(n_vertices: int) -> None:
    """What playback shows: rows in the plan's order (row r is input vertex order[r]),
    equal to LBS from its definition after the permutation."""
    rig = mannequin_rig()
    v, nrm, bones, weights = tiled_skin(rig, n_vertices)
    plan = SkinningPlan.from_skin(bones, weights, v, nrm)
    np.testing.assert_array_equal(plan.order[plan.inverse], np.arange(n_vertices))
    assert not plan.inverse.flags.writeable
    mats = _random_frame(rig, 7, root_shift=(0.1, 0.0, 0.0))
    want_v, want_n = _previous_lbs(v, nrm, bones, weights, mats)
    input_order = [a.copy() for a in plan.apply(mats)]
    out = plan.allocate()
    got = plan.apply(mats, out=out, plan_order=True)
    assert got[0] is out[0] and got[1] is out[1]
    np.testing.assert_allclose(out[0][plan.inverse], want_v, atol=1e-5)
    np.testing.assert_allclose(out[1][plan.inverse], want_n, atol=1e-5)
    np.testing.assert_array_equal(out[0], input_order[0][plan.order])
    np.testing.assert_array_equal(out[1], input_order[1][plan.order])


def test_vertices_of_more_than_four_influences_blend_them_all() -> None:
    v, nrm, bones, weights, mats = _random_skin(3000, 7, 8)
    plan = SkinningPlan.from_skin(bones, weights, v, nrm)
    assert max(len(gb) for gb in plan.group_bones) > 4
    _matches_previous_lbs(plan, v, nrm, bones, weights, mats)
