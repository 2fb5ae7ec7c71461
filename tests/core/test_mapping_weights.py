"""Region growing and blending weights on procedural meshes with exact answers."""
import numpy as np
from helpers import cylinder
from hypothesis import given, settings
from hypothesis import strategies as st

from scanrig.rig import Plane
from scanrig.rigging.mapping import (
    GROW_ORDER,
    LEGS_JOINED_DEPTH,
    bone_coordinates,
    grow,
    grow_regions,
    limbs_joined,
    vertex_adjacency,
)
from scanrig.rigging.weights import blend_weights
from scanrig.skeleton_def import JOINT_NAMES

I = {n: i for i, n in enumerate(JOINT_NAMES)}


def test_region_growing_stops_at_a_plane_and_takes_the_rest():
    v, f = cylinder(0.05, 0.0, 1.0, n_along=41, capped=False)
    adj = vertex_adjacency(len(v), f)
    planes = {j: Plane(j, "bisector", [0, 10, 0], [0, 1, 0]) for j in JOINT_NAMES}  # far away
    planes["left_hand"] = Plane("left_hand", "bisector", [0, 0.5, 0], [0, -1, 0])
    seeds = np.zeros(len(JOINT_NAMES), dtype=np.int64)
    seeds[I["left_hand"]] = 0                                   # a vertex at y = 0
    lab = grow_regions(v, adj, planes, seeds, regions=("left_hand", "hips"))
    hand = lab == I["left_hand"]
    assert np.all(v[hand, 1] <= 0.5) and np.all(v[~hand, 1] > 0.5)
    assert np.all(lab[~hand] == I["hips"])          # the last region takes what is left


def test_unreachable_fragment_gets_the_nearest_region():
    v, f = cylinder(0.05, 0.0, 1.0, capped=False)
    frag = np.array([[0.0, 0.9, 0.06], [0.01, 0.9, 0.06], [0.0, 0.91, 0.06]])
    v2 = np.concatenate([v, frag])
    f2 = np.concatenate([f, [[len(v), len(v) + 1, len(v) + 2]]])
    planes = {j: Plane(j, "bisector", [0, 0.5, 0], [0, -1, 0]) for j in JOINT_NAMES}
    seeds = np.zeros(len(JOINT_NAMES), dtype=np.int64)
    lab = grow_regions(v2, vertex_adjacency(len(v2), f2), planes, seeds,
                       regions=("left_hand", "hips"), main=np.arange(len(v2)) < len(v))
    assert np.all(lab >= 0)
    assert np.all(lab[-3:] == I["hips"])            # nearest labelled vertices are above 0.5


def test_a_loose_piece_larger_than_the_nearest_looked_at_takes_the_nearest_label():
    # a loose patch of 121 vertices beside a labelled cylinder: most of its vertices have
    # only patch vertices among their 16 (and 64) nearest.  Each takes the label of the
    # nearest labelled vertex among its 16 nearest, else of the nearest vertex labelled by
    # then: a search over every vertex gives the same, with or without the nearest vertices
    # kept from the last call
    from scipy.spatial import cKDTree

    from scanrig.rigging.mapping import LOOSE_NEAREST, NearestVertices, _fill_loose
    rng = np.random.default_rng(5)
    v, _ = cylinder(0.05, 0.0, 1.0, n_along=41, capped=False)
    gx, gy = np.meshgrid(np.linspace(0.0, 0.1, 11), np.linspace(0.3, 0.7, 11))
    patch = np.column_stack([0.09 + gx.ravel(), gy.ravel(), np.zeros(gx.size)])
    V = np.concatenate([v, patch + rng.normal(0.0, 1e-4, patch.shape)])   # no ties
    kept = NearestVertices(cKDTree(V))       # searched on the first call, then kept
    d = np.linalg.norm(V[:, None] - V[None], axis=2)
    for cut in (0.45, 0.5, 0.55, 0.5):
        lab = np.where(V[:, 1] < cut, I["left_hand"], I["hips"]).astype(np.int16)
        lab[len(v):] = -1
        if cut == 0.55:
            lab[len(v) + 60] = I["neck"]               # one labelled in the patch
        want = lab.copy()
        order = np.argsort(d, axis=1)
        rest = np.flatnonzero(lab < 0)
        for i in rest:                                 # the 16 nearest
            near = order[i, :LOOSE_NEAREST]
            hit = near[lab[near] >= 0]
            if hit.size:
                want[i] = lab[hit[0]]
        then = want.copy()
        for i in rest[want[rest] < 0]:                 # the nearest labelled by then
            near = order[i][then[order[i]] >= 0]
            want[i] = then[near[0]]
        _fill_loose(V, lab, kept)
        assert np.array_equal(lab, want)
        assert (want[len(v):] != I["hips"]).any() and (want[len(v):] == I["hips"]).any()


def _arm_on_a_cylinder(cuts):
    """A cylinder along y cut by the left arm's planes at the heights ``cuts`` (hand lowest,
    then lower arm, upper arm, shoulder), every other plane out of the way; seeds at the
    middle of each band."""
    v, f = cylinder(0.05, 0.0, 1.0, n_along=41, capped=False)
    chain = ("left_hand", "left_lowerarm", "left_upperarm", "left_shoulder")
    planes = {j: Plane(j, "bisector", [0, 10, 0], [0, 1, 0]) for j in JOINT_NAMES}
    for m in ("left_midline", "right_midline"):            # the thighs keep every vertex
        planes[m] = Plane(m, "midline", [-10, 0, 0], [1, 0, 0])
    for j, y in zip(chain, cuts):
        planes[j] = Plane(j, "bisector", [0, y, 0], [0, -1, 0])   # keeps y <= cut
    seeds = np.zeros(len(JOINT_NAMES), dtype=np.int64)
    bands = np.concatenate([[0.0], cuts])
    for j, lo, hi in zip(chain, bands[:-1], bands[1:]):
        seeds[I[j]] = int(np.argmin(np.abs(v[:, 1] - 0.5 * (lo + hi)) + np.abs(v[:, 0] - 0.05)))
    seeds[I["hips"]] = int(np.argmax(v[:, 1]))
    return v, vertex_adjacency(len(v), f), planes, seeds


@settings(max_examples=25, deadline=None)
@given(st.lists(st.floats(0.05, 0.95), min_size=8, max_size=8, unique=True))
def test_a_growth_reusing_the_last_one_is_the_growth_from_scratch(heights):
    first, second = np.sort(heights[:4]), np.sort(heights[4:])
    v, adj, planes, seeds = _arm_on_a_cylinder(first)
    before = grow(v, adj, planes, seeds)
    assert before.regrown == {r for r in GROW_ORDER if r in before.seeds}
    # move only the upper arm's plane (the lower arm keeps its band): what it bounds
    # regrows, the hand and the lower arm are taken as they were
    moved = dict(planes)
    y = float(np.clip(second[0], first[1] + 0.01, first[3] - 0.01))
    moved["left_upperarm"] = Plane("left_upperarm", "bisector", [0, y, 0], [0, -1, 0])
    again = grow(v, adj, moved, seeds, previous=before)
    assert np.array_equal(again.labels, grow(v, adj, moved, seeds).labels)
    assert "left_hand" not in again.regrown and "left_lowerarm" not in again.regrown
    # any other planes, from the same previous growth: still exactly the growth from scratch
    _, _, other, seeds2 = _arm_on_a_cylinder(second)
    again = grow(v, adj, other, seeds2, previous=before)
    assert np.array_equal(again.labels, grow(v, adj, other, seeds2).labels)
    assert np.array_equal(again.labels, grow_regions(v, adj, other, seeds2))


def test_bone_coordinates_exact():
    joints = np.zeros((19, 3))
    tails = np.zeros((19, 3))
    tails[:, 1] = 1.0                                # every bone: origin -> (0, 1, 0)
    v = np.array([[0.3, 0.25, 0.0], [0.0, 0.5, 0.2]])
    u, r, theta = bone_coordinates(v, np.array([0, 0]), joints, tails)
    np.testing.assert_allclose(u, [0.25, 0.5])
    np.testing.assert_allclose(r, [0.3, 0.2])
    assert abs(abs(theta[0]) - np.pi / 2) < 1e-12 and abs(theta[1]) < 1e-12


def _chain():
    """hips -> left_thigh -> left_calf -> left_foot along -Y, 0.4 m each."""
    joints = np.zeros((19, 3))
    tails = np.zeros((19, 3))
    joints[I["hips"]] = [0.0, 1.0, 0]
    joints[I["left_thigh"]] = [0.1, 1.0, 0]
    joints[I["right_thigh"]] = [-0.1, 1.0, 0]                # the other leg, mirrored
    joints[I["left_calf"]] = [0.1, 0.6, 0]
    joints[I["left_foot"]] = [0.1, 0.2, 0]
    tails[I["left_thigh"]] = joints[I["left_calf"]]
    tails[I["left_calf"]] = joints[I["left_foot"]]
    tails[I["left_foot"]] = [0.1, 0.0, 0.2]
    return joints, tails


def test_two_link_blend_is_half_at_the_joint_and_one_inside():
    joints, tails = _chain()
    calf = I["left_calf"]
    # the last point is on the (tilted) ankle plane
    v = np.array([[0.1, 0.6 - 1e-9, 0.05], [0.1, 0.4, 0.05], [0.1, 0.2 + 1e-9, 0.0]])
    region = np.full(3, calf)
    u, _, _ = bone_coordinates(v, region, joints, tails)
    bones, w = blend_weights(v, region, u, joints, tails, band=0.2)
    np.testing.assert_allclose(w.sum(1), 1.0, atol=1e-6)
    # at the knee: half calf, half thigh; mid-bone: all calf; at the ankle: half foot
    d0 = dict(zip(bones[0].tolist(), w[0].tolist()))
    assert abs(d0[calf] - 0.5) < 1e-6 and abs(d0[I["left_thigh"]] - 0.5) < 1e-6
    assert bones[1, 0] == calf and abs(w[1, 0] - 1.0) < 1e-6
    d2 = dict(zip(bones[2].tolist(), w[2].tolist()))
    assert abs(d2[calf] - 0.5) < 1e-6 and abs(d2[I["left_foot"]] - 0.5) < 1e-6


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.floats(-0.5, 0.5), st.floats(-0.2, 1.8), st.floats(-0.5, 0.5),
                          st.integers(-1, 18)), min_size=1, max_size=40),
       st.floats(0.05, 0.5))
def test_weights_are_nonnegative_and_sum_to_one(rows, band):
    rng = np.random.default_rng(0)
    joints = rng.normal(0, 0.3, (19, 3))
    tails = joints + rng.normal(0, 0.3, (19, 3))
    v = np.array([r[:3] for r in rows], float)
    region = np.array([r[3] for r in rows])
    u, _, _ = bone_coordinates(v, region, joints, tails)
    bones, w = blend_weights(v, region, u, joints, tails, band=band)
    assert np.all(w >= 0)
    kept = region >= 0
    np.testing.assert_allclose(w[kept].sum(1), 1.0, atol=1e-5)
    assert np.all(w[~kept] == 0)
    assert np.all((bones >= 0) & (bones < 19))


def test_limbs_joined_by_touching_legs_or_a_forearm_on_the_trunk():
    from scanrig.skeleton_def import JOINT_INDEX
    # one triangle whose first two corners carry the regions given, at height y; crotch at
    # 1.0 m, stature 1.7 m: legs joined down to 1.0 - LEGS_JOINED_DEPTH x 1.7 are a crotch
    def joined(r0, r1, y):
        V = np.array([[0.0, y, 0.0], [0.01, y, 0.0], [0.0, y + 0.01, 0.0]])
        regions = [JOINT_INDEX[r0], JOINT_INDEX[r1], JOINT_INDEX["hips"]]
        return limbs_joined(V, regions, [[0, 1, 2]], 1.0, 1.7)
    edge = 1.0 - LEGS_JOINED_DEPTH * 1.7
    assert not joined("left_thigh", "right_thigh", edge + 0.01)      # the crotch's bottom
    assert joined("left_thigh", "right_thigh", edge - 0.01)          # touching thighs
    assert joined("right_calf", "left_calf", 0.4)                    # touching knees
    assert not joined("left_thigh", "left_calf", 0.4)                # one leg's own joint
    assert joined("left_hand", "hips", 0.9)                          # a hand on the hip
    assert joined("right_lowerarm", "uppertrunk", 1.2)
    assert not joined("left_upperarm", "uppertrunk", 1.3)            # an armpit
    assert not limbs_joined(np.zeros((0, 3)), [], np.zeros((0, 3), int), 1.0, 1.7)


def test_the_heads_plane_bisects_the_neck_and_the_direction_to_head_top():
    """plane_for("head"): the neck bone and the direction to head_top itself (forward of the
    head's axis on a crown), not the head bone, which stands on the axis (bone_tails)."""
    from scanrig.rigging.mapping import plane_for
    from scanrig.rigging.skeleton import bone_tails
    joints = np.zeros((len(JOINT_NAMES), 3))
    joints[I["neck"]] = [0.0, 1.40, -0.05]
    joints[I["head"]] = [0.0, 1.55, 0.0]
    lms = {"head_top": np.array([0.0, 1.70, 0.03]), "left_fingertip": np.array([0.8, 1.4, 0]),
           "right_fingertip": np.array([-0.8, 1.4, 0]), "left_toe": np.array([0.1, 0, 0.2]),
           "right_toe": np.array([-0.1, 0, 0.2])}
    plane = plane_for("head", joints, bone_tails(joints, lms), lms)
    neck = joints[I["head"]] - joints[I["neck"]]
    top = lms["head_top"] - joints[I["head"]]
    want = neck / np.linalg.norm(neck) + top / np.linalg.norm(top)
    np.testing.assert_allclose(plane.normal, want / np.linalg.norm(want), atol=1e-12)
    np.testing.assert_allclose(plane.origin, joints[I["head"]])


def _extruded(profile_yz: np.ndarray, half_width: float = 0.003) -> tuple[np.ndarray, np.ndarray]:
    """A closed (y, z) polygon extruded along X from -half_width to +half_width: vertices and
    the edges of its side wall (each polygon vertex joined across, each piece on both
    sides, and one diagonal per quad). Every edge crossing X = 0 crosses on the polygon."""
    n = len(profile_yz)
    left = np.column_stack([np.full(n, -half_width), profile_yz])
    right = np.column_stack([np.full(n, half_width), profile_yz])
    vertices = np.vstack([left, right])
    i = np.arange(n)
    j = (i + 1) % n
    edges = np.vstack([np.column_stack([i, i + n]), np.column_stack([i, j]),
                       np.column_stack([i + n, j + n]), np.column_stack([i, j + n])])
    return vertices, edges


def _polygon(points: list[tuple[float, float]], piece: float = 0.005) -> np.ndarray:
    """The closed polygon through ``points`` ((y, z) each), cut into pieces of at most
    ``piece``."""
    out = []
    for a, b in zip(points, points[1:] + points[:1]):
        a, b = np.asarray(a, float), np.asarray(b, float)
        k = max(1, int(np.ceil(np.linalg.norm(b - a) / piece)))
        out += [a + (b - a) * t for t in np.arange(k) / k]
    return np.array(out)


def _head_joints() -> tuple[np.ndarray, np.ndarray]:
    joints = np.zeros((len(JOINT_NAMES), 3))
    tails = np.zeros((len(JOINT_NAMES), 3))
    joints[I["neck"]] = [0.0, 1.45, -0.02]
    joints[I["head"]] = [0.0, 1.55, 0.0]
    tails[I["head"]] = [0.0, 1.72, 0.0]
    tails[I["neck"]] = joints[I["head"]]
    return joints, tails


#: the landmarks all_planes reads besides the joints (the shoulders' planes)
SHOULDERS = {"left_armpit": np.array([0.15, 1.25, 0.0]),
             "right_armpit": np.array([-0.15, 1.25, 0.0]),
             "left_acromion": np.array([0.18, 1.42, 0.0]),
             "right_acromion": np.array([-0.18, 1.42, 0.0])}


def test_the_heads_plane_runs_under_the_chin_and_through_the_nape():
    """head_plane on a body extruded from a sagittal profile (from 1.5 m below the head joint,
    so that the head and neck lie above its mid-height): a throat at z 0.04 up to 0.07 m
    below the head joint, a horizontal underside of the chin out to z 0.09, the
    face, and the back of the head at z -0.09 from below the joint up. The plane goes
    through the nape at the joint's height and the corner under the chin (to the profile's
    resolution: it is read in bins one profile edge high)."""
    from scanrig.rigging.mapping import all_planes, head_plane, profile_edges
    y0 = 1.55
    section = _polygon([(y0 - 1.50, 0.04), (y0 - 0.07, 0.04), (y0 - 0.07, 0.09),
                        (y0 + 0.08, 0.10), (y0 + 0.17, 0.0), (y0 + 0.08, -0.09),
                        (y0 - 0.03, -0.09), (y0 - 1.50, -0.06)])
    vertices, edges = _extruded(section)
    profile = profile_edges(vertices, edges)
    joints, tails = _head_joints()
    plane = head_plane(profile, joints, tails)
    assert plane is not None and plane.kind == "jaw" and plane.joint == "head"
    n, o = plane.normal, plane.origin
    assert n[0] == 0.0 and n[1] > 0.0 and n[2] > 0.0      # square to the midline, tilted forward
    np.testing.assert_allclose(n @ ([0.0, y0, -0.09] - o), 0.0, atol=1e-12)       # the nape
    # the plane's height at the throat's front: the corner, within one profile edge below it
    at_throat = o[1] - n[2] * (0.04 - o[2]) / n[1]
    assert y0 - 0.07 - profile.spacing - 1e-9 <= at_throat <= y0 - 0.07 + 1e-9
    np.testing.assert_allclose(o + n * (n @ (joints[I["head"]] - o)), joints[I["head"]],
                               atol=1e-12)
    got = all_planes(joints, tails, SHOULDERS, profile=profile)["head"]
    assert got.kind == "jaw"
    np.testing.assert_array_equal(got.normal, n)
    np.testing.assert_array_equal(got.origin, o)


def test_a_neck_with_no_chin_keeps_the_heads_bisector():
    """No jaw in the section (a straight front from the neck to the face): no head_plane, and
    all_planes gives the head's bisector."""
    from scanrig.rigging.mapping import all_planes, head_plane, plane_for, profile_edges
    y0 = 1.55
    section = _polygon([(y0 - 1.50, 0.05), (y0 + 0.08, 0.07), (y0 + 0.17, 0.0),
                        (y0 + 0.08, -0.09), (y0 - 1.50, -0.06)])
    vertices, edges = _extruded(section)
    profile = profile_edges(vertices, edges)
    joints, tails = _head_joints()
    assert head_plane(profile, joints, tails) is None
    got = all_planes(joints, tails, SHOULDERS, profile=profile)["head"]
    want = plane_for("head", joints, tails, {})
    assert got.kind == "bisector"
    np.testing.assert_array_equal(got.normal, want.normal)
