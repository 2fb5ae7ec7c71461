"""Motion from other tools: rests with every bone along +X, Z-up worlds, any facing, other
joint names.  The walks are written by tests/foreign_bvh.py, which knows every joint's true
position, so each test checks the retargeted rig against the data."""
from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import numpy as np
import pytest

from scanrig import quaternion as quat
from scanrig.io.bvh import BVHMotion, read_bvh
from scanrig.motion.retarget import (
    match_generic,
    match_joints,
    mocap_reference,
    name_parts,
    pose_joints,
    retarget,
)
from scanrig.skeleton_def import JOINT_NAMES

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from foreign_bvh import NAME_SCHEMES, role_name, truth_positions, walk_bvh, world_rotation  # noqa: E402
from test_retarget import MANNEQUIN  # noqa: E402

J = {n: i for i, n in enumerate(JOINT_NAMES)}
DATA = Path(__file__).resolve().parents[1] / "data" / "motion"
#: rig joint -> walk role
RIG_ROLE = {"hips": "hips", "lowertrunk": "spine", "uppertrunk": "chest", "neck": "neck",
            "head": "head"} | {f"{side}_{rig}": f"{side[0]}_{role}"
                               for side in ("left", "right")
                               for rig, role in (("shoulder", "clav"), ("upperarm", "arm"),
                                                 ("lowerarm", "fore"), ("hand", "hand"),
                                                 ("thigh", "up"), ("calf", "leg"),
                                                 ("foot", "foot"))}


def _tilt_deg(v: np.ndarray) -> np.ndarray:
    return np.degrees(np.arccos(np.clip(v[..., 1] / np.linalg.norm(v, axis=-1), -1, 1)))


def _facing(joints: np.ndarray) -> np.ndarray:
    """(F, 3) unit horizontal facing of a posed rig: the hip line crossed with up."""
    left = joints[:, J["left_thigh"]] - joints[:, J["right_thigh"]]
    f = np.cross(left, [0.0, 1.0, 0.0])
    return f / np.linalg.norm(f, axis=1, keepdims=True)


def _turned(m: BVHMotion, q: np.ndarray) -> BVHMotion:
    """The same file with its whole motion turned by ``q`` (root rotation and position)."""
    frames = m.frames.copy()
    frames[:, 3:6] = quat.to_euler(quat.multiply(q, m.local_rotations()[:, 0]),
                                   m.rotation_order(0))
    frames[:, :3] = quat.rotate(q, m.frames[:, :3])
    return dataclasses.replace(m, frames=frames)


# ------------------------------------------------------------------------------ names
@pytest.mark.parametrize("name, side, word", [
    ("LeftUpLeg", "left", "upleg"), ("L_Hip", "left", "hip"), ("UpperLeg_L", "left", "upperleg"),
    ("upper_arm.L", "left", "upperarm"), ("lfemur", "left", "femur"), ("rShldr", "right", "shldr"),
    ("Bip01 R Clavicle", "right", "clavicle"), ("mixamorig:RightToeBase", "right", "toebase"),
    ("Toes_R", "right", "toes"), ("Hand.r", "right", "hand"), ("lowerback", None, "lowerback"),
    ("LHipJoint", "left", "hipjoint"), ("Spine1", None, "spine1"), ("Head", None, "head"),
    ("hand.L.001", "left", "hand"), ("calf_r", "right", "calf"), ("neck_01", None, "neck01")])
def test_name_parts_finds_side_prefixes_and_suffixes(name: str, side, word: str) -> None:
    assert name_parts(name) == (side, word)


@pytest.mark.parametrize("scheme", sorted(NAME_SCHEMES))
def test_common_name_schemes_map_every_rig_joint(scheme: str) -> None:
    m = walk_bvh(rest="tpose", scheme=scheme, frames=3)
    match = match_joints(m)
    assert match.scheme == "generic"
    assert set(match.mapping) == set(JOINT_NAMES)
    for rig, role in RIG_ROLE.items():
        assert match.bvh_name(m, rig) == role_name(scheme, role), rig


def test_generic_names_leave_toes_and_helpers_out() -> None:
    m = walk_bvh(rest="tpose", scheme="suffix_L", frames=2)
    mapped = {m.names[i] for i in match_generic(m).values()}
    assert "Toes_L" not in mapped and "Toes_R" not in mapped


def test_unmapped_names_are_listed_with_the_files_joints() -> None:
    m = walk_bvh(rest="tpose", scheme="suffix_L", frames=2)
    renamed = dataclasses.replace(m, names=tuple(
        {"LowerLeg_L": "J14", "Foot_R": "J19"}.get(n, n) for n in m.names))
    with pytest.raises(Exception, match=r"cannot map rig joints left_calf, right_foot onto "
                                        r"the BVH skeleton .*its joints are Hips, Spine, .*J14"):
        match_joints(renamed)
    fixed = match_joints(renamed, joint_map={"left_calf": "J14", "right_foot": "J19"})
    assert fixed.scheme == "user+generic" and set(fixed.mapping) == set(JOINT_NAMES)


# ---------------------------------------------------------------- up, facing, rest
@pytest.mark.parametrize("rest", ["line", "tpose"])
@pytest.mark.parametrize("up, facing", [("y", "z"), ("y", "-z"), ("z", "-y"), ("z", "x")])
def test_walk_plays_upright_facing_and_walking_the_datas_way(rest: str, up: str,
                                                             facing: str) -> None:
    m = walk_bvh(rest=rest, up=up, facing=facing, scheme="suffix_L")
    ref = mocap_reference(m, match_joints(m))
    assert ref.source == ("frame 0" if rest == "line" else "rest"), ref.reason
    turn = world_rotation(up, facing)              # columns: the file's left, up and facing
    np.testing.assert_allclose(ref.axes @ turn, np.eye(3), atol=1e-12)
    anim = retarget(m, MANNEQUIN)
    joints = pose_joints(anim, MANNEQUIN)
    mid = anim.n_frames // 2
    trunk = joints[:, J["neck"]] - joints[:, J["hips"]]
    assert _tilt_deg(trunk[[0, mid]]).max() < 10.0
    # the data's trunk leans 3 degrees forward (and the hips sway): the rig's trunk too
    truth = truth_positions(up=up, facing=facing)
    data_trunk = (truth["neck"] - truth["hips"]) @ turn          # canonical axes
    np.testing.assert_allclose(_tilt_deg(trunk), _tilt_deg(data_trunk), atol=1.0)
    face = _facing(joints)
    travel = anim.root_translation[-1] - anim.root_translation[0]
    assert travel[2] > 0.8 * np.linalg.norm(travel) and np.linalg.norm(travel) > 1.0
    assert face[[0, mid], 2].min() > np.cos(np.radians(15))      # facing where it walks


@pytest.mark.parametrize("up, facing", [("y", "-z"), ("z", "-y")])
def test_limbs_point_where_the_datas_limbs_point(up: str, facing: str) -> None:
    """Direction transfer from a line rest: the rig's thighs, shins, arms and spine point
    exactly along the data's (in the internal frame)."""
    m = walk_bvh(rest="line", up=up, facing=facing, scheme="dot_L")
    anim = retarget(m, MANNEQUIN)
    joints = pose_joints(anim, MANNEQUIN)
    truth = truth_positions(up=up, facing=facing)
    turn = world_rotation(up, facing)
    for bone, tail in (("left_thigh", "left_calf"), ("right_calf", "right_foot"),
                       ("left_upperarm", "left_lowerarm"), ("right_lowerarm", "right_hand"),
                       ("lowertrunk", "uppertrunk")):
        rig_dir = joints[:, J[tail]] - joints[:, J[bone]]
        data_dir = (truth[RIG_ROLE[tail]] - truth[RIG_ROLE[bone]]) @ turn
        cos = np.sum(rig_dir * data_dir, axis=1) / np.linalg.norm(rig_dir, axis=1) / \
            np.linalg.norm(data_dir, axis=1)
        assert np.degrees(np.arccos(np.clip(cos, -1, 1))).max() < 1e-3, bone


def test_line_rest_and_t_pose_rest_of_one_walk_agree() -> None:
    """The same walk written with either rest gives the same limb and trunk directions."""
    a = pose_joints(retarget(walk_bvh(rest="line", up="z", facing="-y"), MANNEQUIN), MANNEQUIN)
    b = pose_joints(retarget(walk_bvh(rest="tpose"), MANNEQUIN), MANNEQUIN)
    for bone, tail in (("left_thigh", "left_calf"), ("right_calf", "right_foot"),
                       ("hips", "neck")):
        da, db = a[:, J[tail]] - a[:, J[bone]], b[:, J[tail]] - b[:, J[bone]]
        cos = np.sum(da * db, axis=1) / np.linalg.norm(da, axis=1) / np.linalg.norm(db, axis=1)
        assert np.degrees(np.arccos(np.clip(cos, -1, 1))).max() < 2.0, bone


def test_a_t_pose_rest_lying_in_a_z_up_world_plays_standing() -> None:
    """A Y-up T-pose in the offsets whose root turns the body Z-up in every frame: the rest
    stands along another axis than the motion, so the first standing frame is the reference."""
    m = walk_bvh(rest="tpose", frames=40)
    lying = _turned(m, quat.from_axis_angle([1.0, 0, 0], np.pi / 2))      # y -> z
    ref = mocap_reference(lying, match_joints(lying))
    assert ref.source == "frame 0" and "another axis" in ref.reason
    joints = pose_joints(retarget(lying, MANNEQUIN), MANNEQUIN)
    assert _tilt_deg(joints[:, J["neck"]] - joints[:, J["hips"]]).max() < 10.0
    straight = pose_joints(retarget(m, MANNEQUIN), MANNEQUIN)
    d = joints - joints[:, :1] - (straight - straight[:, :1])
    assert np.abs(d).max() < 0.05             # the same walk, up to where the hips sit


def test_no_standing_frame_takes_the_most_upright_one() -> None:
    """Knees bent past 100 degrees in every frame: no frame stands, the most upright one is
    the reference and the trunk still plays upright."""
    m = walk_bvh(rest="line", frames=10)
    data = m.frames.copy()
    start = m.channel_start
    knee = quat.from_axis_angle([0.0, 0.0, 1.0], np.radians(-100.0))   # the shin's hinge axis
    for role in ("l_leg", "r_leg"):
        j = m.names.index(role_name("suffix_L", role))
        bent = quat.multiply(m.local_rotations()[:, j], knee)
        data[:, start[j]:start[j] + 3] = quat.to_euler(bent, m.rotation_order(j))
    crouch = dataclasses.replace(m, frames=data)
    ref = mocap_reference(crouch, match_joints(crouch))
    assert "no frame stands" in ref.reason
    joints = pose_joints(retarget(crouch, MANNEQUIN), MANNEQUIN)
    assert _tilt_deg(joints[:, J["neck"]] - joints[:, J["hips"]]).max() < 10.0


# ---------------------------------------------------------------- the committed files
COMMITTED = {"walk_line_zup_facing_-y_suffix_L.bvh": dict(rest="line", up="z", facing="-y",
                                                          scheme="suffix_L"),
             "walk_line_yup_facing_-z_suffix_L.bvh": dict(rest="line", up="y", facing="-z",
                                                          scheme="suffix_L")}


@pytest.mark.parametrize("name", sorted(COMMITTED))
def test_committed_walks_are_the_generators_output(name: str) -> None:
    """tests/data/motion holds two of these walks as files (for the CLI and Blender tests
    and for users to try); they are what foreign_bvh.walk_bvh writes."""
    on_disk = read_bvh(DATA / name)
    made = walk_bvh(**COMMITTED[name])
    assert on_disk.names == made.names
    np.testing.assert_allclose(on_disk.offsets, made.offsets, atol=1e-6)
    np.testing.assert_allclose(on_disk.frames, made.frames, atol=1e-6)
    _, pos, _ = on_disk.forward_kinematics(rest=True)
    spread = pos[0].max(axis=0) - pos[0].min(axis=0)
    assert spread[0] > 5 * max(spread[1], spread[2])      # the rest is a line along +X


@pytest.mark.parametrize("yaw", [40.0, -130.0])
def test_a_subject_facing_between_the_axes_walks_the_way_it_faces(yaw: float) -> None:
    """Facing is read from the data: a walk turned off the file's axes plays turned by the
    same angle, still walking forwards and upright."""
    m = _turned(walk_bvh(rest="line", up="z", facing="-y"),
                quat.from_axis_angle([0.0, 0, 1.0], np.radians(yaw)))   # about the file's up
    anim = retarget(m, MANNEQUIN)
    joints = pose_joints(anim, MANNEQUIN)
    assert _tilt_deg(joints[:, J["neck"]] - joints[:, J["hips"]]).max() < 10.0
    travel = anim.root_translation[-1] - anim.root_translation[0]
    travel_dir = travel / np.linalg.norm(travel)
    face = _facing(joints)
    mid = anim.n_frames // 2
    assert np.degrees(np.arccos(np.clip(face[[0, mid]] @ travel_dir, -1, 1))).max() < 15.0
    # turned by the yaw beyond the nearest file axis (a quarter turn at most either way)
    off_axis = np.degrees(np.arctan2(travel_dir[0], travel_dir[2]))
    assert abs(abs(off_axis) - abs(((yaw + 45.0) % 90.0) - 45.0)) < 5.0
