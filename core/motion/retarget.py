"""Retarget BVH motion capture onto the rig's 19-joint skeleton.

Method (direction transfer with initial-pose matching, after Oliveira et al. 2003):

1. **Joint map.**  Each rig joint is matched to a BVH joint through a name scheme (CMU 3ds Max,
   CMU MotionBuilder, ASF, Poser/BioVision, Mixamo, then a generic reading of side prefixes
   and suffixes and limb words with the trunk taken from the hierarchy, :func:`match_generic`;
   the scheme mapping most rig joints wins, a named one on a tie, names compared
   case-insensitively with any ``namespace:`` prefix dropped) or a user map.
2. **Reference pose, axes and scale read from the file, never assumed**
   (:func:`mocap_reference`).  The reference pose is the BVH rest (every rotation zero) when
   it stands and the motion stands along its up; otherwise (a rest with every bone along one
   axis, a rest lying in a Z-up world) the first frame that stands along the motion's mean
   up.  It gives the subject's up and left (left hip and shoulder minus right), each
   snapped to the nearest signed file axis (a file's floor is level in its own axes), and
   so its facing (left x up); these define the rotation into the internal frame (+X left,
   +Y up, +Z facing).  Lengths scale by rig leg / mocap leg (thigh + shin).
3. **Initial-pose matching.**  For every rig bone, ``A`` is the shortest-arc rotation taking the
   mocap's bone direction in the reference pose onto the scan's rest bone direction.  The
   mocap's bone for a rig bone runs from the BVH joint mapped to the rig joint to the BVH
   joint mapped to the rig's next mapped joint down the chain (several BVH spine joints may
   collapse into one rig bone).
4. **Per frame**, each mocap bone's world rotation relative to the reference pose is
   ``W = S @ G``: ``G`` is the world rotation of the last BVH joint on that bone, which
   carries the twist, and ``S`` the small swing that makes the bone point exactly along the
   animated mocap bone (leaf bones: ``W = G`` of their own joint).  Then, relative to the
   rig's rest:

   - limbs and spine (ABSOLUTE_JOINTS: upper and lower arms, thighs, shins, lower and upper
     trunk, neck) take ``Q = W @ inverse(A)``: the world-space bone direction of the mocap
     is transferred, twist included (the paper's initial-pose matching);
   - the hips take the BVH root's ``W`` with ``A`` matched on the hip line and spine
     together;
   - head, hands and feet take the mocap's joint angle relative to their parent bone,
     ``Q = Q_parent @ inverse(W_parent) @ W``, so where a skeleton puts its wrist, toe or
     skull point does not bend the scan;
   - clavicles (SWING_ONLY_JOINTS) take the minimal rotation of the mocap clavicle relative
     to its parent bone, without twist;
   - a rig joint with no BVH counterpart keeps its parent's rotation (local identity).

   Local rotations are ``inverse(Q_parent) @ Q``.
5. **Root.**  The hips follow the BVH root scaled by the leg ratio: horizontally from the
   rig's rest position (the motion's first frame starts there); vertically the hip joints
   ride as high above the rig's rest ankles as the BVH's hip joints ride above its standing
   ankle height (5th percentile over frames), so the feet stay on the floor whatever the two
   pelvises look like.
"""
from __future__ import annotations

import json
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Mapping, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from scanrig import quaternion as quat
from scanrig.arrays import readonly
from scanrig.errors import MotionError, ScanFileNotFound
from scanrig.io.bvh import BVHMotion
from scanrig.skeleton_def import BONE_TAIL, JOINT_INDEX, JOINT_NAMES, JOINT_PARENT_INDEX

__all__ = ["RestSkeleton", "Animation", "SCHEMES", "ABSOLUTE_JOINTS", "SWING_ONLY_JOINTS",
           "REQUIRED_JOINTS", "JointMatch", "name_parts", "match_generic", "load_joint_map",
           "match_joints", "STANDING_SPINE_LEG_DEG", "STANDING_SQUARE_DEG", "STANDING_UP_DEG",
           "REST_FRAMES_SHARE", "MocapReference", "mocap_reference", "mocap_axes", "retarget",
           "sample", "resample", "pose_joints", "pose_tails"]

# ============================================================================ values
@dataclass(frozen=True)
class RestSkeleton:
    """The rig's rest skeleton, internal frame.

    Parameters
    ----------
    joints : (19, 3) float64
        Joint positions, JOINT_NAMES order (stored read-only).
    tails : (19, 3) float64
        Each bone's end: its child joint, or head_top / fingertip / toe (stored read-only).

    Raises
    ------
    MotionError
        For arrays of another shape, or with non-finite values.
    """
    joints: NDArray[np.float64]
    tails: NDArray[np.float64]

    def __post_init__(self) -> None:
        for name in ("joints", "tails"):
            a = np.asarray(getattr(self, name), dtype=np.float64)
            if a.shape != (len(JOINT_NAMES), 3) or not np.all(np.isfinite(a)):
                raise MotionError(f"a rest skeleton needs {name} of shape (19, 3) with finite "
                                  f"values, got shape {a.shape}")
            object.__setattr__(self, name, readonly(a, np.float64))

    @classmethod
    def from_rig(cls, rig) -> "RestSkeleton":
        """The rest skeleton of a rig.

        Parameters
        ----------
        rig : Rig
            Anything with ``joints`` and ``tails`` (19, 3) (a :class:`scanrig.rig.Rig`).

        Returns
        -------
        RestSkeleton
            Its joints and tails.
        """
        return cls(joints=rig.joints, tails=rig.tails)

    @classmethod
    def from_positions(cls, positions: Mapping[str, Sequence[float]], *,
                       hand_length: float = 0.18) -> "RestSkeleton":
        """A rest skeleton from named positions.

        Parameters
        ----------
        positions : mapping of str to (3,) float
            Internal frame: the 19 joints plus ``head_top``, ``left_toe`` and ``right_toe``;
            a ``*_fingertip`` if given.
        hand_length : float
            Without a fingertip, the hand's tail continues the forearm by this many metres.

        Returns
        -------
        RestSkeleton
            Other bones end at their child joint.

        Raises
        ------
        MotionError
            When a needed position is missing.
        """
        missing = [n for n in JOINT_NAMES + ("head_top", "left_toe", "right_toe")
                   if n not in positions]
        if missing:
            raise MotionError(f"a rest skeleton needs positions of {', '.join(missing)}")
        joints = np.array([positions[n] for n in JOINT_NAMES], dtype=np.float64)
        tails = np.empty_like(joints)
        for i, n in enumerate(JOINT_NAMES):
            t = BONE_TAIL[n]
            if t in positions:
                tails[i] = positions[t]
            elif t.endswith("_fingertip"):
                side = t.split("_")[0]
                fore = joints[i] - joints[JOINT_INDEX[f"{side}_lowerarm"]]
                tails[i] = joints[i] + hand_length * fore / max(np.linalg.norm(fore), 1e-12)
            else:
                raise MotionError(f"a rest skeleton needs the position of {t}")
        return cls(joints=joints, tails=tails)


@dataclass(frozen=True)
class Animation:
    """Motion on the rig's skeleton.

    The arrays are stored read-only, the rotations normalised.

    Parameters
    ----------
    times : (F,) float64
        Seconds, strictly increasing, starting at 0.
    rotations : (F, 19, 4) float64
        Unit quaternions (x, y, z, w): each joint's local rotation relative to the rig's rest
        pose, in its parent's rest frame (rest frames are world-aligned).
    root_translation : (F, 3) float64
        The hips joint's position, metres, internal frame.
    joint_names : tuple of str
        The 19 JOINT_NAMES the second axis of ``rotations`` follows.

    Raises
    ------
    MotionError
        For arrays whose shapes do not fit together, or times that do not increase.
    """
    times: NDArray[np.float64]
    rotations: NDArray[np.float64]
    root_translation: NDArray[np.float64]
    joint_names: tuple = field(default=JOINT_NAMES)

    def __post_init__(self) -> None:
        t = np.asarray(self.times, dtype=np.float64).reshape(-1)
        r = np.asarray(self.rotations, dtype=np.float64)
        p = np.asarray(self.root_translation, dtype=np.float64)
        f = len(t)
        if r.shape != (f, len(self.joint_names), 4) or p.shape != (f, 3):
            raise MotionError(f"an animation of {f} frames needs rotations ({f}, "
                              f"{len(self.joint_names)}, 4) and root_translation ({f}, 3), "
                              f"got {r.shape} and {p.shape}")
        if f > 1 and not np.all(np.diff(t) > 0):
            raise MotionError("animation times must increase strictly")
        object.__setattr__(self, "times", readonly(t, np.float64))
        object.__setattr__(self, "rotations", readonly(quat.normalize(r), np.float64))
        object.__setattr__(self, "root_translation", readonly(p, np.float64))
        object.__setattr__(self, "joint_names", tuple(self.joint_names))

    @property
    def n_frames(self) -> int:
        """F, the number of frames."""
        return len(self.times)

    @property
    def duration(self) -> float:
        """Seconds from the first frame to the last (0 without frames)."""
        return float(self.times[-1] - self.times[0]) if len(self.times) else 0.0

    @property
    def fps(self) -> float:
        """Frames per second (from the median frame step; 0 for a single frame)."""
        return float(1.0 / np.median(np.diff(self.times))) if len(self.times) > 1 else 0.0


# ======================================================================= name schemes
def _sided(table: Mapping[str, Sequence[str]]) -> dict[str, tuple[str, ...]]:
    """Expand '{side}' rig names into left and right entries; in the BVH names '{Side}' becomes
    Left / Right, '{s}' l / r."""
    out: dict[str, tuple[str, ...]] = {}
    for rig, names in table.items():
        if "{side}" not in rig:
            out[rig] = tuple(names)
            continue
        for side, word, letter in (("left", "Left", "l"), ("right", "Right", "r")):
            out[rig.format(side=side)] = tuple(
                n.format(Side=word, s=letter) for n in names)
    return out


#: scheme name -> rig joint -> BVH joint names to try, first found wins
SCHEMES: dict[str, dict[str, tuple[str, ...]]] = {
    # CMU, 3ds Max release (cgspeed): Hips, LHipJoint, LeftHip, LeftKnee, LeftAnkle, lowerback,
    # Chest, Chest2, lowerneck, Neck, Head, LeftCollar, LeftShoulder, LeftElbow, LeftWrist
    # (older releases: LowerBack, Spine, Spine1, Neck, Neck1, Head, LeftArm, LeftForeArm)
    "cmu_3dsmax": _sided({
        "hips": ["Hips"], "lowertrunk": ["Chest", "Spine"], "uppertrunk": ["Chest2", "Spine1"],
        "neck": ["Neck1", "Neck"], "head": ["Head"],
        "{side}_shoulder": ["{Side}Collar", "{Side}Shoulder"],
        "{side}_upperarm": ["{Side}Arm", "{Side}Shoulder"],
        "{side}_lowerarm": ["{Side}ForeArm", "{Side}Elbow"],
        "{side}_hand": ["{Side}Wrist", "{Side}Hand"],
        "{side}_thigh": ["{Side}Hip"], "{side}_calf": ["{Side}Knee"],
        "{side}_foot": ["{Side}Ankle"]}),
    # CMU, MotionBuilder release: Hips, LHipJoint, LeftUpLeg, LeftLeg, LeftFoot, LowerBack,
    # Spine, Spine1, Neck, Neck1, Head, LeftShoulder, LeftArm, LeftForeArm, LeftHand
    "cmu_motionbuilder": _sided({
        "hips": ["Hips"], "lowertrunk": ["Spine"], "uppertrunk": ["Spine1"],
        "neck": ["Neck1", "Neck"], "head": ["Head"],
        "{side}_shoulder": ["{Side}Shoulder"], "{side}_upperarm": ["{Side}Arm"],
        "{side}_lowerarm": ["{Side}ForeArm"], "{side}_hand": ["{Side}Hand"],
        "{side}_thigh": ["{Side}UpLeg"], "{side}_calf": ["{Side}Leg"],
        "{side}_foot": ["{Side}Foot"]}),
    # ASF (Acclaim) names as CMU's and ACCAD's converters write them
    "asf": _sided({
        "hips": ["root", "hip", "hips"], "lowertrunk": ["upperback", "lowerback"],
        "uppertrunk": ["thorax"], "neck": ["lowerneck", "neck"], "head": ["head"],
        "{side}_shoulder": ["{s}clavicle", "{s}shoulderjoint", "{s}shoulder"],
        "{side}_upperarm": ["{s}humerus"], "{side}_lowerarm": ["{s}radius"],
        "{side}_hand": ["{s}wrist", "{s}hand"],
        "{side}_thigh": ["{s}femur"], "{side}_calf": ["{s}tibia"], "{side}_foot": ["{s}foot"]}),
    # Poser / BioVision
    "poser": _sided({
        "hips": ["hip"], "lowertrunk": ["abdomen"], "uppertrunk": ["chest"],
        "neck": ["neck"], "head": ["head"],
        "{side}_shoulder": ["{s}Collar"], "{side}_upperarm": ["{s}Shldr"],
        "{side}_lowerarm": ["{s}ForeArm"], "{side}_hand": ["{s}Hand"],
        "{side}_thigh": ["{s}Thigh"], "{side}_calf": ["{s}Shin"], "{side}_foot": ["{s}Foot"]}),
    # Mixamo: mixamorig:Hips, Spine, Spine1, Spine2, Neck, Head, LeftShoulder, LeftArm, ...
    "mixamo": _sided({
        "hips": ["mixamorig:Hips"], "lowertrunk": ["mixamorig:Spine1", "mixamorig:Spine"],
        "uppertrunk": ["mixamorig:Spine2"], "neck": ["mixamorig:Neck"],
        "head": ["mixamorig:Head"],
        "{side}_shoulder": ["mixamorig:{Side}Shoulder"], "{side}_upperarm": ["mixamorig:{Side}Arm"],
        "{side}_lowerarm": ["mixamorig:{Side}ForeArm"], "{side}_hand": ["mixamorig:{Side}Hand"],
        "{side}_thigh": ["mixamorig:{Side}UpLeg"], "{side}_calf": ["mixamorig:{Side}Leg"],
        "{side}_foot": ["mixamorig:{Side}Foot"]}),
}

#: rig bones that take the mocap's world direction (initial-pose matching: an A-pose scan's
#: arms go horizontal on a T-pose frame); the other bones take the mocap's joint angle
#: relative to their parent bone, so definitional differences between skeletons (where a
#: skeleton puts its clavicle, neck, wrist or toe point) do not bend the scan
ABSOLUTE_JOINTS: tuple[str, ...] = tuple(
    f"{side}_{bone}" for side in ("left", "right")
    for bone in ("upperarm", "lowerarm", "thigh", "calf")) + ("lowertrunk", "uppertrunk", "neck")

#: rig bones that take only the swing of the mocap bone relative to its parent bone, no twist:
#: clavicles barely twist, and some skeletons (ACCAD's) reach their rest arm through a half
#: turn of the shoulder joint that would wring the scan's shoulder
SWING_ONLY_JOINTS: tuple[str, ...] = ("left_shoulder", "right_shoulder")

#: rig joints the retargeter cannot do without; the others follow their parent if unmapped
REQUIRED_JOINTS: tuple[str, ...] = tuple(
    n for n in JOINT_NAMES if n not in ("lowertrunk", "uppertrunk", "neck", "left_shoulder",
                                        "right_shoulder", "left_hand", "right_hand"))


def _key(name: str) -> str:
    return name.rsplit(":", 1)[-1].strip().lower()


@dataclass(frozen=True)
class JointMatch:
    """Which BVH joint drives each rig joint.

    Parameters
    ----------
    scheme : str
        The name scheme used (a key of SCHEMES or ``"generic"``; ``"user"`` if a user map
        decided every joint, ``"user+SCHEME"`` if it decided some).
    mapping : dict of str to int
        Rig joint name -> BVH joint index, only for mapped rig joints.
    """
    scheme: str
    mapping: dict

    def bvh_name(self, motion: BVHMotion, rig_joint: str) -> str | None:
        """The BVH joint that drives a rig joint.

        Parameters
        ----------
        motion : BVHMotion
            The motion this match was made for.
        rig_joint : str
            A rig joint name.

        Returns
        -------
        str or None
            The BVH joint's name, None if the rig joint is not mapped.
        """
        i = self.mapping.get(rig_joint)
        return None if i is None else motion.names[i]


def _apply_scheme(names: Sequence[str], table: Mapping[str, Sequence[str]]
                  ) -> tuple[dict[str, int], int]:
    by_key: dict[str, int] = {}
    for i, n in enumerate(names):
        by_key.setdefault(_key(n), i)
    exact = {n: i for i, n in enumerate(names)}
    used: set[int] = set()
    out: dict[str, int] = {}
    n_exact = 0
    for rig in JOINT_NAMES:
        for cand in table.get(rig, ()):
            i = exact.get(cand, by_key.get(_key(cand)))
            if i is not None and i not in used:
                out[rig] = i
                used.add(i)
                n_exact += cand in exact
                break
    return out, n_exact


# ===================================================================== generic names
#: side words, as a whole name token at the start or the end (Left, L_, _L, .L, l)
_SIDE_WORDS = {"left": "left", "right": "right", "l": "left", "r": "right"}
_CAMEL = re.compile(r"[A-Z]+(?=[A-Z][a-z])|[A-Z]?[a-z]+|[A-Z]+|\d+")
#: limb part words (a joint name without its side, lower case, separators dropped)
_PART_WORDS: dict[str, frozenset[str]] = {
    "clavicle": frozenset({"clavicle", "collar", "clav", "collarbone", "scapula"}),
    "shoulder": frozenset({"shoulder"}),
    "upperarm": frozenset({"upperarm", "uparm", "arm", "humerus", "shldr"}),
    "lowerarm": frozenset({"forearm", "lowerarm", "loarm", "elbow", "radius"}),
    "wrist": frozenset({"wrist"}),
    "hand": frozenset({"hand"}),
    "hip": frozenset({"hip"}),
    "thigh": frozenset({"upleg", "upperleg", "thigh", "femur"}),
    "leg": frozenset({"leg"}),
    "calf": frozenset({"lowerleg", "loleg", "shin", "calf", "knee", "tibia"}),
    "ankle": frozenset({"ankle"}),
    "foot": frozenset({"foot"}),
    "toe": frozenset({"toe", "toes", "toebase"}),
}
_ALL_PARTS = frozenset().union(*_PART_WORDS.values())


def name_parts(name: str) -> tuple[str | None, str]:
    """The side ("left", "right" or None) and the part word of a BVH joint name.

    The name is split at separators (space _ . - |) and camel case after dropping a
    ``namespace:`` and a 3ds Max ``Bip01`` prefix; a side word (left, right, l, r) as the first
    or last piece is the side, the rest joined in lower case the part word: ``LeftUpLeg``,
    ``L_UpLeg``, ``upLeg_L``, ``UpLeg.L``, ``Bip01 L UpLeg`` all give ("left", "upleg").  A name
    in one lower-case piece starting with l or r followed by a limb part word (``lfemur``,
    ``rShldr``) is sided too.

    Parameters
    ----------
    name : str
        A BVH joint name.

    Returns
    -------
    side : str or None
        ``"left"``, ``"right"`` or None.
    part : str
        The part word, lower case.
    """
    key = name.rsplit(":", 1)[-1].strip()
    tokens = [t.lower() for chunk in re.split(r"[\s_.\-|]+", key) for t in _CAMEL.findall(chunk)]
    if tokens[:1] == ["bip"]:
        tokens = tokens[1:]
        while tokens and tokens[0].isdigit():
            tokens = tokens[1:]
    side = None
    while len(tokens) > 2 and tokens[-1].isdigit() and tokens[-2] in _SIDE_WORDS:
        tokens = tokens[:-1]                         # Blender's copies: hand.L.001
    if len(tokens) > 1 and tokens[0] in _SIDE_WORDS:
        side, tokens = _SIDE_WORDS[tokens[0]], tokens[1:]
    elif len(tokens) > 1 and tokens[-1] in _SIDE_WORDS:
        side, tokens = _SIDE_WORDS[tokens[-1]], tokens[:-1]
    word = "".join(tokens)
    if side is None and word[:1] in ("l", "r") and word[1:] in _ALL_PARTS:
        side, word = _SIDE_WORDS[word[0]], word[1:]
    return side, word


def _ancestors(parents: NDArray[np.int64], j: int) -> list[int]:
    """j, its parent, ... up to the root."""
    out = [j]
    while parents[out[-1]] >= 0:
        out.append(int(parents[out[-1]]))
    return out


def _common_ancestor(parents: NDArray[np.int64], joints: Sequence[int]) -> int:
    common = set(_ancestors(parents, joints[0]))
    for j in joints[1:]:
        common &= set(_ancestors(parents, j))
    return max(common)                   # hierarchy order: the deepest common ancestor


def match_generic(motion: BVHMotion) -> dict[str, int]:
    """Rig joints mapped by limb part words (:func:`name_parts`) and the hierarchy.

    Limbs, per side: upper arm from UpperArm / Arm / Humerus / Shldr, else Shoulder; clavicle
    from Clavicle / Collar, else Shoulder when an arm word took the upper arm; forearm from
    ForeArm / LowerArm / Elbow / Radius; hand from Wrist, else Hand; thigh from UpLeg /
    UpperLeg / Thigh / Femur, else Hip; shin from LowerLeg / Shin / Calf / Knee / Tibia, else
    Leg; foot from Ankle, else Foot (toes are not rig joints).  Trunk, by the hierarchy: head is
    the first unsided joint called Head; hips the deepest common ancestor of the head and the
    two thighs; the upper trunk the spine joint (Spine*, Chest, ... between hips and head)
    where the arms branch off (its parent if that joint is a Neck), the lower trunk the spine
    joint below it, the neck the first Neck* joint above it (else the next joint).

    Parameters
    ----------
    motion : BVHMotion
        The motion whose joint names and hierarchy are read.

    Returns
    -------
    dict of str to int
        Rig joint -> BVH joint index, only for what it found.
    """
    parts = [name_parts(n) for n in motion.names]
    out: dict[str, int] = {}

    def find(side: str | None, kind: str) -> int | None:
        words = _PART_WORDS[kind]
        return next((j for j, (sd, w) in enumerate(parts) if sd == side and w in words), None)

    for side in ("left", "right"):
        upper, clav = find(side, "upperarm"), find(side, "clavicle")
        if upper is None:
            upper = find(side, "shoulder")
        elif clav is None:
            clav = find(side, "shoulder")
        thigh = find(side, "thigh")
        thigh = find(side, "hip") if thigh is None else thigh
        calf = find(side, "calf")
        calf = find(side, "leg") if calf is None and thigh is not None else calf
        wrist, ankle = find(side, "wrist"), find(side, "ankle")
        found = {"shoulder": clav, "upperarm": upper, "lowerarm": find(side, "lowerarm"),
                 "hand": wrist if wrist is not None else find(side, "hand"),
                 "thigh": thigh, "calf": calf,
                 "foot": ankle if ankle is not None else find(side, "foot")}
        out.update({f"{side}_{k}": j for k, j in found.items() if j is not None})
    out.update(_generic_trunk(motion, parts, out))
    used: dict[int, str] = {}
    for rig in JOINT_NAMES:                  # one BVH joint drives one rig joint at most
        if rig in out and out[rig] in used:
            del out[rig]
        elif rig in out:
            used[out[rig]] = rig
    return out


def _generic_trunk(motion: BVHMotion, parts: Sequence[tuple[str | None, str]],
                   limbs: Mapping[str, int]) -> dict[str, int]:
    """Hips, spine, neck and head by the hierarchy (see :func:`match_generic`)."""
    head = next((j for j, (sd, w) in enumerate(parts) if sd is None and w == "head"), None)
    if head is None or "left_thigh" not in limbs or "right_thigh" not in limbs:
        return {}
    par = motion.parents
    hips = _common_ancestor(par, [head, limbs["left_thigh"], limbs["right_thigh"]])
    out = {"hips": hips, "head": head}
    above = _ancestors(par, head)
    path = above[1:above.index(hips)][::-1] if hips in above else []    # hips (excl.) -> head
    arms = [limbs.get(f"{sd}_shoulder", limbs.get(f"{sd}_upperarm")) for sd in ("left", "right")]
    if not path or None in arms:
        return out
    branch = _common_ancestor(par, arms)
    if branch not in path:
        return out
    i = path.index(branch)
    if parts[branch][1].startswith("neck"):
        out["neck"] = branch
        i -= 1
    else:
        neck = next((j for j in path[i + 1:] if parts[j][1].startswith("neck")),
                    path[i + 1] if i + 1 < len(path) else None)
        if neck is not None:
            out["neck"] = neck
    if i >= 0:
        out["uppertrunk"] = path[i]
        if i >= 1:
            out["lowertrunk"] = path[i - 1]
    return out


def load_joint_map(path: str | os.PathLike) -> dict[str, str | None]:
    """Read a user joint map.

    Parameters
    ----------
    path : str or os.PathLike
        A JSON file ``{rig_joint: bvh_joint}`` (``null`` to leave a rig joint unmapped).

    Returns
    -------
    dict of str to str or None
        The map, as in the file (names are checked by :func:`match_joints`).

    Raises
    ------
    ScanFileNotFound
        If the file does not exist.
    MotionError
        If it is not such a JSON object.
    """
    p = Path(path)
    if not p.is_file():
        raise ScanFileNotFound(f"joint map file not found: {p}")
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise MotionError(f"{p.name}: expected a JSON object {{rig_joint: bvh_joint}}, "
                          f"got invalid JSON ({exc})") from None
    if not isinstance(data, dict) or not all(
            isinstance(k, str) and (v is None or isinstance(v, str)) for k, v in data.items()):
        raise MotionError(f"{p.name}: expected a JSON object mapping rig joint names to BVH "
                          "joint names (strings or null)")
    return data


def match_joints(motion: BVHMotion, *, joint_map: Mapping[str, str | None] | None = None
                 ) -> JointMatch:
    """Map rig joints onto the BVH's joints.

    Every scheme of SCHEMES and :func:`match_generic` is tried; the one mapping most rig
    joints wins (then the most exact names; a named scheme wins a tie with the generic one).

    Parameters
    ----------
    motion : BVHMotion
        The motion.
    joint_map : mapping of str to str or None, optional
        User map rig joint -> BVH joint name (None: leave unmapped); its entries win, the
        best name scheme fills in the rest.

    Returns
    -------
    JointMatch
        The scheme used and the mapping.

    Raises
    ------
    MotionError
        Naming the rig joints of REQUIRED_JOINTS that could not be mapped, or a user entry
        naming a rig or BVH joint that does not exist.
    """
    best_name, best, best_score = "none", {}, (-1, -1)
    for name, table in SCHEMES.items():
        mapping, n_exact = _apply_scheme(motion.names, table)
        score = (len(mapping), n_exact)
        if score > best_score:
            best_name, best, best_score = name, mapping, score
    generic = match_generic(motion)
    if (len(generic), -1) > best_score:               # a named scheme wins a tie
        best_name, best, best_score = "generic", generic, (len(generic), -1)
    mapping = dict(best)
    scheme = best_name
    if joint_map:
        unknown = [k for k in joint_map if k not in JOINT_INDEX]
        if unknown:
            raise MotionError(f"joint map names unknown rig joints {', '.join(unknown)}: rig "
                              f"joints are {', '.join(JOINT_NAMES)}")
        for rig, bvh_name in joint_map.items():
            mapping.pop(rig, None)
            if bvh_name is not None:
                if bvh_name not in motion.names:
                    raise MotionError(f"joint map sends {rig} to {bvh_name!r}, which the BVH "
                                      f"does not have; its joints are {', '.join(motion.names)}")
                i = motion.names.index(bvh_name)
                for other in [k for k, v in mapping.items() if v == i]:
                    del mapping[other]          # the user's word wins over the scheme's
                mapping[rig] = i
        scheme = "user" if all(j in joint_map for j in JOINT_NAMES) else f"user+{best_name}"
    missing = [j for j in REQUIRED_JOINTS if j not in mapping]
    if missing:
        raise MotionError(
            f"cannot map rig joints {', '.join(missing)} onto the BVH skeleton (best name "
            f"scheme: {best_name}); its joints are {', '.join(motion.names)}; give a joint "
            "map file {rig_joint: bvh_joint} (scanrig animate --joint-map FILE)")
    return JointMatch(scheme=scheme, mapping=mapping)


# ========================================================================= geometry
def _unit(v: NDArray[np.float64]) -> NDArray[np.float64]:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.where(n > 1e-12, n, 1.0)


def _triad(primary: np.ndarray, secondary: np.ndarray) -> np.ndarray:
    """(3, 3) rotation whose columns are x along ``primary`` and y along the part of
    ``secondary`` perpendicular to it."""
    x = _unit(primary)
    y = _unit(secondary - np.dot(secondary, x) * x)
    return np.stack([x, y, np.cross(x, y)], axis=1)


def _snap(v: np.ndarray) -> np.ndarray:
    """The signed coordinate axis nearest to direction v: (3,) float64."""
    out = np.zeros(3)
    i = int(np.argmax(np.abs(v)))
    out[i] = np.sign(v[i])
    return out


#: a pose stands when its head-to-hips and feet-to-hips directions are at least this far
#: apart (a straight body: 180; the shared files' rest poses: 176-178; a crouch: ~120)
STANDING_SPINE_LEG_DEG = 150.0
#: ... and its left-right line (hips and shoulders) is within this of square to its up
STANDING_SQUARE_DEG = 30.0
#: ... and, for a frame, its up is within this of the motion's up
STANDING_UP_DEG = 30.0
#: the rest is the reference when at least this share of the frames (and one) stand along
#: its up: mocap clips start or end standing, while a rest lying in a Z-up world never has
#: the body along its up (a clip that never stands up, a crawl, is read the same way)
REST_FRAMES_SHARE = 0.05


@dataclass(frozen=True)
class MocapReference:
    """The BVH pose the rig's rest pose is matched to, and the BVH's axes.

    The arrays are stored read-only.

    Parameters
    ----------
    source : str
        ``"rest"`` (every rotation zero) or ``"frame N"`` (0-based).
    reason : str
        One line saying why that pose was taken.
    axes : (3, 3) float64
        Rotation, BVH axes -> internal frame (rows: the subject's left, up, facing).
    rotations : (J, 4) float64
        The world rotation of every BVH joint in that pose (identity for the rest).
    positions : (J, 3) float64
        Joint positions in that pose, BVH axes and units.
    end_positions : (E, 3) float64
        End Site positions in that pose.
    """
    source: str
    reason: str
    axes: NDArray[np.float64]
    rotations: NDArray[np.float64]
    positions: NDArray[np.float64]
    end_positions: NDArray[np.float64]

    def __post_init__(self) -> None:
        for name in ("axes", "rotations", "positions", "end_positions"):
            object.__setattr__(self, name, readonly(getattr(self, name), np.float64))

    @property
    def frame(self) -> int | None:
        """The frame index, or None for the rest pose."""
        return None if self.source == "rest" else int(self.source.split()[1])


def _standing(points: NDArray[np.float64], m: Mapping[str, int]
              ) -> tuple[NDArray[np.bool_], NDArray[np.float64], NDArray[np.float64]]:
    """Per pose (..., J, 3): whether the body stands straight (head and feet on opposite
    sides of the hips, left-right line square to the body's up), its up (feet to head) and
    its left-right vector (unit hip line + unit shoulder line)."""
    hips = points[..., m["hips"], :]
    head = points[..., m["head"], :]
    feet = (points[..., m["left_foot"], :] + points[..., m["right_foot"], :]) / 2.0
    up = head - feet
    left = _unit(points[..., m["left_thigh"], :] - points[..., m["right_thigh"], :]) + \
        _unit(points[..., m["left_upperarm"], :] - points[..., m["right_upperarm"], :])
    cos_body = np.sum(_unit(head - hips) * _unit(feet - hips), axis=-1)
    cos_square = np.abs(np.sum(_unit(left) * _unit(up), axis=-1))
    ok = (cos_body <= np.cos(np.radians(STANDING_SPINE_LEG_DEG))) & \
        (cos_square <= np.sin(np.radians(STANDING_SQUARE_DEG))) & \
        (np.linalg.norm(left, axis=-1) > 1e-6) & (np.linalg.norm(up, axis=-1) > 1e-9)
    return ok, up, left


def mocap_reference(motion: BVHMotion, match: JointMatch, *, kinematics=None
                    ) -> MocapReference:
    """Choose the BVH pose the rig's rest is matched to, and read the BVH's axes from it.

    A pose *stands* when its head and feet lie on opposite sides of its hips (at least
    STANDING_SPINE_LEG_DEG apart) and its left-right line (hips and shoulders) is square to
    its feet-to-head direction (within STANDING_SQUARE_DEG).

    1. The rest (all rotations zero: a T-pose or any standing pose written in the offsets)
       is the reference if it stands and the motion stands along its up (the file axis
       nearest its hips-to-head direction, within STANDING_UP_DEG) in at least
       REST_FRAMES_SHARE of the frames.  Up is that axis.
    2. Otherwise (a rest with every bone along one axis, or a rest lying in a Z-up world)
       up is the file axis nearest the mean feet-to-head direction over all frames (a file's
       floor is level in its own axes), and the reference is the first frame that stands
       along it; failing that, the frame whose feet-to-head direction is nearest it.
    3. Left is the horizontal file axis nearest the reference pose's left-minus-right hip and
       shoulder lines; facing is left x up.  A subject turned or leaning in the reference pose
       is taken care of bone by bone (the hips take the reference pose's own pelvis frame).

    Parameters
    ----------
    motion : BVHMotion
        The motion.
    match : JointMatch
        Its joint match (:func:`match_joints`); hips, head, thighs, feet and upper arms are
        used.
    kinematics : tuple of ndarray, optional
        ``motion.forward_kinematics()``, if already computed.

    Returns
    -------
    MocapReference
        The pose, why it was taken, and the BVH's axes.

    Raises
    ------
    MotionError
        For a degenerate reference pose: its head at its feet, or its left and right joints
        on its spine.
    """
    m = match.mapping
    rot, pos, ends = kinematics if kinematics is not None else motion.forward_kinematics()
    _, rest, rest_ends = motion.forward_kinematics(rest=True)
    frames_ok, frames_up, _ = _standing(pos, m)
    rest_ok, _, _ = _standing(rest[0], m)
    rest_spine = rest[0, m["head"]] - rest[0, m["hips"]]
    rest_axis = _snap(rest_spine)
    cos_up = np.cos(np.radians(STANDING_UP_DEG))
    with_rest = frames_ok & (np.sum(_unit(frames_up) * rest_axis, axis=-1) >= cos_up)
    if rest_ok and np.count_nonzero(with_rest) >= max(1.0, REST_FRAMES_SHARE * len(pos)):
        source, reason = "rest", "the rest pose stands, and so does the motion along its up"
        points, end_points = rest[0], rest_ends[0]
        world = np.tile(quat.IDENTITY, (len(points), 1))
        up = rest_axis
    else:
        mean_up = np.mean(_unit(frames_up), axis=0)
        motion_up = _snap(mean_up) if np.linalg.norm(mean_up) > 1e-9 else rest_axis
        along = np.sum(_unit(frames_up) * motion_up, axis=-1)
        good = np.flatnonzero(frames_ok & (along >= cos_up))
        f = int(good[0]) if len(good) else int(np.argmax(along))
        why = "the rest pose does not stand" if not rest_ok else \
            "the rest pose stands along another axis than the motion"
        source = f"frame {f}"
        reason = (f"{why}; frame {f} is the first that stands" if len(good) else
                  f"{why} and no frame stands; frame {f} is the most upright")
        points, end_points, world = pos[f], ends[f], rot[f]
        up = motion_up
        if np.linalg.norm(frames_up[f]) < 1e-9:
            raise MotionError("the BVH reference pose is degenerate: its head is at its feet")
    _, _, left = _standing(points, m)
    left = left - np.dot(left, up) * up
    if np.linalg.norm(left) < 1e-9:
        raise MotionError("the BVH reference pose has its left and right joints on its spine "
                          f"({source}): cannot tell which way it faces")
    left = _snap(left)
    return MocapReference(source=source, reason=reason,
                          axes=np.stack([left, up, np.cross(left, up)]), rotations=world,
                          positions=points, end_positions=end_points)


def mocap_axes(motion: BVHMotion, match: JointMatch) -> NDArray[np.float64]:
    """The rotation taking the BVH's axes to the internal frame: :func:`mocap_reference`'s.

    Parameters
    ----------
    motion : BVHMotion
        The motion.
    match : JointMatch
        Its joint match.

    Returns
    -------
    (3, 3) float64
        Rows: the subject's left (+X), up (+Y) and facing (+Z) in the BVH's axes.

    Raises
    ------
    MotionError
        As :func:`mocap_reference`.
    """
    return mocap_reference(motion, match).axes


def _leg_length(points: NDArray[np.float64], index: Callable[[str], int]) -> float:
    total = 0.0
    for side in ("left", "right"):
        t, c, f = (points[index(f"{side}_{b}")] for b in ("thigh", "calf", "foot"))
        total += np.linalg.norm(c - t) + np.linalg.norm(f - c)
    return total / 2.0


def _is_descendant(parents: NDArray[np.int64], node: int, ancestor: int) -> bool:
    while node >= 0:
        if node == ancestor:
            return True
        node = int(parents[node])
    return False


def _mapped_tail(rig_joint: str, mapping: Mapping[str, int]) -> str | None:
    """The first mapped rig joint down the chain of BONE_TAILs from ``rig_joint``."""
    t = BONE_TAIL[rig_joint]
    while t in JOINT_INDEX:
        if t in mapping:
            return t
        t = BONE_TAIL[t]
    return None


def _tip_points(motion: BVHMotion, joint: int, eps: float) -> tuple[list[int], list[int]]:
    """Joints and end sites nearest ``joint`` down each branch that lie off it: the points
    that fix a leaf bone's direction (ignoring zero-length helper joints)."""
    joints: list[int] = []
    ends: list[int] = []
    stack = [joint]
    while stack:
        j = stack.pop()
        for c in motion.children(j):
            (joints.append(c) if np.linalg.norm(motion.offsets[c]) > eps else stack.append(c))
        for e in np.flatnonzero(motion.end_site_parents == j):
            if np.linalg.norm(motion.end_site_offsets[e]) > eps:
                ends.append(int(e))
    return joints, ends


# ========================================================================= retarget
def retarget(motion: BVHMotion, skeleton, *, joint_map: Mapping[str, str | None] | None = None,
             fps: float | None = None) -> Animation:
    """Retarget a BVH motion onto the rig's rest skeleton (see the module docstring).

    Parameters
    ----------
    motion : BVHMotion
        In any axes and units.
    skeleton : RestSkeleton or Rig
        Or anything with ``joints`` and ``tails`` (19, 3).
    joint_map : mapping of str to str or None, optional
        Rig joint -> BVH joint name overrides (see :func:`match_joints`).
    fps : float, optional
        Resample to this frame rate (slerp / linear); None keeps the BVH's frames.

    Returns
    -------
    Animation
        The motion on the rig, internal frame.

    Raises
    ------
    MotionError
        If the motion has no frames or the skeleton cannot be mapped.
    """
    rest = skeleton if isinstance(skeleton, RestSkeleton) else RestSkeleton.from_rig(skeleton)
    if motion.n_frames == 0:
        raise MotionError("the BVH has no frames: expected at least one frame to retarget")
    match = match_joints(motion, joint_map=joint_map)
    m = match.mapping
    kinematics = motion.forward_kinematics()
    ref = mocap_reference(motion, match, kinematics=kinematics)
    axes = ref.axes
    q_axes = quat.from_matrix(axes)

    _, rest_pos, _ = motion.forward_kinematics(rest=True)
    rot, pos, ends = kinematics
    mocap_leg = _leg_length(rest_pos[0], lambda n: m[n])
    rig_leg = _leg_length(rest.joints, lambda n: JOINT_INDEX[n])
    if mocap_leg < 1e-9:
        raise MotionError("the BVH legs have zero length: cannot scale the motion")
    scale = rig_leg / mocap_leg

    # into the internal frame (scaled); world rotations relative to the reference pose
    # (the rest, or a standing frame), conjugated into the internal frame
    ref_pos = scale * (ref.positions @ axes.T)
    ref_ends = scale * (ref.end_positions @ axes.T)
    pos = scale * (pos @ axes.T)
    ends = scale * (ends @ axes.T)
    g = quat.multiply(quat.multiply(q_axes, rot), quat.conjugate(q_axes))   # (F, J, 4)
    if ref.frame is not None:
        g_ref = quat.multiply(quat.multiply(q_axes, ref.rotations), quat.conjugate(q_axes))
        g = quat.multiply(g, quat.conjugate(g_ref))
    f = motion.n_frames
    eps = 1e-6 * mocap_leg * scale

    # each mapped bone's world rotation in the mocap, relative to the mocap's rest (W), and
    # the rotation taking the scan's rest bone onto the mocap's rest bone (A^-1)
    moved: dict[str, np.ndarray] = {}
    align_inv: dict[str, np.ndarray] = {}
    directions: dict[str, tuple[np.ndarray, np.ndarray]] = {}   # rest (3,), animated (F, 3)
    for k, name in enumerate(JOINT_NAMES):
        if name not in m:
            continue
        a = m[name]
        r_dir = rest.tails[k] - rest.joints[k]
        tail = _mapped_tail(name, m)
        b = m[tail] if tail is not None else None
        if JOINT_PARENT_INDEX[k] < 0:
            moved[name] = g[:, a]
            align_inv[name] = _root_alignment(rest, ref_pos, m)
        elif b is not None and _is_descendant(motion.parents, b, a) and \
                np.linalg.norm(ref_pos[b] - ref_pos[a]) > eps:
            # a bone between two mapped joints: twist from its last BVH joint, then the swing
            # that points it exactly along the animated mocap bone
            twist = int(motion.parents[b])
            r_dir = rest.joints[JOINT_INDEX[tail]] - rest.joints[k]
            c_dir = ref_pos[b] - ref_pos[a]
            swing = quat.between(quat.rotate(g[:, twist], c_dir), pos[:, b] - pos[:, a])
            moved[name] = quat.multiply(swing, g[:, twist])
            align_inv[name] = quat.conjugate(quat.between(c_dir, r_dir))
            directions[name] = (c_dir, pos[:, b] - pos[:, a])
        else:
            # a leaf bone (or one whose tail is not in the BVH): the joint's own rotation
            moved[name] = g[:, a]
            align_inv[name] = quat.conjugate(quat.between(
                _leaf_direction(motion, a, k, m, ref_pos, ref_ends, eps, scale), r_dir))

    world = np.empty((f, len(JOINT_NAMES), 4))
    for k, name in enumerate(JOINT_NAMES):
        parent = JOINT_PARENT_INDEX[k]
        if name not in m:
            world[:, k] = world[:, parent] if parent >= 0 else quat.IDENTITY
        elif parent < 0 or name in ABSOLUTE_JOINTS:
            world[:, k] = quat.multiply(moved[name], align_inv[name])
        else:
            up = _mapped_ancestor(k, m)
            up_moved = quat.conjugate(moved[JOINT_NAMES[up]])
            if name in SWING_ONLY_JOINTS and name in directions:
                rest_dir, now = directions[name]
                local = quat.between(rest_dir, quat.rotate(up_moved, now))
            else:
                local = quat.multiply(up_moved, moved[name])
            world[:, k] = quat.multiply(world[:, up], local)

    local = np.empty_like(world)
    for k, parent in enumerate(JOINT_PARENT_INDEX):
        local[:, k] = world[:, k] if parent < 0 else quat.multiply(
            quat.conjugate(world[:, parent]), world[:, k])

    root = _root_path(pos, world[:, 0], rest, m)
    anim = Animation(times=np.arange(f) * motion.frame_time, rotations=local,
                     root_translation=root)
    return resample(anim, fps) if fps is not None else anim


def _root_alignment(rest: RestSkeleton, rest_pos: NDArray[np.float64], m: Mapping[str, int]
                    ) -> np.ndarray:
    """(4,) rotation taking the rig's rest pelvis frame onto the mocap's (hip line first,
    then the spine's up)."""
    spine_rig = next((n for n in ("lowertrunk", "uppertrunk", "neck", "head") if n in m))
    rig_frame = _triad(rest.joints[JOINT_INDEX["left_thigh"]] - rest.joints[JOINT_INDEX["right_thigh"]],
                       rest.joints[JOINT_INDEX[spine_rig]] - rest.joints[JOINT_INDEX["hips"]])
    mocap_frame = _triad(rest_pos[m["left_thigh"]] - rest_pos[m["right_thigh"]],
                         rest_pos[m[spine_rig]] - rest_pos[m["hips"]])
    return quat.from_matrix(mocap_frame @ rig_frame.T)


def _leaf_direction(motion: BVHMotion, a: int, k: int, m: Mapping[str, int],
                    rest_pos: np.ndarray, rest_ends: np.ndarray, eps: float,
                    scale: float) -> np.ndarray:
    """Rest direction of the mocap bone at BVH joint ``a`` that has no mapped tail: towards
    the mean of its nearest off-joint descendants and end sites, or (all at the joint)
    continuing its parent bone."""
    tip_j, tip_e = _tip_points(motion, a, eps / scale)
    pts = [rest_pos[i] for i in tip_j] + [rest_ends[e] for e in tip_e]
    if pts:
        c_dir = np.mean(pts, axis=0) - rest_pos[a]
    else:
        up = m.get(JOINT_NAMES[JOINT_PARENT_INDEX[k]])
        c_dir = rest_pos[a] - rest_pos[up] if up is not None else np.zeros(3)
    return c_dir if np.linalg.norm(c_dir) > eps else np.array([0.0, 1.0, 0.0])


def _mapped_ancestor(k: int, m: Mapping[str, int]) -> int:
    p = JOINT_PARENT_INDEX[k]
    while JOINT_NAMES[p] not in m:
        p = JOINT_PARENT_INDEX[p]
    return p


def _root_path(pos: NDArray[np.float64], hips_world: NDArray[np.float64], rest: RestSkeleton,
               m: Mapping[str, int]) -> np.ndarray:
    """(F, 3) hips positions.

    Horizontally the scaled BVH root travel, starting at the rig's rest hips.  Vertically the
    legs decide: the mid-point of the two hip joints rides at its BVH height above the BVH's
    standing ankle height (5th percentile over frames of the lower ankle), scaled, above the
    rig's rest ankle height; the hips sit where the rig's own pelvis puts them.
    """
    hips = pos[:, m["hips"]]
    mid = (pos[:, m["left_thigh"]] + pos[:, m["right_thigh"]]) / 2.0
    ankle_m = np.minimum(pos[:, m["left_foot"], 1], pos[:, m["right_foot"], 1])
    floor_m = float(np.percentile(ankle_m, 5.0))
    rig_ankle = float(rest.joints[[JOINT_INDEX["left_foot"], JOINT_INDEX["right_foot"]], 1].mean())
    rig_mid = (rest.joints[JOINT_INDEX["left_thigh"]] + rest.joints[JOINT_INDEX["right_thigh"]]) / 2.0
    to_mid = quat.rotate(hips_world, rig_mid - rest.joints[JOINT_INDEX["hips"]])
    out = np.empty_like(hips)
    out[:, [0, 2]] = rest.joints[JOINT_INDEX["hips"], [0, 2]] + hips[:, [0, 2]] - hips[0, [0, 2]]
    out[:, 1] = rig_ankle + (mid[:, 1] - floor_m) - to_mid[:, 1]
    return out


# ========================================================================= resample
def sample(animation: Animation, times: ArrayLike
           ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The pose at any times (playback between frames).

    Rotations by quaternion slerp between the neighbouring frames (the shorter arc), the
    root linearly; times outside the animation hold its first or last frame.

    Parameters
    ----------
    animation : Animation
        The animation.
    times : (T,) float or float
        Seconds.

    Returns
    -------
    rotations : (T, 19, 4) float64
        Local rotations (without the leading axis for a scalar time).
    root_translation : (T, 3) float64
        The hips' position (without the leading axis for a scalar time).
    """
    scalar = np.ndim(times) == 0
    when = np.atleast_1d(np.asarray(times, dtype=np.float64))
    t = animation.times
    if len(t) < 2:
        rot = np.repeat(animation.rotations[:1], len(when), axis=0)
        root = np.repeat(animation.root_translation[:1], len(when), axis=0)
    else:
        i = np.clip(np.searchsorted(t, when, side="right") - 1, 0, len(t) - 2)
        u = np.clip((when - t[i]) / (t[i + 1] - t[i]), 0.0, 1.0)
        rot = quat.slerp(animation.rotations[i], animation.rotations[i + 1], u[:, None])
        root = animation.root_translation[i] * (1 - u[:, None]) + \
            animation.root_translation[i + 1] * u[:, None]
    return (rot[0], root[0]) if scalar else (rot, root)


def resample(animation: Animation, fps: float) -> Animation:
    """The animation at another frame rate, over the same duration.

    Parameters
    ----------
    animation : Animation
        The animation (one of fewer than 2 frames is returned as it is).
    fps : float
        Frames per second, > 0.

    Returns
    -------
    Animation
        A new animation whose times are 0, 1/fps, ... up to the last time, sampled by
        :func:`sample` (slerp for rotations, linear for the root).

    Raises
    ------
    MotionError
        For a frame rate that is not a positive number.
    """
    if not (np.isfinite(fps) and fps > 0):
        raise MotionError(f"frame rate must be a positive number of frames per second, "
                          f"got {fps}")
    t = animation.times
    if len(t) < 2:
        return animation
    new_t = t[0] + np.arange(int(np.floor((t[-1] - t[0]) * fps + 1e-9)) + 1) / fps
    rot, root = sample(animation, new_t)
    return Animation(times=new_t - t[0], rotations=rot, root_translation=root,
                     joint_names=animation.joint_names)


# ==================================================================== forward kinematics
def pose_joints(animation: Animation, skeleton) -> NDArray[np.float64]:
    """The world joint positions of the animated rig.

    Parameters
    ----------
    animation : Animation
        The motion.
    skeleton : RestSkeleton or Rig
        Or anything with ``joints`` and ``tails`` (19, 3).

    Returns
    -------
    (F, 19, 3) float64
        Joint positions per frame, internal frame.
    """
    rest = skeleton if isinstance(skeleton, RestSkeleton) else RestSkeleton.from_rig(skeleton)
    return _fk(animation, rest)[1]


def pose_tails(animation: Animation, skeleton) -> NDArray[np.float64]:
    """The world bone-tail positions of the animated rig.

    Parameters
    ----------
    animation : Animation
        The motion.
    skeleton : RestSkeleton or Rig
        Or anything with ``joints`` and ``tails`` (19, 3).

    Returns
    -------
    (F, 19, 3) float64
        Bone tails per frame, internal frame.
    """
    rest = skeleton if isinstance(skeleton, RestSkeleton) else RestSkeleton.from_rig(skeleton)
    world, pos = _fk(animation, rest)
    return pos + quat.rotate(world, rest.tails - rest.joints)


def _fk(animation: Animation, rest: RestSkeleton
        ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    f = animation.n_frames
    world = np.empty((f, len(JOINT_NAMES), 4))
    pos = np.empty((f, len(JOINT_NAMES), 3))
    for k, parent in enumerate(JOINT_PARENT_INDEX):
        if parent < 0:
            world[:, k] = animation.rotations[:, k]
            pos[:, k] = animation.root_translation
        else:
            world[:, k] = quat.multiply(world[:, parent], animation.rotations[:, k])
            pos[:, k] = pos[:, parent] + quat.rotate(
                world[:, parent], rest.joints[k] - rest.joints[parent])
    return world, pos
