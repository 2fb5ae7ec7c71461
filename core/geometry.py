"""Small geometry kernels over triangle arrays: normals, closest points, ray hits."""
from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "same_points",
    "closest_points_on_triangles",
    "kept_faces",
    "local_index",
    "locality_order",
    "outward_oriented",
    "ray_triangles_hit",
    "vertex_normals",
    "goes_round",
]


def same_points(tree, points: ArrayLike) -> bool:
    """Whether a k-d tree (:class:`scipy.spatial.cKDTree`) is over exactly these points.

    A caller that shares a tree it built over the same points saves building another; the
    check is a comparison of the arrays (a fraction of a millisecond for 100K points, where
    a tree costs 10-20 ms).

    Parameters
    ----------
    tree : cKDTree
        The tree (its ``data``: the points it was built over, in their order).
    points : (n, 3) array_like
        The points it should be over.

    Returns
    -------
    bool
    """
    p = np.asarray(points, dtype=np.float64)
    return tree.data.shape == p.shape and np.array_equal(tree.data, p)


def vertex_normals(vertices: NDArray[np.float64], faces: NDArray[np.int64]
                   ) -> NDArray[np.float64]:
    """Area-weighted unit vertex normals.

    Parameters
    ----------
    vertices : (n, 3) float64
        Vertex positions.
    faces : (m, 3) int64
        Triangle vertex indices.

    Returns
    -------
    (n, 3) float64
        Unit normals, each the area-weighted sum of its faces' normals; +Y where no face
        gives a direction (an unused vertex, or faces that cancel).
    """
    v0, v1, v2 = (vertices[faces[:, i]] for i in range(3))
    face_n = np.cross(v1 - v0, v2 - v0)                   # length = twice the area
    n = np.stack([np.bincount(faces.ravel(), weights=np.repeat(face_n[:, c], 3),
                              minlength=len(vertices)) for c in range(3)], axis=1)
    length = np.linalg.norm(n, axis=1)
    good = length > 1e-300
    out = np.zeros_like(n)
    out[:, 1] = 1.0
    out[good] = n[good] / length[good, None]
    return out


def closest_points_on_triangles(p: NDArray[np.float64], tri: NDArray[np.float64]
                                ) -> NDArray[np.float64]:
    """The closest point to one point on each of many triangles.

    Ericson, *Real-Time Collision Detection*, 5.1.5, vectorised over the triangles.

    Parameters
    ----------
    p : (3,) float64
        The query point.
    tri : (m, 3, 3) float64
        The triangles' corners.

    Returns
    -------
    (m, 3) float64
        For each triangle, its point closest to ``p`` (inside, on an edge or at a corner).
    """
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    ab, ac, ap = b - a, c - a, p - a
    d1, d2 = np.einsum("ij,ij->i", ab, ap), np.einsum("ij,ij->i", ac, ap)
    bp = p - b
    d3, d4 = np.einsum("ij,ij->i", ab, bp), np.einsum("ij,ij->i", ac, bp)
    cp = p - c
    d5, d6 = np.einsum("ij,ij->i", ab, cp), np.einsum("ij,ij->i", ac, cp)
    va = d3 * d6 - d5 * d4
    vb = d5 * d2 - d1 * d6
    vc = d1 * d4 - d3 * d2
    denom = va + vb + vc
    denom = np.where(np.abs(denom) > 1e-30, denom, 1e-30)
    v = vb / denom
    w = vc / denom
    out = a + ab * v[:, None] + ac * w[:, None]           # inside the face
    # edges
    def seg(x0, x1):
        e = x1 - x0
        t = np.clip(np.einsum("ij,ij->i", p - x0, e) / np.maximum(np.einsum("ij,ij->i", e, e), 1e-30), 0, 1)
        return x0 + e * t[:, None]
    on_ab = (vc <= 0) & (d1 >= 0) & (d3 <= 0)
    on_ac = (vb <= 0) & (d2 >= 0) & (d6 <= 0)
    on_bc = (va <= 0) & ((d4 - d3) >= 0) & ((d5 - d6) >= 0)
    out = np.where(on_ab[:, None], seg(a, b), out)
    out = np.where(on_ac[:, None], seg(a, c), out)
    out = np.where(on_bc[:, None], seg(b, c), out)
    out = np.where(((d1 <= 0) & (d2 <= 0))[:, None], a, out)
    out = np.where(((d3 >= 0) & (d4 <= d3))[:, None], b, out)
    out = np.where(((d6 >= 0) & (d5 <= d6))[:, None], c, out)
    return out


def ray_triangles_hit(triangles: ArrayLike, origin: ArrayLike, direction: ArrayLike
                      ) -> NDArray[np.float64] | None:
    """The first point where a ray meets any of the triangles.

    Moller-Trumbore, vectorised over all the triangles.

    Parameters
    ----------
    triangles : (m, 3, 3) float64
        The triangles' corners.
    origin : (3,) float64
        Where the ray starts.
    direction : (3,) float64
        Its direction, any non-zero length (normalised here).

    Returns
    -------
    (3,) float64 or None
        ``origin + t * direction`` for the smallest ``t > 0`` (beyond 1e-9) at which the ray
        meets a triangle, or None when it meets none.
    """
    o = np.asarray(origin, dtype=np.float64)
    d = np.asarray(direction, dtype=np.float64)
    d = d / np.linalg.norm(d)
    tri = np.asarray(triangles, dtype=np.float64)
    e1, e2 = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    pv = np.cross(d, e2)
    det = np.einsum("ij,ij->i", e1, pv)
    ok = np.abs(det) > 1e-15
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    tv = o - tri[:, 0]
    u = np.einsum("ij,ij->i", tv, pv) * inv
    qv = np.cross(tv, e1)
    v = (qv @ d) * inv
    t = np.einsum("ij,ij->i", e2, qv) * inv
    hit = ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 1e-9)
    if not hit.any():
        return None
    return o + d * float(t[hit].min())


def local_index(keep: ArrayLike) -> NDArray[np.int64]:
    """Each vertex's index among the kept ones.

    Parameters
    ----------
    keep : (n,) bool
        The vertices kept.

    Returns
    -------
    (n,) int64
        ``k`` for the k-th kept vertex, -1 for a dropped one.
    """
    keep = np.asarray(keep, dtype=bool)
    out = np.full(len(keep), -1, dtype=np.int64)
    out[keep] = np.arange(int(np.count_nonzero(keep)))
    return out


def kept_faces(faces: ArrayLike, keep: ArrayLike) -> NDArray[np.int64]:
    """The faces made only of kept vertices, renumbered to index ``vertices[keep]``.

    Parameters
    ----------
    faces : (m, 3) int64
        Triangles over all n vertices.
    keep : (n,) bool
        The vertices kept.

    Returns
    -------
    (k, 3) int64
        The faces whose three vertices are kept, in their order, with local indices.
    """
    local = local_index(keep)[np.asarray(faces, dtype=np.int64).reshape(-1, 3)]
    return local[(local >= 0).all(axis=1)]


def outward_oriented(vertices: ArrayLike, faces: ArrayLike) -> bool:
    """Whether the surface's back faces face inwards, so that a viewer may cull them.

    That holds when the winding is consistent (no edge is traversed twice in the same
    direction, so neighbouring triangles agree) and the whole surface encloses a positive
    volume (its triangles wind counter-clockwise seen from outside). Holes are allowed.

    Parameters
    ----------
    vertices : (n, 3) float
        Vertex positions.
    faces : (m, 3) int
        Triangle vertex indices.

    Returns
    -------
    bool
        True when back faces can be culled; False for an empty mesh.
    """
    v = np.asarray(vertices, np.float64)
    f = np.asarray(faces, np.int64)
    if len(f) == 0:
        return False
    directed = f.ravel() * len(v) + np.roll(f, -1, axis=1).ravel()
    directed.sort()
    if np.any(directed[1:] == directed[:-1]):
        return False                         # two triangles traverse an edge the same way
    v0, v1, v2 = (v[f[:, i]] for i in range(3))
    return bool(np.einsum("ij,ij->", v0, np.cross(v1 - v0, v2 - v0)) > 0.0)   # 6x volume


#: bits per axis of the grid whose Morton (Z-order) curve orders the triangles: 1024 cells
#: along the mesh's longest side, 1.7 mm on a standing adult, finer than a scan's edges, so
#: that the curve, not the file's order, decides the order of neighbouring triangles (at 8
#: bits the sample's FIFO-32 vertex-cache misses are 0.88 per triangle, at 10 bits 0.79)
LOCALITY_BITS = 10


def _spread_bits(q: NDArray[np.uint64]) -> NDArray[np.uint64]:
    """Put the low 10 bits of each ``q`` three apart (bit i to bit 3i), for a Morton code."""
    q = q & np.uint64(0x3FF)
    q = (q | (q << np.uint64(16))) & np.uint64(0x030000FF)
    q = (q | (q << np.uint64(8))) & np.uint64(0x0300F00F)
    q = (q | (q << np.uint64(4))) & np.uint64(0x030C30C3)
    return (q | (q << np.uint64(2))) & np.uint64(0x09249249)


def locality_order(vertices: ArrayLike, faces: ArrayLike) -> NDArray[np.int64]:
    """An order of the triangles in which neighbours follow each other, for drawing.

    A rasteriser shades each vertex once per batch of triangles that uses it, and keeps the
    vertices it has shaded in a small cache: drawn in a scanner file's order (or any order
    that hops over the body) the same vertex is shaded again and again.  Sorting the
    triangles along the Morton curve of their centres (on a grid of ``2**LOCALITY_BITS``
    cells along the longest side) keeps each run of triangles on one patch of surface: on
    the bundled sample the misses of a 32-vertex FIFO cache fall from 1.33 to 0.79 per
    triangle (a shuffled mesh's: about 2.9), and a frame under Mesa's llvmpipe, which shades
    vertices on one thread, is drawn 2-4 ms sooner (``docs/measurements.md``).

    Parameters
    ----------
    vertices : (n, 3) float
        Vertex positions.
    faces : (m, 3) int
        Triangle vertex indices.

    Returns
    -------
    (m,) int64
        A permutation of ``range(m)``: draw ``faces[order]``.  Ties keep the given order.
    """
    v = np.asarray(vertices, np.float64)
    f = np.asarray(faces, np.int64).reshape(-1, 3)
    if len(f) == 0:
        return np.zeros(0, np.int64)
    centres = v[f].mean(axis=1)
    low = centres.min(axis=0)
    span = float(np.ptp(centres, axis=0).max())
    cells = (1 << LOCALITY_BITS) - 1
    scale = cells / span if span > 0.0 and np.isfinite(span) else 0.0
    grid = np.clip(np.nan_to_num((centres - low) * scale), 0, cells).astype(np.uint64)
    code = (_spread_bits(grid[:, 0]) | (_spread_bits(grid[:, 1]) << np.uint64(1))
            | (_spread_bits(grid[:, 2]) << np.uint64(2)))
    return np.argsort(code, kind="stable").astype(np.int64)


def goes_round(uv: ArrayLike, widest: float = np.pi) -> bool:
    """Whether points in a plane go round its origin.

    Parameters
    ----------
    uv : (k, 2) float64
        The points, in the plane's coordinates about the origin.
    widest : float
        The angle (radians) no two neighbouring points, seen from the origin, may span:
        pi, the origin inside their convex hull; less, the points close round it.

    Returns
    -------
    bool
        False for fewer than three points.
    """
    uv = np.asarray(uv, dtype=np.float64).reshape(-1, 2)
    if len(uv) < 3:
        return False
    a = np.sort(np.arctan2(uv[:, 1], uv[:, 0]))
    gaps = np.diff(a, append=a[0] + 2.0 * np.pi)
    return bool(gaps.max() < widest)
