"""The project's error classes.

Every error that bad input can cause is a :class:`ScanRigError` that also inherits the
matching builtin, so callers may catch either.  Messages are one line: what was expected,
what came in, and what to do.
"""
from __future__ import annotations

__all__ = ["ScanRigError", "ScanError", "LandmarkError", "IncompleteRigError", "RigFileError",
           "MotionError", "ExportError", "ScanFileNotFound"]


class ScanRigError(Exception):
    """Base class of every error scanrig raises on purpose."""


class ScanError(ScanRigError, ValueError):
    """The scan cannot be read or is not a single standing person."""


class LandmarkError(ScanRigError, ValueError):
    """A landmark cannot be found or a given landmark is unusable."""


class IncompleteRigError(LandmarkError):
    """A body whose landmarks are not all placed, so there is no rig yet.

    An operator (or a landmark file) places the missing ones.  Not bad input: the scan opens
    in the window.

    Parameters
    ----------
    message : str
        One line for the user.
    missing : sequence of str
        The landmarks still missing.
    """

    def __init__(self, message: str, missing=()) -> None:
        super().__init__(message)
        self.missing = tuple(missing)


class RigFileError(ScanRigError, ValueError):
    """A rig.json, landmark file or Markups file is malformed or from an unknown version."""


class MotionError(ScanRigError, ValueError):
    """A BVH file is malformed, or its skeleton cannot be mapped onto the rig."""


class ExportError(ScanRigError, ValueError):
    """A rig cannot be written in the requested format."""


class ScanFileNotFound(ScanRigError, FileNotFoundError):
    """An input file does not exist."""
