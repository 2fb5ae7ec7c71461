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

from scanrig.errors import (ExportError, LandmarkError, MotionError, RigFileError, ScanError,
                            ScanFileNotFound, ScanRigError)
from scanrig.jobs import open_scan, rig_scan
from scanrig.session import Change, RigSession

__all__ = ["RigSession", "Change", "rig_scan", "open_scan", "ScanRigError", "ScanError",
           "LandmarkError", "RigFileError", "MotionError", "ExportError", "ScanFileNotFound",
           "__version__"]
