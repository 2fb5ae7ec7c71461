"""The map between a scan's own frame (its units, up axis, yaw, offset) and scanrig's internal
frame: metres, +Y up, subject facing +Z (glTF's frame), subject's left along +X, feet on y = 0.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from scanrig.arrays import readonly

__all__ = ["UNIT_METRES", "Frame"]

#: metres per unit, for the units a scan may come in
UNIT_METRES: dict[str, float] = {"mm": 1e-3, "cm": 1e-2, "m": 1.0}


@dataclass(frozen=True)
class Frame:
    """The map from a scan's own frame to the internal one.

    ``internal = scale * (source @ rotation.T) + offset``.  The defaults are the identity
    (a scan already in metres, +Y up, facing +Z).

    Parameters
    ----------
    rotation : (3, 3) float64
        Proper rotation, source axes -> internal axes (stored read-only).
    scale : float
        Metres per source unit.
    offset : (3,) float64
        Translation in metres, applied after the rotation and scale (stored read-only).
    units : str
        The source's units: ``"mm"``, ``"cm"`` or ``"m"``.
    up : str
        The source's up axis: ``"x"``, ``"y"`` or ``"z"``, with a ``"-"`` prefix if negative.
    """
    rotation: NDArray[np.float64] = field(default_factory=lambda: np.eye(3))
    scale: float = 1.0
    offset: NDArray[np.float64] = field(default_factory=lambda: np.zeros(3))
    units: str = "m"
    up: str = "y"

    def __post_init__(self) -> None:
        object.__setattr__(self, "rotation", readonly(self.rotation, np.float64))
        object.__setattr__(self, "offset", readonly(self.offset, np.float64))

    def to_internal(self, points: ArrayLike) -> NDArray[np.float64]:
        """Map points from the source frame to the internal frame.

        Parameters
        ----------
        points : (..., 3) float
            Points in the source's units and axes.

        Returns
        -------
        (..., 3) float64
            The same points in the internal frame (metres, +Y up, facing +Z).
        """
        p = np.asarray(points, dtype=np.float64)
        return self.scale * (p @ self.rotation.T) + self.offset

    def to_source(self, points: ArrayLike) -> NDArray[np.float64]:
        """Map points from the internal frame back to the source frame.

        Parameters
        ----------
        points : (..., 3) float
            Points in the internal frame.

        Returns
        -------
        (..., 3) float64
            The same points in the source's units and axes.
        """
        p = np.asarray(points, dtype=np.float64)
        return ((p - self.offset) / self.scale) @ self.rotation

    def directions_to_source(self, vectors: ArrayLike) -> NDArray[np.float64]:
        """Rotate unit-free directions (normals) from the internal axes to the source's.

        Parameters
        ----------
        vectors : (..., 3) float
            Directions in the internal axes; neither scaled nor offset.

        Returns
        -------
        (..., 3) float64
            The directions in the source's axes.
        """
        return np.asarray(vectors, dtype=np.float64) @ self.rotation

    @property
    def matrix(self) -> NDArray[np.float64]:
        """(4, 4) float64 homogeneous matrix, source -> internal."""
        m = np.eye(4)
        m[:3, :3] = self.scale * self.rotation
        m[:3, 3] = self.offset
        return m

    def to_dict(self) -> dict:
        """The frame as a JSON-able dict (the rig file's ``frame``).

        Returns
        -------
        dict
            ``rotation`` (3 lists of 3), ``scale``, ``offset`` (3 floats), ``units``, ``up``.
        """
        return {"rotation": self.rotation.tolist(), "scale": self.scale,
                "offset": self.offset.tolist(), "units": self.units, "up": self.up}

    @classmethod
    def from_dict(cls, d: dict) -> "Frame":
        """Read a frame written by :meth:`to_dict`.

        Parameters
        ----------
        d : dict
            With the keys ``rotation``, ``scale``, ``offset``, ``units`` and ``up``.

        Returns
        -------
        Frame
            The frame; a missing key raises KeyError.
        """
        return cls(rotation=np.asarray(d["rotation"], float), scale=float(d["scale"]),
                   offset=np.asarray(d["offset"], float), units=str(d["units"]), up=str(d["up"]))
