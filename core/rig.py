"""The rig as data: what the pipeline produces and what export, skinning and the GUI consume.

Everything here is in the internal frame (metres, +Y up, subject facing +Z, left = +X);
``Rig.frame`` maps it back to the scan's own frame and units.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from scanrig.arrays import readonly
from scanrig.frame import Frame
from scanrig.skeleton_def import JOINT_NAMES, JOINT_PARENT_INDEX

#: ``readonly`` is re-exported here for the modules that take it from ``scanrig.rig``
__all__ = ["Landmark", "Plane", "Skin", "Rig", "readonly"]


@dataclass(frozen=True)
class Landmark:
    """One landmark: a point on the scan's surface.

    Parameters
    ----------
    position : (3,) float64
        Internal frame (stored read-only).
    source : str
        ``"auto"`` (detected) or ``"manual"`` (placed or given by the operator).
    confidence : float
        In [0, 1].
    """
    position: NDArray[np.float64]
    source: str = "auto"
    confidence: float = 1.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "position", readonly(self.position, np.float64))


@dataclass(frozen=True)
class Plane:
    """A separating plane at a joint.

    Parameters
    ----------
    joint : str
        The joint it separates at (a name in JOINT_NAMES).
    kind : str
        ``"bisector"`` (two-link joints), ``"shoulder"`` (through the armpit landmarks),
        ``"three_fifths"`` (3/5 of chest-to-shoulder), ``"midline"`` (the body's
        mid-sagittal plane that keeps each thigh region on its own side) or ``"jaw"`` (the
        head's, under the jaw: :func:`scanrig.rigging.mapping.head_plane`).
    origin : (3,) float64
        A point of the plane, internal frame (stored read-only).
    normal : (3,) float64
        Unit normal, pointing towards the distal (child) side (stored read-only).
    """
    joint: str
    kind: str
    origin: NDArray[np.float64]
    normal: NDArray[np.float64]

    def __post_init__(self) -> None:
        object.__setattr__(self, "origin", readonly(self.origin, np.float64))
        object.__setattr__(self, "normal", readonly(self.normal, np.float64))


@dataclass(frozen=True)
class Skin:
    """The skinning of every vertex of the full-resolution scan.

    Every array is stored read-only, cast to the dtype given here.

    Parameters
    ----------
    region : (n,) int16
        Index into JOINT_NAMES (a region is named by its bone), -1 for a dropped vertex
        (floor plate, speck).
    bones : (n, 4) int16
        Bone indices into JOINT_NAMES, padded with 0 where the weight is 0.
    weights : (n, 4) float32
        Non-negative, summing to 1 on every kept vertex (0 on dropped ones).
    u : (n,) float32
        Position along the region's bone: 0 at its joint, 1 at its tail.
    r : (n,) float32
        Distance from the bone's axis, in metres.
    theta : (n,) float32
        Angle about the bone's axis, in radians.
    """
    region: NDArray[np.int16]
    bones: NDArray[np.int16]
    weights: NDArray[np.float32]
    u: NDArray[np.float32]
    r: NDArray[np.float32]
    theta: NDArray[np.float32]

    def __post_init__(self) -> None:
        for name, dt in (("region", np.int16), ("bones", np.int16), ("weights", np.float32),
                         ("u", np.float32), ("r", np.float32), ("theta", np.float32)):
            object.__setattr__(self, name, readonly(getattr(self, name), dt))


@dataclass(frozen=True)
class Rig:
    """A complete rig, in the internal frame.

    The arrays are stored read-only.

    Parameters
    ----------
    frame : Frame
        Internal <-> the scan's own frame and units.
    vertices : (n, 3) float64
        Every vertex of the source scan, internal frame.
    faces : (m, 3) int64
        The source scan's triangles.
    kept : (n,) bool
        The vertices that belong to the body (not the floor plate or specks).
    joints : (19, 3) float64
        Joint positions in JOINT_NAMES order.
    tails : (19, 3) float64
        The end of each joint's bone: its child joint, or the head_top / fingertip / toe
        landmark for the leaf bones.
    landmarks : dict of str to Landmark
        Landmark name -> Landmark.
    planes : tuple of Plane
        The separating planes.
    skin : Skin
        Regions, weights and bone coordinates per vertex.
    source_file : str
        The scan's path, as it was opened ("" if unknown).
    source_sha256 : str
        The scan file's SHA-256 ("" if unknown).
    dropped : dict of str to int
        What normalisation left out, ``{"floor": n_vertices, "specks": n_vertices}``.
    joint_names : tuple of str
        The joints' names, JOINT_NAMES by default.
    parents : tuple of int
        Each joint's parent index, -1 for the root; JOINT_PARENT_INDEX by default.
    warnings : tuple of scanrig.rigging.qa.QAWarning
        The rig's plausibility findings, () for a plausible rig.
    """
    frame: Frame
    vertices: NDArray[np.float64]
    faces: NDArray[np.int64]
    kept: NDArray[np.bool_]
    joints: NDArray[np.float64]
    tails: NDArray[np.float64]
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

    def joint(self, name: str) -> NDArray[np.float64]:
        """The position of one joint.

        Parameters
        ----------
        name : str
            A name in :attr:`joint_names` (ValueError otherwise).

        Returns
        -------
        (3,) float64
            The joint's position, internal frame (a read-only view).
        """
        return self.joints[self.joint_names.index(name)]
