"""Retargeting BVH onto the 19-joint rig: name schemes, axes, initial-pose matching, slerp."""
from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from scanrig import quaternion as quat
from scanrig.errors import MotionError
from scanrig.io.bvh import BVHMotion, read_bvh
from scanrig.motion.retarget import (
    SCHEMES,
    Animation,
    RestSkeleton,
    load_joint_map,
    match_joints,
    mocap_axes,
    mocap_reference,
    pose_joints,
    pose_tails,
    resample,
    retarget,
    sample,
)
from scanrig.skeleton_def import JOINT_NAMES, JOINT_PARENT_INDEX

SHARED = Path(__file__).resolve().parents[2].parent / "shared"
MOTION = SHARED / "motion"
SCANS = SHARED / "scans"
needs_shared = pytest.mark.skipif(
    not (MOTION.is_dir() and SCANS.is_dir()),
    reason=f"shared motion and scans not found at {SHARED} (../shared is absent in this checkout)")
J = {n: i for i, n in enumerate(JOINT_NAMES)}


def truth_skeleton(name: str) -> RestSkeleton:
    """A rest skeleton from a shared scan's reference joints, in the internal frame."""
    truth = json.loads((SCANS / f"{name}.truth.json").read_text())
    scale = {"mm": 1e-3, "cm": 1e-2, "m": 1.0}[truth["units"]]
    pts = {}
    for k, (x, y, z) in truth["joints"].items():
        pts[k] = scale * (np.array([x, z, -y]) if truth["up"] == "z" else np.array([x, y, z]))
    return RestSkeleton.from_positions(pts, hand_length=0.18)


def _angle_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    a = a / np.linalg.norm(a, axis=-1, keepdims=True)
    b = b / np.linalg.norm(b, axis=-1, keepdims=True)
    return np.degrees(np.arccos(np.clip(np.sum(a * b, axis=-1), -1, 1)))


# ------------------------------------------------------------- a synthetic humanoid
_ROLES = [  # role, parent, offset (Y up, facing +Z, cm, T-pose)
    ("hips", None, (0, 0, 0)), ("spine1", "hips", (0, 10, 0)), ("spine2", "spine1", (0, 15, 0)),
    ("neck", "spine2", (0, 20, 0)), ("head", "neck", (0, 10, 0)),
    ("l_clav", "spine2", (2, 18, 0)), ("l_arm", "l_clav", (15, 0, 0)),
    ("l_fore", "l_arm", (28, 0, 0)), ("l_hand", "l_fore", (25, 0, 0)),
    ("r_clav", "spine2", (-2, 18, 0)), ("r_arm", "r_clav", (-15, 0, 0)),
    ("r_fore", "r_arm", (-28, 0, 0)), ("r_hand", "r_fore", (-25, 0, 0)),
    ("l_up", "hips", (9, -5, 0)), ("l_leg", "l_up", (0, -42, 0)), ("l_foot", "l_leg", (0, -40, 0)),
    ("l_toe", "l_foot", (0, -7, 12)),
    ("r_up", "hips", (-9, -5, 0)), ("r_leg", "r_up", (0, -42, 0)),
    ("r_foot", "r_leg", (0, -40, 0)), ("r_toe", "r_foot", (0, -7, 12)),
]
_ENDS = {"head": (0, 15, 0), "l_hand": (15, 0, 0), "r_hand": (-15, 0, 0),
         "l_toe": (0, 0, 5), "r_toe": (0, 0, 5)}

NAMES = {  # scheme -> role -> name ({Side}: Left/Right, {s}: l/r)
    "cmu_3dsmax": dict(hips="Hips", spine1="Chest", spine2="Chest2", neck="Neck", head="Head",
                       clav="{Side}Collar", arm="{Side}Shoulder", fore="{Side}Elbow",
                       hand="{Side}Wrist", up="{Side}Hip", leg="{Side}Knee",
                       foot="{Side}Ankle", toe="{Side}Toe"),
    # the older 3ds Max release: MotionBuilder's spine and arms, 3ds Max's legs
    "cmu_3dsmax#spine": dict(hips="Hips", spine1="Spine", spine2="Spine1", neck="Neck1",
                             head="Head", clav="{Side}Shoulder", arm="{Side}Arm",
                             fore="{Side}ForeArm", hand="{Side}Hand", up="{Side}Hip",
                             leg="{Side}Knee", foot="{Side}Ankle", toe="{Side}Toe"),
    "cmu_motionbuilder": dict(hips="Hips", spine1="Spine", spine2="Spine1", neck="Neck1",
                              head="Head", clav="{Side}Shoulder", arm="{Side}Arm",
                              fore="{Side}ForeArm", hand="{Side}Hand", up="{Side}UpLeg",
                              leg="{Side}Leg", foot="{Side}Foot", toe="{Side}ToeBase"),
    "asf": dict(hips="root", spine1="upperback", spine2="thorax", neck="lowerneck", head="head",
                clav="{s}clavicle", arm="{s}humerus", fore="{s}radius", hand="{s}wrist",
                up="{s}femur", leg="{s}tibia", foot="{s}foot", toe="{s}toes"),
    "poser": dict(hips="hip", spine1="abdomen", spine2="chest", neck="neck", head="head",
                  clav="{s}Collar", arm="{s}Shldr", fore="{s}ForeArm", hand="{s}Hand",
                  up="{s}Thigh", leg="{s}Shin", foot="{s}Foot", toe="{s}Toe"),
    "mixamo": dict(hips="mixamorig:Hips", spine1="mixamorig:Spine1", spine2="mixamorig:Spine2",
                   neck="mixamorig:Neck", head="mixamorig:Head",
                   clav="mixamorig:{Side}Shoulder", arm="mixamorig:{Side}Arm",
                   fore="mixamorig:{Side}ForeArm", hand="mixamorig:{Side}Hand",
                   up="mixamorig:{Side}UpLeg", leg="mixamorig:{Side}Leg",
                   foot="mixamorig:{Side}Foot", toe="mixamorig:{Side}ToeBase"),
}
_RIG_OF_ROLE = {"hips": "hips", "spine1": "lowertrunk", "spine2": "uppertrunk", "neck": "neck",
                "head": "head", "clav": "shoulder", "arm": "upperarm", "fore": "lowerarm",
                "hand": "hand", "up": "thigh", "leg": "calf", "foot": "foot"}


def _role_name(scheme: str, role: str) -> str:
    if role[:2] in ("l_", "r_"):
        side = role[0]
        return NAMES[scheme][role[2:]].format(Side="Left" if side == "l" else "Right", s=side)
    return NAMES[scheme][role]


def synthetic_bvh(scheme: str, *, frames: int = 5, skip: tuple[str, ...] = (), seed: int = 0
                  ) -> BVHMotion:
    """A humanoid in T-pose named per ``scheme``, with a few frames of small random motion.
    Roles in ``skip`` are left out (their children hang from the grandparent)."""
    rng = np.random.default_rng(seed)
    roles = [r for r in _ROLES if r[0] not in skip]
    offsets = {r: np.array(o, float) for r, _, o in _ROLES}
    parent_of = {r: p for r, p, _ in _ROLES}
    names, parents, offs, channels = [], [], [], []
    for role, parent, _ in roles:
        off = offsets[role].copy()
        while parent in skip:
            off += offsets[parent]
            parent = parent_of[parent]
        names.append(_role_name(scheme, role))
        parents.append(-1 if parent is None else [r for r, _, _ in roles].index(parent))
        offs.append(off)
        channels.append(("Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation",
                         "Yrotation") if parent is None else ("Zrotation", "Xrotation",
                                                              "Yrotation"))
    ends = [i for i, (r, _, _) in enumerate(roles) if r in _ENDS]
    n_ch = sum(len(c) for c in channels)
    data = rng.normal(scale=10.0, size=(frames, n_ch))
    data[0] = 0.0
    data[:, :3] = [0, 92.0, 0] + np.linspace(0, 30, frames)[:, None] * [0, 0, 1]
    return BVHMotion(names=names, parents=parents, offsets=offs, channels=channels,
                     end_site_parents=ends,
                     end_site_offsets=[_ENDS[roles[i][0]] for i in ends],
                     frame_time=1 / 30, frames=data)


def transformed(motion: BVHMotion, rotation: np.ndarray, scale: float = 1.0) -> BVHMotion:
    """The same motion seen in other world axes (``rotation`` (3, 3) new <- old) and units."""
    q_r = quat.from_matrix(rotation)
    local = motion.local_rotations()
    turned = quat.multiply(quat.multiply(q_r, local), quat.conjugate(q_r))
    frames = motion.frames.copy()
    start = motion.channel_start
    for j, ch in enumerate(motion.channels):
        order = motion.rotation_order(j)
        e = quat.to_euler(turned[:, j], order)
        for i, c in enumerate(ch):
            if c.endswith("rotation"):
                frames[:, start[j] + i] = e[:, order.index(c[0])]
        pcols = [start[j] + i for i, c in enumerate(ch) if c.endswith("position")]
        if pcols:
            frames[:, pcols] = scale * (motion.frames[:, pcols] @ rotation.T)
    return dataclasses.replace(motion, offsets=scale * motion.offsets @ rotation.T,
                               end_site_offsets=scale * motion.end_site_offsets @ rotation.T,
                               frames=frames)


MANNEQUIN = RestSkeleton.from_positions({
    "hips": (0, 0.95, 0), "lowertrunk": (0, 1.05, 0), "uppertrunk": (0, 1.25, 0),
    "neck": (0, 1.45, 0), "head": (0, 1.55, 0), "head_top": (0, 1.75, 0),
    "left_shoulder": (0.03, 1.42, 0), "left_upperarm": (0.18, 1.40, 0),
    "left_lowerarm": (0.22, 1.12, 0), "left_hand": (0.26, 0.86, 0.02),
    "right_shoulder": (-0.03, 1.42, 0), "right_upperarm": (-0.18, 1.40, 0),
    "right_lowerarm": (-0.22, 1.12, 0), "right_hand": (-0.26, 0.86, 0.02),
    "left_thigh": (0.09, 0.92, 0), "left_calf": (0.10, 0.50, 0.01),
    "left_foot": (0.10, 0.09, -0.02), "left_toe": (0.11, 0.03, 0.14),
    "right_thigh": (-0.09, 0.92, 0), "right_calf": (-0.10, 0.50, 0.01),
    "right_foot": (-0.10, 0.09, -0.02), "right_toe": (-0.11, 0.03, 0.14)})


# -------------------------------------------------------------------- name schemes
@pytest.mark.parametrize("scheme", sorted(NAMES))
def test_each_name_scheme_maps_all_19_joints(scheme: str) -> None:
    m = synthetic_bvh(scheme)
    match = match_joints(m)
    assert match.scheme == scheme.split("#")[0]
    assert set(match.mapping) == set(JOINT_NAMES)
    for role, rig in _RIG_OF_ROLE.items():
        for side in (("l_", "left_"), ("r_", "right_")) if role in (
                "clav", "arm", "fore", "hand", "up", "leg", "foot") else (("", ""),):
            rig_name = side[1] + rig
            assert match.bvh_name(m, rig_name) == _role_name(scheme, side[0] + role)
    anim = retarget(m, MANNEQUIN)
    assert np.all(np.isfinite(anim.rotations)) and anim.rotations.shape == (5, 19, 4)


@needs_shared
@pytest.mark.parametrize("name, scheme, upperarm", [
    ("cmu_131_01_walk.bvh", "cmu_3dsmax", "LeftShoulder"),
    ("cmu_01_01_jumps.bvh", "cmu_motionbuilder", "LeftArm"),
    ("accad_swagger_walk.bvh", "asf", "lhumerus")])
def test_shared_files_pick_their_scheme(name: str, scheme: str, upperarm: str) -> None:
    m = read_bvh(MOTION / name)
    match = match_joints(m)
    assert match.scheme == scheme
    assert match.bvh_name(m, "left_upperarm") == upperarm


@needs_shared
@pytest.mark.parametrize("name", ["accad_swagger_walk.bvh", "cmu_01_01_jumps.bvh",
                                  "cmu_131_01_walk.bvh", "cmu_131_03_hop.bvh"])
def test_shared_files_keep_their_t_pose_rest_as_the_reference(name: str) -> None:
    m = read_bvh(MOTION / name)
    ref = mocap_reference(m, match_joints(m))
    assert ref.source == "rest" and ref.frame is None
    np.testing.assert_allclose(ref.axes, np.eye(3))          # Y up, facing +Z


def test_unmappable_skeleton_names_the_missing_rig_joints_and_the_files_joints() -> None:
    m = synthetic_bvh("poser")
    names = tuple("joint07" if n == "lShin" else n for n in m.names)
    broken = dataclasses.replace(m, names=names)
    with pytest.raises(MotionError, match=r"cannot map rig joints left_calf onto") as err:
        retarget(broken, MANNEQUIN)
    assert "its joints are hip, abdomen" in str(err.value) and "joint07" in str(err.value)
    assert "--joint-map FILE" in str(err.value)


def test_user_map_file_fixes_a_missing_joint(tmp_path: Path) -> None:
    m = synthetic_bvh("poser")
    broken = dataclasses.replace(m, names=tuple("joint07" if n == "lShin" else n
                                                for n in m.names))
    path = tmp_path / "map.json"
    path.write_text(json.dumps({"left_calf": "joint07"}))
    joint_map = load_joint_map(path)
    match = match_joints(broken, joint_map=joint_map)
    assert match.bvh_name(broken, "left_calf") == "joint07" and match.scheme == "user+poser"
    a = retarget(broken, MANNEQUIN, joint_map=joint_map)
    b = retarget(m, MANNEQUIN)
    np.testing.assert_allclose(a.rotations, b.rotations, atol=1e-12)


def test_bad_user_maps(tmp_path: Path) -> None:
    m = synthetic_bvh("poser")
    with pytest.raises(MotionError, match="unknown rig joints left_knee"):
        match_joints(m, joint_map={"left_knee": "lShin"})
    with pytest.raises(MotionError, match="'nothere', which the BVH does not have"):
        match_joints(m, joint_map={"left_calf": "nothere"})
    bad = tmp_path / "bad.json"
    bad.write_text("[1, 2]")
    with pytest.raises(MotionError, match="expected a JSON object"):
        load_joint_map(bad)
    bad.write_text("{not json")
    with pytest.raises(MotionError, match="invalid JSON"):
        load_joint_map(bad)


def test_missing_clavicles_leave_the_rig_shoulders_following_the_chest() -> None:
    m = synthetic_bvh("asf", skip=("l_clav", "r_clav"))
    match = match_joints(m)
    assert "left_shoulder" not in match.mapping and "left_upperarm" in match.mapping
    anim = retarget(m, MANNEQUIN)
    np.testing.assert_allclose(np.abs(anim.rotations[:, J["left_shoulder"], 3]), 1.0, atol=1e-12)


# ------------------------------------------------------------- axes, units, facing
def test_axes_read_from_the_rest_offsets() -> None:
    m = synthetic_bvh("asf")
    np.testing.assert_allclose(mocap_axes(m, match_joints(m)), np.eye(3), atol=1e-12)
    z_up = np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]], float)      # y -> z, z -> -y
    turned = transformed(m, z_up)
    np.testing.assert_allclose(mocap_axes(turned, match_joints(turned)) @ z_up, np.eye(3),
                               atol=1e-12)


@pytest.mark.parametrize("rotation", [
    np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]], float),     # Z up, facing -Y
    np.array([[-1, 0, 0], [0, 1, 0], [0, 0, -1]], float),    # Y up, facing -Z
    np.array([[0, 0, 1], [1, 0, 0], [0, 1, 0]], float)])     # Z up, facing +X
def test_retarget_is_independent_of_the_files_axes_and_units(rotation: np.ndarray) -> None:
    m = synthetic_bvh("cmu_motionbuilder", frames=8, seed=4)
    a = retarget(m, MANNEQUIN)
    b = retarget(transformed(m, rotation, scale=25.4), MANNEQUIN)
    dots = np.abs(np.sum(a.rotations * b.rotations, axis=-1))
    np.testing.assert_allclose(dots, 1.0, atol=1e-9)
    np.testing.assert_allclose(a.root_translation, b.root_translation, atol=1e-9)


def test_bone_directions_follow_the_mocap() -> None:
    """Direction transfer: each mapped bone points where the mocap's bone points."""
    m = synthetic_bvh("poser", frames=6, seed=2)
    anim = retarget(m, MANNEQUIN)
    joints = pose_joints(anim, MANNEQUIN)
    _, pos, _ = m.forward_kinematics()
    match = match_joints(m).mapping
    for bone, tail in (("left_upperarm", "left_lowerarm"), ("right_lowerarm", "right_hand"),
                       ("left_thigh", "left_calf"), ("right_calf", "right_foot"),
                       ("lowertrunk", "uppertrunk")):
        rig_dir = joints[:, J[tail]] - joints[:, J[bone]]
        mocap_dir = pos[:, match[tail]] - pos[:, match[bone]]
        assert _angle_deg(rig_dir, mocap_dir).max() < 1e-4, bone


def test_root_travel_scales_by_leg_length() -> None:
    m = synthetic_bvh("asf", frames=4)
    anim = retarget(m, MANNEQUIN)
    rig_leg = (np.linalg.norm(MANNEQUIN.joints[J["left_calf"]] - MANNEQUIN.joints[J["left_thigh"]])
               + np.linalg.norm(MANNEQUIN.joints[J["left_foot"]] - MANNEQUIN.joints[J["left_calf"]]))
    ratio = rig_leg / 82.0                                  # the synthetic legs: 42 + 40
    travel = anim.root_translation[-1] - anim.root_translation[0]
    # horizontally the root's travel (vertically the hip joints decide, see retarget)
    np.testing.assert_allclose(travel[[0, 2]], [0, 30 * ratio], atol=1e-9)
    np.testing.assert_allclose(anim.root_translation[0, [0, 2]], MANNEQUIN.joints[0, [0, 2]])


# ------------------------------------------------------------------ real motion
@needs_shared
def test_t_pose_frame_puts_a_pose_scan_arms_horizontal() -> None:
    skeleton = truth_skeleton("adult_male")          # arms 25 degrees from vertical
    rest_arm = skeleton.joints[J["left_lowerarm"]] - skeleton.joints[J["left_upperarm"]]
    assert _angle_deg(rest_arm, np.array([1.0, 0, 0])) > 45
    anim = retarget(read_bvh(MOTION / "cmu_01_01_jumps.bvh"), skeleton)
    joints = pose_joints(anim, skeleton)
    for side, axis in (("left", [1.0, 0, 0]), ("right", [-1.0, 0, 0])):
        arm = joints[0, J[f"{side}_lowerarm"]] - joints[0, J[f"{side}_upperarm"]]
        assert _angle_deg(arm, np.array(axis)) < 15, side


@needs_shared
@pytest.mark.parametrize("scan", ["adult_male", "child", "tall_muscular_tpose",
                                  "thin_female_metres_yup"])
@pytest.mark.parametrize("motion", ["accad_swagger_walk.bvh", "cmu_01_01_jumps.bvh",
                                    "cmu_131_01_walk.bvh", "cmu_131_03_hop.bvh"])
def test_real_motion_on_truth_skeletons(scan: str, motion: str) -> None:
    skeleton = truth_skeleton(scan)
    m = read_bvh(MOTION / motion)
    anim = retarget(m, skeleton)
    assert anim.n_frames == m.n_frames
    assert np.all(np.isfinite(anim.rotations)) and np.all(np.isfinite(anim.root_translation))
    np.testing.assert_allclose(np.linalg.norm(anim.rotations, axis=-1), 1.0, atol=1e-9)
    joints, tails = pose_joints(anim, skeleton), pose_tails(anim, skeleton)
    feet = [J["left_foot"], J["right_foot"]]
    lowest = np.minimum(joints[:, feet, 1].min(axis=1), tails[:, feet, 1].min(axis=1))
    assert -0.05 < np.median(lowest) < 0.07            # feet near the floor (y = 0)
    # height kept in a standing frame: the CMU files start standing; the ACCAD walk never
    # stops, so take the frame where the mocap's own head is highest
    _, mocap_pos, _ = m.forward_kinematics()
    head = match_joints(m).mapping["head"]
    standing = 0 if motion.startswith("cmu") else int(np.argmax(mocap_pos[:, head, 1]))
    top = tails[standing, J["head"], 1] / skeleton.tails[J["head"], 1]
    assert abs(top - 1) < 0.03
    # bone lengths are the rig's
    for k, p in enumerate(JOINT_PARENT_INDEX):
        if p >= 0:
            got = np.linalg.norm(joints[:, k] - joints[:, p], axis=1)
            want = np.linalg.norm(skeleton.joints[k] - skeleton.joints[p])
            np.testing.assert_allclose(got, want, atol=1e-9)


# ------------------------------------------------------------------ slerp, resample
def test_slerp_endpoints_midpoint_and_short_way() -> None:
    a = quat.from_axis_angle([0, 0, 1], 0.0)
    b = quat.from_axis_angle([0, 0, 1], np.pi / 2)
    np.testing.assert_allclose(quat.slerp(a, b, 0.0), a, atol=1e-12)
    np.testing.assert_allclose(quat.slerp(a, b, 1.0), b, atol=1e-12)
    mid = quat.slerp(a, b, 0.5)
    np.testing.assert_allclose(mid, quat.from_axis_angle([0, 0, 1], np.pi / 4), atol=1e-12)
    # +10 and -10 degrees about z given on opposite hemispheres: the short way passes 0
    p = quat.from_axis_angle([0, 0, 1], np.radians(10))
    q = -quat.from_axis_angle([0, 0, 1], np.radians(-10))
    assert np.degrees(quat.angle(quat.slerp(p, q, 0.5))) == pytest.approx(0.0, abs=1e-9)
    assert np.degrees(quat.angle(quat.slerp(p, q, 0.25))) == pytest.approx(5.0, abs=1e-9)


def _two_frame_animation() -> Animation:
    rot = np.tile(quat.IDENTITY, (2, 19, 1))
    rot[1, J["left_calf"]] = quat.from_axis_angle([1, 0, 0], np.pi / 2)
    return Animation(times=[0.0, 1.0], rotations=rot,
                     root_translation=[[0.0, 1.0, 0.0], [1.0, 1.0, 2.0]])


def test_resample_slerps_rotations_and_lerps_the_root() -> None:
    anim = resample(_two_frame_animation(), 4.0)
    np.testing.assert_allclose(anim.times, [0, 0.25, 0.5, 0.75, 1.0])
    np.testing.assert_allclose(anim.root_translation[2], [0.5, 1.0, 1.0])
    knee = np.degrees(quat.angle(anim.rotations[:, J["left_calf"]]))
    np.testing.assert_allclose(knee, [0, 22.5, 45, 67.5, 90], atol=1e-9)
    assert anim.fps == pytest.approx(4.0)


@needs_shared
def test_resample_real_motion_keeps_coinciding_frames() -> None:
    anim = retarget(read_bvh(MOTION / "cmu_131_01_walk.bvh"), MANNEQUIN)
    slow = resample(anim, 30.0)
    assert slow.n_frames == int(np.floor(anim.duration * 30 + 1e-9)) + 1
    # every 4th 120 fps frame is a 30 fps frame (up to float rounding of the frame time)
    k = np.arange(0, anim.n_frames, 4)[:slow.n_frames]
    dots = np.abs(np.sum(slow.rotations[:len(k)] * anim.rotations[k], axis=-1))
    np.testing.assert_allclose(dots, 1.0, atol=1e-6)


def test_animation_validates_and_is_read_only() -> None:
    anim = _two_frame_animation()
    assert not anim.rotations.flags.writeable and not anim.times.flags.writeable
    with pytest.raises(MotionError, match="rotations"):
        Animation(times=[0.0], rotations=np.zeros((1, 3, 4)), root_translation=np.zeros((1, 3)))
    with pytest.raises(MotionError, match="increase"):
        Animation(times=[0.0, 0.0], rotations=np.tile(quat.IDENTITY, (2, 19, 1)),
                  root_translation=np.zeros((2, 3)))
    with pytest.raises(MotionError, match="frame rate"):
        resample(anim, 0.0)


def test_schemes_cover_every_rig_joint() -> None:
    for name, table in SCHEMES.items():
        assert set(table) == set(JOINT_NAMES), name


def test_retarget_resamples_when_asked() -> None:
    m = synthetic_bvh("poser", frames=2)                 # 30 fps: 1/30 s long
    anim = retarget(m, MANNEQUIN, fps=60.0)
    assert anim.n_frames == 3 and anim.fps == pytest.approx(60.0)


def test_sample_between_frames_and_beyond_the_ends() -> None:
    anim = _two_frame_animation()
    rot, root = sample(anim, 0.5)
    assert rot.shape == (19, 4) and root.shape == (3,)
    assert np.degrees(quat.angle(rot[J["left_calf"]])) == pytest.approx(45.0)
    np.testing.assert_allclose(root, [0.5, 1.0, 1.0])
    rot, root = sample(anim, [-1.0, 5.0])
    np.testing.assert_allclose(root, [[0, 1, 0], [1, 1, 2]])
    assert np.degrees(quat.angle(rot[1, J["left_calf"]])) == pytest.approx(90.0)
