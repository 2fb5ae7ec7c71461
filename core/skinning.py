"""Skinning: pose the scan's vertices from joint rotations.

Linear blend skinning (LBS) blends the bones' 3x4 matrices per vertex; dual-quaternion
skinning (DQS, Kavan et al. 2007) blends unit dual quaternions, which keeps a twisted limb's
volume where LBS collapses it ("candy wrapper").

Speed comes from a binding built once per mesh (:class:`SkinBinding`, libigl's
precompute/solve split): vertices are grouped by their set of influencing bones (a rig has a
few dozen such sets), and each vertex stores ``weight * (x, y, z, 1)`` per influence, so a
frame's LBS is one small float32 matrix product per group, ``(n_g, 4k) @ (4k, 3)``, writing
the blended positions directly; DQS blends the group's sign-fixed dual quaternions with one
``(8, k) @ (k, n_g)`` product per group and finishes with column-wise numpy.  The contract
functions :func:`skin_lbs` / :func:`skin_dqs` build the binding and use it once.
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Sequence

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import ConvexHull, QhullError

from . import quaternion as quat
from .arrays import readonly
from .errors import ScanRigError
from .skeleton_def import JOINT_NAMES, JOINT_PARENT_INDEX


class SkinningError(ScanRigError, ValueError):
    """Skinning input of the wrong shape or out of range."""


# ======================================================================= transforms
def global_transforms(rest_joints: np.ndarray, parents: Sequence[int], rotations: np.ndarray,
                      root_translation: np.ndarray) -> np.ndarray:
    """Skinning matrices ``posed_global @ inverse(rest_global)`` for every frame and joint.

    rest_joints      : (J, 3) float64   rest joint positions (rest frames world-aligned)
    parents          : (J,) int         parent index, -1 for the root; parents[j] < j
    rotations        : (F, J, 4) float64 local rotations (x, y, z, w) relative to rest,
                                        in the parent's rest frame; (J, 4) for one frame
    root_translation : (F, 3) float64   posed root joint position; (3,) for one frame
    Returns (F, J, 4, 4) float64 (or (J, 4, 4) for one frame): a rest-pose vertex ``v`` bound
    to joint j goes to ``M[f, j] @ [v, 1]``.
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


def animation_transforms(animation, rest_joints: np.ndarray) -> np.ndarray:
    """:func:`global_transforms` of a :class:`scanrig.retarget.Animation` on the rig's
    skeleton: (F, 19, 4, 4) float64."""
    return global_transforms(rest_joints, JOINT_PARENT_INDEX, animation.rotations,
                             animation.root_translation)


def matrices_to_dual_quaternions(matrices: np.ndarray) -> np.ndarray:
    """Rigid (..., 4, 4) matrices -> (..., 8) float64 unit dual quaternions: the rotation
    (x, y, z, w) followed by the dual part ``0.5 * (t, 0) * rotation``."""
    m = np.asarray(matrices, dtype=np.float64)
    qr = quat.from_matrix(m[..., :3, :3])
    t = np.concatenate([m[..., :3, 3], np.zeros(m.shape[:-2] + (1,))], axis=-1)
    qd = 0.5 * quat.multiply(t, qr)
    return np.concatenate([qr, qd], axis=-1)


# ========================================================================== binding
@dataclass(frozen=True)
class SkinBinding:
    """A mesh bound to a skeleton, ready to be posed many times.

    Vertices are stored grouped by their set of influencing bones, so a frame is one small
    matrix product per group.  Stored rows follow ``order``.

    order        : (n,) int64         stored row -> input vertex
    inverse      : (n,) int64         input vertex -> stored row
    bounds       : (G + 1,) int64     rows [bounds[g], bounds[g+1]) form group g
    group_bones  : (G, k) int64       the group's bones in index order (unused slots repeat
                                      the first; weight 0)
    pos_terms    : (n, 4k) float32    weight_s * (x, y, z, 1) per influence slot s
    normal_terms : (n, 3k) float32    weight_s * (nx, ny, nz)
    weights_t    : (k, n) float32     weight per slot, transposed (for DQS)
    vertices_t   : (3, n) float32     rest positions, transposed
    normals_t    : (3, n) float32     rest unit normals, transposed
    n_joints     : int
    """
    order: np.ndarray
    inverse: np.ndarray
    bounds: np.ndarray
    group_bones: np.ndarray
    pos_terms: np.ndarray
    normal_terms: np.ndarray
    weights_t: np.ndarray
    vertices_t: np.ndarray
    normals_t: np.ndarray
    n_joints: int

    @classmethod
    def build(cls, vertices: np.ndarray, normals: np.ndarray, bones: np.ndarray,
              weights: np.ndarray, *, n_joints: int = len(JOINT_NAMES)) -> "SkinBinding":
        """vertices, normals : (n, 3); bones : (n, k) int joint indices; weights : (n, k)
        non-negative (rows are renormalised; an all-zero row binds rigidly to bone 0)."""
        v = np.asarray(vertices, dtype=np.float32)
        nrm = np.asarray(normals, dtype=np.float32)
        b = np.asarray(bones)
        w = np.asarray(weights, dtype=np.float32)
        if b.ndim == 1:
            b, w = b[:, None], w[:, None]
        n = len(v)
        if v.shape != (n, 3) or nrm.shape != (n, 3) or b.shape != w.shape or len(b) != n:
            raise SkinningError(f"skinning needs vertices (n, 3), normals (n, 3), bones and "
                                f"weights (n, k): got {v.shape}, {nrm.shape}, {b.shape}, "
                                f"{w.shape}")
        if b.size and (b.min() < 0 or b.max() >= n_joints):
            raise SkinningError(f"bone indices must lie in [0, {n_joints}), got "
                                f"{int(b.min())}..{int(b.max())}")
        if np.any(w < 0) or not np.all(np.isfinite(w)):
            raise SkinningError("skinning weights must be finite and non-negative")
        b = b.astype(np.int64)
        w = w.copy()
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
        vh = np.concatenate([vo, np.ones((n, 1), np.float32)], axis=1)
        pos_terms = (wo[:, :, None] * vh[:, None, :]).reshape(n, 4 * k)
        normal_terms = (wo[:, :, None] * no[:, None, :]).reshape(n, 3 * k)
        return cls(order=readonly(order, np.int64), inverse=readonly(inverse, np.int64),
                   bounds=readonly(bounds, np.int64), group_bones=readonly(keys, np.int64),
                   pos_terms=readonly(pos_terms, np.float32),
                   normal_terms=readonly(normal_terms, np.float32),
                   weights_t=readonly(wo.T, np.float32), vertices_t=readonly(vo.T, np.float32),
                   normals_t=readonly(no.T, np.float32), n_joints=int(n_joints))

    @property
    def n_vertices(self) -> int:
        return len(self.order)

    def _check(self, matrices: np.ndarray) -> np.ndarray:
        m = np.asarray(matrices)
        if m.shape != (self.n_joints, 4, 4):
            raise SkinningError(f"expected one frame of matrices ({self.n_joints}, 4, 4), "
                                f"got {m.shape}")
        return m

    def lbs(self, matrices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Linear blend skinning of one frame.

        matrices : (J, 4, 4) skinning matrices (from :func:`global_transforms`)
        Returns (vertices (n, 3) float32, normals (n, 3) float32 unit), input vertex order.
        Normals are moved by the blended linear part and renormalised.
        """
        m = self._check(matrices)
        full = np.ascontiguousarray(m[:, :3, :].transpose(0, 2, 1), dtype=np.float32)  # (J,4,3)
        lin = np.ascontiguousarray(full[:, :3, :])                                  # (J,3,3)
        k = self.group_bones.shape[1]
        g_pos = full[self.group_bones].reshape(-1, 4 * k, 3)
        g_nrm = lin[self.group_bones].reshape(-1, 3 * k, 3)
        n = self.n_vertices
        pos = np.empty((n, 3), dtype=np.float32)
        nrm = np.empty((n, 3), dtype=np.float32)
        for g in range(len(self.group_bones)):
            lo, hi = self.bounds[g], self.bounds[g + 1]
            np.matmul(self.pos_terms[lo:hi], g_pos[g], out=pos[lo:hi])
            np.matmul(self.normal_terms[lo:hi], g_nrm[g], out=nrm[lo:hi])
        nrm *= (1.0 / np.sqrt(np.maximum(np.einsum("ij,ij->i", nrm, nrm), 1e-30)))[:, None]
        return np.take(pos, self.inverse, axis=0), np.take(nrm, self.inverse, axis=0)

    def dqs(self, matrices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Dual-quaternion skinning of one frame: same arguments and result as :meth:`lbs`.

        Each vertex blends its bones' dual quaternions after flipping those on the far
        hemisphere from its group's first bone (the rotations a vertex blends are much less
        than a half turn apart, so the choice of reference bone does not matter), then
        normalises; normals turn by the blended rotation."""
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


def skin_lbs(vertices: np.ndarray, normals: np.ndarray, bones: np.ndarray,
             weights: np.ndarray, matrices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Linear blend skinning.

    vertices : (n, 3) float    rest positions
    normals  : (n, 3) float    rest unit normals
    bones    : (n, k) int      joint index of each influence
    weights  : (n, k) float    influence weights (renormalised to sum to 1)
    matrices : (J, 4, 4) float skinning matrices of one frame (:func:`global_transforms`)
    Returns (vertices (n, 3) float32, normals (n, 3) float32 unit).  To pose the same mesh
    many times build a :class:`SkinBinding` once and call its ``lbs``.
    """
    m = np.asarray(matrices)
    return SkinBinding.build(vertices, normals, bones, weights, n_joints=len(m)).lbs(m)


def skin_dqs(vertices: np.ndarray, normals: np.ndarray, bones: np.ndarray,
             weights: np.ndarray, matrices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Dual-quaternion skinning; the same arguments and result as :func:`skin_lbs`."""
    m = np.asarray(matrices)
    return SkinBinding.build(vertices, normals, bones, weights, n_joints=len(m)).dqs(m)


# ========================================================================= benchmark
def benchmark_skinning(n_vertices: int = 200_000, *, n_influences: int = 4,
                       n_frames: int = 30, seed: int = 0) -> dict:
    """Time LBS and DQS of one frame on a synthetic mesh bound to the 19-joint skeleton.

    Each vertex has ``n_influences`` bones as on a real rig: a main bone and its skeleton
    neighbours (parent, children, grandparent), 4 such sets per joint (76 groups at most).
    Returns a dict: ``n_vertices``, ``n_influences``, ``n_groups``, ``lbs_ms`` and ``dqs_ms`` (median
    milliseconds per frame with a prebuilt :class:`SkinBinding`), ``lbs_vertices_per_s``,
    ``dqs_vertices_per_s``, ``bind_ms`` (building the binding once) and
    ``lbs_oneshot_ms`` (:func:`skin_lbs`, binding included).
    """
    rng = np.random.default_rng(seed)
    n_joints = len(JOINT_NAMES)
    v = rng.normal(size=(n_vertices, 3)).astype(np.float32)
    nrm = v / np.linalg.norm(v, axis=1, keepdims=True)
    bones = _skeleton_bone_sets(n_influences, rng)[rng.integers(0, 4 * n_joints, n_vertices)]
    w = rng.random((n_vertices, n_influences)).astype(np.float32)
    rest = rng.normal(size=(n_joints, 3))
    rot = quat.normalize(rng.normal(size=(n_frames, n_joints, 4)))
    mats = global_transforms(rest, JOINT_PARENT_INDEX, rot, rng.normal(size=(n_frames, 3)))
    t0 = time.perf_counter()
    binding = SkinBinding.build(v, nrm, bones, w)
    bind_ms = 1e3 * (time.perf_counter() - t0)

    def median_ms(fn) -> float:
        times = []
        for f in range(n_frames):
            t = time.perf_counter()
            fn(mats[f])
            times.append(time.perf_counter() - t)
        return 1e3 * float(np.median(times))

    lbs_ms = median_ms(binding.lbs)
    dqs_ms = median_ms(binding.dqs)
    t0 = time.perf_counter()
    skin_lbs(v, nrm, bones, w, mats[0])
    oneshot_ms = 1e3 * (time.perf_counter() - t0)
    return {"n_vertices": int(n_vertices), "n_influences": int(n_influences),
            "n_groups": len(binding.group_bones),
            "lbs_ms": lbs_ms, "lbs_vertices_per_s": n_vertices / (lbs_ms / 1e3),
            "dqs_ms": dqs_ms, "dqs_vertices_per_s": n_vertices / (dqs_ms / 1e3),
            "bind_ms": bind_ms, "lbs_oneshot_ms": oneshot_ms}


def _skeleton_bone_sets(k: int, rng: np.random.Generator) -> np.ndarray:
    """(4 * 19, k) int64: per joint, 4 sets of k bones made of the joint and random picks
    among its skeleton neighbours (repeating the joint where it has too few)."""
    parents = JOINT_PARENT_INDEX
    sets = []
    for j, p in enumerate(parents):
        near = [c for c, q in enumerate(parents) if q == j]
        if p >= 0:
            near += [p] + ([parents[p]] if parents[p] >= 0 else [])
        for _ in range(4):
            pick = list(rng.permutation(near))[:k - 1] if near else []
            sets.append([j] + pick + [j] * (k - 1 - len(pick)))
    return np.array(sets, dtype=np.int64)


# ============================================================================ volume
def closed_volume(vertices: np.ndarray, faces: np.ndarray) -> float:
    """Signed volume of a closed triangle mesh (divergence theorem), positive for outward
    (counter-clockwise seen from outside) faces.  vertices (n, 3), faces (m, 3) int."""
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


def limb_volume_change(rest_vertices: np.ndarray, posed_vertices, faces: np.ndarray,
                       region: np.ndarray, *, names: Sequence[str] = JOINT_NAMES,
                       regions: Sequence[str] | None = None,
                       min_fill: float = 0.05) -> dict[str, np.ndarray]:
    """Relative volume change of each region over a motion.

    A region's surface is the faces whose three vertices all carry its label; every boundary
    loop (the cuts to neighbouring regions, and scanner holes) is closed by a fan to the
    loop's centroid, and the closed surface's signed volume (divergence theorem) is taken.
    This follows the limb's real shape (a bent knee does not inflate it the way a convex hull
    would) and the same closing is used in every frame, so the change is the skinning's.
    A region too open to have a volume (a patch, or a band so narrow that its cuts touch:
    closed rest volume below ``min_fill`` times its vertices' convex hull volume) gets NaN.

    rest_vertices  : (n, 3) float       rest positions
    posed_vertices : (F, n, 3) float, or an iterable of (n, 3) frames
    faces          : (m, 3) int
    region         : (n,) int           index into ``names`` per vertex, -1 for none
    regions        : names to report (default: every region that has faces)
    min_fill       : see above
    Returns name -> (F,) float64: ``volume(frame) / volume(rest) - 1`` (0 = unchanged).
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
