"""Array helpers shared by the value types."""
from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, DTypeLike, NDArray

__all__ = ["readonly"]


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
