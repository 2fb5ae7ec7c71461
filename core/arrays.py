"""Array helpers shared by the value types and the stages."""
from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, DTypeLike, NDArray

__all__ = ["csr_rows", "readonly", "unique_below"]


def readonly(a: ArrayLike, dtype: DTypeLike | None = None) -> NDArray:
    """A read-only copy of an array.

    Parameters
    ----------
    a : array_like
        The values to copy; never changed.
    dtype : numpy dtype, optional
        Cast the copy to this dtype (default: keep ``a``'s).

    Returns
    -------
    ndarray
        A new array with the values of ``a`` whose ``writeable`` flag is off.
    """
    out = np.array(a, dtype=dtype, copy=True)
    out.setflags(write=False)
    return out


def csr_rows(indptr: ArrayLike, indices: ArrayLike, rows: ArrayLike) -> NDArray:
    """The entries of some rows of a compressed-sparse-row structure, row after row.

    Parameters
    ----------
    indptr : (r + 1,) int
        Row ``i``'s entries are ``indices[indptr[i]:indptr[i + 1]]``.
    indices : (nnz,) array
        The entries.
    rows : (k,) int
        The rows wanted, in the order wanted (repeats allowed).

    Returns
    -------
    (sum of the rows' lengths,) array
        Their entries concatenated, as ``np.concatenate([indices[indptr[i]:indptr[i + 1]]
        for i in rows])`` gives them (and ``csr[rows].indices`` for a scipy matrix).
    """
    ptr = np.asarray(indptr)
    r = np.asarray(rows, dtype=np.int64)
    starts = ptr[r]
    counts = ptr[r + 1] - starts
    offsets = np.repeat(starts - np.cumsum(counts) + counts, counts)
    return np.asarray(indices)[offsets + np.arange(offsets.size, dtype=np.int64)]


def unique_below(ids: ArrayLike, n: int) -> NDArray[np.int64]:
    """The distinct values of some indices below ``n``, ascending, as ``np.unique`` gives them.

    A mark per possible value and one pass over it: for many indices into a small range
    (a mesh's faces or edges near a point) 5-10 times as fast as ``np.unique``'s sort or
    hash.

    Parameters
    ----------
    ids : (k,) int
        Indices in ``[0, n)``, repeats allowed, any order.
    n : int
        The size of the range.

    Returns
    -------
    (d,) int64
        The distinct values, ascending.
    """
    mark = np.zeros(int(n), dtype=bool)
    mark[np.asarray(ids, dtype=np.int64).ravel()] = True
    return np.flatnonzero(mark)
