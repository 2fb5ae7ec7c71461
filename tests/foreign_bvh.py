"""BVH walks written the ways other mocap tools write them, for the retargeting tests.

``walk_bvh(...)`` makes a procedural 1.73 m walk (1.2 m/s forward, legs, knees and arms
swinging, trunk leaning 3 degrees forward) and writes it as another tool would:

- ``rest="tpose"``: the usual BVH, a T-pose in the OFFSETs, rotations relative to it;
- ``rest="line"``: every joint's frame has its x axis along its bone (Maya-style joint
  frames baked into the rotations), so with every rotation zero every bone points along +X
  and the rest pose is a line lying along the file's X axis;

in a world that is Y-up or Z-up and facing any axis (``up``, ``facing``), with joint names
from one of ``NAME_SCHEMES``.  ``truth_positions(...)`` gives the same walk's joint
positions in the file's world, so a test knows where every joint is.
"""
from __future__ import annotations

import numpy as np

from scanrig import quaternion as quat
from scanrig.io.bvh import BVHMotion, format_bvh, parse_bvh

#: role, parent role, T-pose offset (cm, Y up, facing +Z); End Sites in _ENDS
ROLES: tuple[tuple[str, str | None, tuple[float, float, float]], ...] = (
    ("hips", None, (0, 0, 0)), ("spine", "hips", (0, 10, -1)), ("chest", "spine", (0, 18, 0)),
    ("neck", "chest", (0, 22, 0)), ("head", "neck", (0, 10, 1)),
    ("l_clav", "chest", (3, 18, 0)), ("l_arm", "l_clav", (14, 0, 0)),
    ("l_fore", "l_arm", (28, 0, 0)), ("l_hand", "l_fore", (25, 0, 0)),
    ("r_clav", "chest", (-3, 18, 0)), ("r_arm", "r_clav", (-14, 0, 0)),
    ("r_fore", "r_arm", (-28, 0, 0)), ("r_hand", "r_fore", (-25, 0, 0)),
    ("l_up", "hips", (9, -6, 0)), ("l_leg", "l_up", (0, -42, 0)),
    ("l_foot", "l_leg", (0, -41, 0)), ("l_toe", "l_foot", (0, -6, 13)),
    ("r_up", "hips", (-9, -6, 0)), ("r_leg", "r_up", (0, -42, 0)),
    ("r_foot", "r_leg", (0, -41, 0)), ("r_toe", "r_foot", (0, -6, 13)),
)
_ENDS = {"head": (0, 18, 0), "l_hand": (15, 0, 0), "r_hand": (-15, 0, 0),
         "l_toe": (0, 0, 5), "r_toe": (0, 0, 5)}
#: the child that continues each joint's bone (the others branch off)
_BONE_CHILD = {"hips": "spine", "chest": "neck"}
#: the floor-to-hips height of the T-pose (6 + 42 + 41 + 6 cm)
HIPS_HEIGHT = 95.0
#: the body's height: hips + spine, chest, neck, head and the head's End Site
HEIGHT_CM = HIPS_HEIGHT + 10 + 18 + 22 + 10 + 18
WALK_SPEED_CM_S = 120.0

#: naming scheme -> role -> name ({S}: L / R, {Side}: Left / Right, {s}: l / r)
NAME_SCHEMES: dict[str, dict[str, str]] = {
    "suffix_L": dict(hips="Hips", spine="Spine", chest="Chest", neck="Neck", head="Head",
                     clav="Clavicle_{S}", arm="UpperArm_{S}", fore="LowerArm_{S}",
                     hand="Hand_{S}", up="UpperLeg_{S}", leg="LowerLeg_{S}", foot="Foot_{S}",
                     toe="Toes_{S}"),
    "dot_L": dict(hips="pelvis", spine="spine", chest="chest", neck="neck", head="head",
                  clav="shoulder.{S}", arm="upper_arm.{S}", fore="forearm.{S}",
                  hand="hand.{S}", up="thigh.{S}", leg="shin.{S}", foot="foot.{S}",
                  toe="toe.{S}"),
    "prefix_L_": dict(hips="Pelvis", spine="Spine1", chest="Spine2", neck="Neck", head="Head",
                      clav="{S}_Collar", arm="{S}_Shoulder", fore="{S}_Elbow",
                      hand="{S}_Wrist", up="{S}_Hip", leg="{S}_Knee", foot="{S}_Ankle",
                      toe="{S}_Foot"),
    "Left": dict(hips="Hips", spine="Spine", chest="Chest", neck="Neck", head="Head",
                 clav="{Side}Shoulder", arm="{Side}UpperArm", fore="{Side}LowerArm",
                 hand="{Side}Hand", up="{Side}UpLeg", leg="{Side}Leg", foot="{Side}Foot",
                 toe="{Side}Toe"),
    "ue4": dict(hips="pelvis", spine="spine_01", chest="spine_02", neck="neck_01", head="head",
                clav="clavicle_{s}", arm="upperarm_{s}", fore="lowerarm_{s}", hand="hand_{s}",
                up="thigh_{s}", leg="calf_{s}", foot="foot_{s}", toe="ball_{s}"),
    "biped": dict(hips="Bip01 Pelvis", spine="Bip01 Spine", chest="Bip01 Spine1",
                  neck="Bip01 Neck", head="Bip01 Head", clav="Bip01 {S} Clavicle",
                  arm="Bip01 {S} UpperArm", fore="Bip01 {S} Forearm", hand="Bip01 {S} Hand",
                  up="Bip01 {S} Thigh", leg="Bip01 {S} Calf", foot="Bip01 {S} Foot",
                  toe="Bip01 {S} Toe0"),
    "l": dict(hips="hip", spine="abdomen", chest="chest", neck="neck", head="head",
              clav="lclavicle", arm="lhumerus", fore="lradius", hand="lhand", up="lthigh",
              leg="lshin", foot="lfoot", toe="ltoes"),
}


def role_name(scheme: str, role: str) -> str:
    table = NAME_SCHEMES[scheme]
    if role[:2] in ("l_", "r_"):
        s = role[0]
        name = table[role[2:]].format(S=s.upper(), Side="Left" if s == "l" else "Right", s=s)
        return name if scheme != "l" else s + name[1:]
    return table[role]


#: world axes: up and facing -> the rotation from the canonical Y-up, +Z-facing world
def world_rotation(up: str, facing: str) -> np.ndarray:
    """(3, 3) rotation taking the canonical (+Y up, facing +Z, left +X) world to one whose up
    is ``up`` and facing ``facing`` (signed axes such as "z", "-y")."""
    def axis(name: str) -> np.ndarray:
        v = np.zeros(3)
        v["xyz".index(name[-1])] = -1.0 if name.startswith("-") else 1.0
        return v
    u, f = axis(up), axis(facing)
    if abs(u @ f) > 0.5:
        raise ValueError(f"up {up} and facing {facing} must be different axes")
    return np.stack([np.cross(u, f), u, f], axis=1)       # columns: images of x, y, z


def _walk_local(frames: int, fps: float) -> tuple[np.ndarray, np.ndarray]:
    """Canonical local rotations (F, J, 4) relative to the T-pose and root positions (F, 3)."""
    t = np.arange(frames) / fps
    phi = 2 * np.pi * t / 1.1
    names = [r for r, _, _ in ROLES]
    rot = np.tile(quat.IDENTITY, (frames, len(names), 1))

    def about(axis: str, deg) -> np.ndarray:
        v = {"x": [1.0, 0, 0], "y": [0, 1.0, 0], "z": [0, 0, 1.0]}[axis]
        return quat.from_axis_angle(np.tile(v, (frames, 1)), np.radians(deg))

    def put(role: str, q: np.ndarray) -> None:
        rot[:, names.index(role)] = q

    put("hips", about("y", 4 * np.sin(phi)))
    put("spine", quat.multiply(about("x", 3.0 + 0 * phi), about("y", -3 * np.sin(phi))))
    put("chest", about("y", -3 * np.sin(phi)))
    put("head", about("x", -3.0 + 0 * phi))
    for side, sign, shift in (("l", 1.0, 0.0), ("r", -1.0, np.pi)):
        p = phi + shift
        put(f"{side}_up", about("x", -25 * np.sin(p)))
        put(f"{side}_leg", about("x", 5 + 30 * (0.5 + 0.5 * np.sin(p + 1.5))))
        put(f"{side}_foot", about("x", -5 * np.sin(p)))
        arm_down = about("z", -sign * 80.0 + 0 * p)
        put(f"{side}_arm", quat.multiply(about("x", 20 * np.sin(p)), arm_down))
        put(f"{side}_fore", about("y", -sign * 15.0 + 0 * p))
    root = np.stack([0 * t, HIPS_HEIGHT - 1.5 + 1.5 * np.cos(2 * phi), WALK_SPEED_CM_S * t],
                    axis=1)
    return rot, root


def _frame_of(direction: np.ndarray) -> np.ndarray:
    """(4,) a rotation whose x axis is ``direction``."""
    x = direction / np.linalg.norm(direction)
    helper = np.array([0.0, 0.0, 1.0]) if abs(x[2]) < 0.9 else np.array([0.0, 1.0, 0.0])
    y = helper - (helper @ x) * x
    y /= np.linalg.norm(y)
    return quat.from_matrix(np.stack([x, y, np.cross(x, y)], axis=1))


def walk_bvh(*, rest: str = "line", up: str = "y", facing: str = "z", scheme: str = "suffix_L",
             frames: int = 67, fps: float = 30.0) -> BVHMotion:
    """The walk as a parsed BVH file (see the module docstring); centimetres."""
    names = [r for r, _, _ in ROLES]
    parent = [None if p is None else names.index(p) for _, p, _ in ROLES]
    offsets = np.array([o for _, _, o in ROLES], dtype=np.float64)
    local, root = _walk_local(frames, fps)
    # canonical world rotations
    world = np.empty_like(local)
    for j, p in enumerate(parent):
        world[:, j] = local[:, j] if p is None else quat.multiply(world[:, p], local[:, j])
    turn = world_rotation(up, facing)
    q_turn = quat.from_matrix(turn)
    ends_of = [j for j, n in enumerate(names) if n in _ENDS]
    end_offsets = np.array([_ENDS[names[j]] for j in ends_of], dtype=np.float64)
    if rest == "tpose":
        new_local = quat.multiply(quat.multiply(q_turn, local), quat.conjugate(q_turn))
        new_offsets = offsets @ turn.T
        new_ends = end_offsets @ turn.T
    elif rest == "line":
        bone = np.empty((len(names), 4))
        for j, n in enumerate(names):
            child = _BONE_CHILD.get(n) or next((c for c, p in zip(names, parent)
                                                if p == j), None)
            d = offsets[names.index(child)] if child else np.array(_ENDS[n], dtype=float)
            bone[j] = _frame_of(d)
        frame_world = quat.multiply(world, bone)                           # (F, J, 4)
        new_local = np.empty_like(local)
        new_offsets = np.zeros_like(offsets)
        for j, p in enumerate(parent):
            if p is None:
                new_local[:, j] = quat.multiply(q_turn, frame_world[:, j])
            else:
                new_local[:, j] = quat.multiply(quat.conjugate(frame_world[:, p]),
                                                frame_world[:, j])
                new_offsets[j] = quat.rotate(quat.conjugate(bone[p]), offsets[j])
        new_ends = np.array([quat.rotate(quat.conjugate(bone[j]), e)
                             for j, e in zip(ends_of, end_offsets)])
    else:
        raise ValueError(f"rest must be 'tpose' or 'line', got {rest!r}")
    root_channels = ("Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation",
                     "Yrotation")
    channels = [root_channels if p is None else ("Zrotation", "Xrotation", "Yrotation")
                for p in parent]
    data = np.concatenate([root @ turn.T] + [quat.to_euler(new_local[:, j], "ZXY")
                                             for j in range(len(names))], axis=1)
    motion = BVHMotion(names=[role_name(scheme, n) for n in names],
                       parents=[-1 if p is None else p for p in parent], offsets=new_offsets,
                       channels=channels, end_site_parents=ends_of,
                       end_site_offsets=new_ends, frame_time=1.0 / fps, frames=data)
    return parse_bvh(format_bvh(motion), name=f"walk_{rest}_{up}_{facing}_{scheme}.bvh")


def truth_positions(*, up: str = "y", facing: str = "z", frames: int = 67,
                    fps: float = 30.0) -> dict[str, np.ndarray]:
    """Role -> (F, 3) joint positions of the walk in the file's world (cm)."""
    canonical = walk_bvh(rest="tpose", up="y", facing="z", scheme="suffix_L", frames=frames,
                         fps=fps)
    _, pos, _ = canonical.forward_kinematics()
    turn = world_rotation(up, facing)
    return {r: pos[:, j] @ turn.T for j, (r, _, _) in enumerate(ROLES)}
