"""A scan's simplification on another core, while the landmarks are detected.

Simplification (:func:`fast_simplification.simplify`, about 0.1 s on a 100K-triangle scan)
depends on the normalised mesh alone, and so does landmark detection (0.3 s).  The
simplifier holds the GIL, so a thread cannot overlap them; a child Python process can.
:class:`SimplifyProcess` starts one that imports numpy and fast_simplification only (not
scanrig: that would cost it the whole package's imports) while the parent reads and
normalises the scan, then takes one mesh down a pipe (pickled) and sends its
simplification back.
The child runs the very call :func:`scanrig.rigging.pipeline.simplify_now` makes, so the
model is the same as in one process.  Anything that goes wrong with the child (it cannot
start, dies, or answers nonsense) falls back to simplifying in this process.
"""
from __future__ import annotations

import pickle
import subprocess
import sys
import threading
from typing import Callable

import numpy as np
from numpy.typing import NDArray

from scanrig.rigging.pipeline import simplify_now

__all__ = ["SimplifyProcess"]

#: the child's program: (points, faces, target) pickled in, fast_simplification's
#: (vertices, faces) pickled out, or nothing and a non-zero exit on any error
_CHILD = """\
import pickle
import sys
import fast_simplification
points, faces, target = pickle.load(sys.stdin.buffer)
out = fast_simplification.simplify(points, faces, target_count=target)
pickle.dump(tuple(out), sys.stdout.buffer, protocol=pickle.HIGHEST_PROTOCOL)
sys.stdout.buffer.flush()
"""


class SimplifyProcess:
    """One mesh simplified in a child process (see the module docstring).

    Made before the scan is read, so that the child's start overlaps the parent's reading;
    called once as the pipeline's ``simplify`` (:func:`~scanrig.rigging.pipeline.
    build_scan_model`); closed when done (a context manager).

    Parameters
    ----------
    python : str, optional
        The interpreter to run; this one by default.
    """

    def __init__(self, python: str | None = None) -> None:
        self._used = False
        self._proc: subprocess.Popen | None = None
        interpreter = python or sys.executable        # empty in some embedded Pythons
        if not interpreter:
            return
        try:
            self._proc = subprocess.Popen(
                [interpreter, "-c", _CHILD], stdin=subprocess.PIPE,
                stdout=subprocess.PIPE, stderr=subprocess.DEVNULL)
        except (OSError, ValueError):
            self._proc = None

    def __enter__(self) -> "SimplifyProcess":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        """Stop the child if it still runs (it is waited for, leaving no zombie)."""
        proc, self._proc = self._proc, None
        if proc is None:
            return
        if proc.poll() is None:
            proc.kill()
        for stream in (proc.stdin, proc.stdout):
            try:
                stream.close()
            except OSError:
                pass
        proc.wait()

    def __call__(self, points: NDArray[np.float64], faces: NDArray[np.int32], target: int
                 ) -> Callable[[], tuple[NDArray, NDArray]]:
        """Start simplifying ``faces`` over ``points`` to ``target`` triangles.

        Parameters
        ----------
        points : (n, 3) float64
        faces : (m, 3) int32
        target : int
            The triangle count asked of fast_simplification.

        Returns
        -------
        callable
            Returns ``(vertices, faces)`` as :func:`~scanrig.rigging.pipeline.simplify_now`
            does, waiting for the child (or simplifying here if the child failed).
        """
        proc = self._proc
        if proc is None or self._used or proc.poll() is not None:
            self.close()
            return simplify_now(points, faces, target)
        self._used = True
        failed: list[BaseException] = []

        def send() -> None:                 # the pipe holds 64 KB: the mesh goes on a thread
            try:
                pickle.dump((points, faces, int(target)), proc.stdin,
                            protocol=pickle.HIGHEST_PROTOCOL)
                proc.stdin.close()
            except (OSError, ValueError) as exc:
                failed.append(exc)

        sender = threading.Thread(target=send, name="scanrig-simplify-send", daemon=True)
        sender.start()

        def result() -> tuple[NDArray, NDArray]:
            try:
                sv, sf = pickle.load(proc.stdout)
                sender.join()
                ok = (not failed and proc.wait() == 0 and isinstance(sv, np.ndarray)
                      and isinstance(sf, np.ndarray) and sv.ndim == 2 and sv.shape[1] == 3
                      and sf.ndim == 2 and sf.shape[1] == 3)
            except Exception:              # noqa: BLE001 - any failure: simplify here
                ok = False
            finally:
                self.close()
            if not ok:
                return simplify_now(points, faces, target)()
            return sv, sf

        return result
