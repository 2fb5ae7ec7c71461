"""What this machine offers a job: the cores this process may use, whether one is free, and
what CPU it is and how fast it runs now (for the benchmark's record)."""
from __future__ import annotations

import os
import platform
import time

__all__ = ["usable_cores", "load_average", "has_free_core", "cpu_model", "matmul_probe_s"]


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


def cpu_model() -> str:
    """The CPU's model name, as the OS reports it.

    Returns
    -------
    str
        The first ``model name`` of ``/proc/cpuinfo`` on Linux, else what
        :func:`platform.processor` gives; ``""`` when neither says.
    """
    try:
        with open("/proc/cpuinfo", encoding="utf-8", errors="replace") as fh:
            for line in fh:
                if line.lower().startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or ""


def matmul_probe_s(n: int = 2000, repeats: int = 3) -> float:
    """The fastest of a few ``n`` x ``n`` float64 matrix products, in seconds.

    A reading of how fast the machine runs at this minute: a shared machine's speed can
    change from one hour to the next, so a benchmark records this beside its timings.

    Parameters
    ----------
    n : int
        The matrices' size.
    repeats : int
        Products timed; the fastest counts.

    Returns
    -------
    float
    """
    import numpy as np

    a = np.random.default_rng(0).random((n, n))
    best = float("inf")
    for _ in range(max(1, repeats)):
        t0 = time.perf_counter()
        a @ a
        best = min(best, time.perf_counter() - t0)
    return best
