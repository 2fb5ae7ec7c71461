"""Cross-sections of the body's surface, grouped by the mesh's own connectivity.

Two edge crossings of a plane belong to the same contour when their edges share a face, so a
section is split into the loops (or, across scan holes, the open arcs) the surface really
makes there, whatever the mesh's resolution: a coarse mesh gives one piece per limb just as
a dense one does, and two surfaces that nearly touch (an arm against the hip) stay apart
unless they are joined by triangles.

:class:`HorizontalSections` is the once-per-scan precompute (libigl's habit): horizontal
planes every few millimetres with their pieces; a query at a height is then a lookup.
:func:`plane_section` cuts one plane of any orientation (a raised arm's cross-section).
:func:`section_centre` turns a piece's points into the limb's centre: the centre of its
bounding box, or a least-squares circle where the scan saw only part of the contour (the
inside of an arm lying against the body).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, TypeVar

import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from scanrig.arrays import csr_rows, unique_below
from scanrig.rig import readonly
from scanrig.rigging.slicing import PlaneCrossings, horizontal_crossings

T = TypeVar("T")

__all__ = ["face_edges", "Section", "EMPTY_SECTION", "OPEN_COVERAGE",
           "section_centre", "HorizontalSections", "horizontal_sections", "plane_section",
           "section_spacing", "BodySurface"]


def face_edges(faces: ArrayLike, edges: ArrayLike) -> NDArray[np.int64]:
    """Each face's edges, as indices into ``edges``.

    Parameters
    ----------
    faces : (m, 3) int64
        Triangle vertex indices.
    edges : (e, 2) int64
        Unique sorted edges (as from :func:`scanrig.rigging.slicing.unique_edges`).

    Returns
    -------
    (m, 3) int64
        Index into ``edges`` of each face's edges (v0v1, v1v2, v2v0).
    """
    f = np.asarray(faces, dtype=np.int64)
    e = np.asarray(edges, dtype=np.int64)
    n = int(max(f.max(initial=0), e.max(initial=0))) + 1
    key = e[:, 0] * n + e[:, 1]
    order = np.argsort(key)
    out = np.empty(f.shape, dtype=np.int64)
    for j, (a, b) in enumerate(((0, 1), (1, 2), (2, 0))):
        lo, hi = np.minimum(f[:, a], f[:, b]), np.maximum(f[:, a], f[:, b])
        pos = np.searchsorted(key, lo * n + hi, sorter=order)
        out[:, j] = order[np.minimum(pos, len(order) - 1)]
    return out


def _components(n: int, a: NDArray[np.int64], b: NDArray[np.int64]) -> NDArray[np.int64]:
    g = sp.coo_matrix((np.ones(a.size, dtype=np.int8), (a, b)), shape=(n, n))
    return connected_components(g, directed=False)[1]


@dataclass(frozen=True)
class Section:
    """One body part's cross-section.

    Parameters
    ----------
    points : (p, 3) float64
        The contour points used.
    centre : (3,) float64
        The part's centre on the plane (NaN for :data:`EMPTY_SECTION`).
    width, depth : float
        In-plane sizes along x and z (horizontal sections) or the plane's own axes.
    coverage : float
        1 minus the largest angular gap between contour points seen from the box centre, in
        turns (near 1 for a closed loop; about 0.5 where the scan saw only one side).
    """
    points: NDArray[np.float64]
    centre: NDArray[np.float64]
    width: float
    depth: float
    coverage: float

    @property
    def empty(self) -> bool:
        """Whether the section has no points (nothing was cut there)."""
        return len(self.points) == 0


#: the section returned where a plane cuts nothing usable: no points, a NaN centre
EMPTY_SECTION = Section(np.zeros((0, 3)), np.full(3, np.nan), 0.0, 0.0, 0.0)


#: a contour whose largest angular gap seen from its centre exceeds 100 degrees is open
#: (the scan missed one side of the limb): its centre comes from a circle fit
OPEN_COVERAGE = 1.0 - 100.0 / 360.0


def section_centre(points: ArrayLike, normal: ArrayLike
                   ) -> tuple[NDArray[np.float64], float, float, float]:
    """Centre, two in-plane sizes and angular coverage of a contour's points.

    The centre is the in-plane bounding box's; where the contour leaves a gap of more than
    100 degrees around it (a hole on one side), the least-squares circle through the points
    (Kasa's fit) is used instead, as long as its radius is plausible for the points' spread
    (between 0.3 and 1.2 times the larger box side).

    Parameters
    ----------
    points : (p, 3) float64
        Contour points on one plane.
    normal : (3,) float64
        The plane's unit normal.

    Returns
    -------
    centre : (3,) float64
        The contour's centre, on the plane.
    width, depth : float
        The bounding box's sizes along the in-plane axes (x and z for a horizontal plane).
    coverage : float
        1 minus the largest angular gap between points, as a fraction of a turn.
    """
    P = np.asarray(points, dtype=np.float64)
    n = np.asarray(normal, dtype=np.float64)
    flat = n[0] == 0.0 and n[2] == 0.0 and n[1] == 1.0     # y = const: in-plane axes x, z
    if flat:
        # the projections on x and z are the columns themselves (the same numbers as the
        # products with the unit axes, at a fraction of the cost)
        uv = P[:, (0, 2)]
    else:
        if abs(n[1]) > 0.9:                   # horizontal plane: x and z
            u, v = np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0])
        else:
            u = np.cross(n, [0.0, 1.0, 0.0])
            u /= np.linalg.norm(u)
            v = np.cross(n, u)
        uv = np.stack([P @ u, P @ v], axis=1)
    lo, hi = uv.min(axis=0), uv.max(axis=0)
    c = 0.5 * (lo + hi)
    rel = uv - c
    ang = np.sort(np.arctan2(rel[:, 1], rel[:, 0]))
    # the largest gap between neighbours, the last one round to the first included
    widest = max(float((ang[1:] - ang[:-1]).max(initial=0.0)),
                 float(ang[0] + 2 * np.pi - ang[-1]))
    coverage = 1.0 - widest / (2 * np.pi)
    if coverage < OPEN_COVERAGE and len(uv) >= 6:
        c = _circle_centre(uv, lo, hi, c)
    if flat:
        centre = np.array([c[0], P.mean(axis=0)[1], c[1]])
    else:
        plane_off = float(P.mean(axis=0) @ n)
        centre = c[0] * u + c[1] * v + plane_off * n
    return centre, float(hi[0] - lo[0]), float(hi[1] - lo[1]), float(coverage)


def _circle_centre(uv: NDArray[np.float64], lo: NDArray[np.float64], hi: NDArray[np.float64],
                   box: NDArray[np.float64]) -> NDArray[np.float64]:
    """The centre of an open contour's in-plane points ``uv``: the least-squares circle's
    (Kasa's fit) where its radius is between 0.3 and 1.2 times the larger side of the
    points' box (``lo``, ``hi``), else the box's centre ``box``."""
    A = np.column_stack([2 * uv, np.ones(len(uv))])
    rhs = (uv ** 2).sum(axis=1)
    sol, *_ = np.linalg.lstsq(A, rhs, rcond=None)
    cc = sol[:2]
    r = np.sqrt(max(sol[2] + cc @ cc, 0.0))
    span = float(np.max(hi - lo))
    return cc if 0.3 * span < r < 1.2 * span else box


def _select(points: NDArray[np.float64], piece: NDArray[np.int64], near: NDArray[np.float64],
            *, max_radius: float, side: tuple[float, float] | None,
            xband: tuple[float, float] | None = None, around: bool = False
            ) -> NDArray[np.int64]:
    """Indices of the points of the piece nearest ``near``, within ``max_radius`` of it, on
    one side of a vertical plane x = side[1] (side[0] = +1 keeps x > side[1]) and with x in
    ``xband`` = (lo, hi).  With ``around`` (``near`` is inside the part, not on its
    surface), the piece with most points within ``max_radius`` instead."""
    ok = np.ones(len(points), dtype=bool)
    if side is not None:
        ok &= side[0] * (points[:, 0] - side[1]) > 0
    if xband is not None:
        ok &= (points[:, 0] >= xband[0]) & (points[:, 0] <= xband[1])
    if not ok.any():
        return np.zeros(0, dtype=np.int64)
    d = np.linalg.norm(points - near, axis=1)
    if around:
        inside = ok & (d <= max_radius)
        if not inside.any():
            return np.zeros(0, dtype=np.int64)
        held = piece[inside]
        most = held[0]
        if held.min() != held.max():             # more than one piece within reach
            ids, counts = np.unique(held, return_counts=True)
            most = ids[np.argmax(counts)]
        return np.flatnonzero(inside & (piece == most))
    d_ok = np.where(ok, d, np.inf)
    first = int(np.argmin(d_ok))
    sel = ok & (piece == piece[first]) & (d <= max_radius)
    return np.flatnonzero(sel)


@dataclass(frozen=True)
class HorizontalSections:
    """Horizontal planes ``y = origin + k * spacing`` through the body, with their pieces.

    Parameters
    ----------
    spacing : float
        Distance between planes, metres.
    origin : float
        Height of plane 0.
    points : (p, 3) float64
        Edge crossings sorted by plane.
    plane : (p,) int64
        The plane of each point.
    piece : (p,) int64
        Connected contour of each point (numbered over all planes).
    starts : (K + 1,) int64
        The points of plane k are ``points[starts[k]:starts[k + 1]]``.
    """
    spacing: float
    origin: float
    points: NDArray[np.float64] = field(repr=False)
    plane: NDArray[np.int64] = field(repr=False)
    piece: NDArray[np.int64] = field(repr=False)
    starts: NDArray[np.int64] = field(repr=False)

    @property
    def n_planes(self) -> int:
        """The number of planes K."""
        return len(self.starts) - 1

    def plane_points(self, y: float
                     ) -> tuple[NDArray[np.float64], NDArray[np.int64], float]:
        """The contour points of the plane nearest a height.

        Parameters
        ----------
        y : float
            The height (clamped to the planes' range).

        Returns
        -------
        points : (j, 3) float64
            The plane's crossings.
        pieces : (j,) int64
            The contour of each.
        height : float
            The plane's own height.
        """
        k = int(np.clip(round((y - self.origin) / self.spacing), 0, self.n_planes - 1))
        a, b = self.starts[k], self.starts[k + 1]
        return self.points[a:b], self.piece[a:b], self.origin + k * self.spacing

    def points_near(self, point: ArrayLike, radius: float) -> NDArray[np.float64]:
        """The contour points of every plane within a distance of a point.

        Parameters
        ----------
        point : (3,) float64
            The centre of the ball.
        radius : float
            Its radius, metres.

        Returns
        -------
        (j, 3) float64
            The contour points of every plane within ``radius`` of ``point``.
        """
        p = np.asarray(point, dtype=np.float64)
        k0 = int(np.clip(np.floor((p[1] - radius - self.origin) / self.spacing), 0, self.n_planes))
        k1 = int(np.clip(np.ceil((p[1] + radius - self.origin) / self.spacing) + 1, 0,
                         self.n_planes))
        q = self.points[self.starts[k0]:self.starts[k1]]
        d = q - p
        return q[np.einsum("ij,ij->i", d, d) <= radius * radius]

    def section(self, y: float, near: ArrayLike, *, max_radius: float,
                side: tuple[float, float] | None = None,
                xband: tuple[float, float] | None = None, around: bool = False) -> Section:
        """The cross-section at a height of the part whose contour passes nearest a point.

        Parameters
        ----------
        y : float
            The height; the nearest plane is cut.
        near : (3,) float64
            The point the part's contour passes nearest.
        max_radius : float
            Only the points within this distance of ``near`` are kept (a limb merged with
            the trunk by the scan is cut back to the limb).
        side : (float, float), optional
            (sign, x0): keep only the points on one side of the vertical plane x = x0
            (sign +1 keeps x > x0).
        xband : (float, float), optional
            (lo, hi): keep only the points with x in this band.
        around : bool
            ``near`` is inside the part, not on its surface: take the piece with most
            points within ``max_radius`` instead of the one passing nearest.

        Returns
        -------
        Section
            The part's section; :data:`EMPTY_SECTION` where fewer than three points remain.

        Notes
        -----
        The section at ``y`` is interpolated between the two planes bracketing it: centre,
        sizes and coverage blended linearly by the height (the points are the nearer
        plane's).  Taking the nearest plane alone made a joint step by a plane's spacing
        (and a tilted limb's centre by a centimetre) when a landmark moved across the
        middle between two planes, as a remeshed scan's landmarks do by a millimetre or two.
        """
        f = (float(y) - self.origin) / self.spacing
        k0 = int(np.clip(np.floor(f), 0, max(self.n_planes - 1, 0)))
        k1 = min(k0 + 1, self.n_planes - 1)
        t = float(np.clip(f - k0, 0.0, 1.0)) if k1 > k0 else 0.0
        near = np.asarray(near, float)
        parts = [self._plane_section(k, near, max_radius, side, xband, around)
                 for k in ((k0, k1) if 0.0 < t < 1.0 else (k0 if t == 0.0 else k1,))]
        if len(parts) == 1 or parts[0] is None or parts[1] is None:
            found = [x for x in parts if x is not None]
            return found[0] if found else EMPTY_SECTION
        a, b = parts
        q = a.points if t < 0.5 else b.points
        c = (1.0 - t) * a.centre + t * b.centre
        return Section(q, readonly(c), (1.0 - t) * a.width + t * b.width,
                       (1.0 - t) * a.depth + t * b.depth,
                       (1.0 - t) * a.coverage + t * b.coverage)

    def sections_around(self, ys: ArrayLike, nears: ArrayLike, *, max_radius: float,
                        side: tuple[float, float]
                        ) -> tuple[NDArray[np.float64], NDArray[np.float64],
                                   NDArray[np.bool_]]:
        """Many :meth:`section` queries with ``around`` at once: their centres and sizes.

        Each query's result is what ``section(y, near, max_radius=max_radius, side=side,
        around=True)`` gives, bit for bit, but for the centre's height (the planes' own,
        which the caller replaces by its query height anyway); the planes of every query are
        cut in one pass of array operations instead of a call each (a thigh's axis reads
        eight heights at every crotch edit).

        Parameters
        ----------
        ys : (m,) float64
            The heights.
        nears : (m, 3) float64
            Each query's point inside the part.
        max_radius : float
            As for :meth:`section`.
        side : (float, float)
            As for :meth:`section`.

        Returns
        -------
        xz : (m, 2) float64
            Each section's centre, x and z (NaN where nothing was cut).
        sizes : (m, 2) float64
            Its width and depth (0 where nothing was cut).
        found : (m,) bool
            Whether a section was cut.
        """
        ys = np.asarray(ys, dtype=np.float64).reshape(-1)
        nears = np.asarray(nears, dtype=np.float64).reshape(-1, 3)
        m, n = len(ys), self.n_planes
        # each query's one or two planes, as section() takes them
        f = (ys - self.origin) / self.spacing
        k0 = np.clip(np.floor(f), 0, max(n - 1, 0)).astype(np.int64)
        k1 = np.minimum(k0 + 1, n - 1)
        t = np.where(k1 > k0, np.clip(f - k0, 0.0, 1.0), 0.0)
        two = (t > 0.0) & (t < 1.0)
        q_of = np.concatenate([np.arange(m), np.flatnonzero(two)])    # each slot's query
        k_of = np.concatenate([np.where(two | (t == 0.0), k0, k1), k1[two]])
        # every slot's plane's points, slot after slot
        a, b = self.starts[k_of], self.starts[k_of + 1]
        cnt = b - a
        slot = np.repeat(np.arange(len(k_of)), cnt)
        idx = np.repeat(a - (np.cumsum(cnt) - cnt), cnt) + np.arange(slot.size)
        pts, pc = self.points[idx], self.piece[idx]
        # _select's around: the piece with most points within reach, on the side
        ok = side[0] * (pts[:, 0] - side[1]) > 0
        d = np.linalg.norm(pts - nears[q_of][slot], axis=1)
        inside = ok & (d <= max_radius)
        span = int(pc.max(initial=0)) + 1
        keys, counts = np.unique(slot[inside] * span + pc[inside], return_counts=True)
        ks, kp = keys // span, keys % span
        best = np.lexsort((kp, -counts, ks))            # most points, then the lowest piece
        first = best[np.unique(ks[best], return_index=True)[1]]
        most = np.full(len(k_of), -1, dtype=np.int64)
        most[ks[first]] = kp[first]
        sel = inside & (pc == most[slot])
        n_sel = np.bincount(slot[sel], minlength=len(k_of))
        sel &= (n_sel >= 3)[slot]                       # fewer than 3 points: nothing cut
        good = np.flatnonzero(n_sel >= 3)
        xz_s = np.full((len(k_of), 2), np.nan)
        size_s = np.zeros((len(k_of), 2))
        if good.size:
            # section_centre of each slot's points, its box and angular coverage
            uv, s_of = pts[sel][:, (0, 2)], slot[sel]
            bnd = np.searchsorted(s_of, good)
            lo, hi = np.minimum.reduceat(uv, bnd), np.maximum.reduceat(uv, bnd)
            c = 0.5 * (lo + hi)
            rel = uv - np.repeat(c, n_sel[good], axis=0)
            ang = np.arctan2(rel[:, 1], rel[:, 0])
            ang = ang[np.lexsort((ang, s_of))]
            gaps = np.zeros(len(ang))
            gaps[:-1] = ang[1:] - ang[:-1]
            ends = np.append(bnd[1:], len(ang)) - 1
            gaps[ends] = 0.0                            # no gap across two slots
            widest = np.maximum(np.maximum.reduceat(gaps, bnd), ang[bnd] + 2 * np.pi - ang[ends])
            coverage = 1.0 - widest / (2 * np.pi)
            for j in np.flatnonzero((coverage < OPEN_COVERAGE) & (n_sel[good] >= 6)):
                c[j] = _circle_centre(uv[bnd[j]:ends[j] + 1], lo[j], hi[j], c[j])
            xz_s[good], size_s[good] = c, hi - lo
        # blend the two planes' sections by the height, as section() does
        xz, sizes = xz_s[:m].copy(), size_s[:m].copy()
        found = n_sel[:m] >= 3
        w = np.flatnonzero(two)
        if w.size:
            sb = m + np.arange(w.size)
            fa, fb = found[w], n_sel[sb] >= 3
            both = fa & fb
            tw = t[w][both][:, None]
            xz[w[both]] = (1.0 - tw) * xz_s[w[both]] + tw * xz_s[sb[both]]
            sizes[w[both]] = (1.0 - tw) * size_s[w[both]] + tw * size_s[sb[both]]
            only_b = ~fa & fb
            xz[w[only_b]], sizes[w[only_b]] = xz_s[sb[only_b]], size_s[sb[only_b]]
            found[w] = fa | fb
        return xz, sizes, found

    def _plane_section(self, k: int, near: NDArray[np.float64], max_radius: float,
                       side: tuple[float, float] | None, xband: tuple[float, float] | None,
                       around: bool) -> Section | None:
        """The section of plane ``k`` (as :meth:`section`), or None where it cuts nothing."""
        a, b = self.starts[k], self.starts[k + 1]
        pts, pieces = self.points[a:b], self.piece[a:b]
        if len(pts) == 0:
            return None
        sel = _select(pts, pieces, near, max_radius=max_radius, side=side, xband=xband,
                      around=around)
        if sel.size < 3:
            return None
        q = pts[sel]
        c, w, d, cov = section_centre(q, np.array([0.0, 1.0, 0.0]))
        return Section(readonly(q), readonly(c), w, d, cov)


def horizontal_sections(vertices: ArrayLike, faces: NDArray[np.int64],
                        edges: NDArray[np.int64], fe: NDArray[np.int64], *, spacing: float,
                        crossings: PlaneCrossings | None = None) -> HorizontalSections:
    """Cut the mesh with horizontal planes and split each plane's crossings into contours.

    Parameters
    ----------
    vertices : (n, 3) float64
        The mesh's vertices, internal frame.
    faces : (m, 3) int64
        The body's faces.
    edges : (e, 2) int64
        Their unique edges.
    fe : (m, 3) int64
        Each face's edges, from :func:`face_edges`.
    spacing : float
        Distance between planes, metres.
    crossings : PlaneCrossings, optional
        The edges' crossings already computed
        (:func:`scanrig.rigging.slicing.horizontal_crossings` of ``edges``, which then also
        sets the spacing), else computed here.

    Returns
    -------
    HorizontalSections
        The planes' crossings sorted by plane, split into contours by face connectivity.
    """
    V = np.asarray(vertices, dtype=np.float64)
    if crossings is None:
        crossings = horizontal_crossings(V, edges, spacing=spacing)
    spacing, origin = crossings.spacing, crossings.origin
    pts, k = crossings.points, crossings.plane
    K = int(k.max()) + 1 if k.size else 1
    # link the crossings of one face in one plane: the planes a face spans, and the
    # crossing of each of its edges with each of those planes
    fh = V[:, 1][faces] - origin
    flo, fhi = fh.min(axis=1), fh.max(axis=1)
    fk0 = np.ceil(flo / spacing).astype(np.int64)
    fk1 = np.floor(fhi / spacing).astype(np.int64)
    fcnt = np.where(fhi > flo, np.maximum(fk1 - fk0 + 1, 0), 0)
    fi = np.repeat(np.arange(len(faces)), fcnt)
    fk = np.repeat(fk0 - (np.cumsum(fcnt) - fcnt), fcnt) + np.arange(fi.size)
    found = np.stack([crossings.find(fe[fi, j], fk) for j in range(3)], axis=1)
    src, dst = [], []
    for i, j in ((0, 1), (1, 2), (0, 2)):
        m = (found[:, i] >= 0) & (found[:, j] >= 0)
        src.append(found[m, i])
        dst.append(found[m, j])
    piece = _components(len(pts), np.concatenate(src), np.concatenate(dst)) \
        if len(pts) else np.zeros(0, np.int64)
    order = np.argsort(k, kind="stable")
    starts = np.searchsorted(k[order], np.arange(K + 1))
    return HorizontalSections(spacing=float(spacing), origin=origin,
                              points=readonly(pts[order]), plane=readonly(k[order]),
                              piece=readonly(piece[order].astype(np.int64)),
                              starts=readonly(starts.astype(np.int64)))


def plane_section(vertices: ArrayLike, faces: NDArray[np.int64], edges: NDArray[np.int64],
                  fe: NDArray[np.int64], origin: ArrayLike, normal: ArrayLike,
                  near: ArrayLike, *, max_radius: float,
                  candidates: NDArray[np.int64] | None = None) -> Section:
    """The cross-section by one plane of the part whose contour passes nearest a point.

    Costs one pass over the edges: for planes that are not horizontal (a raised or T-pose
    arm).

    Parameters
    ----------
    vertices : (n, 3) float64
        The mesh's vertices, internal frame.
    faces : (m, 3) int64
        The body's faces.
    edges : (e, 2) int64
        Their unique edges.
    fe : (m, 3) int64
        Each face's edges (see :func:`face_edges`).
    origin : (3,) float64
        A point of the plane.
    normal : (3,) float64
        The plane's normal (normalised here).
    near : (3,) float64
        The point the part's contour passes nearest.
    max_radius : float
        Only the points within this distance of ``near`` are kept.
    candidates : (f,) int64, optional
        Ascending indices of the faces that may hold the section: every face with a vertex
        within ``1.5 * max_radius`` of ``near`` (:meth:`BodySurface.across` finds them).
        The section is the same; only the pass over the whole mesh is saved.

    Returns
    -------
    Section
        The part's section; :data:`EMPTY_SECTION` for a zero normal (landmarks on top of
        each other) or where fewer than three points remain.
    """
    V = np.asarray(vertices, dtype=np.float64)
    n = np.asarray(normal, dtype=np.float64)
    if not np.linalg.norm(n) > 1e-12:          # landmarks on top of each other: no plane
        return EMPTY_SECTION
    n = n / np.linalg.norm(n)
    near = np.asarray(near, dtype=np.float64)
    fe = np.asarray(fe)
    if candidates is None:
        local_fe, eids = fe, np.arange(len(edges))
    else:                                     # the edges of the faces near the query point
        local_fe = fe[candidates]
        eids = unique_below(local_fe, len(edges))
    ends = edges[eids]
    # per vertex of those edges, once: its height over the plane and whether it is near the
    # query point (only the surface near the query point matters)
    vids = unique_below(ends, len(V)) if candidates is not None else np.arange(len(V))
    local = np.empty(len(V), dtype=np.int64)
    local[vids] = np.arange(vids.size)
    P = V[vids]
    close = np.linalg.norm(P - near, axis=1) <= 1.5 * max_radius
    h = (P - np.asarray(origin, float)) @ n
    l0, l1 = local[ends[:, 0]], local[ends[:, 1]]
    ha, hb = h[l0], h[l1]
    cross = ((ha < 0) != (hb < 0)) & (close[l0] | close[l1])
    keep = np.flatnonzero(cross)
    eid = eids[keep]
    if eid.size < 3:
        return EMPTY_SECTION
    t = ha[keep] / (ha[keep] - hb[keep])
    a, b = V[edges[eid, 0]], V[edges[eid, 1]]
    pts = a + (b - a) * t[:, None]
    # each face's crossing points (-1: its edge does not cross), by a search in the few
    # crossing edges (eid is ascending) rather than a lookup table over every edge
    at = np.minimum(np.searchsorted(eid, local_fe), eid.size - 1)
    fr = np.where(eid[at] == local_fe, at, -1)
    fr = fr[(fr >= 0).sum(axis=1) >= 2]
    src, dst = [], []
    for i, j in ((0, 1), (1, 2), (0, 2)):
        m = (fr[:, i] >= 0) & (fr[:, j] >= 0)
        src.append(fr[m, i])
        dst.append(fr[m, j])
    piece = _components(eid.size, np.concatenate(src), np.concatenate(dst))
    sel = _select(pts, piece, near, max_radius=max_radius, side=None)
    if sel.size < 3:
        return EMPTY_SECTION
    q = pts[sel]
    c, w, d, cov = section_centre(q, n)
    return Section(readonly(q), readonly(c), w, d, cov)


def section_spacing(height: float) -> float:
    """Distance between the horizontal planes that cut a body.

    Parameters
    ----------
    height : float
        The body's stature, metres.

    Returns
    -------
    float
        The spacing, metres: 5 mm for a 1.7 m body, scaled with stature (detection's slices
        use the same planes).
    """
    return 0.005 * (float(height) / 1.7)


@dataclass(frozen=True)
class BodySurface:
    """The body's surface as the skeleton and the mapping read it (a scan product).

    Build it with :meth:`build`.

    Parameters
    ----------
    vertices : (n, 3) float64
        Internal frame (all source vertices; only ``faces`` matter).
    faces : (m, 3) int64
        The body's faces.
    edges : (e, 2) int64
        Their unique edges.
    fe : (m, 3) int64
        Each face's edges (see :func:`face_edges`).
    sections : HorizontalSections
        The horizontal sections of those faces.
    height : float
        Stature, metres.
    points : (k, 3) float64
        The vertices the faces use.
    tree : cKDTree
        A k-d tree over ``points``.
    point_index : (k,) int64
        Those vertices' indices, ascending.
    vertex_faces : ((n + 1,) int64, (3m,) int64)
        The faces of each vertex (CSR: vertex i's are ``indices[indptr[i]:indptr[i + 1]]``),
        so that a cut by any plane visits only the faces near its query point.
    """
    vertices: NDArray[np.float64] = field(repr=False)
    faces: NDArray[np.int64] = field(repr=False)
    edges: NDArray[np.int64] = field(repr=False)
    fe: NDArray[np.int64] = field(repr=False)
    sections: HorizontalSections = field(repr=False)
    height: float
    points: NDArray[np.float64] = field(repr=False, default_factory=lambda: np.zeros((0, 3)))
    tree: cKDTree | None = field(repr=False, default=None)
    point_index: NDArray[np.int64] = field(repr=False,
                                           default_factory=lambda: np.zeros(0, np.int64))
    vertex_faces: tuple[NDArray[np.int64], NDArray[np.int64]] | None = field(repr=False,
                                                                             default=None)
    #: results of landmark-dependent measurements keyed by the landmarks they read
    #: (:meth:`memo`): an edit of one landmark re-measures only what reads it
    _memo: dict = field(repr=False, compare=False, default_factory=dict, init=False)
    #: slot -> (key, result) of :meth:`latest`
    _latest: dict = field(repr=False, compare=False, default_factory=dict, init=False)

    def memo(self, key: tuple, compute: Callable[[], T]) -> T:
        """A measurement of this surface, computed once per key.

        Parameters
        ----------
        key : tuple
            Hashable, naming the measurement and every input it reads (landmark positions
            as bytes, say); the same key must always give the same result.
        compute : callable
            Computes it.

        Returns
        -------
        object
            ``compute()``'s result, kept for the next call with the key (the last 256 keys
            are kept).
        """
        if key in self._memo:
            return self._memo[key]
        if len(self._memo) >= 256:
            self._memo.pop(next(iter(self._memo)))
        value = self._memo[key] = compute()
        return value

    def latest(self, slot: str, key: tuple, compute: Callable[[], T]) -> T:
        """A large measurement of this surface, kept for its latest key only.

        As :meth:`memo`, for results too large to keep 256 of: each step of a drag has a
        new key, and the memo would hold every step's result.

        Parameters
        ----------
        slot : str
            The measurement's name; one result is kept per slot.
        key : tuple
            Hashable, naming every input the measurement reads; the same key must always
            give the same result.
        compute : callable
            Computes it.

        Returns
        -------
        object
            ``compute()``'s result, or the slot's kept one when its key is ``key``.
        """
        kept = self._latest.get(slot)
        if kept is not None and kept[0] == key:
            return kept[1]
        value = compute()
        self._latest[slot] = (key, value)
        return value

    @classmethod
    def build(cls, vertices: NDArray[np.float64], faces: NDArray[np.int64],
              edges: NDArray[np.int64], height: float, *, spacing: float | None = None,
              fe: NDArray[np.int64] | None = None,
              crossings: PlaneCrossings | None = None) -> "BodySurface":
        """Precompute the face-edge incidence and the horizontal sections.

        Parameters
        ----------
        vertices : (n, 3) float64
            Internal frame.
        faces : (m, 3) int64
            The body's faces.
        edges : (e, 2) int64
            Their unique edges.
        height : float
            Stature, metres.
        spacing : float, optional
            Distance between the horizontal planes; :func:`section_spacing` by default.
        fe : (m, 3) int64, optional
            Each face's edges, when already computed (from :func:`mesh_edges`).
        crossings : PlaneCrossings, optional
            The edges' crossings already computed for detection's slices; their planes are
            used.

        Returns
        -------
        BodySurface
            The surface with its sections and a k-d tree over the vertices the faces use.
        """
        fe = face_edges(faces, edges) if fe is None else np.asarray(fe, dtype=np.int64)
        sp_ = spacing if spacing is not None else section_spacing(height)
        hs = horizontal_sections(vertices, faces, edges, fe, spacing=sp_, crossings=crossings)
        used = np.zeros(len(vertices), dtype=bool)
        used[np.asarray(faces).ravel()] = True
        index = np.flatnonzero(used)
        pts = readonly(vertices[index])
        flat = np.asarray(faces, dtype=np.int64).ravel()
        order = np.argsort(flat, kind="stable")
        indptr = np.zeros(len(vertices) + 1, dtype=np.int64)
        np.cumsum(np.bincount(flat, minlength=len(vertices)), out=indptr[1:])
        return cls(vertices=vertices, faces=faces, edges=edges, fe=readonly(fe), sections=hs,
                   height=float(height), points=pts, tree=cKDTree(pts),
                   point_index=readonly(index),
                   vertex_faces=(readonly(indptr), readonly(order // 3)))

    def points_near(self, point: ArrayLike, radius: float) -> NDArray[np.float64]:
        """The body's vertices within a distance of a point.

        Parameters
        ----------
        point : (3,) float64
            The centre of the ball.
        radius : float
            Its radius, metres.

        Returns
        -------
        (j, 3) float64
            The body's vertices within ``radius`` of ``point``.
        """
        return self.points[self.tree.query_ball_point(np.asarray(point, float), radius)]

    def horizontal(self, y: float, near: ArrayLike, *, max_radius: float,
                   side: tuple[float, float] | None = None,
                   xband: tuple[float, float] | None = None, around: bool = False) -> Section:
        """A horizontal cross-section of the body (:meth:`HorizontalSections.section`).

        Parameters
        ----------
        y, near, max_radius, side, xband, around
            As for :meth:`HorizontalSections.section`.

        Returns
        -------
        Section
            The part's section, or :data:`EMPTY_SECTION`.
        """
        return self.sections.section(y, near, max_radius=max_radius, side=side, xband=xband,
                                     around=around)

    def across(self, origin: ArrayLike, normal: ArrayLike, near: ArrayLike, *,
               max_radius: float) -> Section:
        """A cross-section of the body by any plane (:func:`plane_section`).

        Parameters
        ----------
        origin, normal, near, max_radius
            As for :func:`plane_section`.

        Returns
        -------
        Section
            The part's section, or :data:`EMPTY_SECTION`.
        """
        candidates = None
        if self.tree is not None and self.vertex_faces is not None:
            close = self.point_index[self.tree.query_ball_point(np.asarray(near, float),
                                                                1.5 * max_radius * (1 + 1e-9))]
            candidates = unique_below(csr_rows(*self.vertex_faces, close), len(self.faces))
        return plane_section(self.vertices, self.faces, self.edges, self.fe, origin, normal,
                             near, max_radius=max_radius, candidates=candidates)
