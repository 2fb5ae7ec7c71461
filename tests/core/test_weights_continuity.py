"""Blending weights with no hard seams: continuity across every plane, subset = full."""
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from scanrig.errors import ScanRigError
from scanrig.rigging.mapping import all_planes, bone_coordinates
from scanrig.rigging.weights import (
    END_BAND,
    EVALUATED,
    HINGE_BAND,
    N_INFLUENCES,
    REGION_BONES,
    SEAM_JUMP,
    blend_weights,
    limit_jumps,
    planes_by_joint,
    regions_affected_by,
    vertex_graph,
    within_hops,
)
from scanrig.skeleton_def import BONE_TAIL, JOINT_NAMES, JOINT_PARENT

I = {n: i for i, n in enumerate(JOINT_NAMES)}


def _body():
    """A standing 1.7 m skeleton (arms 25 degrees from vertical) and its landmarks."""
    j = {"hips": [0, 0.95, 0], "lowertrunk": [0, 1.10, 0], "uppertrunk": [0, 1.28, 0],
         "neck": [0, 1.46, 0], "head": [0, 1.57, 0],
         "left_thigh": [0.09, 0.92, 0], "left_calf": [0.10, 0.50, 0], "left_foot": [0.10, 0.08, 0]}
    sh = np.array([0.02, 1.40, 0.0])
    ua = np.array([0.19, 1.38, 0.0])
    down = np.array([np.sin(np.radians(25)), -np.cos(np.radians(25)), 0.0])
    j.update({"left_shoulder": sh, "left_upperarm": ua, "left_lowerarm": ua + 0.26 * down,
              "left_hand": ua + 0.52 * down})
    for k in list(j):
        if k.startswith("left_"):
            p = np.array(j[k], float)
            j[k.replace("left_", "right_")] = p * [-1, 1, 1]
    joints = np.array([np.asarray(j[n], float) for n in JOINT_NAMES])
    lms = {"head_top": np.array([0, 1.72, 0.0])}
    for s, sign in (("left", 1), ("right", -1)):
        lms[f"{s}_fingertip"] = joints[I[f"{s}_hand"]] + 0.18 * down * [sign, 1, 1]
        lms[f"{s}_toe"] = joints[I[f"{s}_foot"]] + [0, -0.06, 0.16]
        lms[f"{s}_armpit"] = np.array([0.15 * sign, 1.30, 0.0])
        lms[f"{s}_acromion"] = np.array([0.20 * sign, 1.45, 0.0])
    tails = np.array([joints[I[BONE_TAIL[n]]] if BONE_TAIL[n] in I else lms[BONE_TAIL[n]]
                      for n in JOINT_NAMES])
    return joints, tails, all_planes(joints, tails, lms)


JOINTS, TAILS, PLANES = _body()


def _dense(bones, weights):
    d = np.zeros((len(bones), len(JOINT_NAMES)))
    for k in range(bones.shape[1]):
        np.add.at(d, (np.arange(len(bones)), bones[:, k].astype(int)), weights[:, k])
    return d


def _weights(points, region, planes=PLANES):
    region = np.full(len(points), region) if np.isscalar(region) else np.asarray(region)
    u, _, _ = bone_coordinates(points, region, JOINTS, TAILS)
    return _dense(*blend_weights(points, region, u, JOINTS, TAILS, planes=planes))


def _on_plane(name, radius, n=200, seed=0):
    """n points on the plane of joint ``name`` within ``radius`` of its origin."""
    pl = PLANES[name]
    rng = np.random.default_rng(seed)
    a = np.cross(pl.normal, [0.0, 0.0, 1.0])
    a = a / np.linalg.norm(a) if np.linalg.norm(a) > 1e-6 else np.array([1.0, 0, 0])
    b = np.cross(pl.normal, a)
    rr = radius * np.sqrt(rng.random(n))
    t = 2 * np.pi * rng.random(n)
    return pl.origin + (rr * np.cos(t))[:, None] * a + (rr * np.sin(t))[:, None] * b


TWO_LINK = ("left_lowerarm", "left_hand", "left_calf", "left_foot", "right_calf", "head")


@pytest.mark.parametrize("joint", TWO_LINK)
def test_two_link_joint_is_half_and_half_on_its_plane(joint):
    # on the joint's own plane near the bone, parent and child share the weight equally,
    # whichever of the two regions the vertex was put in
    parent = JOINT_PARENT[joint]
    pts = _on_plane(joint, 0.03)
    for region in (joint, parent):
        w = _weights(pts, I[region])
        np.testing.assert_allclose(w[:, I[joint]], w[:, I[parent]], atol=1e-9)
        np.testing.assert_allclose(w[:, I[joint]] + w[:, I[parent]], 1.0, atol=1e-9)


def test_straight_two_link_ramp_is_the_papers_in_u():
    # along a straight forearm the weight rises linearly from 0.5 at the elbow to 1 over
    # HINGE_BAND x the forearm's length, and falls to 0.5 at the wrist over END_BAND[0] x
    # its length: the paper's ramps in u
    el, wr = JOINTS[I["left_lowerarm"]], JOINTS[I["left_hand"]]
    u = np.array([0.0, 0.05, 0.1, 0.15, 0.2, 0.4, 0.6, 0.8, 0.88, 0.9, 0.95, 1.0])
    pts = el + u[:, None] * (wr - el)
    w = _weights(pts, I["left_lowerarm"])
    prox = np.clip(0.5 + 0.5 * u / HINGE_BAND, 0.5, 1.0)
    end = END_BAND[0]
    dist = np.clip(1.0 - 0.5 * (u - (1 - end)) / end, 0.5, 1.0)
    np.testing.assert_allclose(w[:, I["left_lowerarm"]], prox * dist, atol=1e-9)
    np.testing.assert_allclose(w[:, I["left_upperarm"]], 1.0 - prox, atol=1e-9)
    np.testing.assert_allclose(w[:, I["left_hand"]], prox * (1.0 - dist), atol=1e-9)


BOUNDARIES = [  # (region a, region b, joint whose plane separates them, radius on the plane)
    ("left_shoulder", "left_upperarm", "left_upperarm", 0.04),     # the shoulder plane
    ("uppertrunk", "left_shoulder", "left_shoulder", 0.04),        # the 3/5 plane
    ("hips", "left_thigh", "left_thigh", 0.05),                    # the hip bisector
    ("hips", "lowertrunk", "lowertrunk", 0.12),
    ("lowertrunk", "uppertrunk", "uppertrunk", 0.12),
    ("uppertrunk", "neck", "neck", 0.05),
    ("neck", "head", "head", 0.05),
    ("left_upperarm", "left_lowerarm", "left_lowerarm", 0.04),
    ("left_thigh", "left_calf", "left_calf", 0.05),
    ("left_thigh", "right_thigh", "left_midline", 0.05),           # between the legs
]


@pytest.mark.parametrize("a,b,joint,radius", BOUNDARIES)
def test_weights_agree_across_each_plane(a, b, joint, radius):
    # a vertex on the boundary gets the same weights whichever side's region it is in:
    # the weights are continuous across the plane
    pts = _on_plane(joint, radius)
    if joint == "left_midline":
        pts = pts[(pts[:, 1] < 0.75) & (pts[:, 1] > 0.3)]      # between the thighs
    wa, wb = _weights(pts, I[a]), _weights(pts, I[b])
    np.testing.assert_allclose(wa, wb, atol=1e-9)


def test_the_thighs_meet_half_and_half_on_the_midline():
    pts = np.array([[0.0, y, z] for y in (0.4, 0.6, 0.7) for z in (-0.03, 0.0, 0.03)])
    for region in ("left_thigh", "right_thigh"):
        w = _weights(pts, I[region])
        np.testing.assert_allclose(w[:, I["left_thigh"]], w[:, I["right_thigh"]], atol=1e-9)


def test_regions_meeting_off_a_plane_agree():
    # under the armpit the lower trunk meets the upper arm, at the trapezius the neck meets
    # the clavicle: no plane there, the weights still agree
    ua, el = JOINTS[I["left_upperarm"]], JOINTS[I["left_lowerarm"]]
    medial = np.array([-np.cos(np.radians(25)), -np.sin(np.radians(25)), 0.0])
    armpit = np.array([ua + 0.25 * (el - ua) + 0.05 * medial + [0, 0, z]
                       for z in (-0.03, 0.0, 0.03)])
    np.testing.assert_allclose(_weights(armpit, I["lowertrunk"]),
                               _weights(armpit, I["left_upperarm"]), atol=1e-9)
    np.testing.assert_allclose(_weights(armpit, I["uppertrunk"]),
                               _weights(armpit, I["left_upperarm"]), atol=1e-9)
    trapezius = np.array([[0.09, 1.47, z] for z in (-0.04, 0.0)])
    np.testing.assert_allclose(_weights(trapezius, I["neck"]),
                               _weights(trapezius, I["left_shoulder"]), atol=1e-9)


def test_a_hand_by_the_thigh_stays_on_the_arm():
    # the hand hangs beside the thigh, beyond the hip plane: it must not follow the leg
    pts = np.array([[0.33, 0.9, 0.0], [0.30, 0.85, 0.02]])
    w = _weights(pts, I["left_hand"])
    assert np.all(w[:, [I["left_hand"], I["left_lowerarm"]]].sum(1) == pytest.approx(1.0))


def test_the_crown_follows_the_head():
    """The neck's near-the-bone gate (NECK_RADIUS, for a T-posed arm) gives way to the head's
    switch: past the neck bone's end it had handed the crown back to the upper trunk (head
    0.65-0.74 at the top of this 15 cm head, the rest the upper trunk's)."""
    crown = np.array([[0.0, 1.70, 0.0], [0.0, 1.68, -0.06], [0.07, 1.66, 0.02]])
    w = _weights(crown, I["head"])
    np.testing.assert_allclose(w[:, I["head"]], 1.0, atol=1e-9)
    # the face in front of the bones, 1-3 cm above the head's plane: head and neck 0.81-0.85
    # before, 0.93-0.94 now (the gate holds until the head's switch takes over)
    face = np.array([[0.0, 1.60, 0.10], [0.04, 1.58, 0.09]])
    w = _weights(face, I["head"])
    assert np.all(w[:, [I["head"], I["neck"]]].sum(1) >= 0.92)


def test_midbone_is_whole():
    pts = np.array([(JOINTS[I[b]] + TAILS[I[b]]) / 2 for b in ("left_lowerarm", "left_calf")])
    w = _weights(pts, [I["left_lowerarm"], I["left_calf"]])
    assert w[0, I["left_lowerarm"]] == pytest.approx(1.0)
    assert w[1, I["left_calf"]] == pytest.approx(1.0)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.floats(-0.6, 0.6), st.floats(-0.1, 1.9), st.floats(-0.4, 0.4),
                          st.integers(-1, 18)), min_size=1, max_size=60),
       st.booleans())
def test_nonnegative_and_sum_to_one(rows, with_planes):
    v = np.array([r[:3] for r in rows], float)
    region = np.array([r[3] for r in rows])
    u, _, _ = bone_coordinates(v, region, JOINTS, TAILS)
    bones, w = blend_weights(v, region, u, JOINTS, TAILS, planes=PLANES if with_planes else None)
    assert bones.shape == (len(v), 4) and w.dtype == np.float32 and bones.dtype == np.int16
    assert np.all(w >= 0)
    kept = region >= 0
    np.testing.assert_allclose(w[kept].sum(1), 1.0, atol=1e-5)
    assert np.all(w[~kept] == 0)
    assert np.all(np.diff(w, axis=1) <= 0)                  # sorted by weight


def _cloud(n=4000, seed=1):
    rng = np.random.default_rng(seed)
    v = rng.uniform([-0.6, 0.0, -0.2], [0.6, 1.8, 0.2], (n, 3))
    region = rng.integers(0, len(JOINT_NAMES), n)
    return v, region


def test_subset_equals_full():
    v, region = _cloud()
    u, _, _ = bone_coordinates(v, region, JOINTS, TAILS)
    fb, fw = blend_weights(v, region, u, JOINTS, TAILS, planes=PLANES)
    sel = np.random.default_rng(2).choice(len(v), 700, replace=False)
    sb, sw = blend_weights(v[sel], region[sel], u[sel], JOINTS, TAILS, planes=PLANES)
    np.testing.assert_array_equal(sw, fw[sel])
    np.testing.assert_array_equal(sb, fb[sel])


@pytest.mark.parametrize("joint", JOINT_NAMES)
def test_an_edit_changes_only_the_regions_it_names(joint):
    # move one joint (and so the tail of its parent's bone): the weights change only in
    # the regions regions_affected_by names for the bones that moved
    v, region = _cloud(6000, seed=3)
    d = np.array([0.013, -0.011, 0.007])
    j2, t2 = JOINTS.copy(), TAILS.copy()
    j2[I[joint]] += d
    moved = {joint}
    for b in JOINT_NAMES:
        if np.allclose(TAILS[I[b]], JOINTS[I[joint]]):
            t2[I[b]] += d
            moved.add(b)
    before = _dense(*blend_weights(v, region, bone_coordinates(v, region, JOINTS, TAILS)[0],
                                   JOINTS, TAILS))
    after = _dense(*blend_weights(v, region, bone_coordinates(v, region, j2, t2)[0], j2, t2))
    changed = {JOINT_NAMES[r] for r in np.unique(region[np.abs(after - before).max(1) > 0])}
    assert changed <= regions_affected_by(moved)


def test_regions_affected_by():
    assert regions_affected_by({"left_hand"}) == {"left_lowerarm", "left_hand"}
    assert not {"right_lowerarm", "right_hand", "left_calf"} & regions_affected_by(
        {"left_lowerarm", "left_upperarm"})
    assert {"left_thigh", "right_thigh"} <= regions_affected_by({"left_midline"})
    assert all(r in REGION_BONES[r] for r in JOINT_NAMES)
    assert all(ev for ev in EVALUATED.values())
    with pytest.raises(ScanRigError, match="unknown bones"):
        regions_affected_by({"tail"})


def _edge_jumps(faces, region, dense):
    e = np.unique(np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]],
                                          faces[:, [2, 0]]]), 1), axis=0)
    e = e[(region[e[:, 0]] >= 0) & (region[e[:, 1]] >= 0)]
    return e, np.abs(dense[e[:, 0]] - dense[e[:, 1]]).sum(1) / 2


def test_sample_rig_has_no_hard_seams(sample_rig):
    # measured on the sample without the seam limit: 0 and 0.001 % of edges above 0.25,
    # 99.9th-percentile jumps of 0.131 (the rig's planes) and 0.140 (planes from the skeleton
    # alone); the paper's weights: 1.2 % and 0.92 on the scans this sample resembles
    rig = sample_rig
    region = rig.skin.region
    for planes in (None, planes_by_joint(rig.planes)):
        bones, w = blend_weights(rig.vertices, region, rig.skin.u.astype(np.float64),
                                 rig.joints, rig.tails, planes=planes)
        _, jump = _edge_jumps(rig.faces, region, _dense(bones, w))
        assert (jump > 0.25).mean() <= 0.0001
        assert np.percentile(jump, 99.9) <= 0.145


def test_the_rigs_weights_have_their_jumps_limited(sample_rig):
    # the rig's own skin has the seam limit (compute_skin passes the body's edges): issue
    # 10's 99.9th-percentile jump of 0.1 (0.13 without the limit, above)
    rig = sample_rig
    _, jump = _edge_jumps(rig.faces, rig.skin.region, _dense(rig.skin.bones, rig.skin.weights))
    assert (jump > 0.25).mean() <= 0.0001
    assert np.percentile(jump, 99.9) <= 0.1


def _grid(nx, ny):
    """A (nx * ny)-vertex triangulated grid: vertex (i, j) is i * ny + j."""
    idx = np.arange(nx * ny).reshape(nx, ny)
    a, b, c, d = idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]
    faces = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3),
                            np.stack([a, c, d], -1).reshape(-1, 3)])
    from scanrig.rigging.slicing import mesh_edges
    return faces, vertex_graph(mesh_edges(faces)[0], nx * ny)


def _step_weights(nx, ny, cut):
    """Bone 0 left of column ``cut``, bone 1 right of it, a 0.5 / 0.5 column between; five
    bones on the top edge's last few vertices before the cut (the four-influence cap)."""
    W = np.zeros((nx * ny, 19))
    i = np.repeat(np.arange(nx), ny)
    W[i < cut, 0] = 1.0
    W[i > cut, 1] = 1.0
    W[i == cut, :2] = 0.5
    top = (np.tile(np.arange(ny), nx) == ny - 1) & (i <= cut) & (i >= cut - 3)
    W[top] = 0.0
    W[top, :5] = [0.4, 0.15, 0.15, 0.15, 0.15]
    return W


def test_limit_jumps_spreads_a_step_and_keeps_weights_valid():
    faces, g = _grid(40, 12)
    W = _step_weights(40, 12, 20)
    region = np.zeros(len(W), dtype=int)
    _, before = _edge_jumps(faces, region, W)
    out = limit_jumps(W, g, steps=64)
    _, after = _edge_jumps(faces, region, out)
    assert before.max() >= 0.5 and after.max() <= SEAM_JUMP + 1e-6
    np.testing.assert_allclose(out.sum(1), 1.0, atol=1e-6)
    assert out.min() >= 0.0 and np.count_nonzero(out, axis=1).max() <= N_INFLUENCES
    # far from the step nothing moves: the first and last columns keep their one bone
    i = np.repeat(np.arange(40), 12)
    np.testing.assert_array_equal(out[(i < 5) | (i > 35)], W[(i < 5) | (i > 35)])


def test_limit_jumps_leaves_gentle_weights_and_dropped_vertices_alone():
    faces, g = _grid(30, 6)
    i = np.repeat(np.arange(30), 6)
    W = np.zeros((len(i), 19))
    W[:, 0] = i / 29.0                  # a ramp of 1/29 per column: no edge above SEAM_JUMP
    W[:, 1] = 1.0 - W[:, 0]
    W[i == 3] = 0.0                     # a dropped column (all-zero rows) stays dropped
    out = limit_jumps(W, g)
    np.testing.assert_allclose(out, W, atol=1e-7)
    assert not out[i == 3].any()


def test_limit_jumps_of_a_neighbourhood_equals_the_whole():
    # the rows within `steps` edges of a set come out bit-identical from the subgraph that
    # holds twice that (what compute_skin recomputes after an edit)
    faces, g = _grid(50, 10)
    W = _step_weights(50, 10, 24)
    full = limit_jumps(W, g, steps=8)
    sel = np.flatnonzero(np.repeat(np.arange(50), 10) == 21)
    near = within_hops(g, sel, 8)
    reach = within_hops(g, near, 8)
    sub = g[reach][:, reach]
    sub.sort_indices()
    part = limit_jumps(W[reach], sub, steps=8)
    np.testing.assert_array_equal(part[np.searchsorted(reach, near)], full[near])
    assert len(reach) < len(W)
