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
from scipy.spatial.transform import Rotation

IDENTITY = np.array([0.0, 0.0, 0.0, 1.0])


def normalize(q: np.ndarray) -> np.ndarray:
    """q : (..., 4) -> (..., 4) float64 of unit length (a zero quaternion becomes identity)."""
    q = np.asarray(q, dtype=np.float64)
    n = np.linalg.norm(q, axis=-1, keepdims=True)
    out = np.where(n > 1e-12, q / np.where(n > 1e-12, n, 1.0), IDENTITY)
    return out


def conjugate(q: np.ndarray) -> np.ndarray:
    """q : (..., 4) -> (..., 4) the inverse of a unit quaternion."""
    q = np.asarray(q, dtype=np.float64)
    return np.concatenate([-q[..., :3], q[..., 3:]], axis=-1)


def multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product a * b (apply b first): (..., 4), (..., 4) -> (..., 4) float64."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    ax, ay, az, aw = np.moveaxis(a, -1, 0)
    bx, by, bz, bw = np.moveaxis(b, -1, 0)
    return np.stack([aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw,
                     aw * bw - ax * bx - ay * by - az * bz], axis=-1)


def rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vectors: q : (..., 4) unit, v : (..., 3) -> (..., 3) float64."""
    q = np.asarray(q, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    u = q[..., :3]
    w = q[..., 3:]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def to_matrix(q: np.ndarray) -> np.ndarray:
    """q : (..., 4) unit -> (..., 3, 3) float64 rotation matrices."""
    q = np.asarray(q, dtype=np.float64)
    x, y, z, w = np.moveaxis(q, -1, 0)
    m = np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w),
                  2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w),
                  2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], axis=-1)
    return m.reshape(q.shape[:-1] + (3, 3))


def from_matrix(m: np.ndarray) -> np.ndarray:
    """m : (..., 3, 3) rotation matrices -> (..., 4) float64 unit quaternions, w >= 0."""
    m = np.asarray(m, dtype=np.float64)
    flat = m.reshape(-1, 3, 3)
    q = Rotation.from_matrix(flat).as_quat() if len(flat) else np.zeros((0, 4))
    q = np.where(q[:, 3:] < 0, -q, q)
    return q.reshape(m.shape[:-2] + (4,))


def from_axis_angle(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """axis : (..., 3) (normalised here), angle : (...) radians -> (..., 4) float64."""
    axis = np.asarray(axis, dtype=np.float64)
    angle = np.asarray(angle, dtype=np.float64)[..., None]
    n = np.linalg.norm(axis, axis=-1, keepdims=True)
    axis = axis / np.where(n > 0, n, 1.0)
    return np.concatenate([axis * np.sin(angle / 2), np.cos(angle / 2)], axis=-1)


def from_euler(angles_deg: np.ndarray, order: str) -> np.ndarray:
    """BVH Euler angles -> quaternions.

    angles_deg : (..., 3) float64 degrees, in the order the axes appear in ``order``
    order      : three distinct letters of "XYZ", e.g. "ZXY" (rotation = Rz @ Rx @ Ry)
    Returns (..., 4) float64 unit quaternions (x, y, z, w).
    """
    a = np.asarray(angles_deg, dtype=np.float64)
    flat = a.reshape(-1, 3)
    if not len(flat):
        return np.zeros(a.shape[:-1] + (4,))
    q = Rotation.from_euler(order.upper(), flat, degrees=True).as_quat()
    return q.reshape(a.shape[:-1] + (4,))


def to_euler(q: np.ndarray, order: str) -> np.ndarray:
    """Inverse of :func:`from_euler`: q : (..., 4) -> (..., 3) float64 degrees in ``order``."""
    q = np.asarray(q, dtype=np.float64)
    flat = q.reshape(-1, 4)
    if not len(flat):
        return np.zeros(q.shape[:-1] + (3,))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")          # gimbal lock: scipy still returns a valid set
        e = Rotation.from_quat(flat).as_euler(order.upper(), degrees=True)
    return e.reshape(q.shape[:-1] + (3,))


def between(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The shortest-arc rotation taking direction u onto direction v.

    u, v : (..., 3) any non-zero length -> (..., 4) float64.  Opposite directions give a half
    turn about an axis perpendicular to u; a zero vector gives identity.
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


def slerp(a: np.ndarray, b: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Spherical linear interpolation along the shorter arc.

    a, b : (..., 4) unit quaternions, t : (...) or scalar in [0, 1] -> (..., 4) float64 unit.
    t = 0 gives a, t = 1 gives b (or -b, the same rotation, when the short way flips sign).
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


def angle(q: np.ndarray) -> np.ndarray:
    """Rotation angle in radians, in [0, pi]: q : (..., 4) -> (...) float64."""
    q = normalize(q)
    return 2.0 * np.arctan2(np.linalg.norm(q[..., :3], axis=-1), np.abs(q[..., 3]))
