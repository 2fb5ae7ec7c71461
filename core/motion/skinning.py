"""Skinning: pose the scan's vertices from joint rotations.

Linear blend skinning (LBS) blends the bones' 3x4 matrices per vertex; dual-quaternion
skinning (DQS, Kavan et al. 2007) blends unit dual quaternions, which keeps a twisted limb's
volume where LBS collapses it ("candy wrapper").

Speed comes from a plan built once per mesh (:class:`SkinningPlan`, libigl's
precompute/solve split).  Vertices (or blocks of ``block`` consecutive vertices, each taking
the union of their non-zero influences) are grouped by their set of influences (a few dozen
groups; rare sets join a containing one, the rarest are blended together as one group of
their bones' union), each group storing, transposed, ``w_s * (x, y, z, 1)`` and
``w_s * (nx, ny, nz)`` per influence, so a frame is one ``(3, 1, 4k) @ (4k, n_g)`` product
for positions and one ``(3, 1, 3k) @ (3k, n_g)`` for normals per group into (3, n) plan-order
rows: the matrix as a stack of three rows makes each product three vector-matrix products in
one numpy call, which its matmul loop hands to BLAS gemv, about twice as fast as the
``(3, 4k) @ (4k, n_g)`` gemm (which packs the terms before multiplying) on the groups' sizes.
The frame goes in a few runs of whole groups (shared out between threads): a run's
products, the renormalisation of its normals (three contiguous rows) and its column copy to
(n, 3) rows into the caller's arrays follow each other while its rows are still in cache.
Playback keeps its mesh in the plan's vertex order (``plan_order=True``); otherwise one
``take`` moves the rows back to the input order.  OpenBLAS multiplies the transposed form
2-3 times as fast as the row form ``(n_g, 4k) @ (4k, 3)``, whose 3-wide output its kernels
handle badly.  Normals of single-bone vertices need no renormalising when the frame's
matrices are rigid.
:class:`SkinBinding` adds DQS, which blends the group's sign-fixed dual quaternions with one
``(8, k) @ (k, n_g)`` product per group.  The contract functions :func:`skin_lbs` /
:func:`skin_dqs` build the binding and use it once.
"""
from __future__ import annotations

import os
import queue
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from itertools import pairwise
from typing import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import ConvexHull, QhullError

from scanrig import quaternion as quat
from scanrig.arrays import readonly
from scanrig.errors import ScanRigError
from scanrig.machine import has_free_core, load_average, usable_cores
from scanrig.skeleton_def import JOINT_NAMES, JOINT_PARENT_INDEX

__all__ = ["BLOCK", "BLOCK_TAIL_LIMIT", "MERGE_VERTEX_BONES", "SKINNING_THREADS",
           "TAIL_GROUP_SIZE", "SkinBinding", "SkinningError", "SkinningPlan",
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
#: bone-set groups smaller than this go to the tail instead of a matrix product of their own:
#: a product call costs a fixed ~5-10 us, about what blending 64 vertices one by one cost
#: (timed with numpy 2.4 / OpenBLAS on the project machine); the tail is now blended by one
#: product over its bones' union (none to a few hundred vertices on the tiled sample)
TAIL_GROUP_SIZE = 64
#: vertices are planned in blocks of this many consecutive input vertices by default, each
#: block taking the union of its vertices' bones.  Blocks pay only for frames moved back to
#: the input order: numpy's ``take`` moves 48-byte blocks of 4 vertices 3-4 times as fast as
#: 12-byte rows (0.18 against 0.57 ms for 200K vertices), but a block of 4 has 2.26 bones
#: where its vertices have 2.08 (the tiled sample: 11 % more terms to stream).  Playback
#: reads frames in the plan's order, where single vertices take 9-10 % less CPU a frame than
#: blocks of 4 (3.17 against 3.49 ms, one thread, load 2.5-3.6 on the project machine,
#: taking turns), and input-order frames 16 % more (4.20 against 3.55-3.62 ms): a caller
#: that wants input-order frames fastest plans with ``block=4``
BLOCK = 1
#: a skin whose blocks would leave more than this share of its vertices to the tail (a
#: vertex order without spatial coherence: every block's bone union is rare) is
#: planned vertex by vertex (blocks of 1) instead
BLOCK_TAIL_LIMIT = 0.1
#: a set of bone-set blocks moves into a containing set with more bones when its vertices
#: times the extra bones stay below this: each product call costs ~3 us, and an extra bone
#: adds 7 float32 terms (28 bytes) a vertex, ~2.8 ns at the ~10 GB/s a frame's products
#: stream at on the loaded project machine; two calls saved (positions and normals) pay for
#: ~2000 vertex-bones (numpy 2.4 / OpenBLAS; 1000 to 4000 time alike there)
MERGE_VERTEX_BONES = 2000
#: OpenBLAS runs a matrix product on one thread when m * n * k <= 65536 *
#: GEMM_MULTITHREAD_THRESHOLD (4 by default; OpenBLAS interface/gemm.c).  Groups are cut into
#: chunks of that size: on a busy machine a threaded (3, 4k) @ (4k, n) product waits for its
#: threads and runs 3-4 times slower (measured on the project machine, load 8-10).  The
#: products are now gemv (see the module's notes), at most 4k * n <= 87K terms each at this
#: size: OpenBLAS ran gemv of up to 400K terms on one thread (CPU time equal to the wall
#: clock), and one of 1.6M on two (0.78 ms on one thread, 15 ms threaded at load 2.5).  Four
#: times this size (44 groups instead of 51) timed as this one did, sixteen times (gemv of
#: 1.4M terms) took 24 ms a frame at load 2
_BLAS_SINGLE_THREAD_MNK = 65536 * 4
#: threads a frame of LBS may run on by default: the caller and helpers, up to the cores
#: this process may use (2 on the project machine)
SKINNING_THREADS = min(2, usable_cores())
#: a helper thread only pays when a core is free: by default a frame uses helpers while the
#: 1-minute load average stays below the cores less this (the posing process itself counts
#: about 1).  On the project machine at load 3-5, two threads cost 7-10 % more CPU than one
#: and no less wall time
_IDLE_MARGIN = 0.5
#: frames of fewer vertices stay on the calling thread: a helper's wake-up and the jobs'
#: locks cost tens of microseconds
_THREADED_MIN_VERTICES = 20_000
_LOAD_CHECK: list[float] = [-1.0, 0.0]         # (time, threads) of the last look at the load
#: a frame's 3x3 parts count as rotations (single-bone normals stay unit length) when
#: |R R^T - I| stays below this: float32 rounding of a rotation is ~1e-7
_RIGID_TOLERANCE = 1e-5
#: a blended normal's length is taken as at least this (a normal blended to zero stays zero
#: instead of NaN): added as a fourth row to the normals' squared lengths, where it changes
#: no unit normal's float32 bits (its square, 1e-30, is below their rounding by 1e23)
_NORMAL_FLOOR = 1e-15
#: a frame on one thread runs in this many runs of groups (each run's products, then its
#: renormalising and copy to rows, while its rows are still in cache)
_RUNS_ONE_THREAD = 2
#: a frame on several threads is cut into this many runs of groups, which the caller and
#: the helpers take as they come
_FRAME_JOBS = 4


def _default_threads() -> int:
    """SKINNING_THREADS while the machine has a free core (see _IDLE_MARGIN), else 1; the
    load average is read at most once a second."""
    now = time.monotonic()
    if now - _LOAD_CHECK[0] > 1.0:
        cores = SKINNING_THREADS
        free = has_free_core(_IDLE_MARGIN)
        _LOAD_CHECK[:] = [now, float(cores if free else 1)]
    return int(_LOAD_CHECK[1])


class _Helper:
    """A persistent helper thread that runs ``fn(*job)`` for jobs it takes from the front of a
    deque it shares with the caller, who takes them from the back.

    ``deque.popleft`` and ``deque.pop`` run under the GIL without releasing it, so the
    threads share the jobs with no lock of their own.  The helper is woken by a
    ``SimpleQueue`` and reports the end of its work by releasing a lock, the cheapest
    hand-offs the standard library has (a ``ThreadPoolExecutor`` future and a condition
    cost tens of microseconds a frame more).
    """

    def __init__(self) -> None:
        self._tasks: queue.SimpleQueue = queue.SimpleQueue()
        self._done = threading.Lock()
        self._done.acquire()
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._loop, name="scanrig-skin", daemon=True)
        self._thread.start()

    def alive(self) -> bool:
        """Whether the thread runs (it does not in a forked child)."""
        return self._thread.is_alive()

    def _loop(self) -> None:
        while True:
            fn, jobs = self._tasks.get()
            try:
                while True:
                    try:
                        job = jobs.popleft()
                    except IndexError:
                        break
                    fn(*job)
            except BaseException as exc:  # noqa: BLE001 - re-raised by the caller
                self._error = exc
                jobs.clear()            # the frame has failed: leave the rest undone
            finally:
                fn = jobs = job = None  # keep no plan alive between frames
                self._done.release()

    def start(self, fn, jobs: deque) -> None:
        """Run ``fn(*job)`` for jobs taken from the front of ``jobs`` until it is empty."""
        self._tasks.put((fn, jobs))

    def wait(self) -> BaseException | None:
        """Wait for the work given by :meth:`start`; its error, if it raised one."""
        self._done.acquire()
        error, self._error = self._error, None
        return error


_HELPERS: list[_Helper] = []
#: held while a frame uses the helpers: a second frame posed at the same time (another
#: thread's plan) runs on its own thread instead of waiting
_HELPERS_BUSY = threading.Lock()


def _forget_helpers() -> None:
    """In a forked child the helper threads do not exist: make new ones on first use."""
    global _HELPERS_BUSY
    _HELPERS.clear()
    _HELPERS_BUSY = threading.Lock()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_forget_helpers)


def _run_jobs(fn, jobs: list, threads: int, *, first=None) -> None:
    """``fn(*job)`` for each job, on ``threads`` threads (the caller's one of them).

    Helpers take jobs from the front of the list, the caller from the back, as they come (a
    helper that starts late costs nothing but the jobs it has not taken).  Every job runs
    once; the first error raised (the caller's before a helper's) is re-raised after all
    the threads have stopped.  ``first()``, when given, runs on the calling thread once the
    helpers have been woken, before the caller's first job.
    """
    if threads <= 1 or len(jobs) <= 1 or not _HELPERS_BUSY.acquire(blocking=False):
        if first is not None:
            first()
        for job in jobs:
            fn(*job)
        return
    try:
        n = min(threads, len(jobs)) - 1
        _HELPERS[:] = [h for h in _HELPERS if h.alive()]
        while len(_HELPERS) < n:
            _HELPERS.append(_Helper())
        shared = deque(jobs)
        for helper in _HELPERS[:n]:
            helper.start(fn, shared)
        error: BaseException | None = None
        try:
            if first is not None:
                first()
            while True:
                try:
                    job = shared.pop()
                except IndexError:
                    break
                fn(*job)
        except BaseException as exc:  # noqa: BLE001 - re-raised below
            error = exc
            shared.clear()
        for helper in _HELPERS[:n]:
            helper_error = helper.wait()
            error = error or helper_error
        if error is not None:
            raise error
    finally:
        _HELPERS_BUSY.release()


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


def _block_sets(used: NDArray[np.bool_], block: int) -> tuple[NDArray[np.bool_],
                                                               NDArray[np.int64],
                                                               NDArray[np.bool_]]:
    """Group the whole blocks of ``block`` consecutive vertices by the union of their bones.

    Returns (sets (U, J) bool, block -> set (nb,), big (U,) bool).  From the smallest set
    up, a set moves into the set with the fewest extra bones among those that contain it
    (its vertices get zero weights for the extra bones) when it is small (fewer than
    TAIL_GROUP_SIZE vertices) or, for a set of several bones, when the extra terms cost less
    than the product calls the move saves (MERGE_VERTEX_BONES); sets left small are not big.
    """
    nb = len(used) // block
    union = used[:nb * block].reshape(nb, block, used.shape[1]).any(axis=1)
    first, of_block, counts = _set_codes(union)
    sets = union[first]
    if len(sets) < 2:
        return sets, of_block, counts * block >= TAIL_GROUP_SIZE
    k = sets.sum(axis=1)
    # contains[s, t]: set s has no bone outside set t
    contains = (sets.astype(np.int64) @ (~sets).astype(np.int64).T) == 0
    np.fill_diagonal(contains, False)
    size = counts * block
    into = np.arange(len(sets))
    alive = np.ones(len(sets), bool)
    for s in np.argsort(size, kind="stable"):
        cand = np.flatnonzero(contains[s] & alive)
        if not len(cand):
            continue
        t = cand[np.lexsort((-size[cand], k[cand]))[0]]        # fewest bones, then largest
        # single-bone sets stay (their normals need no renormalising) unless small
        if size[s] < TAIL_GROUP_SIZE or (k[s] > 1 and
                                         (k[t] - k[s]) * size[s] < MERGE_VERTEX_BONES):
            into[s], alive[s] = t, False
            size[t] += size[s]
    while np.any(into[into] != into):                          # follow chains of moves
        into = into[into]
    return sets, into[of_block], alive & (size >= TAIL_GROUP_SIZE)


@dataclass(frozen=True, eq=False)
class SkinningPlan:
    """Linear blend skinning of one mesh, precomputed: build once, pose every frame.

    The stored ("plan") order puts blocks of ``block`` consecutive input vertices (single
    vertices by default) with the same union of non-zero influences next to each other, so a
    frame is two transposed matrix products per group into (3, n) plan-order rows, the
    normals' renormalisation on those rows and a column copy to (n, 3) rows, written into
    the caller's arrays, and for an input-order frame one block copy back to that order.

    Attributes
    ----------
    order : NDArray[np.int64]
        (n,) plan column -> input vertex.
    bounds : NDArray[np.int64]
        (G + 1,) columns ``[bounds[g], bounds[g+1])`` form group g; groups with 1 influence
        first, then 2, 3, ...; a bone set with many vertices is cut into several groups.
    group_bones : tuple of NDArray[np.int64]
        G (k_g,) arrays, each group's bones in index order.
    pos_terms : tuple of NDArray[np.float32]
        G (4 k_g, n_g) arrays: rows 4s..4s+3 hold ``w_s * (x, y, z, 1)`` of influence s.
    normal_terms : tuple of NDArray[np.float32]
        G (3 k_g, n_g) arrays: ``w_s * (nx, ny, nz)``.
    rigid_end : int
        Columns ``[0, rigid_end)`` have a single influence.
    tail_start : int
        Columns ``[tail_start, n)`` are blended together, as one group of the union of their
        bones (weight 0 for a vertex's other bones): the blocks of bone sets
        with fewer than TAIL_GROUP_SIZE vertices, then the last ``n % block`` vertices.
    tail_bones : NDArray[np.int64]
        (t, K) the tail's influences (unused slots: bone 0, weight 0).
    tail_weights : NDArray[np.float32]
        (t, K) their weights.
    tail_points : NDArray[np.float32]
        (t, 3) their rest positions.
    tail_normals : NDArray[np.float32]
        (t, 3) their rest unit normals.
    n_bone_sets : int
        Distinct sets of non-zero influences of single vertices in the skin.
    n_joints : int
        Skinning matrices per frame.
    block : int
        Consecutive input vertices planned together (BLOCK by default; 1 instead of a
        larger block that BLOCK_TAIL_LIMIT rules out).

    Notes
    -----
    Scratch buffers (and the gather index, kept writable: numpy's ``take`` runs twice as
    fast with a writable index) live in a private dict, so a plan poses one frame at a time
    (one plan per thread).
    """
    order: NDArray[np.int64]
    bounds: NDArray[np.int64]
    group_bones: tuple
    pos_terms: tuple
    normal_terms: tuple
    rigid_end: int
    tail_start: int
    tail_bones: NDArray[np.int64]
    tail_weights: NDArray[np.float32]
    tail_points: NDArray[np.float32]
    tail_normals: NDArray[np.float32]
    n_bone_sets: int
    n_joints: int
    block: int = 1
    _scratch: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    @classmethod
    def from_skin(cls, bones: ArrayLike, weights: ArrayLike, vertices: ArrayLike,
                  normals: ArrayLike, *, n_joints: int = len(JOINT_NAMES),
                  block: int | None = None) -> "SkinningPlan":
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
        block : int, optional
            Consecutive vertices planned together; default BLOCK; 1 when blocks would
            leave more than BLOCK_TAIL_LIMIT of the vertices to the tail.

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
        n_bone_sets = len(_set_codes(used)[0])
        block = BLOCK if block is None else int(block)
        if block < 1:
            raise SkinningError(f"skinning blocks need at least one vertex, got {block}")
        sets, of_block, big = _block_sets(used, block)
        if block > 1 and n - block * np.count_nonzero(big[of_block]) > BLOCK_TAIL_LIMIT * n:
            block = 1
            sets, of_block, big = _block_sets(used, block)
        nb = n // block
        k_of = sets.sum(axis=1)
        # big sets by influence count, then first appearance; the tail's blocks last
        rank = np.full(len(sets), len(sets), dtype=np.int64)
        big_sets = np.flatnonzero(big)
        rank[big_sets[np.argsort(k_of[big_sets], kind="stable")]] = np.arange(len(big_sets))
        block_order = np.argsort(rank[of_block], kind="stable").astype(np.int64)
        order = np.concatenate([(block_order[:, None] * block + np.arange(block)).reshape(-1),
                                np.arange(nb * block, n)]).astype(np.int64)
        in_groups = int(np.count_nonzero(big[of_block]))         # blocks in matrix groups
        set_of = of_block[block_order[:in_groups]]
        runs = np.flatnonzero(np.r_[True, set_of[1:] != set_of[:-1]]) if in_groups else []
        ends = np.r_[runs[1:], in_groups] if in_groups else []
        group_bones, pos_terms, normal_terms, starts = [], [], [], []
        for r0, r1 in zip(runs, ends):
            gb = np.flatnonzero(sets[set_of[r0]])
            cap = max(1, _BLAS_SINGLE_THREAD_MNK // (3 * 4 * len(gb)) // block) * block
            for lo in range(int(r0) * block, int(r1) * block, cap):
                hi = min(lo + cap, int(r1) * block)
                rows = order[lo:hi]
                gw = dense[rows][:, gb]                                       # (n_c, k)
                vh = np.concatenate([v[rows], np.ones((hi - lo, 1))], axis=1)  # (n_c, 4)
                pos = (gw[:, :, None] * vh[:, None, :]).reshape(hi - lo, -1)
                nor = (gw[:, :, None] * nrm[rows][:, None, :]).reshape(hi - lo, -1)
                group_bones.append(readonly(gb, np.int64))
                pos_terms.append(readonly(np.ascontiguousarray(pos.T, np.float32)))
                normal_terms.append(readonly(np.ascontiguousarray(nor.T, np.float32)))
                starts.append(lo)
        tail_start = in_groups * block
        multi = [lo for lo, gb in zip(starts, group_bones) if len(gb) > 1]
        rigid_end = int(multi[0] if multi else tail_start)
        tail_rows = order[tail_start:]
        tail_used = used[tail_rows]
        k_tail = max(int(tail_used.sum(axis=1).max()) if len(tail_rows) else 1, 1)
        slot = np.argsort(~tail_used, axis=1, kind="stable")[:, :k_tail]
        tail_bones = np.where(np.take_along_axis(tail_used, slot, axis=1), slot, 0)
        tail_weights = np.take_along_axis(dense[tail_rows], slot, axis=1)
        gather = np.argsort(block_order).astype(np.intp)       # input block -> plan block
        bounds = np.array(starts + [tail_start], dtype=np.int64)
        plan = cls(order=readonly(order, np.int64), bounds=readonly(bounds, np.int64),
                   group_bones=tuple(group_bones), pos_terms=tuple(pos_terms),
                   normal_terms=tuple(normal_terms), rigid_end=rigid_end,
                   tail_start=tail_start, tail_bones=readonly(tail_bones, np.int64),
                   tail_weights=readonly(tail_weights, np.float32),
                   tail_points=readonly(v[tail_rows], np.float32),
                   tail_normals=readonly(nrm[tail_rows], np.float32),
                   n_bone_sets=n_bone_sets, n_joints=int(n_joints), block=block)
        plan._scratch["gather"] = gather
        return plan

    @property
    def n_vertices(self) -> int:
        """Vertices the plan poses."""
        return len(self.order)

    @property
    def n_groups(self) -> int:
        """Matrix-product groups per frame (the vertices of the tail not counted)."""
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

    def _work(self) -> dict:
        """The plan's scratch, allocated on first use and reused (one plan poses one frame at
        a time): positions and normals as (3, n) plan-order rows (``pos_t``, ``nrm_t``), the
        squared normal lengths (``sq``), every group's (3, 1, 4k) and (3, 1, 3k) matrices
        (stacks of three rows, see the module's notes) side by side in one buffer (``mats``,
        filled by one ``take`` of ``mat_index`` from a frame's (J, 3, 4) matrices; the views
        ``mp``, ``ml``), the tail as one more group of the
        union of its bones (``tail_terms``: a vertex's unused bones get weight 0) and the
        (n, 3) plan-order rows (``pos``, ``nrm``) an input-order frame passes through (made
        on first use)."""
        w = self._scratch
        if "nrm_t" not in w:
            n = self.n_vertices
            # the normals' rows and a fourth of _NORMAL_FLOOR: its square in a squared length
            # keeps the sqrt above 0 for a normal blended to zero, with no pass of its own
            guarded = np.empty((4, n), np.float32)
            guarded[3] = _NORMAL_FLOOR
            w.update(pos_t=np.empty((3, n), np.float32), nrm_guarded=guarded,
                     nrm_t=guarded[:3], sq=np.empty(n, np.float32))
            group_bones = list(self.group_bones)
            t0 = self.tail_start
            if t0 < n:
                tail_bones = np.unique(self.tail_bones)
                dense = np.zeros((n - t0, len(tail_bones)), np.float32)
                np.add.at(dense, (np.arange(n - t0)[:, None],
                                  np.searchsorted(tail_bones, self.tail_bones)),
                          self.tail_weights)
                vh = np.concatenate([self.tail_points, np.ones((n - t0, 1), np.float32)],
                                    axis=1)
                terms = [(dense[:, :, None] * x[:, None, :]).reshape(n - t0, -1).T
                         for x in (vh, self.tail_normals)]
                w["tail_terms"] = tuple(np.ascontiguousarray(t, np.float32) for t in terms)
                group_bones.append(tail_bones)
            index, shapes = [], []
            for gb in group_bones:
                k = len(gb)
                base = gb[None, :, None] * 12 + 4 * np.arange(3)[:, None, None]  # (3, k, 1)
                index += [(base + np.arange(4)).reshape(-1), (base + np.arange(3)).reshape(-1)]
                shapes += [(3, 4 * k), (3, 3 * k)]
            w["mat_index"] = np.concatenate(index).astype(np.intp) if index else \
                np.zeros(0, np.intp)
            w["mats"] = mats = np.empty(len(w["mat_index"]), np.float32)
            ends = np.cumsum([a * b for a, b in shapes]).tolist()
            views = [mats[e - a * b:e].reshape(a, 1, b) for (a, b), e in zip(shapes, ends)]
            w["mp"], w["ml"] = views[0::2], views[1::2]
        return w

    def _jobs(self, parts: int) -> list[tuple]:
        """The frame cut into ``parts`` runs of whole groups of about equal work: (first
        column, end column, the run's products), ordered for :func:`_run_jobs` with the
        costliest runs at both ends and the cheapest in the middle, where the threads meet
        (so the last job each thread runs is a short one).  Each group is one product of
        positions and one of normals however the frame is cut, so a frame has the same bits
        on any number of threads."""
        key = ("jobs", parts)
        if key not in self._scratch:
            w = self._work()
            n = self.n_vertices
            groups = list(zip(self.bounds[:-1].tolist(), self.bounds[1:].tolist(),
                              self.pos_terms, self.normal_terms, w["mp"], w["ml"]))
            if "tail_terms" in w:
                groups.append((self.tail_start, n, *w["tail_terms"], w["mp"][-1],
                               w["ml"][-1]))
            # a column of a k-bone group streams 7 k floats of terms, then is copied to
            # rows, positions and normals (about 6 floats' worth)
            cost = np.array([(7 * (len(pt) // 4) + 6) * (hi - lo)
                             for lo, hi, pt, *_ in groups], dtype=np.float64)
            total = np.cumsum(cost)
            edges = np.searchsorted(total, total[-1] * np.arange(1, parts) / parts) + 1 \
                if len(groups) else np.zeros(0, np.int64)
            edges = np.unique(np.r_[0, np.minimum(edges, len(groups)), len(groups)]).tolist()
            pos_t, nrm_t = w["pos_t"], w["nrm_t"]
            runs, run_cost = [], []
            for g0, g1 in pairwise(edges):
                prods = []
                for lo, hi, pt, nt, mp, ml in groups[g0:g1]:
                    prods += [(mp, pt, pos_t[:, None, lo:hi]), (ml, nt, nrm_t[:, None, lo:hi])]
                runs.append((groups[g0][0], groups[g1 - 1][1], tuple(prods)))
                run_cost.append(float(np.sum(cost[g0:g1])))
            by_cost = np.argsort(-np.array(run_cost), kind="stable").tolist()
            self._scratch[key] = [runs[i] for i in by_cost[0::2] + by_cost[1::2][::-1]]
        return self._scratch[key]

    def apply(self, matrices: ArrayLike, *,
              out: tuple[NDArray[np.float32], NDArray[np.float32]] | None = None,
              threads: int | None = None,
              plan_order: bool = False) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
        """Pose the mesh by one frame of LBS.

        Parameters
        ----------
        matrices : ArrayLike
            (J, 4, 4) float skinning matrices (:func:`global_transforms`).
        out : tuple of NDArray[np.float32], optional
            (vertices, normals), each a writable C-contiguous (n, 3) float32 array
            (:meth:`allocate`), written in place: playback reuses them every frame.
        threads : int, optional
            Threads the frame runs on, the caller's included (runs of groups, each with its
            products, renormalisation and copy to rows, are shared out as they come);
            default SKINNING_THREADS while the load average leaves a core free, else 1, and
            1 below 20,000 vertices.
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
            ``sum_s w_s R[b_s] @ n``.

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
        full = m[:, :3, :].astype(np.float32)                                # (J, 3, 4)
        w = self._work()
        np.take(full.reshape(-1), w["mat_index"], out=w["mats"], mode="clip")
        if threads is None:
            threads = _default_threads() if self.n_vertices >= _THREADED_MIN_VERTICES else 1
        # where the renormalising starts, known once the caller has checked the frame's
        # rigidity (after the helpers have been woken: their wake-up overlaps the check)
        start: list = [None, threading.Lock()]
        start[1].acquire()

        def renormalise_from() -> None:
            try:
                lin = m[:, :3, :3]
                rigid = np.abs(lin @ lin.transpose(0, 2, 1) - np.eye(3)).max() \
                    < _RIGID_TOLERANCE if len(lin) else True
                start[0] = self.rigid_end if rigid else 0
            finally:
                start[1].release()          # on an error the jobs renormalise everything

        if plan_order:
            rows_v, rows_n = out_v, out_n
        else:
            if "pos" not in w:
                w.update(pos=np.empty((self.n_vertices, 3), np.float32),
                         nrm=np.empty((self.n_vertices, 3), np.float32))
            rows_v, rows_n = w["pos"], w["nrm"]
        parts = _RUNS_ONE_THREAD if threads <= 1 else _FRAME_JOBS
        jobs = [(lo, hi, prods, start, rows_v, rows_n) for lo, hi, prods in self._jobs(parts)]
        _run_jobs(self._pose_job, jobs, threads, first=renormalise_from)
        if not plan_order:
            _run_jobs(self._to_input_order, [(rows_v, out_v), (rows_n, out_n)], threads)
        return out_v, out_n

    def _pose_job(self, lo: int, hi: int, prods: tuple, start: list,
                  rows_v: NDArray[np.float32], rows_n: NDArray[np.float32]) -> None:
        """Columns ``[lo, hi)`` of a frame: their transposed products (stacks of three
        vector-matrix products) into (3, n) rows, the
        normals from column ``start[0]`` on scaled to unit length (waiting on the lock
        ``start[1]`` until the caller has set it), and both written to (n, 3) plan-order
        rows by one ufunc each (its loop runs along the columns, writing every third float,
        as fast as a column-by-column copy in one call instead of three)."""
        matmul = np.matmul
        for mat, terms, dst in prods:
            matmul(mat, terms, dst)
        a = start[0]
        if a is None:
            with start[1]:
                a = start[0] or 0
        w = self._scratch
        pos_t, nrm_t = w["pos_t"], w["nrm_t"]
        np.positive(pos_t[:, lo:hi], out=rows_v[lo:hi].T)
        s0 = min(max(lo, a), hi)
        if s0 > lo:
            np.positive(nrm_t[:, lo:s0], out=rows_n[lo:s0].T)
        if s0 < hi:
            s = w["sq"][s0:hi]
            guarded = w["nrm_guarded"][:, s0:hi]
            np.einsum("ij,ij->j", guarded, guarded, out=s)
            np.sqrt(s, out=s)
            np.divide(nrm_t[:, s0:hi], s, out=rows_n[s0:hi].T)

    def _to_input_order(self, rows: NDArray[np.float32], dst: NDArray[np.float32]) -> None:
        """Plan-order (n, 3) rows -> ``dst`` (n, 3), input order: whole blocks moved by one
        ``take`` (48-byte blocks move 3-4 times as fast as 12-byte rows), the last
        ``n % block`` rows in place."""
        r = self.block
        nb = self.n_vertices // r
        np.take(rows[:nb * r].reshape(nb, 3 * r), self._scratch["gather"], axis=0,
                out=dst[:nb * r].reshape(nb, 3 * r), mode="clip")
        dst[nb * r:] = rows[nb * r:]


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
    root moved), in ``rounds`` rounds; in each round the variants (default threads, as
    playback runs; one thread; input vertex order, as :meth:`SkinBinding.lbs` returns) pose
    all the frames in turn, so that other programs' load weighs on them alike while each
    runs its frames back to back, as playback does (taking turns frame by frame, each
    variant's frame would find the cache filled with the other variants' arrays).  Each
    frame is timed by the wall clock and by the process's CPU time (which that load
    inflates less).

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
        ``n_vertices``, ``n_bone_sets`` (distinct sets of non-zero influences),
        ``n_groups`` (matrix products per frame), ``block`` (vertices planned together),
        ``mean_influences`` (non-zero weights per vertex), ``lbs_ms`` and ``dqs_ms``
        (median wall milliseconds per frame), ``lbs_vertices_per_s``,
        ``dqs_vertices_per_s``, ``lbs_cpu_ms`` and ``lbs_cpu_vertices_per_s`` (the same from
        the median CPU time of the process, all its threads), ``lbs_best_ms`` (the fastest
        frame), ``threads`` (the default thread count when the timing began),
        ``lbs_1thread_ms`` and ``lbs_1thread_cpu_ms`` (the same on one thread),
        ``lbs_input_order_ms`` and ``lbs_input_order_cpu_ms`` (default threads, input vertex
        order), ``bind_ms`` (building the binding once), ``lbs_oneshot_ms``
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
    threads_used = _default_threads() if n_vertices >= _THREADED_MIN_VERTICES else 1
    variants = {"lbs": lambda m: plan.apply(m, out=out, plan_order=True),
                "lbs_1thread": lambda m: plan.apply(m, out=out, threads=1, plan_order=True),
                "lbs_input_order": lambda m: binding.lbs(m, out=out)}
    wall: dict[str, list[float]] = {name: [] for name in variants}
    cpu: dict[str, list[float]] = {name: [] for name in variants}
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
            "n_groups": plan.n_groups, "block": plan.block,
            "mean_influences": float(np.mean(np.count_nonzero(np.asarray(weights) > 0, axis=1))),
            "function": "scanrig.motion.skinning.SkinningPlan.apply(plan_order=True), "
                        "positions and normals into preallocated arrays, as the window's "
                        "playback calls it",
            "lbs_ms": ms["lbs"], "lbs_vertices_per_s": n / (ms["lbs"] / 1e3),
            "lbs_cpu_ms": cpu_ms["lbs"],
            "lbs_cpu_vertices_per_s": n / (cpu_ms["lbs"] / 1e3) if cpu_ms["lbs"] > 0
            else float("inf"),
            "lbs_best_ms": 1e3 * float(np.min(wall["lbs"])),
            "threads": threads_used,
            "lbs_1thread_ms": ms["lbs_1thread"], "lbs_1thread_cpu_ms": cpu_ms["lbs_1thread"],
            "lbs_input_order_ms": ms["lbs_input_order"],
            "lbs_input_order_cpu_ms": cpu_ms["lbs_input_order"],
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
