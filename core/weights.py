"""Vertex blending weights (the paper's section 7).

Two-link joints (elbow, wrist, knee, ankle, neck, ...) blend across a deformable band at
each end of a bone: from 1.0 inside the bone to 0.5 at the joint, the rest going to the
neighbouring bone, so the two sides meet at 0.5/0.5.  Multi-link joints (the pelvis, the
chest where neck and clavicles branch, the clavicles) use inverse-square distance to the two
nearest bones.  Every kept vertex's weights are non-negative and sum to 1.
"""
from __future__ import annotations

import numpy as np

from .skeleton_def import JOINT_NAMES, JOINT_PARENT

IDX = {n: i for i, n in enumerate(JOINT_NAMES)}
#: regions weighted by inverse-square distance to the two nearest bones
MULTI_LINK: frozenset[str] = frozenset({"hips", "uppertrunk", "left_shoulder",
                                        "right_shoulder"})
CHILDREN: dict[str, tuple[str, ...]] = {n: tuple(c for c in JOINT_NAMES if JOINT_PARENT[c] == n)
                                        for n in JOINT_NAMES}
#: the one child a two-link bone blends into at its tail (None for leaf bones)
TAIL_CHILD: dict[str, str | None] = {n: (CHILDREN[n][0] if len(CHILDREN[n]) == 1 else None)
                                     for n in JOINT_NAMES}
N_INFLUENCES = 4


def _segment_distance(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance of points (n, 3) to the segments a-b (n, 3) each."""
    ab = b - a
    t = np.clip(np.einsum("ij,ij->i", points - a, ab) /
                np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-12), 0.0, 1.0)
    return np.linalg.norm(points - (a + ab * t[:, None]), axis=1)


def blend_weights(vertices: np.ndarray, region: np.ndarray, u: np.ndarray, joints: np.ndarray,
                  tails: np.ndarray, *, band: float = 0.2) -> tuple[np.ndarray, np.ndarray]:
    """Blending weights per vertex.

    vertices : (n, 3) float64; region : (n,) int (-1: dropped vertex, all-zero weights);
    u : (n,) float64 position along the region's bone; joints, tails : (19, 3).
    band : width of the deformable band at each end of a bone, as a fraction of its length.
    Returns bones (n, 4) int16 and weights (n, 4) float32 (sorted by weight, zero-padded).
    """
    n = len(vertices)
    B = np.zeros((n, N_INFLUENCES), dtype=np.int64)     # candidate bones per vertex
    W = np.zeros((n, N_INFLUENCES), dtype=np.float64)
    kept = region >= 0
    reg = np.where(kept, region, 0)
    parent_idx = np.array([IDX[JOINT_PARENT[j]] if JOINT_PARENT[j] else -1 for j in JOINT_NAMES])
    child_idx = np.array([IDX[TAIL_CHILD[j]] if TAIL_CHILD[j] else -1 for j in JOINT_NAMES])
    multi = np.isin(reg, [IDX[m] for m in MULTI_LINK]) & kept
    two = kept & ~multi
    uu = np.clip(u, 0.0, 1.0)
    # two-link: 1.0 inside the bone, falling to 0.5 at a joint across the band; the rest
    # goes to the neighbouring bone (parent at the proximal end, child at the distal end)
    w_self = np.where(two, 1.0, 0.0)
    p = parent_idx[reg]
    prox = two & (uu < band) & (p >= 0)
    w_self[prox] = 0.5 + 0.5 * uu[prox] / band
    B[:, 1] = np.maximum(p, 0)
    W[prox, 1] = 1.0 - w_self[prox]
    c = child_idx[reg]
    dist = two & (uu > 1.0 - band) & (c >= 0)
    w_tail = 0.5 + 0.5 * (1.0 - uu[dist]) / band
    B[:, 2] = np.maximum(c, 0)
    W[dist, 2] = w_self[dist] * (1.0 - w_tail)
    w_self[dist] *= w_tail
    B[:, 0] = reg
    W[:, 0] = w_self
    # multi-link: inverse-square distance to the two nearest of the bones meeting there
    for m in MULTI_LINK:
        sel = np.flatnonzero(multi & (reg == IDX[m]))
        if sel.size == 0:
            continue
        names = sorted({m, *CHILDREN[m], *([JOINT_PARENT[m]] if JOINT_PARENT[m] else [])})
        ids = np.array([IDX[x] for x in names])
        P = vertices[sel]
        d = np.stack([_segment_distance(P, np.broadcast_to(joints[i], P.shape),
                                        np.broadcast_to(tails[i], P.shape)) for i in ids], 1)
        d = np.maximum(d, 1e-4)
        near = np.argsort(d, axis=1)[:, :2]
        dd = np.take_along_axis(d, near, 1)
        w = 1.0 / dd ** 2
        w /= w.sum(axis=1, keepdims=True)
        B[sel, :2] = ids[near]
        W[sel, :2] = w
        B[sel, 2:] = 0
        W[sel, 2:] = 0.0
    order = np.argsort(-W, axis=1, kind="stable")
    wt = np.take_along_axis(W, order, 1)
    bones = np.take_along_axis(B, order, 1)
    s = wt.sum(axis=1, keepdims=True)
    wt = np.where(s > 0, wt / np.where(s > 0, s, 1.0), 0.0)
    bones = np.where(wt > 0, bones, 0).astype(np.int16)
    return bones, wt.astype(np.float32)
