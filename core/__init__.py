"""scanrig: turn a 3D whole-body scan into an animatable rig.

The method is that of *Animating Scanned Human Models* (Oliveira, Zhang, Buxton, Spanlang,
WSCG 2003), improved where it is weak.  This package is GUI-free.
"""
from __future__ import annotations

__version__ = "0.1.0"

from .errors import (ExportError, LandmarkError, MotionError, RigFileError, ScanError,
                     ScanFileNotFound, ScanRigError)


def __getattr__(name: str):
    # keep `import scanrig` light: the session and pipeline load on first use
    if name == "RigSession":
        from .session import RigSession
        return RigSession
    if name == "rig_scan":
        from .pipeline import rig_scan
        return rig_scan
    raise AttributeError(name)


__all__ = ["RigSession", "rig_scan", "ScanRigError", "ScanError", "LandmarkError",
           "RigFileError", "MotionError", "ExportError", "ScanFileNotFound"]
