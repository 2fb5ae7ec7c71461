"""The fixed 19-joint hierarchy every scanrig rig uses, and the landmark names.

A joint is the proximal end of the bone it names (``left_lowerarm`` is the elbow).  The
internal frame is metres, +Y up, subject facing +Z, so the subject's left is +X.
"""
from __future__ import annotations

__all__ = ["JOINT_NAMES", "JOINT_PARENT", "JOINT_INDEX", "JOINT_PARENT_INDEX", "BONE_TAIL",
           "LANDMARK_NAMES", "LANDMARK_DESCRIPTIONS"]

#: the 19 joints, in the fixed order every per-joint array follows
JOINT_NAMES: tuple[str, ...] = (
    "hips", "lowertrunk", "uppertrunk", "neck", "head",
    "left_shoulder", "left_upperarm", "left_lowerarm", "left_hand",
    "right_shoulder", "right_upperarm", "right_lowerarm", "right_hand",
    "left_thigh", "left_calf", "left_foot",
    "right_thigh", "right_calf", "right_foot",
)

#: joint name -> its parent's name, None for the root (hips)
JOINT_PARENT: dict[str, str | None] = {
    "hips": None, "lowertrunk": "hips", "uppertrunk": "lowertrunk", "neck": "uppertrunk",
    "head": "neck",
    "left_shoulder": "uppertrunk", "left_upperarm": "left_shoulder",
    "left_lowerarm": "left_upperarm", "left_hand": "left_lowerarm",
    "right_shoulder": "uppertrunk", "right_upperarm": "right_shoulder",
    "right_lowerarm": "right_upperarm", "right_hand": "right_lowerarm",
    "left_thigh": "hips", "left_calf": "left_thigh", "left_foot": "left_calf",
    "right_thigh": "hips", "right_calf": "right_thigh", "right_foot": "right_calf",
}

#: joint name -> its index in JOINT_NAMES (the one such index: every module uses this)
JOINT_INDEX: dict[str, int] = {n: i for i, n in enumerate(JOINT_NAMES)}

#: parent index per joint in JOINT_NAMES order, -1 for the root
JOINT_PARENT_INDEX: tuple[int, ...] = tuple(
    -1 if JOINT_PARENT[n] is None else JOINT_INDEX[JOINT_PARENT[n]] for n in JOINT_NAMES)

#: the joint (or landmark, for leaf bones) each bone points at: its tail
BONE_TAIL: dict[str, str] = {
    "hips": "lowertrunk", "lowertrunk": "uppertrunk", "uppertrunk": "neck", "neck": "head",
    "head": "head_top",                      # landmark
    "left_shoulder": "left_upperarm", "left_upperarm": "left_lowerarm",
    "left_lowerarm": "left_hand", "left_hand": "left_fingertip",   # landmark
    "right_shoulder": "right_upperarm", "right_upperarm": "right_lowerarm",
    "right_lowerarm": "right_hand", "right_hand": "right_fingertip",
    "left_thigh": "left_calf", "left_calf": "left_foot", "left_foot": "left_toe",
    "right_thigh": "right_calf", "right_calf": "right_foot", "right_foot": "right_toe",
}

#: the 23 landmarks a full rig needs: 5 on the midline, then 9 per side (left first)
LANDMARK_NAMES: tuple[str, ...] = ("head_top", "neck", "chest", "waist", "crotch") + tuple(
    f"{side}_{part}" for side in ("left", "right")
    for part in ("armpit", "acromion", "elbow", "wrist", "fingertip", "hip", "knee", "ankle", "toe"))

#: landmark name -> where it is on the body, in words an operator can act on
LANDMARK_DESCRIPTIONS: dict[str, str] = {
    "head_top": "top of the skull (vertex), the highest point of the head",
    "neck": "front of the neck at its base, where neck meets the chest",
    "chest": "front of the chest on the midline (sternum), just below the armpits",
    "waist": "front of the abdomen on the midline, at the narrowest height of the trunk",
    "crotch": "the highest point between the legs, where the two legs separate",
}
for _side in ("left", "right"):
    LANDMARK_DESCRIPTIONS.update({
        f"{_side}_armpit": f"{_side} armpit: the highest point of the gap between arm and torso",
        f"{_side}_acromion": f"{_side} shoulder tip: the outer top of the shoulder, above the joint",
        f"{_side}_elbow": f"{_side} elbow: outside of the elbow at the joint, where the arm bends",
        f"{_side}_wrist": f"{_side} wrist: front of the wrist, its narrowest point above the hand",
        f"{_side}_fingertip": f"{_side} hand's end: the tip of the middle finger",
        f"{_side}_hip": f"{_side} hip: outside of the pelvis at the height of the hip joint",
        f"{_side}_knee": f"{_side} knee: front of the knee at the joint line",
        f"{_side}_ankle": f"{_side} ankle: at the ankle bones, where leg meets foot",
        f"{_side}_toe": f"{_side} toe: the front end of the foot",
    })
