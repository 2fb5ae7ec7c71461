"""The seam limit as it was before it kept an active edge set (commit 112e4b9): every edge
of the mesh measured again each step.  Kept as the reference the faster
``scanrig.rigging.weights.limit_jumps`` must equal bit for bit."""
import numpy as np
import scipy.sparse as sp

from scanrig.rigging.weights import N_INFLUENCES, SEAM_JUMP, SEAM_RELAX, SEAM_STEPS, SEAM_TARGET


def limit_jumps(W: np.ndarray, graph: sp.csr_matrix, *, jump: float = SEAM_JUMP,
                steps: int = SEAM_STEPS, relax: float = SEAM_RELAX,
                target: float = SEAM_TARGET) -> np.ndarray:
    """Weights whose jump across any edge is spread onto the neighbours beyond ``jump``.

    W     : (n, J) float64 weights, rows summing to 1 (all-zero rows: dropped vertices,
            left out, as their edges are)
    graph : (n, n) csr vertex adjacency with sorted indices (:func:`vertex_graph`)
    jump, target, steps, relax : SEAM_JUMP, SEAM_TARGET, SEAM_STEPS, SEAM_RELAX
    A jump is the total-variation distance ``0.5 * sum |W_a - W_b|`` (as
    ../shared/tools/weight_seams.py measures it).  Each of ``steps`` Jacobi steps moves each
    end of every edge whose jump exceeds ``jump`` towards the other end, by ``relax / 2`` of
    its excess over ``target``, divided by the number of such edges at that end, then keeps
    each moved row's N_INFLUENCES largest weights (renormalised), so the steps see the capped
    weights the skin stores.  Edges at or below ``jump`` move nothing, so the rest of the
    body is left exactly as it was.  A vertex's result
    depends only on the weights within ``steps`` edges of it, computed in the same order
    whatever the rest of the graph: the rows of a subgraph that hold all of a vertex's
    ``steps``-hop neighbourhood come out bit-identical to the whole graph's.
    Returns (n, J) float64.
    """
    W = np.array(W, dtype=np.float32)
    if len(W) == 0 or steps <= 0:
        return W.astype(np.float64)
    live = W.sum(axis=1) > 0
    W = _top_rows(W)
    counts = np.diff(graph.indptr)
    a = np.repeat(np.arange(len(W), dtype=np.int64), counts)
    b = graph.indices.astype(np.int64)
    keep = (a < b) & live[a] & live[b]
    a, b = a[keep], b[keep]                  # each edge once, by first vertex then second

    def jumps(p: np.ndarray, q: np.ndarray) -> np.ndarray:
        return 0.5 * np.abs(W[p] - W[q]).sum(axis=1)

    J = jumps(a, b)
    changed = np.zeros(len(W), dtype=bool)
    for _ in range(steps):
        hot = np.flatnonzero(J > jump)
        if hot.size == 0:
            break
        # both ends of each steep edge, grouped by the vertex that moves, in graph order
        r = np.concatenate([a[hot], b[hot]])
        c = np.concatenate([b[hot], a[hot]])
        j = np.concatenate([J[hot], J[hot]])
        o = np.lexsort((c, r))
        r, c, j = r[o], c[o], j[o]
        first = np.flatnonzero(np.concatenate([[True], r[1:] != r[:-1]]))
        n_hot = np.diff(np.append(first, len(r)))
        beta = (0.5 * relax) * (1.0 - target / j) / np.repeat(n_hot, n_hot)
        delta = np.add.reduceat(beta[:, None].astype(np.float32) * (W[c] - W[r]), first, axis=0)
        moved = r[first]
        W[moved] = _top_rows(W[moved] + delta)
        changed[:] = False
        changed[moved] = True
        redo = np.flatnonzero(changed[a] | changed[b])
        J[redo] = jumps(a[redo], b[redo])
    return W.astype(np.float64)


def _top_rows(W: np.ndarray) -> np.ndarray:
    """W (k, J) with all but each row's N_INFLUENCES largest weights zeroed, renormalised."""
    many = np.count_nonzero(W, axis=1) > N_INFLUENCES
    if not many.any():
        return W
    W = W.copy()
    W[many] = _top_of(W[many])
    return W


def _top_of(W: np.ndarray) -> np.ndarray:
    """Each row of W (k, J) cut to its N_INFLUENCES largest (the lowest bones on a tie)."""
    cut = -np.partition(-W, N_INFLUENCES - 1, axis=1)[:, N_INFLUENCES - 1:N_INFLUENCES]
    rank = (W > cut).sum(axis=1, keepdims=True)
    # ties at the cut: keep those of lowest bone index up to four
    tie = (W == cut) & (np.cumsum(W == cut, axis=1) <= N_INFLUENCES - rank)
    W = np.where((W > cut) | tie, W, 0.0)
    return W / W.sum(axis=1, keepdims=True)
