"""Compiled linear blend skinning of one frame (numba), for ``skinning.SkinningPlan``.

The plan stores its vertices grouped by their set of non-zero influences, as six float32
rows (x, y, z, nx, ny, nz) and one weight row per influence slot, all in the plan's vertex
order; a group is cut into chunks of at most ``skinning.CHUNK`` vertices.
:func:`lbs_frame` poses a chunk at a time: a single-bone chunk moves by its bone's 3x4
matrix directly, a blended chunk first sums its bones' matrices weighted per vertex into
twelve scratch rows (one pass per bone, the bone's twelve numbers held in registers), then
moves its vertices and normals by those matrices.  Every inner loop runs along the vertices
over contiguous rows with loop-invariant matrices, which LLVM vectorises; the outputs are
written straight as (n, 3) rows.  The normals are renormalised (a normal blended to zero
stays zero).

numba is imported only when a plan first poses a frame (``scanrig rig`` never pays for it),
and the compiled code is cached on disk, so only the very first frame on a machine waits
for the compiler (2-3 s; a later process about 0.3 s to load it).  Where numba finds no
writable place for its cache, each process compiles instead.

Options: ``error_model="numpy"`` (a float division by zero gives inf instead of raising,
which is what lets the loops vectorise), ``fastmath`` (reassociation, so the sums of a blend
may round differently from numpy's in the last bit), no bounds checks (the plan builds the
index arrays itself and checks every caller's array).
"""
from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["lbs_frame", "rows_to"]

_OPTIONS = dict(nogil=True, fastmath=True, boundscheck=False, error_model="numpy")


def _compiled(fn):
    """``fn`` compiled with _OPTIONS, its machine code cached on disk where numba finds a
    writable place for it (beside this file, else the user's cache folder); where it finds
    none (a read-only install and home) numba refuses ``cache=True`` outright, and the code
    is compiled in each process instead."""
    try:
        return njit(cache=True, **_OPTIONS)(fn)
    except RuntimeError:
        return njit(cache=False, **_OPTIONS)(fn)


@_compiled
def _move(a, x, y, z, nx, ny, nz, ov, on):            # pragma: no cover - compiled
    """Rows ``ov``, ``on`` (3 n_c,) = the per-vertex 3x4 matrices ``a`` (12, >= n_c) applied to
    the positions (x, y, z) and, linear part only, renormalised, to the normals."""
    for i in range(x.shape[0]):
        p = x[i]
        q = y[i]
        r = z[i]
        ov[3 * i] = a[0, i] * p + a[1, i] * q + a[2, i] * r + a[3, i]
        ov[3 * i + 1] = a[4, i] * p + a[5, i] * q + a[6, i] * r + a[7, i]
        ov[3 * i + 2] = a[8, i] * p + a[9, i] * q + a[10, i] * r + a[11, i]
        p = nx[i]
        q = ny[i]
        r = nz[i]
        u = a[0, i] * p + a[1, i] * q + a[2, i] * r
        v = a[4, i] * p + a[5, i] * q + a[6, i] * r
        w = a[8, i] * p + a[9, i] * q + a[10, i] * r
        s = np.float32(1.0) / np.sqrt(u * u + v * v + w * w + np.float32(1e-30))
        on[3 * i] = u * s
        on[3 * i + 1] = v * s
        on[3 * i + 2] = w * s


@_compiled
def _rigid(m, x, y, z, nx, ny, nz, ov, on):            # pragma: no cover - compiled
    """As :func:`_move` for one 3x4 matrix ``m`` (12,) shared by every vertex."""
    m0, m1, m2, m3 = m[0], m[1], m[2], m[3]
    m4, m5, m6, m7 = m[4], m[5], m[6], m[7]
    m8, m9, m10, m11 = m[8], m[9], m[10], m[11]
    for i in range(x.shape[0]):
        p = x[i]
        q = y[i]
        r = z[i]
        ov[3 * i] = m0 * p + m1 * q + m2 * r + m3
        ov[3 * i + 1] = m4 * p + m5 * q + m6 * r + m7
        ov[3 * i + 2] = m8 * p + m9 * q + m10 * r + m11
        p = nx[i]
        q = ny[i]
        r = nz[i]
        u = m0 * p + m1 * q + m2 * r
        v = m4 * p + m5 * q + m6 * r
        w = m8 * p + m9 * q + m10 * r
        s = np.float32(1.0) / np.sqrt(u * u + v * v + w * w + np.float32(1e-30))
        on[3 * i] = u * s
        on[3 * i + 1] = v * s
        on[3 * i + 2] = w * s


@_compiled
def _blend_into(a, m, w, first):                        # pragma: no cover - compiled
    """Scratch rows ``a[:, :n_c]`` (of (12, >= n_c)) += (or, when ``first``, =) weight row
    ``w`` (n_c,) times one bone's matrix ``m`` (12,)."""
    n = w.shape[0]
    for e in range(12):
        c = m[e]
        row = a[e]
        if first:
            for i in range(n):
                row[i] = w[i] * c
        else:
            for i in range(n):
                row[i] += w[i] * c


@_compiled
def lbs_frame(m, chunks, rest, weights, out_v, out_n, scratch):  # pragma: no cover
    """Pose every chunk of a plan by one frame.

    Parameters
    ----------
    m : (J, 12) float32
        The frame's matrices, the first three rows of each 4x4, row-major.
    chunks : (C, 3 + K) int64
        Per chunk: first and end plan row, its influence count k, then its k bones (the
        rest of the row unused).
    rest : (6, n) float32
        Rest x, y, z and unit normal x, y, z rows, plan order.
    weights : (K, n) float32
        Weight of influence slot s of each vertex's group (row s).
    out_v, out_n : (3 n,) float32
        The posed positions and normals, written as (n, 3) rows in plan order.
    scratch : (12, >= the longest chunk) float32
        Where a blended chunk's per-vertex matrices are summed.
    """
    for c in range(chunks.shape[0]):
        lo = chunks[c, 0]
        hi = chunks[c, 1]
        k = chunks[c, 2]
        x, y, z = rest[0, lo:hi], rest[1, lo:hi], rest[2, lo:hi]
        nx, ny, nz = rest[3, lo:hi], rest[4, lo:hi], rest[5, lo:hi]
        ov = out_v[3 * lo:3 * hi]
        on = out_n[3 * lo:3 * hi]
        if k == 1:
            _rigid(m[chunks[c, 3]], x, y, z, nx, ny, nz, ov, on)
        else:
            for s in range(k):
                _blend_into(scratch, m[chunks[c, 3 + s]], weights[s, lo:hi], s == 0)
            _move(scratch, x, y, z, nx, ny, nz, ov, on)


@_compiled
def rows_to(rows, order, out):                          # pragma: no cover - compiled
    """``out[order[r]] = rows[r]`` for (n, 3) rows: a plan-order frame moved back to the
    input order."""
    for r in range(order.shape[0]):
        i = order[r]
        out[i, 0] = rows[r, 0]
        out[i, 1] = rows[r, 1]
        out[i, 2] = rows[r, 2]
