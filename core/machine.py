"""What this machine offers a job: the cores this process may use, and whether one is free."""
from __future__ import annotations

import os

__all__ = ["usable_cores", "load_average", "has_free_core"]


def usable_cores() -> int:
    """The CPU cores this process may run on (its affinity mask where the OS has one).

    Returns
    -------
    int
        At least 1.
    """
    if hasattr(os, "sched_getaffinity"):
        return max(1, len(os.sched_getaffinity(0)))
    return max(1, os.cpu_count() or 1)


def load_average() -> float | None:
    """The 1-minute load average, or None where the OS gives none.

    Returns
    -------
    float or None
    """
    try:
        return float(os.getloadavg()[0])
    except (OSError, AttributeError):
        return None


def has_free_core(margin: float = 0.5) -> bool:
    """Whether another core is idle enough for a second thread or process to pay.

    Parameters
    ----------
    margin : float
        A core counts as free while the 1-minute load average stays below the usable cores
        less this (the asking process itself counts about 1).

    Returns
    -------
    bool
        False on a one-core process; True where the OS gives no load average.
    """
    cores = usable_cores()
    if cores < 2:
        return False
    load = load_average()
    return True if load is None else load < cores - margin
