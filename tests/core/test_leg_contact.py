"""The legs' contact on the mesh sets the midline blend: its floor and its width; CoR keeps
a vertex weighted by both legs at its own centre."""
import numpy as np
import pytest

from scanrig.motion.cor import rotation_centers
from scanrig.rigging.weights import (
    MIDLINE_BAND,
    LegContact,
    dense_weights,
    leg_contact,
    skeleton_planes,
)
from scanrig.skeleton_def import JOINT_INDEX as I
from tests.core.test_weights_continuity import JOINTS, TAILS


def _two_columns(joined_from: float, step: float = 0.02):
    """Vertices in two columns at x = -+0.01 (right, left thigh) every ``step`` of height from
    0.40 to 0.90 m; edges up each column, and across between the columns from
    ``joined_from`` up.  Returns vertices, region, first, second."""
    y = np.arange(0.40, 0.90 + 1e-9, step)
    n = len(y)
    v = np.concatenate([np.stack([np.full(n, -0.01), y, np.zeros(n)], 1),
                        np.stack([np.full(n, 0.01), y, np.zeros(n)], 1)])
    region = np.concatenate([np.full(n, I["right_thigh"]), np.full(n, I["left_thigh"])])
    up = np.arange(n - 1)
    across = np.flatnonzero(y >= joined_from - 1e-9)
    first = np.concatenate([up, up + n, across])
    second = np.concatenate([up + 1, up + n + 1, across + n])
    return v, region, first, second


def test_the_contact_reaches_down_to_the_lowest_edge_joining_the_legs():
    v, region, a, b = _two_columns(0.60)
    c = leg_contact(v, region, a, b, JOINTS)
    assert c.floor == pytest.approx(0.60)
    # the edges across are 0.02 m long: a ramp of twice that on each side of the plane
    assert c.half_width == pytest.approx(0.04)


def test_without_an_edge_between_the_legs_the_band_is_the_hip_gap_fraction():
    v, region, a, b = _two_columns(2.0)
    c = leg_contact(v, region, a, b, JOINTS)
    gap = np.linalg.norm(JOINTS[I["left_thigh"]] - JOINTS[I["right_thigh"]])
    assert c.floor == -np.inf
    assert c.half_width == pytest.approx(MIDLINE_BAND * gap)
    # a thigh vertex joined to the hips still sets the floor
    region = region.copy()
    region[-1] = I["hips"]
    assert leg_contact(v, region, a, b, JOINTS).floor == pytest.approx(0.88)


def test_below_the_floor_the_blend_fades_out_over_the_half_width():
    planes = skeleton_planes(JOINTS, TAILS)
    contact = LegContact(floor=0.60, half_width=0.04)
    y = np.arange(0.45, 0.70, 0.005)
    pts = np.stack([np.full(len(y), 0.01), y, np.zeros(len(y))], 1)     # 0.01 left of midline
    region = np.full(len(pts), I["left_thigh"])
    W = dense_weights(pts, region, JOINTS, TAILS, planes=planes, contact=contact)
    other = W[:, I["right_thigh"]] + W[:, I["right_calf"]] + W[:, I["right_foot"]]
    # at and above the floor: the ramp (0.5 on the plane, 0.25 a quarter of the way out)
    np.testing.assert_allclose(other[y >= 0.60], 0.5 - 0.01 / (2 * 0.04), atol=1e-9)
    # a half-width below it: the left leg's alone
    assert np.all(other[y <= 0.56 - 1e-9] == 0.0)
    # in between a linear fade, no steeper than the ramp across the plane
    assert np.all(np.diff(other) >= -1e-12)
    assert np.max(np.diff(other) / 0.005) <= 0.5 / 0.04 + 1e-6
    # the right thigh's region gets the same weights where the mesh joins the legs
    W_r = dense_weights(pts, np.full(len(pts), I["right_thigh"]), JOINTS, TAILS,
                        planes=planes, contact=contact)
    np.testing.assert_allclose(W_r[y >= 0.60], W[y >= 0.60], atol=1e-12)


def test_cor_keeps_a_vertex_weighted_by_both_legs_at_its_own_position():
    v, region, _, _ = _two_columns(0.40, step=0.05)
    n = len(v) // 2
    faces = np.concatenate([np.stack([np.arange(n - 1), np.arange(n - 1) + 1,
                                      np.arange(n - 1) + n], 1),
                            np.stack([np.arange(n - 1) + 1, np.arange(n - 1) + n + 1,
                                      np.arange(n - 1) + n], 1)])
    share = np.where(region == I["left_thigh"], 0.7, 0.3)
    bones = np.stack([np.full(len(v), I["left_thigh"]), np.full(len(v), I["right_thigh"])], 1)
    weights = np.stack([share, 1 - share], 1)
    kept = rotation_centers(v, faces, bones, weights, cache=False)
    np.testing.assert_array_equal(kept, v)
    # without the legs apart Le & Hodgins' centre is the average of like-weighted triangles
    free = rotation_centers(v, faces, bones, weights, apart=(), cache=False)
    assert np.abs(free - v).max() > 0.05
    # a blend along one leg still gets its centre
    chain = np.stack([np.full(len(v), I["left_thigh"]), np.full(len(v), I["left_calf"])], 1)
    assert np.abs(rotation_centers(v, faces, chain, weights, cache=False) - v).max() > 0.05
