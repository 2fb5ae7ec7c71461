"""scanrig: turn a 3D whole-body scan into an animatable rig.

The method is that of *Animating Scanned Human Models* (Oliveira, Zhang, Buxton, Spanlang,
WSCG 2003), improved where it is weak.  This package is GUI-free.

The layout follows the paper (see docs/CONTRACTS.md, "Layout"):

- ``scanrig.rigging``: the stages, from the raw scan to the weights, on arrays only;
- ``scanrig.io``: files in and out (meshes, rig.json, markups, glTF, BVH);
- ``scanrig.motion``: BVH retargeting, skinning, ``scanrig animate``;
- at the top, :class:`RigSession` (the one stateful object, with its undo stack), the
  commands, :func:`rig_scan` / :func:`open_scan` (whole jobs on files), the survey, the CLI
  and the benchmark.
"""
from __future__ import annotations

__version__ = "0.1.0"


def _defer_numpy_extras() -> None:
    """Make ``numpy.f2py`` and ``numpy.testing`` load on first use, not at scipy's import.

    SciPy's array-API layer (``scipy._lib.array_api_compat.numpy``, imported by
    ``scipy.sparse``) looks up every name in ``dir(numpy)``, which imports numpy's lazy
    submodules; ``numpy.f2py`` (which imports ``charset_normalizer``) and ``numpy.testing``
    (``unittest``, ``importlib.metadata``) are about 0.1 s of CPU that scanrig never uses.
    They become :class:`importlib.util.LazyLoader` modules: the first attribute read
    loads them whole, so any code that uses them gets the real module.  Nothing changes
    when they are already imported or scipy already is.  (Python 3.11's LazyLoader takes no
    lock: two threads reading one of them for the first time at once could both load it;
    scanrig's own threads never use them.)
    """
    import importlib.util
    import sys
    if "scipy" in sys.modules:
        return
    import numpy
    for sub in ("f2py", "testing"):
        name = f"numpy.{sub}"
        if name in sys.modules or sub in vars(numpy):
            continue
        try:
            spec = importlib.util.find_spec(name)
        except (ImportError, ValueError):
            continue
        if spec is None or spec.loader is None or not hasattr(spec.loader, "exec_module"):
            continue
        spec.loader = importlib.util.LazyLoader(spec.loader)
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        spec.loader.exec_module(module)
        setattr(numpy, sub, module)    # as the import system does (numpy's __getattr__ not hit)


_defer_numpy_extras()

from scanrig.errors import (ExportError, LandmarkError, MotionError, RigFileError, ScanError,
                            ScanFileNotFound, ScanRigError)
from scanrig.jobs import open_scan, rig_scan
from scanrig.session import Change, RigSession

__all__ = ["RigSession", "Change", "rig_scan", "open_scan", "ScanRigError", "ScanError",
           "LandmarkError", "RigFileError", "MotionError", "ExportError", "ScanFileNotFound",
           "__version__"]
