"""A coarser copy of a skinned mesh: fewer triangles, the same skeleton.

The simplified surface comes from ``fast_simplification`` (quadric edge collapse); its
vertices are new points, so each takes the skin weights of the nearest full-resolution
vertex.  Nearest-vertex transfer keeps every limb moving even at a few hundred triangles,
where barycentric interpolation on a far-away projected surface would blur bones together.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree

from scanrig.arrays import readonly
from scanrig.errors import ExportError
from scanrig.geometry import local_index

__all__ = ["SkinnedMesh", "simplify_skinned", "keep_every_bone"]


@dataclass(frozen=True)
class SkinnedMesh:
    """A triangle mesh with up to ``k`` bone influences per vertex.

    The arrays are stored read-only, cast to the dtypes given here.

    Parameters
    ----------
    vertices : (n, 3) float64
        Vertex positions.
    faces : (m, 3) int64
        Triangle vertex indices.
    bones : (n, k) int16
        Bone indices, 0 where the weight is 0.
    weights : (n, k) float32
        Non-negative, summing to 1 per vertex.
    """
    vertices: NDArray[np.float64]
    faces: NDArray[np.int64]
    bones: NDArray[np.int16]
    weights: NDArray[np.float32]

    def __post_init__(self) -> None:
        for name, dt in (("vertices", np.float64), ("faces", np.int64), ("bones", np.int16),
                         ("weights", np.float32)):
            object.__setattr__(self, name, readonly(getattr(self, name), dt))


def simplify_skinned(vertices: ArrayLike, faces: ArrayLike, bones: ArrayLike,
                     weights: ArrayLike, *, target_triangles: int) -> SkinnedMesh:
    """Simplify a skinned mesh to about ``target_triangles`` and carry its weights over.

    Parameters
    ----------
    vertices : (n, 3) float64
        The full-resolution mesh (every vertex weighted).
    faces : (m, 3) int64
        Its triangles.
    bones : (n, k) int
        Bone indices per vertex.
    weights : (n, k) float
        Weights per vertex.
    target_triangles : int
        The wanted triangle count (>= 4); a mesh already that small is returned as it is,
        without unreferenced vertices.

    Returns
    -------
    SkinnedMesh
        Vertex i has the bones and weights of the full-resolution surface vertex nearest to
        it, except that every bone with weight on the full mesh keeps weight on at least one
        simplified vertex (see :func:`keep_every_bone`); vertices no triangle uses are
        dropped.

    Raises
    ------
    ExportError
        For ``target_triangles`` below 4, or a mesh with no triangles.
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
    used = np.zeros(len(points), dtype=bool)
    used[tris.ravel()] = True
    points, tris = points[used], local_index(used)[tris]
    bones, weights = np.asarray(bones), np.asarray(weights)
    source = np.unique(faces)                 # transfer only from vertices on the surface
    _, nearest = cKDTree(vertices[source]).query(points)
    nearest = keep_every_bone(points, vertices, bones, weights, source[nearest])
    return SkinnedMesh(points, tris, bones[nearest], weights[nearest])


def keep_every_bone(points: NDArray[np.float64], vertices: NDArray[np.float64],
                    bones: NDArray[np.integer], weights: NDArray[np.floating],
                    nearest: NDArray[np.int64]) -> NDArray[np.int64]:
    """Make every bone that moves the full mesh also move the simplified one.

    A small region (a clavicle) can lose all its simplified vertices to its neighbours.  For
    each such bone, the simplified vertex closest to one of that bone's full-resolution
    vertices takes that vertex's weights instead of its nearest one's, unless it is the last
    simplified vertex of a bone of its own.

    Parameters
    ----------
    points : (p, 3) float64
        The simplified mesh's vertices.
    vertices : (n, 3) float64
        The full-resolution mesh's vertices.
    bones : (n, k) int
        Bone indices per full-resolution vertex.
    weights : (n, k) float
        Weights per full-resolution vertex.
    nearest : (p,) int64
        The full-resolution vertex each simplified vertex takes its weights from (not
        changed).

    Returns
    -------
    (p,) int64
        ``nearest`` with the changes above: the source vertex per simplified vertex.
    """
    nearest = nearest.copy()
    n_bones = int(bones.max()) + 1 if bones.size else 0

    def carriers(rows: np.ndarray) -> np.ndarray:         # simplified vertices per bone
        used = weights[rows] > 0
        return np.bincount(bones[rows][used].ravel(), minlength=n_bones)

    full = np.flatnonzero(np.bincount(bones[weights > 0].ravel(), minlength=n_bones))
    count = carriers(nearest)
    tree = cKDTree(points)
    for bone in full[count[full] == 0]:
        owners = np.flatnonzero(((bones == bone) & (weights > 0)).any(axis=1))
        main = owners[bones[owners, 0] == bone]           # prefer vertices it dominates
        owners = main if len(main) else owners
        near = min(len(points), 16)                       # a few candidates per owner
        dist, lod_vertex = tree.query(vertices[owners], k=near)
        dist, lod_vertex = dist.reshape(len(owners), near), lod_vertex.reshape(len(owners), near)
        for flat in np.argsort(dist, axis=None, kind="stable"):
            owner, i = owners[flat // near], lod_vertex.flat[flat]
            own = bones[nearest[i]][weights[nearest[i]] > 0]
            if (count[own] > 1).all():
                count[own] -= 1
                nearest[i] = owner
                count += carriers(nearest[i:i + 1])
                break
    return nearest
