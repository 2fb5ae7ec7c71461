"""A coarser copy of a skinned mesh: fewer triangles, the same skeleton.

The simplified surface comes from ``fast_simplification`` (quadric edge collapse); its
vertices are new points, so each takes the skin weights of the nearest full-resolution
vertex.  Nearest-vertex transfer keeps every limb moving even at a few hundred triangles,
where barycentric interpolation on a far-away projected surface would blur bones together.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from .errors import ExportError
from .rig import readonly


@dataclass(frozen=True)
class SkinnedMesh:
    """A triangle mesh with up to ``k`` bone influences per vertex.

    vertices : (n, 3) float64
    faces    : (m, 3) int64
    bones    : (n, k) int16    bone indices, 0 where the weight is 0
    weights  : (n, k) float32  non-negative, summing to 1 per vertex
    """
    vertices: np.ndarray
    faces: np.ndarray
    bones: np.ndarray
    weights: np.ndarray

    def __post_init__(self) -> None:
        for name, dt in (("vertices", np.float64), ("faces", np.int64), ("bones", np.int16),
                         ("weights", np.float32)):
            object.__setattr__(self, name, readonly(getattr(self, name), dt))


def simplify_skinned(vertices: np.ndarray, faces: np.ndarray, bones: np.ndarray,
                     weights: np.ndarray, *, target_triangles: int) -> SkinnedMesh:
    """Simplify a skinned mesh to about ``target_triangles`` and carry its weights over.

    vertices : (n, 3) float64   the full-resolution mesh (every vertex weighted)
    faces    : (m, 3) int64
    bones    : (n, k) int       bone indices per vertex
    weights  : (n, k) float     weights per vertex
    target_triangles            wanted triangle count (>= 4); a mesh already that small is
                                returned as it is, without unreferenced vertices
    Returns a SkinnedMesh whose vertex i has the bones and weights of the full-resolution
    vertex nearest to it; vertices no triangle uses are dropped.
    """
    import fast_simplification  # a project dependency; imported here to keep import light

    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    if int(target_triangles) < 4:
        raise ExportError(f"a simplified mesh needs at least 4 triangles: got "
                          f"lod_triangles={target_triangles}")
    if len(faces) == 0:
        raise ExportError("cannot simplify a mesh with no triangles: the body mesh is empty")
    if len(faces) > target_triangles:
        reduction = 1.0 - float(target_triangles) / len(faces)
        points, tris = fast_simplification.simplify(vertices, faces.astype(np.int32),
                                                    target_reduction=reduction)
        points = np.asarray(points, dtype=np.float64)
        tris = np.asarray(tris, dtype=np.int64).reshape(-1, 3)
    else:
        points, tris = vertices, faces
    used = np.unique(tris)
    remap = np.full(len(points), -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    points, tris = points[used], remap[tris]
    source = np.unique(faces)                 # transfer only from vertices on the surface
    _, nearest = cKDTree(vertices[source]).query(points)
    nearest = source[nearest]
    return SkinnedMesh(points, tris, np.asarray(bones)[nearest], np.asarray(weights)[nearest])
