"""Skinning with optimized centers of rotation (Le & Hodgins, SIGGRAPH 2016).

Linear blend skinning (LBS) blends the bones' matrices, so where a vertex has several
influences its blended matrix is no rotation and the skin shrinks as the joint bends
(scanrig's continuous weights blend over wide bands, so LBS shrinks the bands). Le and
Hodgins give every vertex ``i`` a centre of rotation ``p*_i`` in the rest pose, the
average of the mesh's triangle centroids weighted by how similar the triangle's skin
weights are to the vertex's:

    p*_i = sum_t s(w_i, w_t) a_t c_t / sum_t s(w_i, w_t) a_t          (their eq. 4)
    s(w_p, w_v) = sum_{j != k} w_pj w_pk w_vj w_vk exp(-(w_pj w_vk - w_pk w_vj)^2 / sigma^2)

(``a_t`` area, ``c_t`` centroid, ``w_t`` the mean of the triangle's vertex weights,
``sigma = 0.1``, their eq. 3). A frame then turns the vertex about its centre by the
rotation of the normalised blend of its bones' quaternions, ``R_i``, and moves the centre as
LBS does: ``v'_i = R_i (v_i - p*_i) + LBS_i(p*_i)`` (their eq. 5), and ``n'_i = R_i n_i``.
A vertex bound to one bone moves rigidly with it, exactly as in LBS, whatever its centre.

The centres depend only on the skin (vertices, faces, bones, weights) and are computed once
per rig (:func:`rotation_centers`, cached on the skin's bytes). Only pairs of bones that
both weight the vertex and the triangle contribute, so the sum runs pair by pair over the
vertices and triangles that two bones share (the bone-support restriction); the triangles of
one pair are further gathered in a ``WEIGHT_BINS`` x ``WEIGHT_BINS`` grid of their two
weights, each cell keeping its triangles' summed area terms, centroid terms and mean
weights. A cell spans 1/64 in weight, against the kernel's width ``sigma = 0.1``, so the
centres move by well under a millimetre while a vertex sums over a few hundred cells instead
of every triangle: O(n k) for k occupied cells.

:class:`CorBinding` poses the mesh: vertices grouped by their bone set, as the LBS and DQS
bindings do, a frame blends the group's quaternions and 3x4 matrices with one small product
each and then turns and moves every vertex.
"""
from __future__ import annotations

import hashlib
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from scanrig import quaternion as quat
from scanrig.arrays import readonly
from scanrig.motion.skinning import SkinningError, checked_influences
from scanrig.skeleton_def import JOINT_INDEX, JOINT_NAMES

__all__ = ["APART_CHAINS", "SIMILARITY_SIGMA", "WEIGHT_BINS", "CorBinding", "benchmark_cor",
           "rotation_centers", "skin_cor"]

#: width of the weight-similarity kernel: Le & Hodgins 2016, section 4 (sigma = 0.1)
SIMILARITY_SIGMA = 0.1
#: bone chains that swing apart about joints of their own: a vertex that both chains weight
#: (the legs' midline blend, where the mesh joins touching thighs) keeps its own position as
#: its centre, so it moves as in LBS.  Le & Hodgins' centre is the joint two bones turn
#: about; two legs have none.  The triangles that weigh like such a vertex lie along the
#: front and the back of the contact, so their average sits inside the body, about 0.1 m
#: from the vertex (heavy_female_thighs_touch: median 98 mm), and the legs' opposite swings
#: blend into a rotation neither leg makes, turning the vertex about that far point: over the
#: CMU walk that scan's thighs changed 41 % in volume with CoR against 36 % with LBS, and
#: 37 % with these centres (docs/measurements.md, "Skinning with optimized centres of rotation").
APART_CHAINS: tuple[tuple[int, ...], tuple[int, ...]] = tuple(
    tuple(JOINT_INDEX[f"{s}_{p}"] for p in ("thigh", "calf", "foot")) for s in ("left", "right"))
#: cells per weight axis in which one bone pair's triangles are gathered: 1/64 is a sixth of
#: SIMILARITY_SIGMA, so a cell's triangles differ in the kernel's exponent by at most
#: (1/64 / 0.1)^2 = 0.024 (a kernel value within 2.5 %), and their mean weights are used
WEIGHT_BINS = 64
#: vertex-by-cell kernel entries computed at once (bounds the scratch memory to ~32 MB)
_CHUNK = 1 << 22
#: a vertex whose similarity total (area-weighted, m^2) is below this keeps itself as its
#: centre: it has one influence (no pair) and moves rigidly whatever the centre is
_MIN_SIMILARITY = 1e-18
_CACHE: OrderedDict[bytes, NDArray[np.float64]] = OrderedDict()
_CACHE_SIZE = 8


def _dense_weights(bones: NDArray, weights: NDArray, n_vertices: int, n_joints: int
                   ) -> NDArray[np.float64]:
    """(n, J) weight rows from (n, k) bones and weights, each non-zero row summing to 1."""
    b, w = checked_influences(bones, weights, n_joints)
    if len(b) != n_vertices:
        raise SkinningError(f"rotation centres need bones and weights (n, k) for the "
                            f"{n_vertices} vertices: got {b.shape} and {w.shape}")
    dense = np.zeros((n_vertices, n_joints))
    np.add.at(dense, (np.repeat(np.arange(n_vertices), b.shape[1]), b.reshape(-1)),
              w.reshape(-1))
    total = dense.sum(axis=1, keepdims=True)
    return np.divide(dense, total, out=np.zeros_like(dense), where=total > 0)


def _key(*arrays: NDArray, extra: tuple) -> bytes:
    h = hashlib.blake2b(repr(extra).encode(), digest_size=20)
    for a in arrays:
        a = np.ascontiguousarray(a)
        h.update(repr((a.shape, a.dtype.str)).encode())
        h.update(a.tobytes())
    return h.digest()


def rotation_centers(vertices: ArrayLike, faces: ArrayLike, bones: ArrayLike,
                     weights: ArrayLike, *, n_joints: int = len(JOINT_NAMES),
                     sigma: float = SIMILARITY_SIGMA, bins: int = WEIGHT_BINS,
                     apart: tuple[tuple[int, ...], ...] = APART_CHAINS,
                     cache: bool = True) -> NDArray[np.float64]:
    """Every vertex's optimized centre of rotation in the rest pose (Le & Hodgins, eq. 4).

    Parameters
    ----------
    vertices : (n, 3) float64
        Rest positions.
    faces : (m, 3) int64
        Triangles of the skinned surface (faces of dropped vertices should be left out).
    bones : (n, k) int
        Joint index of each influence.
    weights : (n, k) float
        Non-negative influence weights (rows are renormalised; an all-zero row is rigid).
    n_joints : int
        Number of joints the bone indices refer to.
    sigma : float
        Width of the weight-similarity kernel (the paper's 0.1).
    bins : int
        Cells per weight axis in which a bone pair's triangles are gathered (module
        docstring); 0 sums over every triangle exactly (O(n m), for tests and checks).
    apart : tuple of tuples of int
        Bone chains with no common centre (:data:`APART_CHAINS`, the two legs): a vertex
        weighted by bones of two of them keeps its own position. ``()``: none.
    cache : bool
        Keep the result for the same inputs (compared by their bytes) and return it again.

    Returns
    -------
    (n, 3) float64
        Read-only centres. A vertex with one influence (or a blend that no triangle shares)
        gets its own position, where the centre does not change the result; so does a
        vertex weighted by two of the ``apart`` chains.

    Raises
    ------
    SkinningError
        For arrays of the wrong shape, bone indices out of range or negative weights.
    """
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    n = len(v)
    if v.shape != (n, 3):
        raise SkinningError(f"rotation centres need vertices (n, 3), got {v.shape}")
    if f.size and (f.min() < 0 or f.max() >= n):
        raise SkinningError(f"faces index vertices 0..{n - 1}, got {int(f.min())}.."
                            f"{int(f.max())}")
    key = None
    if cache:
        key = _key(v, f, np.asarray(bones), np.asarray(weights),
                   extra=(n_joints, float(sigma), int(bins), tuple(map(tuple, apart))))
        if key in _CACHE:
            _CACHE.move_to_end(key)
            return _CACHE[key]
    W = _dense_weights(np.asarray(bones), np.asarray(weights), n, n_joints)
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    area = 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)
    centroid = (a + b + c) / 3.0
    Wt = (W[f[:, 0]] + W[f[:, 1]] + W[f[:, 2]]) / 3.0
    num = np.zeros((n, 3))
    den = np.zeros(n)
    inv_s2 = 1.0 / (float(sigma) ** 2)
    on_v, on_t = W > 0, Wt > 0
    for j in range(n_joints):
        for k in range(j + 1, n_joints):
            rows = np.flatnonzero(on_v[:, j] & on_v[:, k])
            tris = np.flatnonzero(on_t[:, j] & on_t[:, k])
            if not len(rows) or not len(tris):
                continue
            tj, tk = Wt[tris, j], Wt[tris, k]
            mass = area[tris] * tj * tk
            if bins:
                cell = (np.minimum((tj * bins).astype(np.int64), bins - 1) * bins
                        + np.minimum((tk * bins).astype(np.int64), bins - 1))
                used, cell = np.unique(cell, return_inverse=True)
                m_c = np.bincount(cell, weights=mass, minlength=len(used))
                keep = m_c > 0
                safe = np.where(keep, m_c, 1.0)
                cj = np.bincount(cell, weights=mass * tj, minlength=len(used)) / safe
                ck = np.bincount(cell, weights=mass * tk, minlength=len(used)) / safe
                pc = np.stack([np.bincount(cell, weights=mass * centroid[tris, d],
                                           minlength=len(used)) for d in range(3)], axis=1)
                m_c, cj, ck, pc = m_c[keep], cj[keep], ck[keep], pc[keep]
            else:
                m_c, cj, ck, pc = mass, tj, tk, mass[:, None] * centroid[tris]
            step = max(1, _CHUNK // max(len(m_c), 1))
            for lo in range(0, len(rows), step):
                r = rows[lo:lo + step]
                vj, vk = W[r, j][:, None], W[r, k][:, None]
                kern = np.exp(-inv_s2 * (vj * ck[None] - vk * cj[None]) ** 2) * (vj * vk)
                num[r] += kern @ pc
                den[r] += kern @ m_c
    ok = den > _MIN_SIMILARITY
    chains = [np.asarray([j for j in c if 0 <= j < n_joints], dtype=np.int64) for c in apart]
    on_chain = [W[:, c].sum(axis=1) > 0 for c in chains if c.size]
    if len(on_chain) > 1:
        ok &= np.add.reduce([o.astype(np.int64) for o in on_chain]) < 2
    centres = v.copy()
    centres[ok] = num[ok] / den[ok, None]
    out = readonly(centres, np.float64)
    if key is not None:
        _CACHE[key] = out
        while len(_CACHE) > _CACHE_SIZE:
            _CACHE.popitem(last=False)
    return out


@dataclass(frozen=True, eq=False)
class CorBinding:
    """A mesh bound for skinning with optimized centers of rotation: build once, pose often.

    Stored columns follow ``order``: vertices with the same bones next to each other.

    Parameters
    ----------
    order : (n,) int64
        Stored column -> input vertex.
    inverse : (n,) int64
        Input vertex -> stored column.
    bounds : (G + 1,) int64
        Columns ``[bounds[g], bounds[g + 1])`` form group g.
    group_bones : (G, k) int64
        Each group's bones in index order (unused slots repeat the first, with weight 0).
    weights_t : (k, n) float32
        Weight per slot.
    centers_t : (3, n) float32
        The rest centres of rotation ``p*``.
    offsets_t : (3, n) float32
        ``v - p*``: the rest vertex seen from its centre.
    normals_t : (3, n) float32
        Rest unit normals.
    n_joints : int
        Skinning matrices per frame.
    """
    order: NDArray[np.int64]
    inverse: NDArray[np.int64]
    bounds: NDArray[np.int64]
    group_bones: NDArray[np.int64]
    weights_t: NDArray[np.float32]
    centers_t: NDArray[np.float32]
    offsets_t: NDArray[np.float32]
    normals_t: NDArray[np.float32]
    n_joints: int

    @classmethod
    def build(cls, vertices: ArrayLike, normals: ArrayLike, bones: ArrayLike,
              weights: ArrayLike, centers: ArrayLike, *,
              n_joints: int = len(JOINT_NAMES)) -> CorBinding:
        """Bind a skinned mesh with its centres of rotation.

        Parameters
        ----------
        vertices : (n, 3) float
            Rest positions.
        normals : (n, 3) float
            Rest normals (normalised here).
        bones : (n, k) int
            Joint index of each influence.
        weights : (n, k) float
            Non-negative weights (rows renormalised; an all-zero row binds rigidly to
            bone 0).
        centers : (n, 3) float
            Centres of rotation (:func:`rotation_centers`).
        n_joints : int
            Skinning matrices per frame.

        Returns
        -------
        CorBinding
            The binding.

        Raises
        ------
        SkinningError
            For arrays of the wrong shape, bone indices out of range or negative weights.
        """
        v = np.asarray(vertices, dtype=np.float64)
        nrm = np.asarray(normals, dtype=np.float64)
        p = np.asarray(centers, dtype=np.float64)
        n = len(v)
        if v.shape != (n, 3) or nrm.shape != (n, 3) or p.shape != (n, 3):
            raise SkinningError(f"CoR skinning needs vertices, normals and centers (n, 3): "
                                f"got {v.shape}, {nrm.shape}, {p.shape}")
        W = _dense_weights(np.asarray(bones), np.asarray(weights), n, n_joints)
        W[W.sum(axis=1) == 0, 0] = 1.0
        k = max(1, int(np.count_nonzero(W, axis=1).max(initial=1)))
        # the k largest influences, sorted by bone index, unused slots repeating the first
        top = np.argsort(-W, axis=1, kind="stable")[:, :k]
        w = np.take_along_axis(W, top, axis=1)
        b = np.where(w > 0, top, n_joints + 1)
        slot = np.argsort(b, axis=1, kind="stable")
        b = np.take_along_axis(b, slot, axis=1)
        w = np.take_along_axis(w, slot, axis=1)
        b = np.where(w > 0, b, b[:, :1]).astype(np.int64)
        code = b @ (n_joints ** np.arange(k, dtype=np.int64))
        _, first, group = np.unique(code, return_index=True, return_inverse=True)
        group = group.reshape(-1)
        order = np.argsort(group, kind="stable").astype(np.int64)
        inverse = np.empty_like(order)
        inverse[order] = np.arange(n)
        bounds = np.searchsorted(group[order], np.arange(len(first) + 1)).astype(np.int64)
        length = np.linalg.norm(nrm, axis=1, keepdims=True)
        nrm = nrm / np.where(length > 0, length, 1.0)
        return cls(order=readonly(order, np.int64), inverse=readonly(inverse, np.int64),
                   bounds=readonly(bounds, np.int64), group_bones=readonly(b[first], np.int64),
                   weights_t=readonly(w[order].T, np.float32),
                   centers_t=readonly(p[order].T, np.float32),
                   offsets_t=readonly((v - p)[order].T, np.float32),
                   normals_t=readonly(nrm[order].T, np.float32), n_joints=int(n_joints))

    @classmethod
    def from_rig(cls, rig, normals: ArrayLike | None = None) -> CorBinding:
        """Bind every vertex of a rig (dropped ones rigidly), centres from its kept faces.

        Parameters
        ----------
        rig : scanrig.rig.Rig
            Vertices, faces, kept mask and skin (bones, weights).
        normals : (n, 3) float, optional
            Rest normals; the area-weighted vertex normals by default.

        Returns
        -------
        CorBinding
            The binding of all ``len(rig.vertices)`` vertices.
        """
        from scanrig.geometry import vertex_normals
        v = np.asarray(rig.vertices, dtype=np.float64)
        nrm = vertex_normals(v, rig.faces) if normals is None else normals
        kept = np.asarray(rig.kept, dtype=bool)
        faces = np.asarray(rig.faces)[kept[np.asarray(rig.faces)].all(axis=1)]
        centres = rotation_centers(v, faces, rig.skin.bones, rig.skin.weights)
        return cls.build(v, nrm, rig.skin.bones, rig.skin.weights, centres)

    @property
    def n_vertices(self) -> int:
        """Vertices the binding poses."""
        return len(self.order)

    def apply(self, matrices: ArrayLike, *, out: tuple[NDArray[np.float32],
                                                       NDArray[np.float32]] | None = None
              ) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
        """Pose the mesh by one frame: ``v' = R (v - p*) + LBS(p*)``, ``n' = R n``.

        Parameters
        ----------
        matrices : (J, 4, 4) float
            Rigid skinning matrices of one frame
            (:func:`scanrig.motion.skinning.global_transforms`).
        out : tuple of two (n, 3) float32, optional
            Arrays to write the vertices and normals into.

        Returns
        -------
        vertices : (n, 3) float32
            Posed positions, input vertex order.
        normals : (n, 3) float32
            Posed unit normals.

        Raises
        ------
        SkinningError
            For matrices of the wrong shape.
        """
        m = np.asarray(matrices, dtype=np.float64)
        if m.shape != (self.n_joints, 4, 4):
            raise SkinningError(f"expected one frame of matrices ({self.n_joints}, 4, 4), "
                                f"got {m.shape}")
        q = quat.from_matrix(m[:, :3, :3]).astype(np.float32)               # (J, 4)
        rows = np.ascontiguousarray(m[:, :3, :].reshape(self.n_joints, 12), np.float32)
        n = self.n_vertices
        qb = np.empty((4, n), np.float32)
        mb = np.empty((12, n), np.float32)
        for g, gb in enumerate(self.group_bones):
            lo, hi = self.bounds[g], self.bounds[g + 1]
            d = q[gb]
            d = d * np.where(d @ d[0] < 0, -1.0, 1.0).astype(np.float32)[:, None]
            w = self.weights_t[:, lo:hi]
            np.matmul(d.T, w, out=qb[:, lo:hi])
            np.matmul(rows[gb].T, w, out=mb[:, lo:hi])
        qb *= 1.0 / np.sqrt(np.maximum(np.einsum("ij,ij->j", qb, qb), 1e-30))
        px, py, pz = self.centers_t
        pos = _rotate_columns(qb, self.offsets_t)
        for r in range(3):               # + LBS(p*) = blended (3, 4) matrix @ (p*, 1)
            pos[r] += mb[4 * r] * px
            pos[r] += mb[4 * r + 1] * py
            pos[r] += mb[4 * r + 2] * pz
            pos[r] += mb[4 * r + 3]
        nrm = _rotate_columns(qb, self.normals_t)
        out_v, out_n = (np.empty((n, 3), np.float32), np.empty((n, 3), np.float32)) \
            if out is None else out
        out_v[...] = np.take(pos, self.inverse, axis=1).T
        out_n[...] = np.take(nrm, self.inverse, axis=1).T
        return out_v, out_n


def _rotate_columns(q: NDArray[np.float32], v: NDArray[np.float32]) -> NDArray[np.float32]:
    """Rotate the columns of ``v`` (3, n) by the unit quaternions in the columns of ``q``."""
    rx, ry, rz, rw = q
    x, y, z = v
    tx = 2.0 * (ry * z - rz * y)                 # t = 2 r x v;  v' = v + w t + r x t
    ty = 2.0 * (rz * x - rx * z)
    tz = 2.0 * (rx * y - ry * x)
    return np.stack([x + rw * tx + (ry * tz - rz * ty),
                     y + rw * ty + (rz * tx - rx * tz),
                     z + rw * tz + (rx * ty - ry * tx)])


def skin_cor(vertices: ArrayLike, normals: ArrayLike, faces: ArrayLike, bones: ArrayLike,
             weights: ArrayLike, matrices: ArrayLike
             ) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
    """Skinning with optimized centers of rotation, in one call.

    Parameters
    ----------
    vertices : (n, 3) float
        Rest positions.
    normals : (n, 3) float
        Rest normals.
    faces : (m, 3) int
        The surface's triangles (the centres are averages over them).
    bones : (n, k) int
        Joint index of each influence.
    weights : (n, k) float
        Influence weights.
    matrices : (J, 4, 4) float
        Rigid skinning matrices of one frame.

    Returns
    -------
    vertices : (n, 3) float32
        Posed positions.
    normals : (n, 3) float32
        Posed unit normals.
    """
    m = np.asarray(matrices)
    centres = rotation_centers(vertices, faces, bones, weights, n_joints=len(m))
    return CorBinding.build(vertices, normals, bones, weights, centres,
                            n_joints=len(m)).apply(m)


def benchmark_cor(rig, *, n_vertices: int = 200_000, n_frames: int = 30, seed: int = 0
                  ) -> dict:
    """Time CoR skinning as :func:`scanrig.motion.skinning.benchmark_skinning` times LBS.

    The rig's skin is tiled to ``n_vertices`` (:func:`scanrig.motion.skinning.tiled_skin`),
    its centres with it (a copy of the mesh has the copy's centres), and posed by
    :meth:`CorBinding.apply` into preallocated arrays, positions and normals, in the same
    ``n_frames`` random poses (same ``seed``) as the LBS benchmark.

    Parameters
    ----------
    rig : scanrig.rig.Rig
        A real rig.
    n_vertices : int
        Vertices to skin.
    n_frames : int
        Frames timed.
    seed : int
        Seed of the random poses.

    Returns
    -------
    dict
        ``n_vertices``; ``centers_s``: CPU seconds of :func:`rotation_centers` on the rig
        itself (not cached); ``cor_ms``: median milliseconds per frame;
        ``cor_vertices_per_s``; ``function``: what was timed.
    """
    import time

    from scanrig.motion.skinning import random_poses, tiled_skin
    kept = np.asarray(rig.kept, dtype=bool)
    faces = np.asarray(rig.faces)[kept[np.asarray(rig.faces)].all(axis=1)]
    t0 = time.process_time()
    centres = rotation_centers(rig.vertices, faces, rig.skin.bones, rig.skin.weights,
                               cache=False)
    centers_s = time.process_time() - t0
    v, nrm, bones, weights = tiled_skin(rig, n_vertices)
    reps = -(-int(n_vertices) // int(kept.sum()))
    shift = (1e-3 * np.arange(reps))[:, None, None] * np.array([1.0, 0.0, 0.0])
    tiled = (centres[kept][None] + shift).reshape(-1, 3)[:len(v)]
    mats = random_poses(rig, n_frames, seed)
    binding = CorBinding.build(v, nrm, bones, weights, tiled)
    out = (np.empty((len(v), 3), np.float32), np.empty((len(v), 3), np.float32))
    binding.apply(mats[0], out=out)
    times = []
    for f in range(n_frames):
        t = time.perf_counter()
        binding.apply(mats[f], out=out)
        times.append(time.perf_counter() - t)
    ms = 1e3 * float(np.median(times))
    return {"n_vertices": len(v), "centers_s": centers_s, "cor_ms": ms,
            "cor_vertices_per_s": len(v) / (ms / 1e3),
            "function": "scanrig.motion.cor.CorBinding.apply, positions and normals into "
                        "preallocated arrays"}
