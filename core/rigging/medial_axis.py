"""Approximate medial axes: per body part, the polyline through its cross-section centres."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from scanrig.rig import readonly

__all__ = ["PARTS", "MedialAxes", "closest_point_on_polyline", "point_at_height",
           "point_at_arclength", "arclength", "smooth_polyline", "BEND_SIGNIFICANCE",
           "polyline_bend", "polyline_corner"]

#: the body parts that have a medial axis, in MedialAxes' field order
PARTS: tuple[str, ...] = ("trunk", "left_arm", "right_arm", "left_leg", "right_leg")


@dataclass(frozen=True)
class MedialAxes:
    """The medial axis of each body part, a polyline through its cross-section centres.

    Each field is read-only after construction, reshaped to ``(k, 3)`` (``k`` may be 0 for
    a part that was not found).

    Parameters
    ----------
    trunk : (k, 3) float64
        The trunk's axis, from the head top down to the crotch.
    left_arm, right_arm : (k, 3) float64
        Each arm's axis, from the body out to the tip.
    left_leg, right_leg : (k, 3) float64
        Each leg's axis, from the body down to the tip.
    """
    trunk: NDArray[np.float64]
    left_arm: NDArray[np.float64]
    right_arm: NDArray[np.float64]
    left_leg: NDArray[np.float64]
    right_leg: NDArray[np.float64]

    def __post_init__(self) -> None:
        for p in PARTS:
            object.__setattr__(self, p, readonly(np.asarray(getattr(self, p)).reshape(-1, 3),
                                                 np.float64))

    def __getitem__(self, part: str) -> NDArray[np.float64]:
        if part not in PARTS:
            raise KeyError(part)
        return getattr(self, part)

    def as_dict(self) -> dict[str, NDArray[np.float64]]:
        """The axes by part name.

        Returns
        -------
        dict of str to (k, 3) float64
            Part (in PARTS order) -> its polyline.
        """
        return {p: getattr(self, p) for p in PARTS}


def closest_point_on_polyline(polyline: ArrayLike, point: ArrayLike
                              ) -> tuple[NDArray[np.float64], float]:
    """Closest point of a polyline to ``point``.

    Parameters
    ----------
    polyline : (k, 3) float64
        The polyline's vertices, ``k >= 1``.
    point : (3,) float64
        The point to project.

    Returns
    -------
    closest : (3,) float64
        The polyline's point closest to ``point``.
    s : float
        Its arc-length parameter along the polyline, from the first vertex.
    """
    p = np.asarray(polyline, dtype=np.float64)
    x = np.asarray(point, dtype=np.float64)
    if len(p) == 1:
        return p[0].copy(), 0.0
    a, b = p[:-1], p[1:]
    ab = b - a
    ll = np.einsum("ij,ij->i", ab, ab)
    t = np.clip(np.einsum("ij,ij->i", x - a, ab) / np.where(ll > 0, ll, 1.0), 0.0, 1.0)
    q = a + ab * t[:, None]
    d = np.einsum("ij,ij->i", q - x, q - x)
    i = int(np.argmin(d))
    seg = np.sqrt(ll)
    s = float(seg[:i].sum() + t[i] * seg[i])
    return q[i], s


def point_at_height(polyline: ArrayLike, y: float) -> NDArray[np.float64]:
    """The point of a polyline at height ``y``.

    Parameters
    ----------
    polyline : (k, 3) float64
        The polyline's vertices, ``k >= 1``.
    y : float
        The height (internal frame, +Y up).

    Returns
    -------
    (3,) float64
        Linear interpolation on the first crossing; the nearest end if ``y`` is outside the
        polyline's range of heights.
    """
    p = np.asarray(polyline, dtype=np.float64)
    ys = p[:, 1]
    order = np.argsort(ys, kind="stable")
    ys_s, p_s = ys[order], p[order]
    if y <= ys_s[0]:
        return p_s[0].copy()
    if y >= ys_s[-1]:
        return p_s[-1].copy()
    return np.array([np.interp(y, ys_s, p_s[:, i]) for i in range(3)])


def point_at_arclength(polyline: ArrayLike, s: float) -> NDArray[np.float64]:
    """The point at arc length ``s`` from the polyline's start.

    Parameters
    ----------
    polyline : (k, 3) float64
        The polyline's vertices, ``k >= 1``.
    s : float
        Arc length from the first vertex (clamped to the polyline's length).

    Returns
    -------
    (3,) float64
        The point, interpolated linearly along the segment holding it.
    """
    p = np.asarray(polyline, dtype=np.float64)
    seg = np.linalg.norm(np.diff(p, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    return np.array([np.interp(s, cum, p[:, i]) for i in range(3)])


def arclength(polyline: ArrayLike) -> float:
    """The length of a polyline.

    Parameters
    ----------
    polyline : (k, 3) float64
        The polyline's vertices.

    Returns
    -------
    float
        The summed segment lengths; 0.0 for fewer than two vertices.
    """
    p = np.asarray(polyline, dtype=np.float64)
    return float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum()) if len(p) > 1 else 0.0


def smooth_polyline(polyline: ArrayLike, window: int = 5) -> NDArray[np.float64]:
    """Moving-average smoothing that keeps the end points.

    Parameters
    ----------
    polyline : (k, 3) float64
        The polyline's vertices.
    window : int
        The moving average's width in vertices (odd); the ends are padded with copies of
        the end vertices.

    Returns
    -------
    (k, 3) float64
        The smoothed polyline; a copy of the input when ``k <= window``.
    """
    p = np.asarray(polyline, dtype=np.float64)
    if len(p) <= window:
        return p.copy()
    k = np.ones(window) / window
    pad = window // 2
    padded = np.concatenate([np.repeat(p[:1], pad, 0), p, np.repeat(p[-1:], pad, 0)])
    return np.stack([np.convolve(padded[:, i], k, mode="valid") for i in range(3)], 1)


#: a bend is told from a straight polyline's jitter when its corner lies this many times the
#: residual RMS of the two-line fit off the chord (three standard deviations)
BEND_SIGNIFICANCE = 3.0


def polyline_bend(polyline: ArrayLike, *, min_points: int = 3) -> tuple[int, float, bool]:
    """Where a polyline bends: the corner of the best two-line fit.

    Every interior vertex ``b`` (with ``min_points`` or more vertices on each side) splits
    the polyline in two; each part gets its total-least-squares line, and the split with
    the least summed squared distances to the lines wins.

    Parameters
    ----------
    polyline : (k, 3) float64
        E.g. an arm's section centres from wrist to shoulder.
    min_points : int
        The fewest vertices on each side of a split.

    Returns
    -------
    b : int
        The split vertex; ``k // 2`` for a polyline too short to split.
    angle : float
        The angle between the two lines in degrees (0.0 when too short to split).
    significant : bool
        Whether the bend is significant: the corner lies more than BEND_SIGNIFICANCE times
        the fit's residual RMS off the chord from the first to the last vertex (False when
        too short to split).
    """
    p = np.asarray(polyline, dtype=np.float64)
    k = len(p)
    if k < 2 * min_points + 1:
        return k // 2, 0.0, False
    best = (np.inf, k // 2, np.zeros(3), np.zeros(3))
    for b in range(min_points, k - min_points):
        sse, dirs = 0.0, []
        for part in (p[:b + 1], p[b:]):
            c = part - part.mean(axis=0)
            sv, vt = np.linalg.svd(c, full_matrices=False)[1:]
            sse += float((sv[1:] ** 2).sum())
            dirs.append(vt[0])
        if sse < best[0]:
            best = (sse, b, dirs[0], dirs[1])
    sse, b, d0, d1 = best
    angle = float(np.degrees(np.arccos(np.clip(abs(d0 @ d1), 0.0, 1.0))))
    chord = p[-1] - p[0]
    chord /= max(float(np.linalg.norm(chord)), 1e-12)
    off = p[b] - p[0]
    deviation = float(np.linalg.norm(off - (off @ chord) * chord))
    rms = np.sqrt(sse / k)
    return int(b), angle, bool(deviation > BEND_SIGNIFICANCE * rms)


def polyline_corner(polyline: ArrayLike, b: int) -> NDArray[np.float64]:
    """The corner of a polyline split at vertex ``b`` (as :func:`polyline_bend` splits it).

    The point midway between the closest points of the two parts' total-least-squares
    lines, which moves continuously with the points (the split vertex moves a whole vertex
    at a time).

    Parameters
    ----------
    polyline : (k, 3) float64
        The polyline's vertices.
    b : int
        The split vertex, ``1 <= b <= k - 2``.

    Returns
    -------
    (3,) float64
        The corner; the vertex ``b`` itself where the lines are parallel.
    """
    p = np.asarray(polyline, dtype=np.float64)
    lines = []
    for part in (p[:b + 1], p[b:]):
        m = part.mean(axis=0)
        lines.append((m, np.linalg.svd(part - m, full_matrices=False)[2][0]))
    (m0, d0), (m1, d1) = lines
    w = m0 - m1
    a, c, e = d0 @ d1, d0 @ w, d1 @ w
    den = 1.0 - a * a
    if den < 1e-9:
        return p[b].copy()
    t0 = (a * e - c) / den
    t1 = (e - a * c) / den
    return 0.5 * ((m0 + t0 * d0) + (m1 + t1 * d1))
