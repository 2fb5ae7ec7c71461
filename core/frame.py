"""The map between a scan's own frame (its units, up axis, yaw, offset) and scanrig's internal
frame: metres, +Y up, subject facing +Z (glTF's frame), subject's left along +X, feet on y = 0.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from scanrig.arrays import readonly

UNIT_METRES: dict[str, float] = {"mm": 1e-3, "cm": 1e-2, "m": 1.0}


@dataclass(frozen=True)
class Frame:
    """internal = scale * (source @ rotation.T) + offset

    rotation : (3, 3) float64   proper rotation, source axes -> internal axes
    scale    : float            metres per source unit
    offset   : (3,) float64     in metres
    units    : str              the source's units: "mm", "cm" or "m"
    up       : str              the source's up axis: "x", "y", "z" (a "-" prefix if negative)
    """
    rotation: np.ndarray = field(default_factory=lambda: np.eye(3))
    scale: float = 1.0
    offset: np.ndarray = field(default_factory=lambda: np.zeros(3))
    units: str = "m"
    up: str = "y"

    def __post_init__(self) -> None:
        object.__setattr__(self, "rotation", readonly(self.rotation, np.float64))
        object.__setattr__(self, "offset", readonly(self.offset, np.float64))

    def to_internal(self, points: np.ndarray) -> np.ndarray:
        """points : (..., 3) in source units and axes -> (..., 3) float64 internal."""
        p = np.asarray(points, dtype=np.float64)
        return self.scale * (p @ self.rotation.T) + self.offset

    def to_source(self, points: np.ndarray) -> np.ndarray:
        """points : (..., 3) internal -> (..., 3) float64 in the source's units and axes."""
        p = np.asarray(points, dtype=np.float64)
        return ((p - self.offset) / self.scale) @ self.rotation

    def directions_to_source(self, vectors: np.ndarray) -> np.ndarray:
        """Unit-free directions (normals): (..., 3) internal -> source axes."""
        return np.asarray(vectors, dtype=np.float64) @ self.rotation

    @property
    def matrix(self) -> np.ndarray:
        """(4, 4) float64 homogeneous source -> internal."""
        m = np.eye(4)
        m[:3, :3] = self.scale * self.rotation
        m[:3, 3] = self.offset
        return m

    def to_dict(self) -> dict:
        return {"rotation": self.rotation.tolist(), "scale": self.scale,
                "offset": self.offset.tolist(), "units": self.units, "up": self.up}

    @classmethod
    def from_dict(cls, d: dict) -> "Frame":
        return cls(rotation=np.asarray(d["rotation"], float), scale=float(d["scale"]),
                   offset=np.asarray(d["offset"], float), units=str(d["units"]), up=str(d["up"]))
