"""Open boundaries of a scan: where a hole, or the scanner's volume, leaves the surface open.

A closed scan's every edge is shared by two triangles; an edge of one triangle only lies on
an opening.  The openings group into loops (the edges joined end to end).  A part that the
scanner's volume cropped (a hand held beyond it) ends in a loop as wide as the part is where
it was cut, at the part's far end, where a scan's small holes (at a fingertip, between the
fingers) are narrow.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray
from scipy.sparse.csgraph import connected_components
from scipy.spatial.distance import pdist

__all__ = ["SPAN_VERTICES", "HAND_OPENING", "boundary_edges", "boundary_loops", "edge_loops",
           "open_end", "hand_cut_across"]


def boundary_edges(faces: ArrayLike) -> NDArray[np.int64]:
    """The edges that only one triangle uses.

    Parameters
    ----------
    faces : (m, 3) int
        Triangles as vertex indices.  A repeated triangle (an export's duplicate faces)
        counts once.

    Returns
    -------
    (b, 2) int64
        Each open edge once, its two vertex indices in increasing order; (0, 2) for a
        closed mesh.
    """
    F = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    if len(F) == 0:
        return np.zeros((0, 2), dtype=np.int64)
    F = np.sort(F, axis=1)
    F = F[(F[:, 0] != F[:, 1]) & (F[:, 1] != F[:, 2])]       # a corner twice: no triangle
    n = int(F.max()) + 1 if len(F) else 1
    if n < 2 ** 21:                                # one int64 key per triangle, per edge
        F = F[np.unique((F[:, 0] * n + F[:, 1]) * n + F[:, 2], return_index=True)[1]]
    else:
        F = np.unique(F, axis=0)
    e = np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [0, 2]]])
    key, count = np.unique(e[:, 0] * n + e[:, 1], return_counts=True)
    key = key[count == 1]
    return np.stack([key // n, key % n], axis=1)


def boundary_loops(vertices: ArrayLike, faces: ArrayLike, *, edges: ArrayLike | None = None
                   ) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.float64]]:
    """The open edges, grouped into the loops they join into, with each loop's length.

    Parameters
    ----------
    vertices : (n, 3) float64
        Vertex coordinates.
    faces : (m, 3) int
        Triangles as vertex indices.
    edges : (b, 2) int, optional
        Their open edges, when the caller has them (a mesh's edge-face table gives them
        without the sorts :func:`boundary_edges` does); ``faces`` is then not read.

    Returns
    -------
    edges : (b, 2) int64
        The open edges (:func:`boundary_edges`).
    loop : (b,) int64
        Each edge's loop, 0 .. k - 1 (edges that share a vertex share a loop).
    length : (k,) float64
        Each loop's length (sum of its edges' lengths, in the vertices' units).
    """
    V = np.asarray(vertices, dtype=np.float64)
    edges = boundary_edges(faces) if edges is None else \
        np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    loop = edge_loops(edges)
    seg = np.linalg.norm(V[edges[:, 0]] - V[edges[:, 1]], axis=1)
    k = int(loop.max()) + 1 if len(loop) else 0
    return edges, loop, np.bincount(loop, weights=seg, minlength=k)


def edge_loops(edges: ArrayLike) -> NDArray[np.int64]:
    """Which loop each edge is in: edges joined end to end share one.

    Parameters
    ----------
    edges : (b, 2) int
        Edges as vertex indices (open edges: :func:`boundary_edges`).

    Returns
    -------
    (b,) int64
        Each edge's loop, 0 .. k - 1 (the connected components of the edges' graph).
    """
    E = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    if len(E) == 0:
        return np.zeros(0, dtype=np.int64)
    used, local = np.unique(E, return_inverse=True)
    local = local.reshape(-1, 2)
    n = len(used)
    graph = sp.coo_matrix((np.ones(len(local)), (local[:, 0], local[:, 1])), shape=(n, n))
    _, comp = connected_components(graph, directed=False)
    return comp[local[:, 0]].astype(np.int64)


#: the most vertices of one loop whose span is measured pair by pair (a longer loop is
#: sampled evenly, which shortens its span by under the sampled edges' length)
SPAN_VERTICES = 2000


def open_end(vertices: ArrayLike, faces: ArrayLike | None, part: ArrayLike, origin: ArrayLike, *,
             loops: tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.float64]]
             | None = None) -> tuple[float, float]:
    """How wide the widest opening in a part's far half is.

    The part's reach is its farthest vertex from ``origin`` (a hand's from its wrist).  The
    loops looked at are those with an edge inside the part (both ends in it) that reaches
    farther from ``origin`` than half the reach: the part's distal half.  A loop's span is
    the largest distance between two of its vertices: a part cut across there ends in a
    loop as wide as the part is at the cut, where a scan's small holes are narrow.

    Parameters
    ----------
    vertices : (n, 3) float64
        Vertex coordinates.
    faces : (m, 3) int or None
        Triangles as vertex indices (not read when ``loops`` is given).
    part : (n,) bool
        The part's vertices.
    origin : (3,) float64
        Where the part starts (its joint).
    loops : tuple, optional
        :func:`boundary_loops` of ``vertices`` and ``faces`` computed already (they depend
        on the mesh alone); computed when not given.

    Returns
    -------
    span : float
        The widest of those loops' spans (the vertices' units); 0.0 when there is none.
    reach : float
        The part's farthest vertex from ``origin``; 0.0 for an empty part.
    """
    V = np.asarray(vertices, dtype=np.float64)
    inside = np.asarray(part, dtype=bool)
    o = np.asarray(origin, dtype=np.float64)
    if not inside.any():
        return 0.0, 0.0
    reach = float(np.linalg.norm(V[inside] - o, axis=1).max())
    edges, loop, _ = boundary_loops(V, faces) if loops is None else loops
    own = inside[edges].all(axis=1)
    if not own.any():
        return 0.0, reach
    far = np.linalg.norm(V[edges[own]] - o, axis=2).max(axis=1) > 0.5 * reach
    distal = np.flatnonzero(own)[far]
    span = 0.0
    for k in np.unique(loop[distal]):
        ring = np.unique(edges[loop == k])
        ring = ring[::max(1, -(-len(ring) // SPAN_VERTICES))]
        if len(ring) > 1:
            span = max(span, float(pdist(V[ring]).max()))
    return span, reach


#: a hand whose distal half holds an opening this wide (x the stature; the largest distance
#: between two points of its rim) was cut across: the scanner's volume cropped it.  A cut
#: across the palm opens the palm's breadth, about 0.048 of the stature (ANSUR II, Gordon
#: et al. 2014: hand breadth 8.9 cm for men at 1.76 m, 7.8 cm for women at 1.63 m;
#: make_stress.py's crops measure 0.050); the limit is 0.7 of it.  The openings scans leave
#: at the fingertips and along sensor seams are narrower: at most 0.0255 of the stature on
#: the 20 shared scans (the T-pose's fingertips; the seams' 0.012).  A cut across the
#: fingers alone leaves one narrow opening per finger and is not flagged (the palm, and the
#: wrist placed from it, are whole).  Detection applies the rule (:func:`hand_cut_across`)
#: to the hand it finds, and places a cut hand's wrist on the forearm traced again.
HAND_OPENING = 0.034


def hand_cut_across(vertices: ArrayLike, faces: ArrayLike | None, hand: ArrayLike,
                    wrist: ArrayLike, stature: float, *,
                    loops: tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.float64]]
                    | None = None) -> float | None:
    """The opening that says a hand was cut across (the scanner's volume cropped it), if any.

    The rule the QA's ``hand_cropped`` check and detection's wrist share: the widest opening
    in the hand's distal half (:func:`open_end`, seen from the wrist) spans more than
    HAND_OPENING times the stature.

    Parameters
    ----------
    vertices : (n, 3) float64
        Vertex coordinates (metres).
    faces : (m, 3) int or None
        Triangles as vertex indices (not read when ``loops`` is given).
    hand : (n,) bool
        The hand's vertices.
    wrist : (3,) float64
        Where the hand starts (the wrist joint, or the wrist section's centre).
    stature : float
        The body's height (metres).
    loops : tuple, optional
        :func:`boundary_loops` of the mesh, computed already.

    Returns
    -------
    float or None
        The opening's span (metres) when wider than ``HAND_OPENING * stature``, else None.
    """
    span, _ = open_end(vertices, faces, hand, wrist, loops=loops)
    return span if span > HAND_OPENING * float(stature) else None
