"""The skeleton: 19 joints placed from the landmarks and the medial axes.

Each joint depends on named landmarks only (``JOINT_LANDMARKS``), so a landmark edit re-snaps
just the joints that use it.  Hinge joints (elbow, wrist, knee, ankle, neck, spine) are the
medial-axis point nearest their landmark, as in the paper (the knee: the axis point at its
landmark's height, since the kneecap is in front of the bend).  Ball joints (shoulder, hip) are
not on a slice centroid: their centre sits inside the shoulder cap or above the crotch, so
they are their landmark plus the offset measured when the scan was analysed.
"""
from __future__ import annotations

from typing import Mapping

import numpy as np

from .landmarks import (ANKLE_POSTERIOR, ELBOW_POSTERIOR, HEAD_ON_TRUNK, HEAD_POSTERIOR,
                        NECK_ON_TRUNK, NECK_POSTERIOR, PELVIS_FORWARD, PELVIS_UP, WRIST_POSTERIOR,
                        BodyAnalysis)
from .medial_axis import MedialAxes, closest_point_on_polyline, point_at_height
from .skeleton_def import BONE_TAIL, JOINT_NAMES

#: joint -> landmarks it is computed from (joints computed from other joints list those too)
JOINT_LANDMARKS: dict[str, tuple[str, ...]] = {
    "left_upperarm": ("left_acromion",), "right_upperarm": ("right_acromion",),
    "left_lowerarm": ("left_elbow",), "right_lowerarm": ("right_elbow",),
    "left_hand": ("left_wrist",), "right_hand": ("right_wrist",),
    "left_thigh": ("left_hip",), "right_thigh": ("right_hip",),
    "left_calf": ("left_knee",), "right_calf": ("right_knee",),
    "left_foot": ("left_ankle",), "right_foot": ("right_ankle",),
    "hips": ("left_hip", "right_hip"),
    "lowertrunk": ("waist", "left_hip", "right_hip"),
    "uppertrunk": ("chest",),
    "neck": ("neck",),
    "head": ("neck", "head_top"),
    "left_shoulder": ("neck", "left_acromion"), "right_shoulder": ("neck", "right_acromion"),
}


def joints_using(landmark: str) -> frozenset[str]:
    """Names of the joints that depend on ``landmark``."""
    return frozenset(j for j, lms in JOINT_LANDMARKS.items() if landmark in lms)


def place_joints(landmarks: Mapping[str, np.ndarray], analysis: BodyAnalysis, *,
                 only: frozenset[str] | None = None,
                 previous: np.ndarray | None = None) -> np.ndarray:
    """Joint positions from landmark positions.

    landmarks : name -> (3,) float64 internal frame (all of LANDMARK_NAMES)
    analysis  : the scan's BodyAnalysis (medial axes, ball-joint offsets)
    only      : recompute just these joints, copying the rest from ``previous``
    Returns (19, 3) float64 in JOINT_NAMES order.
    """
    ax: MedialAxes = analysis.axes
    out = np.array(previous, dtype=np.float64, copy=True) if previous is not None \
        else np.zeros((len(JOINT_NAMES), 3))
    todo = set(JOINT_NAMES) if only is None or previous is None else set(only)
    L = {k: np.asarray(v, dtype=np.float64) for k, v in landmarks.items()}
    idx = {n: i for i, n in enumerate(JOINT_NAMES)}

    def put(name: str, value: np.ndarray) -> None:
        out[idx[name]] = value

    def hinge(part: str, landmark: np.ndarray, posterior: float) -> np.ndarray:
        # the nearest medial-axis point, moved back by a fraction of the limb's depth there
        # (the hinge's axis runs behind the cross-section's centre)
        q, s = closest_point_on_polyline(ax[part], landmark)
        q[2] -= posterior * analysis.limb_depth_at(part, s)
        return q

    for side in ("left", "right"):
        leg = ax[f"{side}_leg"]
        if f"{side}_upperarm" in todo:
            put(f"{side}_upperarm", L[f"{side}_acromion"] + analysis.joint_offsets[f"{side}_upperarm"])
        if f"{side}_lowerarm" in todo:
            put(f"{side}_lowerarm", hinge(f"{side}_arm", L[f"{side}_elbow"], ELBOW_POSTERIOR))
        if f"{side}_hand" in todo:
            put(f"{side}_hand", hinge(f"{side}_arm", L[f"{side}_wrist"], WRIST_POSTERIOR))
        if f"{side}_thigh" in todo:
            put(f"{side}_thigh", L[f"{side}_hip"] + analysis.joint_offsets[f"{side}_thigh"])
        if f"{side}_calf" in todo:
            # the kneecap sits in front of the bend of the leg's axis, where the nearest
            # axis point slides up the thigh: the knee is the axis at the landmark's height
            put(f"{side}_calf", point_at_height(leg, L[f"{side}_knee"][1]))
        if f"{side}_foot" in todo:
            put(f"{side}_foot", hinge(f"{side}_leg", L[f"{side}_ankle"], ANKLE_POSTERIOR))
    lt, rt = out[idx["left_thigh"]], out[idx["right_thigh"]]
    if "hips" in todo:
        # the pelvis joint sits a little above and in front of the hip joints' midpoint
        put("hips", 0.5 * (lt + rt) + analysis.height * np.array([0.0, PELVIS_UP, PELVIS_FORWARD]))
    hips = out[idx["hips"]]
    trunk = ax.trunk
    def spine(y: float, posterior: float) -> np.ndarray:
        # the spine runs behind the centre of the neck's cross-section
        c = point_at_height(trunk, y)
        c[2] -= posterior * analysis.trunk_depth_at(y)
        return c

    if "neck" in todo:
        put("neck", spine(L["neck"][1], NECK_POSTERIOR))
    neck = out[idx["neck"]]
    if "head" in todo:
        top = L["head_top"][1]
        frac = (HEAD_ON_TRUNK - NECK_ON_TRUNK) / (1.0 - NECK_ON_TRUNK)
        put("head", spine(neck[1] + frac * (top - neck[1]), HEAD_POSTERIOR))
    if "lowertrunk" in todo:
        c = point_at_height(trunk, L["waist"][1])
        put("lowertrunk", np.array([hips[0], c[1], 0.5 * (c[2] + hips[2])]))
    if "uppertrunk" in todo:
        put("uppertrunk", point_at_height(trunk, L["chest"][1]))
    for side in ("left", "right"):
        name = f"{side}_shoulder"
        if name in todo:
            ua = out[idx[f"{side}_upperarm"]]
            put(name, np.array([neck[0] + 0.12 * (ua[0] - neck[0]),
                                neck[1] + 0.7 * (ua[1] - neck[1]), 0.5 * (neck[2] + ua[2])]))
    return out


def bone_tails(joints: np.ndarray, landmarks: Mapping[str, np.ndarray]) -> np.ndarray:
    """(19, 3) float64 end of each bone: its child joint, or the leaf landmark."""
    idx = {n: i for i, n in enumerate(JOINT_NAMES)}
    tails = np.zeros_like(joints)
    for n, t in BONE_TAIL.items():
        tails[idx[n]] = joints[idx[t]] if t in idx else np.asarray(landmarks[t], float)
    return tails
