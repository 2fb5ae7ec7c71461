"""scanrig: turn a 3D whole-body scan into an animatable rig.

The method is that of *Animating Scanned Human Models* (Oliveira, Zhang, Buxton, Spanlang,
WSCG 2003), improved where it is weak.  This package is GUI-free.

``RigSession`` and ``rig_scan`` load the pipeline (scipy, fast_simplification: about half a
second) on first use, so ``import scanrig`` and ``scanrig --help`` stay quick; type checkers
and IDEs see them through the ``TYPE_CHECKING`` imports below.
"""
from __future__ import annotations

from typing import TYPE_CHECKING

from .errors import (ExportError, LandmarkError, MotionError, RigFileError, ScanError,
                     ScanFileNotFound, ScanRigError)

if TYPE_CHECKING:
    from .pipeline import rig_scan
    from .session import RigSession

__version__ = "0.1.0"

__all__ = ["RigSession", "rig_scan", "ScanRigError", "ScanError", "LandmarkError",
           "RigFileError", "MotionError", "ExportError", "ScanFileNotFound"]

_LAZY = {"RigSession": "session", "rig_scan": "pipeline"}


def __getattr__(name: str):
    """``scanrig.RigSession`` and ``scanrig.rig_scan``, imported on first use."""
    if name in _LAZY:
        from importlib import import_module
        value = getattr(import_module(f".{_LAZY[name]}", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
