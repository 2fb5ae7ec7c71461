"""Whole jobs on files: open a scan file as a ScanModel, or rig it end to end.

These join the I/O layer (reading meshes and landmark files) to the rigging stages, which
work on arrays only; the session, the survey and the CLI call them.
"""
from __future__ import annotations

from contextlib import nullcontext
from pathlib import Path
from typing import Mapping

import numpy as np
from numpy.typing import ArrayLike

from scanrig.io.mesh import file_sha256, load_mesh
from scanrig.io.rigfile import read_landmark_file
from scanrig.rig import Rig
from scanrig.rigging.pipeline import (
    DEFAULT_TRIANGLES,
    Progress,
    ScanModel,
    build_scan_model,
    landmarks_from_model,
    make_rig,
    report_progress,
    solve_rig,
)
from scanrig.workers import SimplifyProcess

__all__ = ["rig_scan", "open_scan"]


def rig_scan(path: str | Path, *, units: str | None = None, up: str | None = None,
             landmarks: Mapping[str, ArrayLike] | str | Path | None = None,
             landmarks_frame: str = "source", progress: Progress = None,
             target_triangles: int = DEFAULT_TRIANGLES, parallel: bool = False) -> Rig:
    """Rig a scan file end to end.

    With no operator to place them, an arm that nothing sees leave the trunk (the mesh
    joins it to the trunk from the forearm up, and the other arm does not complete it) is
    proposed at low confidence from its armpit at the trunk's share, and the rig's QA warns
    on it (``landmarks_from_model``'s ``propose_unseen_arms``); the window leaves such an
    arm missing for the operator to place instead.

    Parameters
    ----------
    path : str or Path
        A scan file (any format :func:`scanrig.io.mesh.load_mesh` reads).
    units : str, optional
        The scan's units (``"mm"``, ``"cm"``, ``"m"``); detected from the body's height by
        default.
    up : str, optional
        The scan's up axis (``"x"``, ``"y"``, ``"z"``, a ``"-"`` prefix if negative);
        detected by default.
    landmarks : mapping of str to (3,) float64, str or Path, optional
        Given landmark positions (the manual fallback) by name, in the scan's own frame and
        units (``landmarks_frame="source"``) or the internal frame; or the path of a landmark
        file (read once the scan's units are known, in the scan's frame).  They replace the
        detected ones.
    landmarks_frame : str
        ``"source"`` (the scan's frame and units) or anything else for the internal frame:
        the frame of a ``landmarks`` mapping.
    progress : callable, optional
        ``progress(fraction in [0, 1], text)``.
    target_triangles : int
        The simplified mesh's triangle count.
    parallel : bool
        Simplify in a child process on another core while the landmarks are detected
        (:class:`scanrig.workers.SimplifyProcess`); the same model, sooner when a core is
        free.

    Returns
    -------
    Rig
        The rig, internal frame, with its QA warnings.

    Raises
    ------
    ScanFileNotFound
        For a missing scan or landmark file.
    ScanError
        For a file that is not a usable mesh or not a body.
    LandmarkError
        When landmarks are still missing after the given ones (naming them).
    RigFileError
        For a malformed landmark file.
    """
    model = open_scan(path, units=units, up=up, progress=progress,
                      target_triangles=target_triangles, parallel=parallel)
    given = None
    if isinstance(landmarks, (str, Path)):
        landmarks = read_landmark_file(landmarks, expect_units=model.frame.units)
    if landmarks:
        given = {k: (model.frame.to_internal(np.asarray(v, float)) if landmarks_frame == "source"
                     else np.asarray(v, float)) for k, v in landmarks.items()}
    report_progress(progress, 0.8, "joints, regions, weights")
    state, _, _ = solve_rig(model, landmarks_from_model(model, given, propose_unseen_arms=True))
    report_progress(progress, 0.9, "rigged")
    return make_rig(model, state)


def open_scan(path: str | Path, *, units: str | None = None, up: str | None = None,
              progress: Progress = None, target_triangles: int = DEFAULT_TRIANGLES,
              parallel: bool = False) -> ScanModel:
    """Load a scan file and build its ScanModel (the once-per-scan precompute).

    Parameters
    ----------
    path : str or Path
        A scan file (any format :func:`scanrig.io.mesh.load_mesh` reads).
    units : str, optional
        The scan's units; detected from the body's height by default.
    up : str, optional
        The scan's up axis; detected by default.
    progress : callable, optional
        ``progress(fraction in [0, 1], text)``.
    target_triangles : int
        The simplified mesh's triangle count.
    parallel : bool
        Simplify in a child process on another core while the landmarks are detected
        (:class:`scanrig.workers.SimplifyProcess`); the same model, sooner when a core is
        free.

    Returns
    -------
    ScanModel
        With the detected landmarks (``auto_landmarks``) and what detection could not place
        (``missing``).

    Raises
    ------
    ScanFileNotFound
        For a missing file.
    ScanError
        For a file that is not a usable mesh, or a mesh that is not a body.
    """
    path = Path(path)
    report_progress(progress, 0.0, f"reading {path.name}")
    with (SimplifyProcess() if parallel else nullcontext()) as simplify:
        v, f = load_mesh(path)
        return build_scan_model(v, f, units=units, up=up, target_triangles=target_triangles,
                                source_file=str(path), sha256=file_sha256(path),
                                progress=progress, simplify=simplify)
