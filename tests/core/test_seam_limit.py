"""The seam limit's active edge set: bit-identical to measuring every edge every step."""
import numpy as np
import pytest
from seam_limit_reference import limit_jumps as reference_limit_jumps

from scanrig.rigging.pipeline import solve_rig
from scanrig.rigging.slicing import mesh_edges
from scanrig.rigging.weights import (
    EdgeIncidence,
    dense_weights,
    limit_blend,
    limit_jumps,
    planes_by_joint,
    vertex_graph,
)
from scanrig.session import RigSession


def _noisy_grid(nx, ny, seed):
    """A triangulated grid with bone patches, ramps, five-bone rows and dropped vertices."""
    rng = np.random.default_rng(seed)
    idx = np.arange(nx * ny).reshape(nx, ny)
    a, b, c, d = idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]
    faces = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3),
                            np.stack([a, c, d], -1).reshape(-1, 3)])
    edges = mesh_edges(faces)[0]
    i = np.repeat(np.arange(nx), ny)
    W = np.zeros((nx * ny, 19))
    W[np.arange(len(W)), rng.integers(0, 3, nx * ny) * (i > nx // 2) + (i % 7 == 0)] = 1.0
    blend = rng.random((len(W), 19)) * (rng.random((len(W), 19)) < 0.25)
    ramp = rng.random(len(W)) < 0.3
    W[ramp] = blend[ramp] + 1e-3
    W /= W.sum(1, keepdims=True)
    W[rng.random(len(W)) < 0.03] = 0.0          # dropped vertices
    return W, edges


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("steps,jump", [(32, 0.085), (8, 0.05), (64, 0.2)])
def test_limit_jumps_equals_the_reference_bit_for_bit(seed, steps, jump):
    W, edges = _noisy_grid(30, 17, seed)
    g = vertex_graph(edges, len(W))
    want = reference_limit_jumps(W, g, steps=steps, jump=jump, target=jump - 0.01)
    got = limit_jumps(W, g, steps=steps, jump=jump, target=jump - 0.01)
    assert not np.array_equal(want, np.array(W, np.float32)), "the limit moved something"
    assert np.array_equal(got, want)


def test_incidence_of_edges_equals_that_of_the_graph():
    _, edges = _noisy_grid(9, 7, 0)
    messy = np.concatenate([edges[:, ::-1], edges[:5], [[3, 3]]])   # flipped, repeated, loop
    a = EdgeIncidence.of_edges(messy, 63)
    b = EdgeIncidence.of_graph(vertex_graph(edges, 63))
    for name in ("first", "second", "indptr", "edge_ids"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    v = np.array([0, 10, 62])
    at = a.at(v)
    assert set(at) == {e for e in range(len(a.first)) if a.first[e] in v or a.second[e] in v}


@pytest.mark.parametrize("seed", range(3))
def test_an_edit_of_some_rows_equals_the_limit_from_scratch(seed):
    W, edges = _noisy_grid(30, 17, seed)
    inc = EdgeIncidence.of_edges(edges, len(W))
    before, _ = limit_blend(W, inc)
    rng = np.random.default_rng(100 + seed)
    rows = rng.choice(len(W), 60, replace=False)
    W2 = W.copy()
    W2[rows[:40]] = np.roll(W2[rows[:40]], 1, axis=1)     # the rest recomputed, unchanged
    W2[rows[40:45]] = 0.0                                   # newly dropped
    full, _ = limit_blend(W2, inc)
    edit, changed = limit_blend(W2[rows], inc, previous=before, rows=rows)
    for name in ("blend", "jumps", "moved", "limited"):
        assert np.array_equal(getattr(edit, name), getattr(full, name)), name
    differ = np.flatnonzero((full.limited != before.limited).any(1))
    assert np.array_equal(changed, differ) and differ.size


def test_the_sample_rig_limit_equals_the_reference(sample_rig):
    rig = sample_rig
    W = dense_weights(rig.vertices, rig.skin.region, rig.joints, rig.tails,
                      planes=planes_by_joint(rig.planes))
    g = vertex_graph(mesh_edges(rig.faces[rig.kept[rig.faces].all(1)])[0], len(rig.vertices))
    assert np.array_equal(limit_jumps(W, g), reference_limit_jumps(W, g))


def test_edits_give_the_full_solves_skin_bit_for_bit(sample_copy):
    s = RigSession.open(sample_copy)
    drag = s.new_drag_id()
    base = s.landmark_info["left_knee"].position
    for k in range(3):                          # weights left stale by a drag, then asked for
        s.move_landmark("left_knee", base + [0.0, 0.01 * k, 0.004], internal=True,
                        drag_id=drag)
    for name in ("left_knee", "right_acromion", "crotch", "neck"):
        p = s.landmark_info[name].position
        s.move_landmark(name, p + np.array([0.006, -0.02, 0.004]), internal=True)
        full, _, _ = solve_rig(s.model, s.landmark_info)
        skin = s.rig.skin
        assert np.array_equal(full.skin.bones, skin.bones), name
        assert np.array_equal(full.skin.weights, skin.weights), name


def test_group_sums_are_reduceats_bit_for_bit():
    from scanrig.rigging.weights import _group_sums
    rng = np.random.default_rng(0)
    for _ in range(20):
        counts = rng.integers(1, 14, 300)
        first = np.concatenate([[0], np.cumsum(counts)[:-1]])
        x = (rng.random((counts.sum(), 19)) *
             rng.choice([1, 1e-4, 1e4], (counts.sum(), 19))).astype(np.float32)
        assert np.array_equal(_group_sums(x, first, counts), np.add.reduceat(x, first, axis=0))
