"""The arms' contact with the trunk on the mesh: below the lowest edge joining an arm to the
trunk the trunk's side moves with the trunk alone (issue 10: the curtain from armpit to hip)."""
import numpy as np
import pytest

from scanrig.rigging.weights import (
    ARM_RADIUS,
    ArmContact,
    arm_contact,
    dense_weights,
    skeleton_planes,
)
from scanrig.skeleton_def import JOINT_INDEX as I
from tests.core.test_weights_continuity import JOINTS, TAILS

ARM = [I[f"left_{p}"] for p in ("shoulder", "upperarm", "lowerarm", "hand")]
J_UA, T_UA = JOINTS[I["left_upperarm"]], TAILS[I["left_upperarm"]]
L_UA = float(np.linalg.norm(T_UA - J_UA))


def _arm_against_trunk(joined_from: float, step: float = 0.02):
    """Two columns of vertices along the left upper arm's bone, every ``step`` of its
    length: the arm's inner side 0.04 m medial of the bone (left_upperarm region) and the
    trunk's side 0.02 m further in (lower / upper trunk by height), both within
    ARM_RADIUS[0] of the bone.  Edges run up each column, and across from the height
    ``joined_from`` up.  Returns vertices, region, first, second."""
    axis = (T_UA - J_UA) / L_UA
    medial = np.array([-axis[1], axis[0], 0.0])
    medial *= -np.sign(medial[0])                       # towards the midline (-X)
    t = np.arange(0.0, L_UA + 1e-9, step)
    bone = J_UA + t[:, None] * axis
    arm, trunk = bone + 0.04 * medial, bone + 0.06 * medial
    n = len(t)
    v = np.concatenate([arm, trunk])
    region = np.concatenate([np.full(n, I["left_upperarm"]),
                             np.where(trunk[:, 1] < JOINTS[I["uppertrunk"], 1],
                                      I["lowertrunk"], I["uppertrunk"])])
    up = np.arange(n - 1)
    across = np.flatnonzero(np.minimum(arm[:, 1], trunk[:, 1]) >= joined_from - 1e-9)
    first = np.concatenate([up, up + n, across])
    second = np.concatenate([up + 1, up + n + 1, across + n])
    return v, region, first, second


def _arm_weight(points, region, arms):
    W = dense_weights(points, region, JOINTS, TAILS, planes=skeleton_planes(JOINTS, TAILS),
                      arms=arms)
    return W[:, ARM].sum(1)


def _u(points):
    return (points - J_UA) @ (T_UA - J_UA) / L_UA ** 2


def test_the_contact_reaches_as_far_down_the_arm_as_an_edge_joins_it_to_the_trunk():
    v, region, a, b = _arm_against_trunk(1.25)
    c = arm_contact(v, region, a, b, JOINTS, TAILS)
    n = len(v) // 2
    joined = np.flatnonzero(np.minimum(v[:n, 1], v[n:, 1]) >= 1.25 - 1e-9)
    reach = max(_u(v[joined]).max(), _u(v[joined + n]).max())
    assert 0.3 < reach < 0.6
    assert c.reach[0] == pytest.approx(reach)
    # four times the 0.02 m edges across, in upper-arm lengths, or the rest of the upper arm
    assert c.fade[0] == pytest.approx(max(0.08 / L_UA, 1.0 - reach))
    # the right arm touches nothing
    assert c.reach[1] == np.inf


def test_a_contact_down_to_the_elbow_fades_over_its_edges():
    v, region, a, b = _arm_against_trunk(1.0)
    c = arm_contact(v, region, a, b, JOINTS, TAILS)
    assert c.reach[0] > 0.95
    assert c.fade[0] == pytest.approx(0.08 / L_UA)


def test_a_hand_on_the_hip_far_from_the_upper_arm_is_no_contact():
    v, region, a, b = _arm_against_trunk(2.0)               # nothing joined
    hand = np.array([[0.45, 0.85, 0.0], [0.40, 0.85, 0.0]])  # far from the upper arm's bone
    assert np.linalg.norm(hand[1] - T_UA) > ARM_RADIUS[1] * L_UA
    v2 = np.concatenate([v, hand])
    r2 = np.concatenate([region, [I["left_hand"], I["hips"]]])
    a2, b2 = np.append(a, len(v)), np.append(b, len(v) + 1)
    assert arm_contact(v2, r2, a2, b2, JOINTS, TAILS).reach[0] == np.inf
    # the same edge next to the upper arm is a contact
    near = np.array([T_UA + [-0.03, 0.0, 0.0], T_UA + [-0.05, 0.0, 0.0]])
    r3 = np.concatenate([region, [I["left_upperarm"], I["lowertrunk"]]])
    c = arm_contact(np.concatenate([v, near]), r3, a2, b2, JOINTS, TAILS)
    assert c.reach[0] == pytest.approx(_u(near).max())


def test_past_the_reach_the_trunk_side_leaves_the_arm_over_the_fade():
    v, region, _, _ = _arm_against_trunk(1.25)
    n = len(v) // 2
    trunk, t_region = v[n:], region[n:]
    reach, fade = 0.5, 0.3
    before = _arm_weight(trunk, t_region, None)
    after = _arm_weight(trunk, t_region, ArmContact((reach, np.inf), (fade, 0.0)))
    u = _u(trunk)
    # without the contact the trunk's side follows the arm far down the upper arm: the curtain
    assert before[u > reach + fade].min() > 0.9
    # up to the reach nothing changes, so the edges across the contact keep their weights
    np.testing.assert_array_equal(after[u <= reach], before[u <= reach])
    # past reach + fade, the trunk alone
    assert np.all(after[u >= reach + fade] == 0.0)
    # in between the upper arm's attachment times a linear fade (the clavicle's, which
    # reaches a little way down here, does not fade: the sum is at most a little above it)
    mid = (u > reach) & (u < reach + fade)
    assert mid.sum() >= 3
    linear = before[mid] * (1.0 - (u[mid] - reach) / fade)
    assert np.all(after[mid] < before[mid])
    assert np.all((after[mid] >= linear - 1e-12) & (after[mid] <= linear + 0.02))
    assert np.all(np.diff(after[np.argsort(u)][u[np.argsort(u)] > reach]) <= 1e-12)
    # the arm's own region keeps the arm whatever the contact
    arm = _arm_weight(v[:n], region[:n], ArmContact((reach, np.inf), (fade, 0.0)))
    np.testing.assert_array_equal(arm, _arm_weight(v[:n], region[:n], None))


def test_the_rows_depend_on_their_own_vertex_only():
    v, region, a, b = _arm_against_trunk(1.25)
    c = arm_contact(v, region, a, b, JOINTS, TAILS)
    planes = skeleton_planes(JOINTS, TAILS)
    W = dense_weights(v, region, JOINTS, TAILS, planes=planes, arms=c)
    sub = np.arange(0, len(v), 3)
    np.testing.assert_array_equal(
        dense_weights(v[sub], region[sub], JOINTS, TAILS, planes=planes, arms=c), W[sub])
    np.testing.assert_allclose(W.sum(1), 1.0, atol=1e-12)
    assert W.min() >= 0.0


def test_an_edit_that_moves_the_contact_gives_the_full_solves_skin(sample_copy):
    """Moving an elbow moves the upper arm's tail, so the contact's reach (u along the
    upper arm) changes: the incremental skin equals a full solve bit for bit.  (These edits
    move the arm's bones too, so they recompute the arm's regions anyway; the skin's own
    check of the contact covers edits that change the contact's regions alone.)"""
    from scanrig.rigging.pipeline import solve_rig
    from scanrig.rigging.slicing import mesh_edges
    from scanrig.session import RigSession

    def reach(rig):
        e = mesh_edges(rig.faces[rig.kept[rig.faces].all(1)])[0]
        return arm_contact(rig.vertices, rig.skin.region, e[:, 0], e[:, 1], rig.joints,
                           rig.tails).reach

    s = RigSession.open(sample_copy)
    reach0 = reach(s.rig)
    changed = False
    for name in ("left_elbow", "right_armpit"):
        p = s.landmark_info[name].position
        s.move_landmark(name, p + np.array([0.01, 0.04, 0.0]), internal=True)
        full, _, _ = solve_rig(s.model, s.landmark_info)
        skin = s.rig.skin
        assert np.array_equal(full.skin.bones, skin.bones), name
        assert np.array_equal(full.skin.weights, skin.weights), name
        changed |= reach(s.rig) != reach0
    assert changed


def test_past_the_root_a_trunk_vertex_keeps_the_arm_only_near_the_contact():
    """An arm joined to the trunk down past the elbow (female_arms_touching): the reach
    never cuts in, so the trunk's side within ARM_RADIUS of the bone followed the arm all
    the way down.  Now past ARM_ALONG[1] a trunk vertex keeps the arm's attachment only
    within the band (four joining-edge lengths) of a joining edge's trunk end."""
    from scanrig.rigging.weights import ARM_ALONG
    v, region, a, b = _arm_against_trunk(0.0)                # joined all the way down
    c = arm_contact(v, region, a, b, JOINTS, TAILS)
    n = len(v) // 2
    assert c.reach[0] > 0.95
    # the contact's trunk ends are the trunk column, the band four 0.02 m edges
    np.testing.assert_array_equal(c.ends[0], v[n:])
    assert c.band[0] == pytest.approx(0.08)
    assert len(c.ends[1]) == 0 and c.band[1] == 0.0
    # a column of trunk vertices in front of the bone, 0.09 m from it (near the bone, so
    # the gate by the bone keeps most of the arm there), more than the band from the contact
    axis = (T_UA - J_UA) / L_UA
    t = np.arange(0.0, L_UA + 1e-9, 0.02)
    front = J_UA + t[:, None] * axis + np.array([0.0, 0.0, 0.09])
    f_region = np.where(front[:, 1] < JOINTS[I["uppertrunk"], 1], I["lowertrunk"],
                        I["uppertrunk"])
    assert np.all(c.distance(0, front) > c.band[0])
    old = ArmContact(c.reach, c.fade)                        # no ends: the reach alone
    before, after = _arm_weight(front, f_region, old), _arm_weight(front, f_region, c)
    u = _u(front)
    root = ARM_ALONG[1] + c.fade[0]
    assert before[u > root].min() > 0.5                      # the curtain
    assert np.all(after[u >= root] == 0.0)
    np.testing.assert_array_equal(after[u <= ARM_ALONG[1]], before[u <= ARM_ALONG[1]])
    # the trunk's side at the contact keeps the arm as before: its edges do not jump
    np.testing.assert_array_equal(_arm_weight(v[n:], region[n:], c),
                                  _arm_weight(v[n:], region[n:], old))
    # the arm's own region is not gated
    np.testing.assert_array_equal(_arm_weight(v[:n], region[:n], c),
                                  _arm_weight(v[:n], region[:n], old))
    # the contact compares by value
    assert c == arm_contact(v, region, a, b, JOINTS, TAILS) and c != old
    assert c.same_side(old, 1) and not c.same_side(old, 0)
