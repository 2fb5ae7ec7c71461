"""Region growing and blending weights on procedural meshes with exact answers."""
import numpy as np
from helpers import cylinder
from hypothesis import given, settings
from hypothesis import strategies as st

from scanrig.rig import Plane
from scanrig.rigging.mapping import bone_coordinates, grow_regions, vertex_adjacency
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
