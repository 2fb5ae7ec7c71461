"""Body parts by radius-normalised distance to the bones (rigging.parts) on a stick figure."""
import numpy as np
import pytest

from scanrig.rigging.mapping import forbidden_masks
from scanrig.rigging.parts import CLEAR_RATIO, PARTS, vertex_parts
from scanrig.skeleton_def import JOINT_NAMES

TRUNK, LEFT_ARM = PARTS.index("trunk"), PARTS.index("left_arm")
#: the stick figure's radii (m): a trunk of 0.12, arms of 0.04 (0.048 at the shoulder)
RADII = {"waist": 0.12, "chest": 0.12, "neck": 0.05, "head": 0.1}
for _s in ("left", "right"):
    RADII.update({f"{_s}_upperarm": 0.048, f"{_s}_elbow": 0.04, f"{_s}_wrist": 0.04,
                  f"{_s}_thigh": 0.09, f"{_s}_knee": 0.06, f"{_s}_ankle": 0.04})


def stick_figure(armpit_y: float = 1.3):
    """Joints and landmarks of an upright figure whose arms hang straight down at x = +-0.2
    (y up, facing +z), with the armpits at ``armpit_y``."""
    J = {"hips": (0, 0.8, 0), "lowertrunk": (0, 1.0, 0), "uppertrunk": (0, 1.2, 0),
         "neck": (0, 1.45, 0), "head": (0, 1.55, 0)}
    L = {"head_top": np.array([0, 1.75, 0.0])}
    for s, x in (("left", 0.2), ("right", -0.2)):
        J.update({f"{s}_shoulder": (x / 4, 1.4, 0), f"{s}_upperarm": (x, 1.4, 0),
                  f"{s}_lowerarm": (x, 1.1, 0), f"{s}_hand": (x, 0.85, 0),
                  f"{s}_thigh": (x / 2, 0.75, 0), f"{s}_calf": (x / 2, 0.4, 0),
                  f"{s}_foot": (x / 2, 0.05, 0)})
        L.update({f"{s}_fingertip": np.array([x, 0.7, 0]), f"{s}_toe": np.array([x / 2, 0, 0.15]),
                  f"{s}_armpit": np.array([x * 0.7, armpit_y, 0])})
    joints = np.array([J[n] for n in JOINT_NAMES], dtype=np.float64)
    return joints, L


def test_clear_parts():
    joints, L = stick_figure()
    pts = np.array([[0.0, 1.0, 0.05],      # by the trunk's axis: the trunk
                    [0.2, 1.0, 0.03],      # inside the arm's tube: the arm
                    [0.1, 0.4, 0.0]])      # on the left calf's bone: the left leg
    assert vertex_parts(pts, joints, L, RADII).tolist() == [TRUNK, LEFT_ARM,
                                                            PARTS.index("left_leg")]


@pytest.mark.parametrize("x", [0.14, 0.155])
def test_below_the_armpit_what_is_not_clearly_the_arm_is_the_trunk(x):
    """A vertex between the trunk and a hanging arm, well below the armpit, whose nearest
    parts are not CLEAR_RATIO apart (at x = 0.14 the trunk is nearer, at 0.155 the arm): the
    trunk's, so an arm region (grown first) cannot take it; with the armpit dragged down to
    it, it is undecided again."""
    joints, L = stick_figure()
    p = np.array([[x, 1.0, 0.0]])
    trunk_r, arm_r = x / 0.12, (0.2 - x) / 0.04
    assert max(trunk_r, arm_r) < CLEAR_RATIO * min(trunk_r, arm_r)     # not clear
    assert vertex_parts(p, joints, L, RADII)[0] == TRUNK
    assert forbidden_masks(vertex_parts(p, joints, L, RADII))["left_upperarm"][0]
    # the armpit within the upper arm's radius above it: the shoulder's band again
    joints2, L2 = stick_figure(armpit_y=1.0 + 0.5 * RADII["left_upperarm"])
    assert vertex_parts(p, joints2, L2, RADII)[0] == -1
    assert not forbidden_masks(vertex_parts(p, joints2, L2, RADII))["left_upperarm"][0]


def test_below_the_armpit_a_vertex_clearly_the_arms_stays_the_arms():
    joints, L = stick_figure()
    p = np.array([[0.165, 1.0, 0.0]])          # arm 0.875 radii, trunk 1.375: clear
    assert vertex_parts(p, joints, L, RADII)[0] == LEFT_ARM
    # and a vertex between the arm and a leg (a hand by the thigh) is not the trunk's
    q = np.array([[0.15, 0.78, 0.0]])
    assert vertex_parts(q, joints, L, RADII)[0] != TRUNK


def test_the_rule_is_per_side():
    """The left armpit dragged down leaves the right side as it was."""
    joints, L = stick_figure()
    L["left_armpit"] = np.array([0.14, 1.02, 0.0])
    p = np.array([[0.14, 1.0, 0.0], [-0.14, 1.0, 0.0]])
    assert vertex_parts(p, joints, L, RADII).tolist() == [-1, TRUNK]


def test_kept_segment_columns_give_the_parts_computed_afresh():
    # an elbow moving step by step, as in a drag: with the columns kept between calls only
    # the two moved segments' are new, and every call gives exactly the fresh answer
    from scanrig.rigging.parts import SegmentRatios
    rng = np.random.default_rng(2)
    pts = rng.uniform([-0.4, 0.0, -0.2], [0.4, 1.8, 0.2], (3000, 3))
    joints, L = stick_figure()
    kept = SegmentRatios(pts)
    elbow = JOINT_NAMES.index("left_lowerarm")
    for step in range(6):
        moved = joints.copy()
        moved[elbow] += [0.01 * step, -0.02 * step, 0.015 * step]
        before = len(kept._columns)
        got = vertex_parts(pts, moved, L, RADII, ratios=kept)
        assert np.array_equal(got, vertex_parts(pts, moved, L, RADII))
        if step:
            assert len(kept._columns) == before + 2     # upper arm and forearm only
    with pytest.raises(ValueError):
        vertex_parts(pts[:10], joints, L, RADII, ratios=kept)
