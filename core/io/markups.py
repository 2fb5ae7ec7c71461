"""Landmarks as a 3D Slicer Markups fiducial list (``.mrk.json``, markups schema v1.0.3).

Positions are the scan's own coordinates, in the scan's own units, with no conversion: load
the scan (PLY/OBJ/STL) into Slicer, which reads a model's coordinates as LPS, and the points
sit on the surface.  ``coordinateSystem`` is therefore written as "LPS" by default, only as
that label; with ``coordinate_system="RAS"`` the writer negates x and y, as Slicer would, and
the reader undoes it, so a file in either system reads back as the scan's own coordinates.
``coordinateUnits`` names the scan's units ("mm" or "um" as plain strings, the schema's
enumeration; "cm" and "m" as the schema's UCUM code triple, e.g. ["m", "UCUM", "meter"]).

One control point per landmark: ``label`` = the landmark name, ``position`` = (x, y, z).
"""
from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from scanrig.errors import ExportError, RigFileError, ScanFileNotFound
from scanrig.io.atomic import atomic_write_text

__all__ = ["SCHEMA", "write_markups", "read_markups"]

#: the markups schema URL written in ``@schema``
SCHEMA = ("https://raw.githubusercontent.com/slicer/slicer/master/Modules/Loadable/Markups/"
          "Resources/Schema/markups-schema-v1.0.3.json#")
_SCHEMA_STEM = "markups-schema-v1."
_UCUM = {"mm": "millimeter", "um": "micrometer", "cm": "centimeter", "m": "meter"}
_PLAIN_UNITS = ("mm", "um")          # the schema's string enumeration
_SYSTEMS = ("LPS", "RAS")
_TO_LPS = np.array([-1.0, -1.0, 1.0])  # RAS <-> LPS: negate x and y (its own inverse)


def _units_field(units: str) -> str | list[str]:
    return units if units in _PLAIN_UNITS else [units, "UCUM", _UCUM[units]]


def write_markups(path: str | os.PathLike, landmarks: Mapping[str, Any], *, units: str = "mm",
                  coordinate_system: str = "LPS", name: str = "landmarks") -> Path:
    """Write landmarks as one 3D Slicer fiducial list.

    Parameters
    ----------
    path : str or os.PathLike
        The target, by convention ``NAME.mrk.json`` (written atomically).
    landmarks : mapping of str to (3,) float64
        Name -> position in the scan's own frame and units (a value with a ``position``
        attribute, e.g. ``scanrig.rig.Landmark``, is accepted too).
    units : str
        The scan's units: ``"mm"``, ``"cm"``, ``"m"`` or ``"um"``.
    coordinate_system : str
        ``"LPS"`` (positions as given) or ``"RAS"`` (x and y negated in the file).
    name : str
        The markups node name Slicer shows.

    Returns
    -------
    Path
        The path written.

    Raises
    ------
    ExportError
        For an empty or non-string landmark name, a position that is not 3 finite numbers,
        or unknown units or coordinate system.
    """
    if units not in _UCUM:
        raise ExportError(f"markups units must be one of {sorted(_UCUM)}: got {units!r}")
    if coordinate_system not in _SYSTEMS:
        raise ExportError(f"markups coordinate system must be LPS or RAS: got "
                          f"{coordinate_system!r}")
    points = []
    for i, (label, value) in enumerate(landmarks.items(), start=1):
        if not isinstance(label, str) or not label:
            raise ExportError(f"landmark names must be non-empty strings: got {label!r}")
        p = np.asarray(getattr(value, "position", value), dtype=np.float64)
        if p.shape != (3,) or not np.isfinite(p).all():
            raise ExportError(f"landmark {label!r} needs a position of 3 finite numbers: got "
                              f"{np.asarray(getattr(value, 'position', value)).tolist()!r}")
        if coordinate_system == "RAS":
            p = p * _TO_LPS
        points.append({
            "id": str(i), "label": label, "description": "", "associatedNodeID": "",
            "position": [float(x) for x in p],
            "orientation": [-1.0, -0.0, -0.0, -0.0, -1.0, -0.0, 0.0, 0.0, 1.0],
            "selected": True, "locked": False, "visibility": True, "positionStatus": "defined",
        })
    document = {"@schema": SCHEMA, "markups": [{
        "type": "Fiducial", "name": str(name), "coordinateSystem": coordinate_system,
        "coordinateUnits": _units_field(units), "locked": False,
        "fixedNumberOfControlPoints": False, "labelFormat": "%N-%d",
        "lastUsedControlPointNumber": len(points), "controlPoints": points,
        "measurements": [],
        "display": {"visibility": True, "opacity": 1.0, "color": [0.4, 1.0, 1.0],
                    "selectedColor": [1.0, 0.5, 0.5], "activeColor": [0.4, 1.0, 0.0],
                    "propertiesLabelVisibility": False, "pointLabelsVisibility": True,
                    "textScale": 3.0, "glyphType": "Sphere3D", "glyphScale": 1.0,
                    "glyphSize": 5.0, "useGlyphScale": True},
    }]}
    out = Path(path)
    atomic_write_text(out, json.dumps(document, indent=4, allow_nan=False) + "\n")
    return out


def _show(got: Any) -> str:
    """A short description of a JSON value for a one-line message."""
    if isinstance(got, (dict, list)):
        return f"{'an object' if isinstance(got, dict) else 'a list'} of {len(got)} items"
    try:
        shown = repr(got)
    except ValueError:                      # an int too long to print
        return "a number too long to print"
    return shown if len(shown) <= 60 else shown[:57] + "..."


def _fail(where: str, expected: str, got: Any) -> RigFileError:
    return RigFileError(f"{where}: expected {expected}, got {_show(got)}")


def _units_of(markup: dict, where: str) -> str:
    raw = markup.get("coordinateUnits", "mm")
    if isinstance(raw, list) and len(raw) == 3 and all(isinstance(x, str) for x in raw):
        raw = raw[0]
    if not isinstance(raw, str) or raw not in _UCUM:
        raise _fail(f"{where} coordinateUnits", f"one of {sorted(_UCUM)} (or its UCUM triple)",
                    markup.get("coordinateUnits"))
    return raw


def _number(x: Any) -> bool:
    if isinstance(x, bool) or not isinstance(x, (int, float)):
        return False
    try:
        return math.isfinite(float(x))
    except OverflowError:                   # an int beyond float range
        return False


def read_markups(path: str | os.PathLike, *, expect_units: str | None = None
                 ) -> dict[str, NDArray[np.float64]]:
    """Read the fiducial control points of a 3D Slicer ``.mrk.json`` file.

    Parameters
    ----------
    path : str or os.PathLike
        A markups file (any schema v1.x; other markup types in it are ignored).
    expect_units : str, optional
        If given (``"mm"``, ``"cm"``, ``"m"``, ``"um"``), refuse a file in other units.

    Returns
    -------
    dict of str to (3,) float64
        Label -> position in the scan's own coordinates (an RAS file is turned back to LPS
        by negating x and y), in file order.  Points whose positionStatus is "undefined" or
        "preview" are not landmarks yet and are left out.

    Raises
    ------
    ScanFileNotFound
        For a missing file.
    RigFileError
        One line, naming what was expected, for anything else that is not such a file
        (including a fiducial list in other units than ``expect_units``).
    """
    where = Path(path).name
    try:
        data = Path(path).read_bytes()
    except FileNotFoundError:
        raise ScanFileNotFound(f"markups file not found: {path}") from None
    except OSError as exc:
        raise RigFileError(f"{where}: cannot read the markups file: {exc.strerror}") from None
    try:
        doc = json.loads(data.decode("utf-8-sig"))
    except (UnicodeDecodeError, ValueError, RecursionError) as exc:
        reason = str(exc).splitlines()[0][:80] if str(exc) else type(exc).__name__
        raise RigFileError(f"{where}: expected a Slicer markups JSON file, got text that is "
                           f"not UTF-8 JSON ({reason})") from None
    if not isinstance(doc, dict):
        raise _fail(where, "a JSON object with '@schema' and 'markups'", doc)
    schema = doc.get("@schema")
    if not isinstance(schema, str) or _SCHEMA_STEM not in schema:
        raise _fail(f"{where} '@schema'", f"a Slicer markups schema URL ({_SCHEMA_STEM}x)",
                    schema)
    markups = doc.get("markups")
    if not isinstance(markups, list):
        raise _fail(f"{where} 'markups'", "a list of markups", markups)
    out: dict[str, np.ndarray] = {}
    fiducials = 0
    for m, markup in enumerate(markups):
        at = f"{where} markups[{m}]"
        if not isinstance(markup, dict) or not isinstance(markup.get("type"), str):
            raise _fail(at, "an object with a string 'type'", markup)
        if markup["type"] != "Fiducial":
            continue
        fiducials += 1
        system = markup.get("coordinateSystem", "LPS")
        if system not in _SYSTEMS:
            raise _fail(f"{at} coordinateSystem", "'LPS' or 'RAS'", system)
        units = _units_of(markup, at)
        if expect_units is not None and units != expect_units:
            raise RigFileError(f"{at}: expected positions in {expect_units} (the scan's units), "
                               f"got {units}")
        points = markup.get("controlPoints", [])
        if not isinstance(points, list):
            raise _fail(f"{at} controlPoints", "a list", points)
        for i, point in enumerate(points):
            pat = f"{at} controlPoints[{i}]"
            if not isinstance(point, dict):
                raise _fail(pat, "an object with 'label' and 'position'", point)
            status = point.get("positionStatus", "defined")
            if status not in ("defined", "undefined", "preview"):
                raise _fail(f"{pat} positionStatus", "'defined', 'undefined' or 'preview'",
                            status)
            if status != "defined":
                continue
            label, pos = point.get("label"), point.get("position")
            if not isinstance(label, str) or not label:
                raise _fail(f"{pat} label", "a non-empty string (the landmark name)", label)
            if not (isinstance(pos, list) and len(pos) == 3 and all(_number(x) for x in pos)):
                raise _fail(f"{pat} position", "a list of 3 finite numbers", pos)
            if label in out:
                raise _fail(f"{pat} label", "each landmark once", label)
            p = np.array(pos, dtype=np.float64)
            out[label] = p * _TO_LPS if system == "RAS" else p
    if fiducials == 0:
        raise _fail(f"{where} 'markups'", "at least one 'Fiducial' point list",
                    ", ".join(str(m.get("type")) for m in markups) or "none")
    return out
