"""Skinning: pose the scan's vertices from joint rotations.

Linear blend skinning (LBS) blends the bones' 3x4 matrices per vertex; dual-quaternion
skinning (DQS, Kavan et al. 2007) blends unit dual quaternions, which keeps a twisted limb's
volume where LBS collapses it ("candy wrapper").

Speed comes from a plan built once per mesh (:class:`SkinningPlan`, libigl's
precompute/solve split): vertices grouped by their set of non-zero influences, their rest
positions, normals and weights stored as rows in that order, and a frame posed by one call of
a compiled kernel (:mod:`scanrig.motion.lbs_kernel`, numba), whose loops run along each
group's vertices with the group's matrices held fixed, so that they vectorise.  Playback keeps
its mesh in the plan's vertex order (``plan_order=True``); otherwise one more compiled loop
moves the rows back to the input order.
:class:`SkinBinding` adds DQS, which blends the group's sign-fixed dual quaternions with one
``(8, k) @ (k, n_g)`` product per group.  The contract functions :func:`skin_lbs` /
:func:`skin_dqs` build the binding and use it once.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import ConvexHull, QhullError

from scanrig import quaternion as quat
from scanrig.arrays import readonly
from scanrig.errors import ScanRigError
from scanrig.machine import load_average
from scanrig.skeleton_def import JOINT_NAMES, JOINT_PARENT_INDEX

__all__ = ["CHUNK", "SkinBinding", "SkinningError", "SkinningPlan",
           "animation_transforms", "benchmark_skinning", "checked_influences", "closed_volume",
           "global_transforms", "limb_volume_change", "matrices_to_dual_quaternions",
           "random_poses", "skin_dqs", "skin_lbs", "tiled_skin"]


class SkinningError(ScanRigError, ValueError):
    """Skinning input of the wrong shape or out of range."""


# ======================================================================= transforms
def global_transforms(rest_joints: ArrayLike, parents: Sequence[int], rotations: ArrayLike,
                      root_translation: ArrayLike) -> NDArray[np.float64]:
    """Skinning matrices ``posed_global @ inverse(rest_global)`` for every frame and joint.

    Parameters
    ----------
    rest_joints : ArrayLike
        (J, 3) float rest joint positions (rest frames world-aligned).
    parents : sequence of int
        (J,) parent index, -1 for the root; ``parents[j] < j``.
    rotations : ArrayLike
        (F, J, 4) float local rotations (x, y, z, w) relative to rest, in the parent's rest
        frame; (J, 4) for one frame.
    root_translation : ArrayLike
        (F, 3) float posed root joint position; (3,) for one frame.

    Returns
    -------
    NDArray[np.float64]
        (F, J, 4, 4) (or (J, 4, 4) for one frame): a rest-pose vertex ``v`` bound to joint j
        goes to ``M[f, j] @ [v, 1]``.

    Raises
    ------
    SkinningError
        On arrays of the wrong shape, or a parent that does not come before its child.
    """
    rest = np.asarray(rest_joints, dtype=np.float64)
    rot = np.asarray(rotations, dtype=np.float64)
    root = np.asarray(root_translation, dtype=np.float64)
    single = rot.ndim == 2
    if single:
        rot, root = rot[None], root.reshape(1, 3)
    n_joints = len(rest)
    if rest.shape != (n_joints, 3) or len(parents) != n_joints or \
            rot.shape[1:] != (n_joints, 4) or root.shape != (rot.shape[0], 3):
        raise SkinningError(f"global_transforms needs rest_joints (J, 3), parents (J,), "
                            f"rotations (F, J, 4), root_translation (F, 3); got "
                            f"{rest.shape}, {len(parents)}, {rot.shape}, {root.shape}")
    f = rot.shape[0]
    world = np.empty((f, n_joints, 4))
    pos = np.empty((f, n_joints, 3))
    for j, p in enumerate(parents):
        if p < 0:
            world[:, j] = rot[:, j]
            pos[:, j] = root
        else:
            if p >= j:
                raise SkinningError(f"parents must come before their children: joint {j} "
                                    f"has parent {p}")
            world[:, j] = quat.multiply(world[:, p], rot[:, j])
            pos[:, j] = pos[:, p] + quat.rotate(world[:, p], rest[j] - rest[p])
    out = np.zeros((f, n_joints, 4, 4))
    r = quat.to_matrix(world)
    out[..., :3, :3] = r
    out[..., :3, 3] = pos - np.einsum("fjab,jb->fja", r, rest)
    out[..., 3, 3] = 1.0
    return out[0] if single else out


def animation_transforms(animation, rest_joints: ArrayLike) -> NDArray[np.float64]:
    """:func:`global_transforms` of an animation on the rig's skeleton.

    Parameters
    ----------
    animation : scanrig.motion.retarget.Animation
        Its ``rotations`` (F, 19, 4) and ``root_translation`` (F, 3).
    rest_joints : ArrayLike
        (19, 3) the rig's rest joints.

    Returns
    -------
    NDArray[np.float64]
        (F, 19, 4, 4) skinning matrices.
    """
    return global_transforms(rest_joints, JOINT_PARENT_INDEX, animation.rotations,
                             animation.root_translation)


def matrices_to_dual_quaternions(matrices: ArrayLike) -> NDArray[np.float64]:
    """Rigid matrices as unit dual quaternions.

    Parameters
    ----------
    matrices : ArrayLike
        (..., 4, 4) rigid transforms.

    Returns
    -------
    NDArray[np.float64]
        (..., 8): the rotation (x, y, z, w) followed by the dual part
        ``0.5 * (t, 0) * rotation``.
    """
    m = np.asarray(matrices, dtype=np.float64)
    qr = quat.from_matrix(m[..., :3, :3])
    t = np.concatenate([m[..., :3, 3], np.zeros(m.shape[:-2] + (1,))], axis=-1)
    qd = 0.5 * quat.multiply(t, qr)
    return np.concatenate([qr, qd], axis=-1)


# ============================================================================= plan
#: the most vertices of one bone set the compiled kernel poses at a time: a blended chunk sums
#: its bones' matrices per vertex into twelve float32 rows of this length (48 KB), which stay
#: in the core's cache between its passes (``lbs_kernel``)
CHUNK = 1024


def _set_codes(used: NDArray[np.bool_]) -> tuple[NDArray[np.int64], NDArray[np.int64],
                                                  NDArray[np.int64]]:
    """Distinct rows of a boolean (m, J) matrix: (first row of each, row -> set, rows per
    set)."""
    if len(used) == 0:
        z = np.zeros(0, np.int64)
        return z, z, z
    if used.shape[1] <= 62:
        code = used.astype(np.int64) @ (np.int64(1) << np.arange(used.shape[1], dtype=np.int64))
        _, first, group, counts = np.unique(code, return_index=True, return_inverse=True,
                                            return_counts=True)
    else:
        _, first, group, counts = np.unique(used, axis=0, return_index=True,
                                            return_inverse=True, return_counts=True)
    return first.astype(np.int64), group.reshape(-1).astype(np.int64), counts.astype(np.int64)


def _kernels():
    """The compiled frame and the move back to the input order (imported on first use:
    numba's import and its on-disk cache cost a few tenths of a second, which only posing
    should pay)."""
    from scanrig.motion.lbs_kernel import lbs_frame, rows_to
    return lbs_frame, rows_to


@dataclass(frozen=True, eq=False)
class SkinningPlan:
    """Linear blend skinning of one mesh, precomputed: build once, pose every frame.

    The stored ("plan") order groups the vertices by their set of non-zero influences
    (single-bone sets first, then by influence count), and keeps the rest positions and
    normals as six float32 rows and one weight row per influence slot in that order.  A
    frame is one call of the compiled kernel (:func:`scanrig.motion.lbs_kernel.lbs_frame`),
    which poses the groups chunk by chunk and writes (n, 3) rows in plan order straight into
    the caller's arrays; for an input-order frame one more compiled loop moves them back.

    Attributes
    ----------
    order : NDArray[np.int64]
        (n,) plan row -> input vertex.
    bounds : NDArray[np.int64]
        (G + 1,) rows ``[bounds[g], bounds[g+1])`` form group g, one per bone set, groups of
        one influence first, then two, three, ...
    group_bones : tuple of NDArray[np.int64]
        G (k_g,) arrays, each group's bones in index order.
    chunks : NDArray[np.int64]
        (C, 3 + K) per chunk of at most CHUNK rows of one group: first and end row, the
        group's influence count k, its k bones (the rest of the row 0).
    rest : NDArray[np.float32]
        (6, n) rest x, y, z and unit normal x, y, z, plan order.
    weights : NDArray[np.float32]
        (K, n) weight of each vertex's influence slot s (its group's bone s), plan order;
        K is the largest influence count (at least 1).
    n_bone_sets : int
        Distinct sets of non-zero influences in the skin (= G).
    n_joints : int
        Skinning matrices per frame.

    Notes
    -----
    The kernel's scratch (and the rows an input-order frame passes through) live in a
    private dict, so a plan poses one frame at a time (one plan per thread).
    """
    order: NDArray[np.int64]
    bounds: NDArray[np.int64]
    group_bones: tuple
    chunks: NDArray[np.int64]
    rest: NDArray[np.float32]
    weights: NDArray[np.float32]
    n_bone_sets: int
    n_joints: int
    _scratch: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    @classmethod
    def from_skin(cls, bones: ArrayLike, weights: ArrayLike, vertices: ArrayLike,
                  normals: ArrayLike, *, n_joints: int = len(JOINT_NAMES)) -> "SkinningPlan":
        """Plan LBS of a skinned mesh.

        Parameters
        ----------
        bones : ArrayLike
            (n, k) int joint index of each influence ((n,) for one each).
        weights : ArrayLike
            (n, k) float, non-negative; rows are renormalised, repeated bones merged, zero
            weights dropped; an all-zero row binds rigidly to bone 0.
        vertices : ArrayLike
            (n, 3) float rest positions.
        normals : ArrayLike
            (n, 3) float rest normals (normalised here).
        n_joints : int
            J, the number of skinning matrices a frame has.

        Returns
        -------
        SkinningPlan
            The plan; :meth:`apply` poses a frame.

        Raises
        ------
        SkinningError
            On arrays of the wrong shape, bone indices out of range or negative weights.
        """
        b, w = checked_influences(bones, weights, n_joints)
        v = np.asarray(vertices, dtype=np.float64)
        nrm = np.asarray(normals, dtype=np.float64)
        n = len(b)
        if v.shape != (n, 3) or nrm.shape != (n, 3):
            raise SkinningError(f"skinning needs vertices (n, 3) and normals (n, 3) for the "
                                f"{n} rows of bones and weights: got {v.shape}, {nrm.shape}")
        length = np.linalg.norm(nrm, axis=1, keepdims=True)
        nrm = nrm / np.where(length > 0, length, 1.0)
        dense = np.bincount((np.arange(n)[:, None] * n_joints + b).reshape(-1),
                            weights=w.reshape(-1), minlength=n * n_joints
                            ).astype(np.float64, copy=False).reshape(n, n_joints)
        total = dense.sum(axis=1)
        dense[total == 0, 0] = 1.0
        dense /= dense.sum(axis=1, keepdims=True)
        used = dense > 0
        first, of_vertex, counts = _set_codes(used)
        k_of_set = used[first].sum(axis=1) if len(first) else np.zeros(0, np.int64)
        # sets by influence count, then by first appearance in the input
        sets_in_order = np.lexsort((first, k_of_set))
        set_rank = np.empty(len(first), np.int64)
        set_rank[sets_in_order] = np.arange(len(first))
        order = np.argsort(set_rank[of_vertex], kind="stable").astype(np.int64)
        bounds = np.concatenate([[0], np.cumsum(counts[sets_in_order])]).astype(np.int64)
        k_max = max(int(k_of_set.max()) if len(first) else 1, 1)
        group_bones = tuple(readonly(np.flatnonzero(used[first[s]]), np.int64)
                            for s in sets_in_order)
        slot_weights = np.zeros((k_max, n), np.float32)
        chunks = []
        for g, gb in enumerate(group_bones):
            lo, hi = int(bounds[g]), int(bounds[g + 1])
            slot_weights[:len(gb), lo:hi] = dense[order[lo:hi]][:, gb].T
            chunks += [[c, min(c + CHUNK, hi), len(gb), *gb, *[0] * (k_max - len(gb))]
                       for c in range(lo, hi, CHUNK)]
        rest = np.ascontiguousarray(np.concatenate([v[order].T, nrm[order].T]), np.float32)
        return cls(order=readonly(order, np.int64), bounds=readonly(bounds, np.int64),
                   group_bones=group_bones,
                   chunks=readonly(np.array(chunks, np.int64).reshape(-1, 3 + k_max),
                                   np.int64),
                   rest=readonly(rest, np.float32), weights=readonly(slot_weights, np.float32),
                   n_bone_sets=len(first), n_joints=int(n_joints))

    @property
    def n_vertices(self) -> int:
        """Vertices the plan poses."""
        return len(self.order)

    @property
    def n_groups(self) -> int:
        """Groups of vertices sharing a bone set."""
        return len(self.bounds) - 1

    def allocate(self) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
        """New output arrays for :meth:`apply`.

        Returns
        -------
        vertices, normals : NDArray[np.float32]
            (n, 3) each, uninitialised.
        """
        return (np.empty((self.n_vertices, 3), np.float32),
                np.empty((self.n_vertices, 3), np.float32))

    @property
    def inverse(self) -> NDArray[np.int64]:
        """(n,) input vertex -> plan row, the inverse of ``order``.

        Row ``inverse[i]`` of a plan-order frame (:meth:`apply` with ``plan_order=True``) is
        input vertex ``i``; a mesh shown in plan order takes ``inverse[faces]`` as its faces.
        """
        if "inverse" not in self._scratch:
            inverse = np.empty(self.n_vertices, np.int64)
            inverse[self.order] = np.arange(self.n_vertices)
            self._scratch["inverse"] = readonly(inverse, np.int64)
        return self._scratch["inverse"]

    def apply(self, matrices: ArrayLike, *,
              out: tuple[NDArray[np.float32], NDArray[np.float32]] | None = None,
              plan_order: bool = False) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
        """Pose the mesh by one frame of LBS.

        Parameters
        ----------
        matrices : ArrayLike
            (J, 4, 4) float skinning matrices (:func:`global_transforms`).
        out : tuple of NDArray[np.float32], optional
            (vertices, normals), each a writable C-contiguous (n, 3) float32 array
            (:meth:`allocate`), written in place: playback reuses them every frame.
        plan_order : bool
            Write the rows in the plan's order (row r is input vertex ``order[r]``;
            :attr:`inverse` maps back) instead of the input order: it saves moving the frame
            back, which a consumer that keeps its mesh in plan order (the window's playback)
            does not need.

        Returns
        -------
        vertices, normals : NDArray[np.float32]
            (n, 3) each (the ``out`` arrays when given), input vertex order unless
            ``plan_order``: ``sum_s w_s M[b_s] @ (v, 1)`` and the normalised
            ``sum_s w_s R[b_s] @ n`` (a normal blended to zero stays zero).

        Raises
        ------
        SkinningError
            On matrices of the wrong shape or unusable output arrays.
        """
        m = np.asarray(matrices)
        if m.shape != (self.n_joints, 4, 4):
            raise SkinningError(f"expected one frame of matrices ({self.n_joints}, 4, 4), "
                                f"got {m.shape}")
        out_v, out_n = self.allocate() if out is None else out
        for a in (out_v, out_n):
            if a.shape != (self.n_vertices, 3) or a.dtype != np.float32 or \
                    not a.flags.c_contiguous or not a.flags.writeable:
                raise SkinningError(f"skinning output arrays must be writable C-contiguous "
                                    f"({self.n_vertices}, 3) float32, got {a.shape} {a.dtype}")
        w = self._scratch
        if "kernel" not in w:
            frame, move = _kernels()
            w.update(kernel=frame, move=move, work=np.empty((12, CHUNK), np.float32))
        if plan_order:
            rows_v, rows_n = out_v, out_n
        else:
            if "pos" not in w:
                w.update(pos=np.empty((self.n_vertices, 3), np.float32),
                         nrm=np.empty((self.n_vertices, 3), np.float32))
            rows_v, rows_n = w["pos"], w["nrm"]
        mats = np.ascontiguousarray(m[:, :3, :], dtype=np.float32).reshape(self.n_joints, 12)
        w["kernel"](mats, self.chunks, self.rest, self.weights, rows_v.reshape(-1),
                    rows_n.reshape(-1), w["work"])
        if not plan_order:
            w["move"](rows_v, self.order, out_v)
            w["move"](rows_n, self.order, out_n)
        return out_v, out_n

def checked_influences(bones: ArrayLike, weights: ArrayLike, n_joints: int
                       ) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """Skinning influences checked: one shape, indices in range, weights finite, >= 0.

    Parameters
    ----------
    bones : (n, k) or (n,) int
        Bone indices per vertex (a 1-D array is one influence each).
    weights : (n, k) or (n,) float
        Their weights.
    n_joints : int
        Skinning matrices per frame.

    Returns
    -------
    bones : (n, k) int64
    weights : (n, k) float64

    Raises
    ------
    SkinningError
        For other shapes, indices out of range, or negative or non-finite weights.
    """
    b = np.asarray(bones)
    w = np.asarray(weights, dtype=np.float64)
    if b.ndim == 1:
        b, w = b[:, None], w.reshape(-1, 1)
    if b.ndim != 2 or b.shape != w.shape:
        raise SkinningError(f"skinning needs bones and weights of one shape (n, k): got "
                            f"{b.shape} and {w.shape}")
    if b.size and (b.min() < 0 or b.max() >= n_joints):
        raise SkinningError(f"bone indices must lie in [0, {n_joints}), got "
                            f"{int(b.min())}..{int(b.max())}")
    if np.any(w < 0) or not np.all(np.isfinite(w)):
        raise SkinningError("skinning weights must be finite and non-negative")
    return b.astype(np.int64), w


# ========================================================================== binding
@dataclass(frozen=True)
class SkinBinding:
    """A mesh bound to a skeleton, ready to be posed many times by LBS or DQS.

    LBS goes through ``plan`` (:class:`SkinningPlan`).  For DQS, vertices are stored grouped
    by their set of influence slots, so a frame is one small product per group.  Stored
    rows follow ``order``.

    Attributes
    ----------
    order : NDArray[np.int64]
        (n,) stored row -> input vertex.
    inverse : NDArray[np.int64]
        (n,) input vertex -> stored row.
    bounds : NDArray[np.int64]
        (G + 1,) rows ``[bounds[g], bounds[g+1])`` form group g.
    group_bones : NDArray[np.int64]
        (G, k) the group's bones in index order (unused slots repeat the first; weight 0).
    plan : SkinningPlan
        The LBS plan of the same mesh.
    weights_t : NDArray[np.float32]
        (k, n) weight per slot, transposed (for DQS).
    vertices_t : NDArray[np.float32]
        (3, n) rest positions, transposed.
    normals_t : NDArray[np.float32]
        (3, n) rest unit normals, transposed.
    n_joints : int
        Skinning matrices per frame.
    """
    order: NDArray[np.int64]
    inverse: NDArray[np.int64]
    bounds: NDArray[np.int64]
    group_bones: NDArray[np.int64]
    plan: SkinningPlan
    weights_t: NDArray[np.float32]
    vertices_t: NDArray[np.float32]
    normals_t: NDArray[np.float32]
    n_joints: int

    @classmethod
    def build(cls, vertices: ArrayLike, normals: ArrayLike, bones: ArrayLike,
              weights: ArrayLike, *, n_joints: int = len(JOINT_NAMES)) -> "SkinBinding":
        """Bind a skinned mesh for LBS (through its :class:`SkinningPlan`) and DQS.

        Parameters
        ----------
        vertices, normals : ArrayLike
            (n, 3) rest positions and normals.
        bones : ArrayLike
            (n, k) int joint indices.
        weights : ArrayLike
            (n, k) non-negative (rows are renormalised; an all-zero row binds rigidly to
            bone 0).
        n_joints : int
            Skinning matrices per frame.

        Returns
        -------
        SkinBinding
            The binding.

        Raises
        ------
        SkinningError
            On arrays of the wrong shape, bone indices out of range or negative weights.
        """
        v = np.asarray(vertices, dtype=np.float32)
        nrm = np.asarray(normals, dtype=np.float32)
        b, w = checked_influences(bones, weights, n_joints)
        n = len(v)
        if v.shape != (n, 3) or nrm.shape != (n, 3) or len(b) != n:
            raise SkinningError(f"skinning needs vertices (n, 3), normals (n, 3), bones and "
                                f"weights (n, k): got {v.shape}, {nrm.shape}, {b.shape}, "
                                f"{w.shape}")
        plan = SkinningPlan.from_skin(b, w, v, nrm, n_joints=n_joints)
        w = w.astype(np.float32)
        total = w.sum(axis=1)
        b[total == 0, 0] = 0
        w[total == 0, 0] = 1.0
        w /= w.sum(axis=1, keepdims=True)
        # influences sorted by bone index, unused slots repeating the first bone, so vertices
        # sharing a bone set share a group whatever order their influences came in
        slot = np.argsort(np.where(w > 0, b, n_joints + 1), axis=1, kind="stable")
        b = np.take_along_axis(b, slot, axis=1)
        w = np.take_along_axis(w, slot, axis=1)
        b = np.where(w > 0, b, b[:, :1])
        k = b.shape[1]
        if float(n_joints) ** k < 2.0 ** 62:      # one integer per bone set: a fast unique
            code = b @ (n_joints ** np.arange(k, dtype=np.int64))
            _, first, group = np.unique(code, return_index=True, return_inverse=True)
            keys = b[first]
        else:
            keys, group = np.unique(b, axis=0, return_inverse=True)
        group = group.reshape(-1)
        order = np.argsort(group, kind="stable").astype(np.int64)
        inverse = np.empty_like(order)
        inverse[order] = np.arange(n)
        bounds = np.searchsorted(group[order], np.arange(len(keys) + 1)).astype(np.int64)
        wo, vo, no = w[order], v[order], nrm[order]
        return cls(order=readonly(order, np.int64), inverse=readonly(inverse, np.int64),
                   bounds=readonly(bounds, np.int64), group_bones=readonly(keys, np.int64),
                   plan=plan,
                   weights_t=readonly(wo.T, np.float32), vertices_t=readonly(vo.T, np.float32),
                   normals_t=readonly(no.T, np.float32), n_joints=int(n_joints))

    @property
    def n_vertices(self) -> int:
        """Vertices the binding poses."""
        return len(self.order)

    def _check(self, matrices: ArrayLike) -> NDArray[np.float64]:
        m = np.asarray(matrices)
        if m.shape != (self.n_joints, 4, 4):
            raise SkinningError(f"expected one frame of matrices ({self.n_joints}, 4, 4), "
                                f"got {m.shape}")
        return m

    def lbs(self, matrices: ArrayLike, *,
            out: tuple[NDArray[np.float32], NDArray[np.float32]] | None = None
            ) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
        """Linear blend skinning of one frame: :meth:`SkinningPlan.apply` of ``plan``.

        Parameters
        ----------
        matrices : ArrayLike
            (J, 4, 4) skinning matrices (from :func:`global_transforms`).
        out : tuple of NDArray[np.float32], optional
            Preallocated (vertices, normals), (n, 3) float32 each, to write into.

        Returns
        -------
        vertices, normals : NDArray[np.float32]
            (n, 3) each, input vertex order; normals are moved by the blended linear part
            and renormalised.
        """
        return self.plan.apply(matrices, out=out)

    def dqs(self, matrices: ArrayLike) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
        """Dual-quaternion skinning of one frame.

        Each vertex blends its bones' dual quaternions after flipping those on the far
        hemisphere from its group's first bone (the rotations a vertex blends are much less
        than a half turn apart, so the choice of reference bone does not matter), then
        normalises; normals turn by the blended rotation.

        Parameters
        ----------
        matrices : ArrayLike
            (J, 4, 4) rigid skinning matrices (from :func:`global_transforms`).

        Returns
        -------
        vertices, normals : NDArray[np.float32]
            (n, 3) each, input vertex order.
        """
        m = self._check(matrices)
        dq = matrices_to_dual_quaternions(m).astype(np.float32)           # (J, 8)
        blend = np.empty((8, self.n_vertices), dtype=np.float32)
        for g, bones in enumerate(self.group_bones):
            lo, hi = self.bounds[g], self.bounds[g + 1]
            d = dq[bones]                                                   # (k, 8)
            d = d * np.where(d[:, :4] @ d[0, :4] < 0, -1.0, 1.0).astype(np.float32)[:, None]
            np.matmul(d.T, self.weights_t[:, lo:hi], out=blend[:, lo:hi])
        blend *= 1.0 / np.sqrt(np.maximum(np.einsum("ij,ij->j", blend[:4], blend[:4]), 1e-30))
        rx, ry, rz, rw, dx, dy, dz, dw = blend
        pos = _rotate_rows(rx, ry, rz, rw, self.vertices_t)
        # translation t = 2 (rw d - dw r + r x d)
        pos[0] += 2.0 * (rw * dx - dw * rx + ry * dz - rz * dy)
        pos[1] += 2.0 * (rw * dy - dw * ry + rz * dx - rx * dz)
        pos[2] += 2.0 * (rw * dz - dw * rz + rx * dy - ry * dx)
        nrm = _rotate_rows(rx, ry, rz, rw, self.normals_t)
        nrm *= 1.0 / np.sqrt(np.maximum(np.einsum("ij,ij->j", nrm, nrm), 1e-30))
        return (np.ascontiguousarray(np.take(pos, self.inverse, axis=1).T),
                np.ascontiguousarray(np.take(nrm, self.inverse, axis=1).T))


def _rotate_rows(rx, ry, rz, rw, v: np.ndarray) -> np.ndarray:
    """Rotate the columns of v (3, n) by per-column unit quaternions given as rows."""
    x, y, z = v
    # t = 2 r x v ; v' = v + w t + r x t
    tx = 2.0 * (ry * z - rz * y)
    ty = 2.0 * (rz * x - rx * z)
    tz = 2.0 * (rx * y - ry * x)
    return np.stack([x + rw * tx + (ry * tz - rz * ty),
                     y + rw * ty + (rz * tx - rx * tz),
                     z + rw * tz + (rx * ty - ry * tx)])


def skin_lbs(vertices: ArrayLike, normals: ArrayLike, bones: ArrayLike,
             weights: ArrayLike, matrices: ArrayLike
             ) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
    """Linear blend skinning of one frame.

    To pose the same mesh many times build a :class:`SkinningPlan` once and call its
    :meth:`SkinningPlan.apply`.

    Parameters
    ----------
    vertices : ArrayLike
        (n, 3) float rest positions.
    normals : ArrayLike
        (n, 3) float rest unit normals.
    bones : ArrayLike
        (n, k) int joint index of each influence.
    weights : ArrayLike
        (n, k) float influence weights (renormalised to sum to 1).
    matrices : ArrayLike
        (J, 4, 4) float skinning matrices of one frame (:func:`global_transforms`).

    Returns
    -------
    vertices, normals : NDArray[np.float32]
        (n, 3) each; the normals unit length.
    """
    m = np.asarray(matrices)
    return SkinningPlan.from_skin(bones, weights, vertices, normals, n_joints=len(m)).apply(m)


def skin_dqs(vertices: ArrayLike, normals: ArrayLike, bones: ArrayLike,
             weights: ArrayLike, matrices: ArrayLike
             ) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
    """Dual-quaternion skinning of one frame (:meth:`SkinBinding.dqs`).

    Parameters
    ----------
    vertices, normals : ArrayLike
        (n, 3) rest positions and unit normals.
    bones : ArrayLike
        (n, k) int joint index of each influence.
    weights : ArrayLike
        (n, k) influence weights (renormalised to sum to 1).
    matrices : ArrayLike
        (J, 4, 4) rigid skinning matrices of one frame.

    Returns
    -------
    vertices, normals : NDArray[np.float32]
        (n, 3) each; the normals unit length.
    """
    m = np.asarray(matrices)
    return SkinBinding.build(vertices, normals, bones, weights, n_joints=len(m)).dqs(m)


# ========================================================================= benchmark
def tiled_skin(rig, n_vertices: int) -> tuple[NDArray[np.float64], NDArray[np.float64],
                                               NDArray[np.int64], NDArray[np.float64]]:
    """A real rig's skin repeated to ``n_vertices`` vertices.

    A bigger scan with the same influence structure and vertex order: each copy of the kept
    vertices shifted by 1 mm along X.

    Parameters
    ----------
    rig : scanrig.rig.Rig
        Its vertices, faces, kept, skin.bones and skin.weights.
    n_vertices : int
        Vertices wanted.

    Returns
    -------
    vertices : NDArray[np.float64]
        (n_vertices, 3).
    normals : NDArray[np.float64]
        (n_vertices, 3) unit.
    bones : NDArray[np.int64]
        (n_vertices, k).
    weights : NDArray[np.float64]
        (n_vertices, k).

    Raises
    ------
    SkinningError
        When the rig keeps no vertex.
    """
    from scanrig.geometry import vertex_normals
    kept = np.asarray(rig.kept, dtype=bool)
    v = np.asarray(rig.vertices, dtype=np.float64)[kept]
    nrm = vertex_normals(np.asarray(rig.vertices, dtype=np.float64), rig.faces)[kept]
    if len(v) == 0:
        raise SkinningError("the rig has no kept vertices to skin")
    reps = -(-int(n_vertices) // len(v))
    shift = (1e-3 * np.arange(reps))[:, None, None] * np.array([1.0, 0.0, 0.0])
    tile = lambda a: np.concatenate([a] * reps)[:n_vertices]          # noqa: E731
    return ((v[None] + shift).reshape(-1, 3)[:n_vertices], tile(nrm),
            tile(np.asarray(rig.skin.bones)[kept]), tile(np.asarray(rig.skin.weights)[kept]))


def random_poses(rig, n_frames: int, seed: int = 0) -> NDArray[np.float64]:
    """Skinning matrices of random poses of a rig's skeleton, as the benchmarks time them.

    Parameters
    ----------
    rig : scanrig.rig.Rig
        The rig whose rest joints are posed.
    n_frames : int
        Poses.
    seed : int
        The random generator's seed.

    Returns
    -------
    (n_frames, J, 4, 4) float64
        Each joint turned by a random rotation (about 0.3 rad per axis) and the root moved
        by about 0.1 (:func:`global_transforms`).
    """
    rng = np.random.default_rng(seed)
    n_joints = len(JOINT_NAMES)
    rot = quat.normalize(np.concatenate([0.3 * rng.normal(size=(n_frames, n_joints, 3)),
                                         np.ones((n_frames, n_joints, 1))], axis=-1))
    root = np.asarray(rig.joints[0]) + 0.1 * rng.normal(size=(n_frames, 3))
    return global_transforms(rig.joints, JOINT_PARENT_INDEX, rot, root)


def benchmark_skinning(rig, *, n_vertices: int = 200_000, n_frames: int = 30,
                       rounds: int = 5, seed: int = 0) -> dict:
    """Time one frame of playback skinning on a real rig's skin tiled to ``n_vertices``.

    The timed call is what the window's playback calls for LBS: :meth:`SkinningPlan.apply`
    of the binding's plan, positions and normals into preallocated arrays, in the plan's
    vertex order (``plan_order=True``; the window shows its mesh in that order).  Frames are
    the rig's skeleton in ``n_frames`` random poses (each joint turned up to ~35 degrees, the
    root moved), in ``rounds`` rounds; in each round the variants (plan order, as playback
    runs; input vertex order, as :meth:`SkinBinding.lbs` returns) pose all the frames in
    turn, so that other programs' load weighs on them alike while each runs its frames back
    to back, as playback does.  Each frame is timed by the wall clock and by the process's
    CPU time (which that load inflates less).  The kernel is compiled (or loaded from its
    cache) before the timing, and that first frame is reported apart.

    Parameters
    ----------
    rig : scanrig.rig.Rig
        The rig whose skin is tiled (:func:`tiled_skin`).
    n_vertices : int
        Vertices of the tiled skin.
    n_frames : int
        Random poses timed.
    rounds : int
        Rounds of the variants; each pose is timed once a round.
    seed : int
        Seed of the poses.

    Returns
    -------
    dict
        ``n_vertices``, ``n_bone_sets`` (distinct sets of non-zero influences, the plan's
        groups), ``n_chunks`` (the kernel's chunks), ``mean_influences`` (non-zero weights
        per vertex), ``lbs_ms`` and ``dqs_ms`` (median wall milliseconds per frame),
        ``lbs_vertices_per_s``, ``dqs_vertices_per_s``, ``lbs_cpu_ms`` and
        ``lbs_cpu_vertices_per_s`` (the same from the median CPU time of the process),
        ``lbs_best_ms`` (the fastest frame), ``lbs_input_order_ms`` and
        ``lbs_input_order_cpu_ms`` (input vertex order), ``lbs_first_frame_ms`` (the first
        frame the process poses, the kernel's compilation or its load from the cache
        included), ``bind_ms`` (building the binding once), ``lbs_oneshot_ms``
        (:func:`skin_lbs`, binding included), ``load_average`` (the 1-minute load average
        before and after the timing, None where unknown) and ``function`` (what was timed).
    """
    v, nrm, bones, weights = tiled_skin(rig, n_vertices)
    mats = random_poses(rig, n_frames, seed)
    t0 = time.perf_counter()
    binding = SkinBinding.build(v, nrm, bones, weights)
    bind_ms = 1e3 * (time.perf_counter() - t0)
    plan = binding.plan
    out = plan.allocate()

    load_before = load_average()
    variants = {"lbs": lambda m: plan.apply(m, out=out, plan_order=True),
                "lbs_input_order": lambda m: binding.lbs(m, out=out)}
    wall: dict[str, list[float]] = {name: [] for name in variants}
    cpu: dict[str, list[float]] = {name: [] for name in variants}
    t0 = time.perf_counter()
    variants["lbs"](mats[0])                             # compiles or loads the kernel
    first_ms = 1e3 * (time.perf_counter() - t0)
    for fn in variants.values():
        fn(mats[0])                                        # first use allocates scratch
    for _ in range(max(1, int(rounds))):
        for name, fn in variants.items():
            for f in range(n_frames):
                t, c = time.perf_counter(), time.process_time()
                fn(mats[f])
                cpu[name].append(time.process_time() - c)
                wall[name].append(time.perf_counter() - t)
    load_after = load_average()
    ms = {name: 1e3 * float(np.median(x)) for name, x in wall.items()}
    cpu_ms = {name: 1e3 * float(np.median(x)) for name, x in cpu.items()}
    dqs = []
    for f in range(n_frames):
        t = time.perf_counter()
        binding.dqs(mats[f])
        dqs.append(time.perf_counter() - t)
    dqs_ms = 1e3 * float(np.median(dqs))
    t0 = time.perf_counter()
    skin_lbs(v, nrm, bones, weights, mats[0])
    oneshot_ms = 1e3 * (time.perf_counter() - t0)
    n = len(v)
    return {"n_vertices": int(n), "n_bone_sets": plan.n_bone_sets,
            "n_chunks": int(len(plan.chunks)),
            "mean_influences": float(np.mean(np.count_nonzero(np.asarray(weights) > 0, axis=1))),
            "function": "scanrig.motion.skinning.SkinningPlan.apply(plan_order=True), "
                        "positions and normals into preallocated arrays, as the window's "
                        "playback calls it",
            "lbs_ms": ms["lbs"], "lbs_vertices_per_s": n / (ms["lbs"] / 1e3),
            "lbs_cpu_ms": cpu_ms["lbs"],
            "lbs_cpu_vertices_per_s": n / (cpu_ms["lbs"] / 1e3) if cpu_ms["lbs"] > 0
            else float("inf"),
            "lbs_best_ms": 1e3 * float(np.min(wall["lbs"])),
            "lbs_input_order_ms": ms["lbs_input_order"],
            "lbs_input_order_cpu_ms": cpu_ms["lbs_input_order"],
            "lbs_first_frame_ms": first_ms,
            "dqs_ms": dqs_ms, "dqs_vertices_per_s": n / (dqs_ms / 1e3),
            "bind_ms": bind_ms, "lbs_oneshot_ms": oneshot_ms,
            "load_average": [load_before, load_after]}


# ============================================================================ volume
def closed_volume(vertices: ArrayLike, faces: ArrayLike) -> float:
    """Signed volume of a closed triangle mesh (divergence theorem).

    Parameters
    ----------
    vertices : ArrayLike
        (n, 3) float.
    faces : ArrayLike
        (m, 3) int, outward (counter-clockwise seen from outside).

    Returns
    -------
    float
        The volume, positive for outward faces.
    """
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    return float(np.einsum("ij,ij->", a, np.cross(b, c)) / 6.0)


@dataclass(frozen=True)
class _ClosedRegion:
    faces: np.ndarray        # (m, 3) into [vertices, cap centres]
    caps: object             # sparse (L, n) averaging matrix: cap centre per boundary loop


def _close_region(faces: np.ndarray, n_vertices: int) -> _ClosedRegion:
    """The region's faces plus, for every boundary loop, a fan to the loop's centroid."""
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    key = np.minimum(e[:, 0], e[:, 1]) * n_vertices + np.maximum(e[:, 0], e[:, 1])
    _, inv, count = np.unique(key, return_inverse=True, return_counts=True)
    boundary = e[count[inv] == 1]
    if not len(boundary):
        return _ClosedRegion(faces=faces, caps=coo_matrix((0, n_vertices)).tocsr())
    verts = np.unique(boundary)
    local = np.searchsorted(verts, boundary)
    graph = coo_matrix((np.ones(len(local)), (local[:, 0], local[:, 1])),
                       shape=(len(verts), len(verts)))
    n_loops, label = connected_components(graph, directed=False)
    size = np.bincount(label, minlength=n_loops)
    caps = coo_matrix((1.0 / size[label], (label, verts)), shape=(n_loops, n_vertices)).tocsr()
    centre = n_vertices + label[local[:, 0]]
    fans = np.stack([boundary[:, 1], boundary[:, 0], centre], axis=1)
    return _ClosedRegion(faces=np.concatenate([faces, fans]), caps=caps)


def limb_volume_change(rest_vertices: ArrayLike, posed_vertices, faces: ArrayLike,
                       region: ArrayLike, *, names: Sequence[str] = JOINT_NAMES,
                       regions: Sequence[str] | None = None,
                       min_fill: float = 0.05) -> dict[str, NDArray[np.float64]]:
    """Relative volume change of each region over a motion.

    A region's surface is the faces whose three vertices all carry its label; every boundary
    loop (the cuts to neighbouring regions, and scanner holes) is closed by a fan to the
    loop's centroid, and the closed surface's signed volume (divergence theorem) is taken.
    This follows the limb's real shape (a bent knee does not inflate it the way a convex hull
    would) and the same closing is used in every frame, so the change is the skinning's.
    A region too open to have a volume (a patch, or a band so narrow that its cuts touch:
    closed rest volume below ``min_fill`` times its vertices' convex hull volume) gets NaN.

    Parameters
    ----------
    rest_vertices : ArrayLike
        (n, 3) float rest positions.
    posed_vertices : ArrayLike or iterable
        (F, n, 3) float, or an iterable of (n, 3) frames.
    faces : ArrayLike
        (m, 3) int.
    region : ArrayLike
        (n,) int index into ``names`` per vertex, -1 for none.
    names : sequence of str
        Region names.
    regions : sequence of str, optional
        Names to report (default: every region that has faces).
    min_fill : float
        See above.

    Returns
    -------
    dict of str to NDArray[np.float64]
        Name -> (F,) ``volume(frame) / volume(rest) - 1`` (0 = unchanged).

    Raises
    ------
    SkinningError
        For a region name not in ``names``.
    """
    rest = np.asarray(rest_vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    region = np.asarray(region)
    n = len(rest)
    face_region = np.where((region[faces[:, 0]] == region[faces[:, 1]]) &
                           (region[faces[:, 1]] == region[faces[:, 2]]), region[faces[:, 0]], -1)
    wanted = list(regions) if regions is not None else [
        nm for i, nm in enumerate(names) if np.any(face_region == i)]
    closed: dict[str, _ClosedRegion] = {}
    for nm in wanted:
        if nm not in names:
            raise SkinningError(f"unknown region {nm!r}: regions are {', '.join(names)}")
        sel = faces[face_region == list(names).index(nm)]
        if len(sel):
            closed[nm] = _close_region(sel, n)

    def volumes(v: np.ndarray) -> dict[str, float]:
        return {nm: closed_volume(np.concatenate([v, c.caps @ v]), c.faces)
                for nm, c in closed.items()}

    base = volumes(rest)
    for nm, c in closed.items():
        pts = rest[np.unique(c.faces[c.faces < n])]
        try:
            hull = ConvexHull(pts).volume
        except QhullError:
            hull = 0.0
        if hull <= 0 or abs(base[nm]) < min_fill * hull:
            base[nm] = np.nan
    series: dict[str, list[float]] = {nm: [] for nm in closed}
    for frame in posed_vertices:
        vol = volumes(np.asarray(frame, dtype=np.float64))
        for nm in closed:
            series[nm].append(vol[nm] / base[nm] - 1.0)
    return {nm: readonly(s, np.float64) for nm, s in series.items()}
