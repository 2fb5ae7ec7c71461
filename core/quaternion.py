"""Unit quaternions as numpy arrays, in (x, y, z, w) order (glTF's and scipy's).

Every function broadcasts over leading axes: ``q : (..., 4) float64``.  Rotations act on
column vectors, ``rotate(multiply(a, b), v) == rotate(a, rotate(b, v))``.
Euler conversions follow BVH: the order string lists the axes as the CHANNELS line does, and
the rotation is the product in that order (``"ZXY"`` means ``Rz @ Rx @ Ry``, i.e. scipy's
intrinsic upper-case convention).
"""
from __future__ import annotations

import warnings

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial.transform import Rotation

__all__ = ["IDENTITY", "normalize", "conjugate", "multiply", "rotate", "to_matrix",
           "from_matrix", "from_axis_angle", "from_euler", "to_euler", "between", "slerp",
           "angle"]

#: (4,) float64, the identity rotation (x, y, z, w) = (0, 0, 0, 1)
IDENTITY = np.array([0.0, 0.0, 0.0, 1.0])


def normalize(q: ArrayLike) -> NDArray[np.float64]:
    """Scale quaternions to unit length.

    Parameters
    ----------
    q : (..., 4) float64
        Quaternions (x, y, z, w), any length.

    Returns
    -------
    (..., 4) float64
        Unit quaternions; a zero quaternion (norm below 1e-12) becomes the identity.
    """
    q = np.asarray(q, dtype=np.float64)
    n = np.linalg.norm(q, axis=-1, keepdims=True)
    out = np.where(n > 1e-12, q / np.where(n > 1e-12, n, 1.0), IDENTITY)
    return out


def conjugate(q: ArrayLike) -> NDArray[np.float64]:
    """The conjugate: the inverse of a unit quaternion.

    Parameters
    ----------
    q : (..., 4) float64
        Quaternions (x, y, z, w).

    Returns
    -------
    (..., 4) float64
        ``(-x, -y, -z, w)``.
    """
    q = np.asarray(q, dtype=np.float64)
    return np.concatenate([-q[..., :3], q[..., 3:]], axis=-1)


def multiply(a: ArrayLike, b: ArrayLike) -> NDArray[np.float64]:
    """The Hamilton product ``a * b``: the rotation that applies ``b`` first, then ``a``.

    Parameters
    ----------
    a, b : (..., 4) float64
        Quaternions (x, y, z, w), broadcast against each other.

    Returns
    -------
    (..., 4) float64
        The products.
    """
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    ax, ay, az, aw = np.moveaxis(a, -1, 0)
    bx, by, bz, bw = np.moveaxis(b, -1, 0)
    return np.stack([aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw,
                     aw * bw - ax * bx - ay * by - az * bz], axis=-1)


def rotate(q: ArrayLike, v: ArrayLike) -> NDArray[np.float64]:
    """Rotate vectors by unit quaternions.

    Parameters
    ----------
    q : (..., 4) float64
        Unit quaternions (x, y, z, w).
    v : (..., 3) float64
        Vectors, broadcast against ``q``.

    Returns
    -------
    (..., 3) float64
        The rotated vectors.
    """
    q = np.asarray(q, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    u = q[..., :3]
    w = q[..., 3:]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def to_matrix(q: ArrayLike) -> NDArray[np.float64]:
    """Rotation matrices of unit quaternions.

    Parameters
    ----------
    q : (..., 4) float64
        Unit quaternions (x, y, z, w).

    Returns
    -------
    (..., 3, 3) float64
        The rotation matrices (acting on column vectors).
    """
    q = np.asarray(q, dtype=np.float64)
    x, y, z, w = np.moveaxis(q, -1, 0)
    m = np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w),
                  2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w),
                  2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], axis=-1)
    return m.reshape(q.shape[:-1] + (3, 3))


def from_matrix(m: ArrayLike) -> NDArray[np.float64]:
    """Unit quaternions of rotation matrices.

    Parameters
    ----------
    m : (..., 3, 3) float64
        Rotation matrices.

    Returns
    -------
    (..., 4) float64
        Unit quaternions (x, y, z, w) with ``w >= 0``.
    """
    m = np.asarray(m, dtype=np.float64)
    flat = m.reshape(-1, 3, 3)
    q = Rotation.from_matrix(flat).as_quat() if len(flat) else np.zeros((0, 4))
    q = np.where(q[:, 3:] < 0, -q, q)
    return q.reshape(m.shape[:-2] + (4,))


def from_axis_angle(axis: ArrayLike, angle: ArrayLike) -> NDArray[np.float64]:
    """Quaternions of rotations about axes.

    Parameters
    ----------
    axis : (..., 3) float64
        Rotation axes, any length (normalised here; a zero axis stays zero).
    angle : (...) float64
        Angles in radians, right-handed about ``axis``.

    Returns
    -------
    (..., 4) float64
        Unit quaternions (x, y, z, w).
    """
    axis = np.asarray(axis, dtype=np.float64)
    angle = np.asarray(angle, dtype=np.float64)[..., None]
    n = np.linalg.norm(axis, axis=-1, keepdims=True)
    axis = axis / np.where(n > 0, n, 1.0)
    return np.concatenate([axis * np.sin(angle / 2), np.cos(angle / 2)], axis=-1)


def from_euler(angles_deg: ArrayLike, order: str) -> NDArray[np.float64]:
    """Quaternions of BVH Euler angles.

    Parameters
    ----------
    angles_deg : (..., 3) float64
        Angles in degrees, in the order the axes appear in ``order``.
    order : str
        Three distinct letters of ``"XYZ"``, e.g. ``"ZXY"`` (rotation = Rz @ Rx @ Ry).

    Returns
    -------
    (..., 4) float64
        Unit quaternions (x, y, z, w).
    """
    a = np.asarray(angles_deg, dtype=np.float64)
    flat = a.reshape(-1, 3)
    if not len(flat):
        return np.zeros(a.shape[:-1] + (4,))
    q = Rotation.from_euler(order.upper(), flat, degrees=True).as_quat()
    return q.reshape(a.shape[:-1] + (4,))


def to_euler(q: ArrayLike, order: str) -> NDArray[np.float64]:
    """BVH Euler angles of quaternions: the inverse of :func:`from_euler`.

    Parameters
    ----------
    q : (..., 4) float64
        Unit quaternions (x, y, z, w).
    order : str
        Three distinct letters of ``"XYZ"``, as in :func:`from_euler`.

    Returns
    -------
    (..., 3) float64
        Angles in degrees, in the order of ``order`` (a valid set at gimbal lock).
    """
    q = np.asarray(q, dtype=np.float64)
    flat = q.reshape(-1, 4)
    if not len(flat):
        return np.zeros(q.shape[:-1] + (3,))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")          # gimbal lock: scipy still returns a valid set
        e = Rotation.from_quat(flat).as_euler(order.upper(), degrees=True)
    return e.reshape(q.shape[:-1] + (3,))


def between(u: ArrayLike, v: ArrayLike) -> NDArray[np.float64]:
    """The shortest-arc rotation taking direction ``u`` onto direction ``v``.

    Parameters
    ----------
    u, v : (..., 3) float64
        Directions, any non-zero length, broadcast against each other.

    Returns
    -------
    (..., 4) float64
        Unit quaternions.  Opposite directions give a half turn about an axis perpendicular
        to ``u``; a zero vector gives the identity.
    """
    u = np.asarray(u, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    u, v = np.broadcast_arrays(u, v)
    nu = np.linalg.norm(u, axis=-1, keepdims=True)
    nv = np.linalg.norm(v, axis=-1, keepdims=True)
    ok = (nu > 1e-12) & (nv > 1e-12)
    u = u / np.where(ok, nu, 1.0)
    v = v / np.where(ok, nv, 1.0)
    d = np.sum(u * v, axis=-1, keepdims=True)
    axis = np.cross(u, v)
    q = np.concatenate([axis, 1.0 + d], axis=-1)
    # opposite: any perpendicular axis
    perp = np.cross(u, np.array([1.0, 0.0, 0.0]))
    small = np.linalg.norm(perp, axis=-1, keepdims=True) < 1e-6
    perp = np.where(small, np.cross(u, np.array([0.0, 1.0, 0.0])), perp)
    opposite = (1.0 + d) < 1e-9
    q = np.where(opposite, np.concatenate([perp, np.zeros_like(d)], axis=-1), q)
    q = np.where(ok, q, IDENTITY)
    return normalize(q)


def slerp(a: ArrayLike, b: ArrayLike, t: ArrayLike) -> NDArray[np.float64]:
    """Spherical linear interpolation along the shorter arc.

    Parameters
    ----------
    a, b : (..., 4) float64
        Unit quaternions (x, y, z, w).
    t : (...) float64 or float
        Interpolation parameters in [0, 1].

    Returns
    -------
    (..., 4) float64
        Unit quaternions: ``t = 0`` gives ``a``, ``t = 1`` gives ``b`` (or ``-b``, the same
        rotation, when the short way flips the sign).
    """
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    t = np.asarray(t, dtype=np.float64)[..., None]
    d = np.sum(a * b, axis=-1, keepdims=True)
    b = np.where(d < 0, -b, b)
    d = np.abs(d)
    theta = np.arccos(np.clip(d, -1.0, 1.0))
    s = np.sin(theta)
    near = s < 1e-8
    safe = np.where(near, 1.0, s)
    wa = np.where(near, 1.0 - t, np.sin((1.0 - t) * theta) / safe)
    wb = np.where(near, t, np.sin(t * theta) / safe)
    return normalize(wa * a + wb * b)


def angle(q: ArrayLike) -> NDArray[np.float64]:
    """The rotation angles of quaternions.

    Parameters
    ----------
    q : (..., 4) float64
        Quaternions (x, y, z, w), normalised here.

    Returns
    -------
    (...) float64
        Angles in radians, in [0, pi].
    """
    q = normalize(q)
    return 2.0 * np.arctan2(np.linalg.norm(q[..., :3], axis=-1), np.abs(q[..., 3]))
