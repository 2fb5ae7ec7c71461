import numpy as np
import pytest

from scanrig.rigging.medial_axis import (
    arclength,
    closest_point_on_polyline,
    point_at_arclength,
    point_at_height,
)


def test_closest_point_on_an_L_shaped_polyline():
    poly = np.array([[0.0, 0, 0], [1, 0, 0], [1, 1, 0]])
    q, s = closest_point_on_polyline(poly, np.array([0.5, 0.3, 0.0]))
    np.testing.assert_allclose(q, [0.5, 0, 0])
    assert s == 0.5
    q, s = closest_point_on_polyline(poly, np.array([2.0, 0.75, 0.0]))
    np.testing.assert_allclose(q, [1, 0.75, 0])
    assert abs(s - 1.75) < 1e-12


def test_point_at_height_and_arclength():
    poly = np.array([[0.0, 0, 0], [0, 2, 0], [1, 2, 0]])
    np.testing.assert_allclose(point_at_height(poly[:2], 0.5), [0, 0.5, 0])
    np.testing.assert_allclose(point_at_arclength(poly, 2.5), [0.5, 2, 0])
    assert arclength(poly) == 3.0


def test_polyline_bend_finds_the_corner_of_a_bent_limb_and_not_a_straight_ones():
    from scanrig.rigging.medial_axis import polyline_bend
    rng = np.random.default_rng(0)
    # a forearm 0.26 m and an upper arm 0.30 m meeting at 40 degrees, sampled every 1 cm,
    # with 1 mm of jitter: the corner is vertex 26
    t = np.linspace(0, 0.26, 27)
    fore = np.stack([np.zeros_like(t), t * np.cos(np.radians(40)), -t * np.sin(np.radians(40))], 1)
    corner = fore[-1]
    u = np.linspace(0.01, 0.30, 30)
    upper = corner + np.stack([np.zeros_like(u), u, np.zeros_like(u)], 1)
    bent = np.concatenate([fore, upper]) + rng.normal(0, 0.001, (57, 3))
    b, angle, significant = polyline_bend(bent)
    assert b in (25, 26, 27) and significant
    assert angle == pytest.approx(40.0, abs=3.0)
    straight = np.stack([np.zeros(57), np.linspace(0, 0.56, 57), np.zeros(57)], 1)
    straight += rng.normal(0, 0.001, (57, 3))
    assert not polyline_bend(straight)[2]
    assert polyline_bend(straight[:5]) == (2, 0.0, False)


def test_polyline_corner_moves_with_the_limb_not_with_its_sampling():
    """The same bent limb sampled every 1 cm from two starts 6 mm apart (a fingertip that a
    coarser mesh shortens): the corner vertex moves by a sample, the lines' corner does not."""
    from scanrig.rigging.medial_axis import polyline_bend, polyline_corner
    a = np.radians(40)
    corner = np.array([0.0, 0.26 * np.cos(a), -0.26 * np.sin(a)])

    def limb(start: float) -> np.ndarray:
        s = np.arange(start, 0.56, 0.01)            # arc length from the wrist
        fore = np.stack([np.zeros_like(s), s * np.cos(a), -s * np.sin(a)], 1)
        upper = corner + np.stack([np.zeros_like(s), s - 0.26, np.zeros_like(s)], 1)
        return np.where((s <= 0.26)[:, None], fore, upper)

    found, split = [], []
    for start in (0.0, 0.006):
        p = limb(start)
        b, _, bent = polyline_bend(p)
        assert bent
        found.append(polyline_corner(p, b))
        split.append(p[b])
    # the split vertices stand 4 mm apart along the limb; the corners within 1 mm of the
    # true one (the sample at the split is fitted to both lines)
    assert np.linalg.norm(split[0] - split[1]) > 0.003
    for c in found:
        np.testing.assert_allclose(c, corner, atol=1e-3)


def test_the_head_bone_ends_above_the_head_joint_at_the_head_tops_height():
    """bone_tails: the head's tail is the point of the head's (upright) axis at head_top's
    height, so a head_top on an open crown's rim, 5 cm to a side, does not tilt the bone;
    the window's drawn axis starts there too; the other leaf bones end on their landmarks,
    and a head_top below the head joint (a misplaced landmark) is kept as it is."""
    from scanrig.rigging.skeleton import bone_tails, medial_axes
    from scanrig.skeleton_def import JOINT_INDEX, JOINT_NAMES
    joints = np.zeros((len(JOINT_NAMES), 3))
    joints[JOINT_INDEX["head"]] = [0.01, 1.55, 0.02]
    lms = {"head_top": np.array([0.05, 1.71, -0.03]), "left_fingertip": np.array([0.8, 1.4, 0]),
           "right_fingertip": np.array([-0.8, 1.4, 0]), "left_toe": np.array([0.1, 0, 0.2]),
           "right_toe": np.array([-0.1, 0, 0.2])}
    tails = bone_tails(joints, lms)
    np.testing.assert_allclose(tails[JOINT_INDEX["head"]], [0.01, 1.71, 0.02])
    axes = medial_axes(joints, tails, {"crotch": np.array([0.0, 0.9, 0.0])})
    np.testing.assert_allclose(axes["trunk"][0], [0.01, 1.71, 0.02])   # the drawn axis too
    for bone, lm in (("left_hand", "left_fingertip"), ("right_foot", "right_toe")):
        np.testing.assert_array_equal(tails[JOINT_INDEX[bone]], lms[lm])
    np.testing.assert_array_equal(tails[JOINT_INDEX["neck"]], joints[JOINT_INDEX["head"]])
    lms["head_top"] = np.array([0.05, 1.50, -0.03])
    np.testing.assert_array_equal(bone_tails(joints, lms)[JOINT_INDEX["head"]], lms["head_top"])
