"""The rig as data: what the pipeline produces and what export, skinning and the GUI consume.

Everything here is in the internal frame (metres, +Y up, subject facing +Z, left = +X);
``Rig.frame`` maps it back to the scan's own frame and units.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from scanrig.arrays import readonly
from scanrig.frame import Frame
from scanrig.skeleton_def import JOINT_NAMES, JOINT_PARENT_INDEX


@dataclass(frozen=True)
class Landmark:
    """One landmark: a point on the scan's surface.

    position   : (3,) float64 internal frame
    source     : "auto" or "manual"
    confidence : float in [0, 1]
    """
    position: np.ndarray
    source: str = "auto"
    confidence: float = 1.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "position", readonly(self.position, np.float64))


@dataclass(frozen=True)
class Plane:
    """A separating plane at a joint.

    joint  : the joint it separates at (its bone is on the positive side's parent... see kind)
    kind   : "bisector" (two-link joints), "shoulder" (through the armpit landmarks) or
             "three_fifths" (3/5 of chest-to-shoulder)
    origin : (3,) float64, normal : (3,) float64 unit, pointing towards the distal (child) side
    """
    joint: str
    kind: str
    origin: np.ndarray
    normal: np.ndarray

    def __post_init__(self) -> None:
        object.__setattr__(self, "origin", readonly(self.origin, np.float64))
        object.__setattr__(self, "normal", readonly(self.normal, np.float64))


@dataclass(frozen=True)
class Skin:
    """Per vertex of the full-resolution scan.

    region  : (n,) int16    index into JOINT_NAMES (a region is named by its bone), -1 for a
                            dropped vertex (floor plate, speck)
    bones   : (n, 4) int16  bone indices into JOINT_NAMES, padded with 0 where weight is 0
    weights : (n, 4) float32 non-negative, summing to 1 on every kept vertex (0 on dropped ones)
    u, r, theta : (n,) float32  position along the region's bone (0 at its joint, 1 at its
                            tail), distance from the bone axis (metres), angle about it (radians)
    """
    region: np.ndarray
    bones: np.ndarray
    weights: np.ndarray
    u: np.ndarray
    r: np.ndarray
    theta: np.ndarray

    def __post_init__(self) -> None:
        for name, dt in (("region", np.int16), ("bones", np.int16), ("weights", np.float32),
                         ("u", np.float32), ("r", np.float32), ("theta", np.float32)):
            object.__setattr__(self, name, readonly(getattr(self, name), dt))


@dataclass(frozen=True)
class Rig:
    """A complete rig.

    frame     : Frame                   internal <-> the scan's own frame and units
    vertices  : (n, 3) float64          every vertex of the source scan, internal frame
    faces     : (m, 3) int64            the source scan's triangles
    kept      : (n,) bool               vertices that belong to the body (not floor or specks)
    joints    : (19, 3) float64         joint positions in JOINT_NAMES order
    tails     : (19, 3) float64         end of each joint's bone (child joint, or the
                                        head_top / fingertip / toe landmark for leaf bones)
    landmarks : name -> Landmark
    planes    : tuple of Plane
    skin      : Skin
    source_file, source_sha256 : str
    dropped   : what normalisation left out, {"floor": n_vertices, "specks": n_vertices}
    warnings  : tuple of scanrig.rigging.qa.QAWarning, the rig's plausibility findings
    """
    frame: Frame
    vertices: np.ndarray
    faces: np.ndarray
    kept: np.ndarray
    joints: np.ndarray
    tails: np.ndarray
    landmarks: dict
    planes: tuple
    skin: Skin
    source_file: str = ""
    source_sha256: str = ""
    dropped: dict = field(default_factory=dict)
    joint_names: tuple = field(default=JOINT_NAMES)
    parents: tuple = field(default=JOINT_PARENT_INDEX)
    warnings: tuple = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "vertices", readonly(self.vertices, np.float64))
        object.__setattr__(self, "faces", readonly(self.faces, np.int64))
        object.__setattr__(self, "kept", readonly(self.kept, bool))
        object.__setattr__(self, "joints", readonly(self.joints, np.float64))
        object.__setattr__(self, "tails", readonly(self.tails, np.float64))

    def joint(self, name: str) -> np.ndarray:
        return self.joints[self.joint_names.index(name)]
