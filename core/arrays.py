"""Array helpers shared by the value types."""
from __future__ import annotations

import numpy as np


def readonly(a, dtype=None) -> np.ndarray:
    """A read-only copy of ``a`` (optionally cast to ``dtype``)."""
    out = np.array(a, dtype=dtype, copy=True)
    out.setflags(write=False)
    return out
