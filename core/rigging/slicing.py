"""Parallel slices of a triangle mesh, split into the separate pieces each slice cuts.

A slice is the set of points where mesh edges cross a plane; the points of one plane are
grouped in the plane by the mesh's connectivity (crossings of edges that share a vertex)
and by a fine occupancy grid (8-connected) that bridges scan holes, so a slice through the thighs
gives two pieces and one through the chest gives three (torso and two arms).  Pieces in
neighbouring planes that overlap are linked, which is what body segmentation walks.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray
from scipy.sparse.csgraph import connected_components

from scanrig.rig import readonly

__all__ = ["Slices", "mesh_edges", "unique_edges", "coincident_vertices", "orientation_flips",
           "plane_basis", "edge_crossings", "PlaneCrossings", "horizontal_crossings",
           "grid_neighbours", "grid_components", "crossing_components", "slice_mesh"]


@dataclass(frozen=True)
class Slices:
    """Slices of a mesh along ``direction``.

    The arrays are read-only copies after construction.

    Parameters
    ----------
    direction : (3,) float64
        Unit normal of the planes.
    basis : (2, 3) float64
        In-plane axes (u, v).
    spacing : float
        Distance between planes; plane k is at ``origin + k * spacing``.
    origin : float
        Where plane 0 lies along ``direction``.
    points : (p, 3) float64
        Edge-plane crossings.
    plane : (p,) int64
        Plane index of each point.
    piece : (p,) int64
        Piece index of each point.
    piece_plane : (c,) int64
        Plane of each piece.
    piece_count : (c,) int64
        Number of points of each piece.
    piece_centroid : (c, 3) float64
        Mean of each piece's points.
    piece_center : (c, 3) float64
        Centre of each piece's in-plane bounding box, on the plane.
    piece_extent : (c, 2) float64
        In-plane bounding-box size along (u, v).
    links : (l, 2) int64
        Pairs (piece in plane k, piece in plane k + 1) that overlap.
    """
    direction: NDArray[np.float64]
    basis: NDArray[np.float64]
    spacing: float
    origin: float
    points: NDArray[np.float64]
    plane: NDArray[np.int64]
    piece: NDArray[np.int64]
    piece_plane: NDArray[np.int64]
    piece_count: NDArray[np.int64]
    piece_centroid: NDArray[np.float64]
    piece_center: NDArray[np.float64]
    piece_extent: NDArray[np.float64]
    links: NDArray[np.int64]

    def __post_init__(self) -> None:
        for name in ("direction", "basis", "points", "piece_centroid", "piece_center",
                     "piece_extent"):
            object.__setattr__(self, name, readonly(getattr(self, name), np.float64))
        for name in ("plane", "piece", "piece_plane", "piece_count", "links"):
            object.__setattr__(self, name, readonly(getattr(self, name), np.int64))

    @property
    def n_planes(self) -> int:
        """The number of planes up to the highest one holding a piece (0 without pieces)."""
        return int(self.piece_plane.max()) + 1 if self.piece_plane.size else 0

    def pieces_in(self, k: int) -> NDArray[np.int64]:
        """The pieces of one plane.

        Parameters
        ----------
        k : int
            The plane index.

        Returns
        -------
        (j,) int64
            The pieces of plane ``k``, in increasing order.
        """
        return np.flatnonzero(self.piece_plane == k)

    def successors(self, piece: int) -> NDArray[np.int64]:
        """The pieces of the next plane linked to ``piece``.

        Parameters
        ----------
        piece : int
            A piece of plane k.

        Returns
        -------
        (j,) int64
            The pieces of plane k + 1 that overlap it.
        """
        return self.links[self.links[:, 0] == piece, 1]

    def predecessors(self, piece: int) -> NDArray[np.int64]:
        """The pieces of the previous plane linked to ``piece``.

        Parameters
        ----------
        piece : int
            A piece of plane k.

        Returns
        -------
        (j,) int64
            The pieces of plane k - 1 that overlap it.
        """
        return self.links[self.links[:, 1] == piece, 0]


def mesh_edges(faces: ArrayLike) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Unique edges of a triangle mesh and each face's edges, in one sort.

    Parameters
    ----------
    faces : (m, 3) int64
        Triangle vertex indices.

    Returns
    -------
    edges : (e, 2) int64
        The unique edges, a < b, sorted by (a, b).
    fe : (m, 3) int64
        Index into ``edges`` of each face's edges v0v1, v1v2, v2v0 (as ``sections.face_edges``).
    """
    f = np.asarray(faces, dtype=np.int64)
    a = np.concatenate([f[:, 0], f[:, 1], f[:, 2]])
    b = np.concatenate([f[:, 1], f[:, 2], f[:, 0]])
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    n = int(f.max()) + 1 if f.size else 1
    key, inverse = np.unique(lo * n + hi, return_inverse=True)
    edges = np.stack([key // n, key % n], axis=1)
    return edges, inverse.reshape(3, -1).T.copy()


#: odd 64-bit multipliers that mix a vertex's three coordinates' bits into one sort key
_MIX = np.array([0x9E3779B97F4A7C15, 0xC2B2AE3D27D4EB4F, 0x165667B19E3779F9], dtype=np.uint64)


def coincident_vertices(vertices: ArrayLike) -> NDArray[np.int64]:
    """Each vertex's representative among the vertices at exactly its coordinates.

    An unwelded triangle soup (every triangle its own three vertices, as STL and some PLY
    exports are) or a mesh cut along its texture seams repeats a vertex once per triangle
    or per patch; faces remapped through this share their corners again.

    Parameters
    ----------
    vertices : (n, 3) float64
        Vertex coordinates.

    Returns
    -------
    (n,) int64
        The lowest index of a vertex at the same coordinates (itself when none is); equal
        coordinates means bit for bit, with -0.0 and 0.0 one.
    """
    v = np.ascontiguousarray(vertices, dtype=np.float64).reshape(-1, 3) + 0.0
    n = len(v)
    if n == 0:
        return np.zeros(0, dtype=np.int64)
    bits = v.view(np.uint64)
    key = bits[:, 0] * _MIX[0] ^ bits[:, 1] * _MIX[1] ^ bits[:, 2] * _MIX[2]
    order = np.argsort(key, kind="stable")
    ks = key[order]
    new = np.empty(n, dtype=bool)
    new[0] = True
    new[1:] = ks[1:] != ks[:-1]
    if new.all():                              # no two vertices share a key: none coincide
        return np.arange(n, dtype=np.int64)
    canon = np.empty(n, dtype=np.int64)
    canon[order] = order[np.flatnonzero(new)][np.cumsum(new) - 1]
    if not np.array_equal(v[canon], v):        # a key shared by different points: sort them
        order = np.lexsort((v[:, 2], v[:, 1], v[:, 0]))
        s = v[order]
        new[1:] = np.any(s[1:] != s[:-1], axis=1)
        canon[order] = order[np.flatnonzero(new)][np.cumsum(new) - 1]
    return canon


def orientation_flips(vertices: ArrayLike, faces: ArrayLike, fe: ArrayLike, *,
                      min_share: float = 0.01) -> NDArray[np.bool_]:
    """The faces whose winding to reverse for each piece to be consistent and face outwards.

    Two faces across an edge that only they share agree when they run along it in opposite
    directions.  Where some disagree (a file with mixed windings), each piece joined through
    such edges is made consistent with the orientation of its face of lowest index.  A
    piece holding at least ``min_share`` of the faces (the whole mesh, when every such edge
    agrees) is then turned outwards if its signed volume about its centroid is negative;
    smaller ones keep the file's winding.

    Parameters
    ----------
    vertices : (n, 3) float64
        Vertex coordinates.
    faces : (m, 3) int64
        Triangle vertex indices.
    fe : (m, 3) int64
        Each face's edges v0v1, v1v2, v2v0 as indices into the unique edges
        (:func:`mesh_edges`).
    min_share : float
        The share of the faces a piece needs to be turned outwards by its volume.

    Returns
    -------
    (m,) bool
        True for the faces to reverse; all False for a consistent, outward mesh.
    """
    V = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    m = len(f)
    if m == 0:
        return np.zeros(0, dtype=bool)
    e = np.asarray(fe, dtype=np.int64).ravel()           # half-edges, face-major
    n_e = int(e.max()) + 1
    fwd = np.stack([f[:, 0] < f[:, 1], f[:, 1] < f[:, 2], f[:, 2] < f[:, 0]], axis=1).ravel()
    count = np.bincount(e, minlength=n_e)
    ahead = np.bincount(e[fwd], minlength=n_e)
    two = count == 2
    flip = np.zeros(m, dtype=bool)
    if np.any(two & (ahead != 1)):
        # the two faces of each two-face edge from the sums of their ids and squared ids
        fid = np.repeat(np.arange(m, dtype=np.float64), 3)
        s1 = np.bincount(e, weights=fid, minlength=n_e)[two]
        s2 = np.bincount(e, weights=fid * fid, minlength=n_e)[two]
        d = np.sqrt(np.maximum(2.0 * s2 - s1 * s1, 0.0))
        fa, fb = np.rint((s1 - d) / 2).astype(np.int64), np.rint((s1 + d) / 2).astype(np.int64)
        same = ahead[two] != 1                            # they disagree: one must turn
        # face f unturned is node f, turned is node f + m; agreeing faces join like states
        rows = np.concatenate([fa, fa + m])
        cols = np.concatenate([np.where(same, fb + m, fb), np.where(same, fb, fb + m)])
        g = sp.coo_matrix((np.ones(rows.size, dtype=np.int8), (rows, cols)),
                          shape=(2 * m, 2 * m))
        _, lab = connected_components(g, directed=False)
        flip = lab[:m] > lab[m:]               # an unorientable piece (equal labels) stays
        piece = np.minimum(lab[:m], lab[m:])
    elif _signed_volume(V, f) < 0:             # consistent: the whole mesh is one piece
        flip[:] = True
        return flip
    else:
        return flip
    # outwards: each large piece's signed volume about its centroid
    F = np.where(flip[:, None], f[:, ::-1], f)
    _, piece = np.unique(piece, return_inverse=True)
    sizes = np.bincount(piece)
    for k in np.flatnonzero(sizes >= min_share * m):
        mine = piece == k
        if _signed_volume(V, F if sizes[k] == m else F[mine]) < 0:
            flip[mine] ^= True
    return flip


#: faces the outward test sums at most (every k-th: a body's volume is far from 0, so its
#: sign does not need every face)
VOLUME_SAMPLE = 50000


def _signed_volume(V: np.ndarray, F: np.ndarray) -> float:
    """Six times the signed volume the triangles enclose about their first corners' mean,
    estimated from every k-th face (at most VOLUME_SAMPLE of them)."""
    F = F[::max(1, len(F) // VOLUME_SAMPLE)]
    x, y, z = np.ascontiguousarray((V - V[F[:, 0]].mean(axis=0)).T)
    i, j, k = np.ascontiguousarray(F.T)
    return float(np.sum(x[i] * (y[j] * z[k] - z[j] * y[k]) - y[i] * (x[j] * z[k] - z[j] * x[k])
                        + z[i] * (x[j] * y[k] - y[j] * x[k])))


def unique_edges(faces: ArrayLike) -> NDArray[np.int64]:
    """The unique undirected edges of a triangle mesh.

    Parameters
    ----------
    faces : (m, 3) int64
        Triangle vertex indices.

    Returns
    -------
    (e, 2) int64
        Each edge once, as (a, b) with a < b, sorted.
    """
    return mesh_edges(faces)[0]


def plane_basis(direction: ArrayLike) -> NDArray[np.float64]:
    """Orthonormal in-plane axes for a plane.

    Parameters
    ----------
    direction : (3,) float64
        The plane's normal (normalised here).

    Returns
    -------
    (2, 3) float64
        The in-plane axes (u, v), with ``u x v = direction``.
    """
    d = np.asarray(direction, dtype=np.float64)
    d = d / np.linalg.norm(d)
    helper = np.array([1.0, 0.0, 0.0]) if abs(d[0]) < 0.9 else np.array([0.0, 0.0, 1.0])
    u = _cross(helper, d)
    u /= np.linalg.norm(u)
    v = _cross(d, u)
    return np.stack([u, v])


def _cross(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """(3,) float64: a x b by np.cross's own formulas, without its broadcasting machinery
    (some 40 us a call; a limb trace asks for a basis at every step)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                     a[0] * b[1] - a[1] * b[0]])


def edge_crossings(vertices: NDArray[np.float64], edges: NDArray[np.int64],
                   direction: ArrayLike, spacing: float, origin: float | None = None
                   ) -> tuple[NDArray[np.float64], NDArray[np.int64], float]:
    """Points where edges cross the planes ``x . direction = origin + k * spacing``.

    Parameters
    ----------
    vertices : (n, 3) float64
        The mesh's vertices.
    edges : (e, 2) int64
        The edges to cross (see :func:`unique_edges`).
    direction : (3,) float64
        The planes' normal.
    spacing : float
        Distance between planes.
    origin : float, optional
        Where plane 0 lies along ``direction``; the lowest vertex by default.

    Returns
    -------
    points : (p, 3) float64
        The crossings.
    plane : (p,) int64
        The plane index k of each crossing.
    origin : float
        The origin used.
    """
    pts, k, _, origin = _crossings(vertices, edges, direction, spacing, origin)
    return pts, k, origin


def _crossings(vertices: NDArray[np.float64], edges: NDArray[np.int64], direction: ArrayLike,
               spacing: float, origin: float | None
               ) -> tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.int64], float]:
    """As :func:`edge_crossings`, plus (p,) int64 the edge of each crossing; the crossings
    of one edge are consecutive and in increasing plane order."""
    h = vertices @ np.asarray(direction, dtype=np.float64)
    if origin is None:
        origin = float(h.min())
    ha, hb = h[edges[:, 0]] - origin, h[edges[:, 1]] - origin
    lo, hi = np.minimum(ha, hb), np.maximum(ha, hb)
    k0 = np.ceil(lo / spacing).astype(np.int64)
    k1 = np.floor(hi / spacing).astype(np.int64)
    n = np.where(hi > lo, np.maximum(k1 - k0 + 1, 0), 0)
    k0 = np.maximum(k0, 0)
    ei = np.repeat(np.arange(len(edges)), n)
    first = np.repeat(np.cumsum(n) - n, n)
    k = np.repeat(k0, n) + (np.arange(ei.size) - first)
    t = (k * spacing - ha[ei]) / (hb[ei] - ha[ei])
    a, b = vertices[edges[ei, 0]], vertices[edges[ei, 1]]
    return a + (b - a) * t[:, None], k, ei, origin


@dataclass(frozen=True)
class PlaneCrossings:
    """Where mesh edges cross the horizontal planes ``y = origin + k * spacing``.

    Computed once per scan and read by both detection's slices (:func:`slice_mesh`) and the
    skeleton's cross-sections (:func:`scanrig.sections.horizontal_sections`), which cut the
    same planes.  A plane through a vertex is crossed by the edges that rise from it (so a
    contour through a vertex has one point there, not one per edge meeting it).

    Parameters
    ----------
    spacing : float
        Distance between planes.
    origin : float
        Height of plane 0 (by default the lowest vertex the edges use).
    points : (p, 3) float64
        The crossings, ordered by edge and, along an edge, by plane.
    plane : (p,) int64
        Plane index k of each crossing.
    edge : (p,) int64
        Index into the edges of each crossing.
    edge_first : (e,) int64
        Position of each edge's first crossing in ``points``.
    edge_k0 : (e,) int64
        Plane of that first crossing (an edge with ``edge_count`` 0 crosses none).
    edge_count : (e,) int64
        Crossings of each edge.
    """
    spacing: float
    origin: float
    points: NDArray[np.float64]
    plane: NDArray[np.int64]
    edge: NDArray[np.int64]
    edge_first: NDArray[np.int64]
    edge_k0: NDArray[np.int64]
    edge_count: NDArray[np.int64]

    def find(self, edge: NDArray[np.int64], plane: NDArray[np.int64]) -> NDArray[np.int64]:
        """Where given edges cross given planes.

        Parameters
        ----------
        edge : (q,) int64
            Indices into the edges.
        plane : (q,) int64
            A plane index for each.

        Returns
        -------
        (q,) int64
            Position in ``points`` of the crossing of each ``edge`` with its ``plane``, or
            -1 where that edge does not cross that plane.
        """
        off = plane - self.edge_k0[edge]
        hit = (off >= 0) & (off < self.edge_count[edge])
        return np.where(hit, self.edge_first[edge] + off, -1)


def horizontal_crossings(vertices: ArrayLike, edges: ArrayLike, *, spacing: float,
                         origin: float | None = None) -> PlaneCrossings:
    """The crossings of a mesh's edges with the planes ``y = origin + k * spacing`` (k >= 0).

    Parameters
    ----------
    vertices : (n, 3) float64
        The mesh's vertices (internal frame, +Y up).
    edges : (e, 2) int64
        The edges to cross.
    spacing : float
        Distance between planes.
    origin : float, optional
        Height of plane 0; defaults to the lowest vertex the edges use.

    Returns
    -------
    PlaneCrossings
        See :class:`PlaneCrossings`.
    """
    V = np.asarray(vertices, dtype=np.float64)
    E = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    h = V[:, 1]
    if origin is None:
        used = np.zeros(len(V), dtype=bool)
        used[E.ravel()] = True
        origin = float(h[used].min()) if used.any() else 0.0
    ha, hb = h[E[:, 0]] - origin, h[E[:, 1]] - origin
    lo, hi = np.minimum(ha, hb), np.maximum(ha, hb)
    k0 = np.ceil(lo / spacing).astype(np.int64)
    k1 = np.floor(hi / spacing).astype(np.int64)
    k1 = np.where((k1 * spacing == hi) & (hi > lo), k1 - 1, k1)
    k0 = np.maximum(k0, 0)
    cnt = np.where(hi > lo, np.maximum(k1 - k0 + 1, 0), 0)
    first = np.cumsum(cnt) - cnt
    ei = np.repeat(np.arange(len(E)), cnt)
    k = np.repeat(k0 - first, cnt) + np.arange(ei.size)
    t = (k * spacing - ha[ei]) / (hb[ei] - ha[ei])
    a, b = V[E[ei, 0]], V[E[ei, 1]]
    return PlaneCrossings(spacing=float(spacing), origin=float(origin),
                          points=readonly(a + (b - a) * t[:, None]), plane=readonly(k),
                          edge=readonly(ei), edge_first=readonly(first),
                          edge_k0=readonly(k0), edge_count=readonly(cnt))


def grid_neighbours(occupied: NDArray[np.bool_]) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """The occupied cells of a grid and the pairs of them that touch in a plane.

    Two cells touch when they share a side or a corner in one plane.

    Parameters
    ----------
    occupied : (m, n) or (k, m, n) bool
        The occupied cells; of a stack, cells of different planes ``occupied[i]`` never touch.

    Returns
    -------
    cells : (c,) int64
        The occupied cells' flat indices, ascending (raster order).
    pairs : (q, 2) int64
        Each touching pair once, as indices into ``cells``.
    """
    occupied = np.asarray(occupied, dtype=bool)
    m, n = occupied.shape[-2:]
    # the cells' flat indices in the grid with an empty border: there a step to a neighbour
    # is one offset, and none leaves the plane
    framed = np.zeros(occupied.shape[:-2] + (m + 2, n + 2), dtype=bool)
    framed[..., 1:-1, 1:-1] = occupied
    key = np.flatnonzero(framed)
    # the four neighbours that follow a cell in raster order, of its eight: (0, +1),
    # (+1, -1), (+1, 0), (+1, +1)
    after = key[:, None] + np.array([1, n + 1, n + 2, n + 3])
    at = np.minimum(np.searchsorted(key, after), max(key.size - 1, 0))
    cell, step = np.nonzero(key[at] == after) if key.size else (key, key)
    return np.flatnonzero(occupied), np.stack([cell, at[cell, step]], axis=1).astype(np.int64)


def grid_components(occupied: NDArray[np.bool_]) -> tuple[NDArray[np.int32], int]:
    """Label the groups of occupied grid cells that touch, sides or corners, in a plane.

    What ``scipy.ndimage.label(occupied, structure)`` gives with the structure joining the
    eight neighbours of the last two axes (and none along the first, for a stack of
    planes), without importing ``scipy.ndimage``.

    Parameters
    ----------
    occupied : (m, n) or (k, m, n) bool
        The occupied cells; of a stack, each plane ``occupied[i]`` is labelled apart.

    Returns
    -------
    labels : int32, the shape of ``occupied``
        0 at empty cells, 1..count at occupied ones, numbered in raster order of each
        group's first cell.
    count : int
        The number of groups.
    """
    cells, pairs = grid_neighbours(occupied)
    # a float64 csr graph, what connected_components would convert any other graph to
    graph = sp.csr_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])),
                          shape=(cells.size, cells.size))
    count, group = connected_components(graph, directed=False)
    labels = np.zeros(np.shape(occupied), dtype=np.int32)
    labels.flat[cells] = group + 1
    return labels, int(count)


def crossing_components(edge_ends: NDArray[np.int64], plane: NDArray[np.int64],
                        labels: NDArray[np.int64], joins: NDArray[np.bool_] | None = None,
                        links: NDArray[np.int64] | None = None) -> NDArray[np.int64]:
    """Pieces of edge-plane crossings that follow the mesh's connectivity.

    Two crossings of one plane are in one piece when their edges share a vertex (a
    triangle that the plane cuts has two such edges), so a contour stays one piece however
    long its edges are.

    Parameters
    ----------
    edge_ends : (p, 2) int64
        The two vertices of each crossing's edge.
    plane : (p,) int64
        The plane of each crossing.
    labels : (p,) int64
        An extra grouping to merge with (e.g. a fine occupancy grid that bridges scan
        holes), or all distinct to use connectivity alone.
    joins : (p,) bool, optional
        The crossings whose edges take part (default all; crossings of edges shorter than
        the grid's cell gain nothing from it).
    links : (l, 2) int64, optional
        Pairs of ``labels`` values whose crossings are one piece too (e.g. the cells of a
        grid that touch, :func:`grid_neighbours`, with ``labels`` each crossing's cell).

    Returns
    -------
    (p,) int64
        Piece labels 0..c-1.
    """
    p = len(plane)
    if p == 0:
        return np.zeros(0, dtype=np.int64)
    sel = np.arange(p) if joins is None else np.flatnonzero(joins)
    labels = np.asarray(labels).reshape(-1)
    # labels that are a run of integers lo..hi, each used (a grid's cells, one per crossing,
    # a grid's groups): lab - lo, as np.unique's inverse would give it, without its sort
    lo = int(labels.min()) if labels.dtype.kind in "iu" else 0
    used = np.bincount(labels - lo) if (labels.dtype.kind in "iu"
                                        and int(labels.max()) - lo < 2 * p + 64) else None
    if used is not None and used.all():
        n_labels, label_values = used.size, None
        lab_id = labels.astype(np.int64) - lo
    else:
        label_values, lab_id = np.unique(labels, return_inverse=True)
        n_labels = label_values.size
        lab_id = lab_id.astype(np.int64).reshape(-1)
    if sel.size == 0 and links is None:
        return lab_id
    # a graph of the labels: the crossings that share a (vertex, plane) key are consecutive
    # in the keys' order, and each joins its label to the next one's
    kmax = int(plane.max()) + 1
    keys = np.concatenate([edge_ends[sel, 0] * kmax + plane[sel],
                           edge_ends[sel, 1] * kmax + plane[sel]])
    order = np.argsort(keys, kind="stable")
    crossing = np.concatenate([sel, sel])[order]
    shared = keys[order][1:] == keys[order][:-1]
    rows, cols = [lab_id[crossing[:-1][shared]]], [lab_id[crossing[1:][shared]]]
    if links is not None:
        links = np.asarray(links).reshape(-1, 2)
        linked = links.astype(np.int64) - lo if label_values is None else \
            np.searchsorted(label_values, links)
        rows.append(linked[:, 0])
        cols.append(linked[:, 1])
    rows, cols = np.concatenate(rows), np.concatenate(cols)
    root = _component_roots(n_labels, rows, cols)
    if root is None:                 # (a graph that hooks slowly: scipy's, the same pieces)
        g = sp.csr_matrix((np.ones(rows.size), (rows, cols)), shape=(n_labels,) * 2)
        root = connected_components(g, directed=False)[1]       # (float64 csr, as above)
    comp = root[lab_id]
    # pieces numbered in the order of their first crossing (every label has one, so every
    # piece does): whatever ids the pieces had, the same numbers
    first = np.full(n_labels, p, dtype=np.int64)
    np.minimum.at(first, comp, np.arange(p, dtype=np.int64))
    piece = np.flatnonzero(first < p)
    rank = np.empty(n_labels, dtype=np.int64)
    rank[piece[np.argsort(first[piece])]] = np.arange(piece.size)
    return rank[comp]


def _component_roots(n: int, rows: NDArray[np.int64], cols: NDArray[np.int64],
                     max_rounds: int = 64) -> NDArray[np.int64] | None:
    """(n,) int64: each node's component as its smallest node, for the graph of edges
    (rows[i], cols[i]); None after ``max_rounds`` rounds of hooking.

    Each round hooks every root to the smallest root across its edges and then jumps
    pointers to the roots: a few numpy steps for a graph of some hundred nodes, where a
    sparse matrix and ``connected_components`` cost a few times more (the limb trace
    builds one per slice).
    """
    root = np.arange(n, dtype=np.int64)
    for _ in range(max_rounds):
        a, b = root[rows], root[cols]
        apart = a != b
        if not apart.any():
            return root
        a, b = a[apart], b[apart]
        np.minimum.at(root, np.maximum(a, b), np.minimum(a, b))
        while True:
            up = root[root]
            if np.array_equal(up, root):
                break
            root = up
    return None


def slice_mesh(vertices: NDArray[np.float64], edges: NDArray[np.int64], *,
               direction: ArrayLike = (0.0, 1.0, 0.0), spacing: float = 0.01,
               cell: float = 0.012, origin: float | None = None, min_points: int = 1,
               crossings: PlaneCrossings | None = None) -> Slices:
    """Slice a mesh with parallel planes and split each slice into pieces.

    Parameters
    ----------
    vertices : (n, 3) float64
        The mesh's vertices.
    edges : (e, 2) int64
        Its edges (see :func:`unique_edges`).
    direction : (3,) float64
        The planes' normal.
    spacing : float
        Distance between planes (metres).
    cell : float
        In-plane grid cell: points closer than about ``cell`` join one piece.
    origin : float, optional
        Where plane 0 lies along ``direction``; the lowest vertex by default.
    min_points : int
        Pieces with fewer points are dropped (noise).
    crossings : PlaneCrossings, optional
        The edges' crossings with horizontal planes, already computed
        (:func:`horizontal_crossings` of the same ``edges``); they set the planes, and
        ``direction``, ``spacing`` and ``origin`` are not used.

    Returns
    -------
    Slices
        The crossings, their pieces and the links between pieces of neighbouring planes.
    """
    if crossings is not None:
        d = np.array([0.0, 1.0, 0.0])
        spacing, origin = crossings.spacing, crossings.origin
        pts, k, ei = crossings.points, crossings.plane, crossings.edge
    else:
        d = np.asarray(direction, dtype=np.float64)
        d = d / np.linalg.norm(d)
        pts, k, ei, origin = _crossings(vertices, edges, d, spacing, origin)
    basis = plane_basis(d)
    if pts.size == 0:
        empty = np.zeros((0, 3))
        return Slices(d, basis, spacing, origin, empty, np.zeros(0), np.zeros(0), np.zeros(0),
                      np.zeros(0), empty, empty, np.zeros((0, 2)), np.zeros((0, 2)))
    uv = pts @ basis.T
    lo = uv.min(axis=0)
    ij = np.floor((uv - lo) / cell).astype(np.int64)
    shape = (int(k.max()) + 1, int(ij[:, 0].max()) + 1, int(ij[:, 1].max()) + 1)
    occ = np.zeros(shape, dtype=bool)
    occ[k, ij[:, 0], ij[:, 1]] = True
    lab, _ = grid_components(occ)
    # grid cells bridge scan holes narrower than a cell; the mesh's connectivity joins the
    # crossings of long edges (a coarse mesh) that no fixed cell would
    ends = np.asarray(edges)[ei]
    long_edge = np.linalg.norm(vertices[ends[:, 0]] - vertices[ends[:, 1]], axis=1) > 0.5 * cell
    raw = crossing_components(ends, k, lab[k, ij[:, 0], ij[:, 1]], joins=long_edge)
    counts = np.bincount(raw)
    keep_piece = counts >= min_points
    remap = np.full(counts.size, -1, dtype=np.int64)
    remap[keep_piece] = np.arange(int(keep_piece.sum()))
    piece = remap[raw]
    ok = piece >= 0
    pts, k, uv, ij, piece, ei = pts[ok], k[ok], uv[ok], ij[ok], piece[ok], ei[ok]
    c = int(keep_piece.sum())
    cnt = np.bincount(piece, minlength=c)
    centroid = np.stack([np.bincount(piece, pts[:, i], minlength=c) for i in range(3)], 1)
    centroid /= cnt[:, None]
    pplane = np.zeros(c, dtype=np.int64)
    pplane[piece] = k
    umin = np.full((c, 2), np.inf)
    umax = np.full((c, 2), -np.inf)
    np.minimum.at(umin, piece, uv)
    np.maximum.at(umax, piece, uv)
    mid = 0.5 * (umin + umax)
    center = (origin + pplane * spacing)[:, None] * d + mid @ basis
    # links: a piece's cells (dilated by one) overlapping the next plane's cells, looked
    # up from the occupied cells only (a cell holds the last piece written to it)
    grid = np.full(shape, -1, dtype=np.int64)
    grid[k, ij[:, 0], ij[:, 1]] = piece
    cells = np.flatnonzero(grid[:-1].ravel() >= 0)
    ck, ci, cj = np.unravel_index(cells, (shape[0] - 1, shape[1], shape[2]))
    here = grid[ck, ci, cj]
    pairs = []
    for di in (-1, 0, 1):
        for dj in (-1, 0, 1):
            ni, nj = ci + di, cj + dj
            inside = (ni >= 0) & (ni < shape[1]) & (nj >= 0) & (nj < shape[2])
            there = np.full(cells.size, -1, dtype=np.int64)
            there[inside] = grid[ck[inside] + 1, ni[inside], nj[inside]]
            both = there >= 0
            pairs.append(np.stack([here[both], there[both]], 1))
    # and the pieces an edge crosses in consecutive planes (crossings of one edge are
    # consecutive in increasing plane order)
    same = (ei[1:] == ei[:-1]) & (k[1:] == k[:-1] + 1)
    pairs.append(np.stack([piece[:-1][same], piece[1:][same]], 1))
    # unique pairs, in (first, second) order: one sort of a scalar key per pair
    pair = np.concatenate(pairs)
    key = np.unique(pair[:, 0] * c + pair[:, 1])
    links = np.stack([key // c, key % c], axis=1) if c else np.zeros((0, 2), np.int64)
    return Slices(direction=d, basis=basis, spacing=spacing, origin=origin, points=pts,
                  plane=k, piece=piece, piece_plane=pplane, piece_count=cnt,
                  piece_centroid=centroid, piece_center=center, piece_extent=umax - umin,
                  links=links)
