"""Mesh I/O: read a scan's triangle mesh from PLY, OBJ, STL, OFF, legacy VTK or VTP; write
PLY, OBJ, STL and OFF.

``load_mesh`` returns the scan exactly as its file holds it (its own units and axes; the map to
scanrig's frame is :mod:`scanrig.frame`'s job) as two plain arrays::

    vertices : (n, 3) float64
    faces    : (m, 3) int64      polygons fan-triangulated, every index in [0, n)

Every way a file can be bad ends in a one-line :class:`~scanrig.errors.ScanError` (or
:class:`~scanrig.errors.ScanFileNotFound`) that names what was expected, what came in and what
to do; no numpy, struct or zlib error leaks out.

The binary readers never loop in Python per record: a uniform face list is one
``np.frombuffer`` with a structured dtype; a list of mixed polygon sizes is walked by up to 4096
walkers in lockstep, one numpy step moving them all (see ``walk_records``).
"""
from __future__ import annotations

import base64
import binascii
import hashlib
import os
import re
import struct
import warnings
import zlib
from pathlib import Path
from typing import Callable, Sequence
from xml.etree import ElementTree

import numpy as np
from numpy.typing import ArrayLike, NDArray

from scanrig.errors import ScanError, ScanFileNotFound
from scanrig.io.atomic import atomic_open

__all__ = [
    "SUPPORTED_FORMATS",
    "load_mesh",
    "read_mesh_bytes",
    "write_ply",
    "write_obj",
    "write_stl",
    "write_off",
    "file_sha256",
    "walk_records",
    "walk_records_exhaustively",
]

Progress = Callable[[float], None]

#: format name -> file extensions it is read from
SUPPORTED_FORMATS: dict[str, tuple[str, ...]] = {
    "PLY": (".ply",),
    "OBJ": (".obj",),
    "STL": (".stl",),
    "OFF": (".off",),
    "legacy VTK": (".vtk",),
    "VTP": (".vtp",),
}
_SUPPORTED_TEXT = ", ".join(f"{name} ({'/'.join(exts)})" for name, exts in SUPPORTED_FORMATS.items())

_MIN_VERTICES = 4
_MIN_FACES = 2


# --------------------------------------------------------------------------------------------
# public entry point


def load_mesh(path: str | os.PathLike, *, progress: Progress | None = None
              ) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Read a triangle mesh from a scan file.

    Parameters
    ----------
    path : str or os.PathLike
        PLY (ascii / binary little or big endian), OBJ, STL (ascii / binary), OFF, legacy
        VTK (POLYDATA, ASCII / BINARY) or VTP (XML PolyData).  The format is found from the
        content first, then the extension.
    progress : callable, optional
        ``progress(fraction)``, fraction in [0, 1].

    Returns
    -------
    vertices : (n, 3) float64
        In the file's own units and axes.
    faces : (m, 3) int64
        Polygons fan-triangulated, every index in [0, n); STL's per-triangle corners are
        welded where they are identical.

    Raises
    ------
    ScanFileNotFound
        If ``path`` does not exist.
    ScanError
        For anything else that is not a usable mesh (a directory, empty, truncated, garbage,
        an unknown format, a point cloud, indices out of range, NaN or infinite coordinates,
        fewer than 4 vertices).
    """
    report = progress or (lambda fraction: None)
    p = Path(path)
    name = p.name
    if not p.exists():
        raise ScanFileNotFound(f"scan file not found: {str(p)!r} does not exist; check the path")
    if p.is_dir():
        raise ScanError(f"expected a scan file, got a directory: {str(p)!r}; "
                        f"pass one mesh file ({_SUPPORTED_TEXT})")
    report(0.0)
    try:
        data = p.read_bytes()
    except OSError as exc:
        raise ScanError(f"cannot read scan file {str(p)!r}: {exc.strerror or exc}; "
                        "check its permissions") from None
    report(0.2)
    vertices, faces = read_mesh_bytes(data, name=name)
    report(1.0)
    return vertices, faces


def read_mesh_bytes(data: bytes, *, name: str = "scan.ply"
                    ) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Read a triangle mesh from a file's content: :func:`load_mesh` without the file.

    Parameters
    ----------
    data : bytes
        The whole file.
    name : str
        The file's name: its extension is a hint to the format, and messages name it.

    Returns
    -------
    vertices : (n, 3) float64
        In the file's own units and axes.
    faces : (m, 3) int64
        Fan-triangulated, every index in [0, n).

    Raises
    ------
    ScanError
        For content that is not a usable mesh (as :func:`load_mesh`).
    """
    if len(data) == 0:
        raise ScanError(f"scan file {name!r} is empty (0 bytes); expected a mesh "
                        f"({_SUPPORTED_TEXT}); re-export the scan")
    fmt = _detect_format(data, name)
    reader = _READERS[fmt]
    try:
        with np.errstate(all="ignore"):             # overflowing casts become inf: refused below
            vertices, faces = reader(data, name)
            return _checked(vertices, faces, name)
    except ScanError:
        raise
    except (ValueError, IndexError, KeyError, TypeError, OverflowError, struct.error,
            zlib.error, binascii.Error, UnicodeDecodeError, ElementTree.ParseError,
            MemoryError) as exc:
        detail = " ".join(str(exc).split())[:120] or type(exc).__name__
        raise ScanError(f"cannot read {name!r} as {fmt}: the file is malformed ({detail}); "
                        "re-export it from the scanning software") from None


# --------------------------------------------------------------------------------------------
# format detection and the final checks


def _detect_format(data: bytes, name: str) -> str:
    head = data[:512]
    stripped = head.lstrip(b"\xef\xbb\xbf \t\r\n")
    ext = Path(name).suffix.lower()
    if re.match(rb"ply\r?\n", head):
        return "PLY"
    if stripped.startswith(b"# vtk DataFile"):
        return "legacy VTK"
    if stripped.startswith(b"<?xml") or stripped.startswith(b"<VTKFile"):
        return "VTP"
    if re.match(rb"(ST)?C?N?4?n?OFF\b", stripped) and ext not in (".obj", ".stl") or ext == ".off":
        return "OFF"
    if ext == ".stl":
        return "STL"
    if ext == ".obj":
        return "OBJ"
    what = _describe_start(head)
    if ext in (".ply", ".vtk", ".vtp"):
        fmt = {".ply": "PLY", ".vtk": "legacy VTK", ".vtp": "VTP"}[ext]
        magic = {".ply": "'ply'", ".vtk": "'# vtk DataFile'",
                 ".vtp": "'<?xml' or '<VTKFile'"}[ext]
        raise ScanError(f"{name!r} is not a {fmt} file: expected it to start with {magic}, "
                        f"got {what}; re-export the scan")
    if stripped.startswith(b"solid") or _is_binary_stl(data):
        return "STL"
    shown = ext or "no extension"
    raise ScanError(f"unknown scan format for {name!r} ({shown}, content starts with {what}); "
                    f"supported: {_SUPPORTED_TEXT}; convert the scan to one of them")


def _describe_start(head: bytes) -> str:
    first = head[:16]
    if first and all(32 <= b < 127 or b in (9, 10, 13) for b in first):
        return repr(first.decode("ascii"))
    return "binary bytes " + first[:8].hex(" ")


def _checked(vertices: np.ndarray, faces: np.ndarray, name: str) -> tuple[np.ndarray, np.ndarray]:
    vertices = np.ascontiguousarray(vertices, dtype=np.float64).reshape(-1, 3)
    faces = np.ascontiguousarray(faces, dtype=np.int64).reshape(-1, 3)
    n, m = len(vertices), len(faces)
    if n == 0:
        raise ScanError(f"scan {name!r} has no vertices: expected a triangle mesh, got an empty "
                        "mesh; re-export the scan")
    if m == 0:
        raise ScanError(f"scan has no faces: got a point cloud of {n} points; mesh it first")
    if n < _MIN_VERTICES or m < _MIN_FACES:
        raise ScanError(f"scan {name!r} is too small: expected a body mesh (at least "
                        f"{_MIN_VERTICES} vertices and {_MIN_FACES} triangles), got {n} "
                        f"vertices and {m} triangle{'s' if m != 1 else ''}; load the whole scan")
    lo, hi = int(faces.min()), int(faces.max())
    if lo < 0 or hi >= n:
        bad = int(np.count_nonzero((faces < 0) | (faces >= n)))
        raise ScanError(f"scan {name!r} has {bad} face indices out of range: expected 0..{n - 1} "
                        f"for {n} vertices, got {lo}..{hi}; the file is corrupt, re-export it")
    finite = np.isfinite(vertices).all(axis=1)
    if not finite.all():
        bad = int(n - np.count_nonzero(finite))
        nan = int(np.count_nonzero(np.isnan(vertices).any(axis=1)))
        raise ScanError(f"scan {name!r} has {bad} of {n} vertices with NaN or infinite "
                        f"coordinates ({nan} NaN, {bad - nan} infinite); expected finite numbers; "
                        "repair or re-export the scan")
    return vertices, faces


def _truncated(name: str, fmt: str, what: str) -> ScanError:
    return ScanError(f"{name!r} is truncated or corrupt: the {fmt} header promises {what}, "
                     "but the file ends first; copy or export the scan again")


def _fan(counts: np.ndarray, flat: np.ndarray) -> np.ndarray:
    """Fan-triangulate polygons given as (counts (m,), flat indices (sum counts,)).

    Polygons of fewer than 3 corners are dropped. Returns (t, 3) int64.
    """
    counts = np.asarray(counts, dtype=np.int64)
    flat = np.asarray(flat)
    if counts.size and (counts == 3).all():
        return flat.reshape(-1, 3).astype(np.int64, copy=False)
    starts = np.concatenate(([0], np.cumsum(counts)[:-1])) if counts.size else counts
    ntri = np.maximum(counts - 2, 0)
    poly = np.repeat(np.arange(counts.size), ntri)
    first_tri = np.concatenate(([0], np.cumsum(ntri)[:-1])) if ntri.size else ntri
    j = np.arange(poly.size) - first_tri[poly] + 1
    base = starts[poly]
    tri = np.stack([flat[base], flat[base + j], flat[base + j + 1]], axis=1)
    return tri.astype(np.int64, copy=False)


def _as_indices(values: np.ndarray, name: str, fmt: str) -> np.ndarray:
    """Face indices that came as floats (ascii tokens, float lists) -> int64."""
    values = np.asarray(values)
    if values.dtype.kind == "f":
        if values.size and not (np.isfinite(values).all() and (values == np.floor(values)).all()):
            raise ScanError(f"{name!r} has face indices that are not whole numbers: expected "
                            f"integer vertex indices in its {fmt} face list; re-export the scan")
        values = np.clip(values, -2.0**62, 2.0**62)
    return values.astype(np.int64)


# --------------------------------------------------------------------------------------------
# walking variable-length records without a Python loop per record


Step = Callable[[np.ndarray], np.ndarray]


def walk_records(count: int, limit: int, step: Step) -> tuple[NDArray[np.int64], int]:
    """The starts of ``count`` back-to-back variable-length records from position 0.

    Parameters
    ----------
    count : int
        How many records.
    limit : int
        How many units (bytes, tokens) they may span.
    step : callable
        ``step(positions)``: (k,) int64 -> (k,) int64, where a record starting at each
        position would end; any value outside (p, limit] where p cannot start a record.

    Returns
    -------
    starts : (count,) int64
        Where each record starts.
    end : int
        Where the last record ends.

    Raises
    ------
    IndexError
        When the records do not fit in ``limit`` units.

    Notes
    -----

    No Python loop per record: the span is cut into up to 4096 chunks and one walker per chunk
    steps through its chunk, all walkers in lockstep (one numpy step moves every walker). A
    walker starts at its chunk's most plausible record start (the one whose chain of record
    sizes looks most like the first records'); the true chain, which begins at 0, is then
    stitched from chunk to chunk, checking that it meets each walker's path. Chunks where it
    does not are walked from the true entry until they meet; if many do not, every position
    is a candidate and pointer doubling finds the chain (:func:`walk_records_exhaustively`).
    """
    if count == 0:
        return np.zeros(0, dtype=np.int64), 0
    if count > limit:
        raise IndexError("records do not fit")

    def advance(p: np.ndarray) -> np.ndarray:
        e = np.asarray(step(p), dtype=np.int64)
        return np.where((e > limit) | (e <= p), limit + 1, e)

    chunks = int(np.clip(count // 128, 1, 4096))
    bounds = (np.arange(chunks + 1, dtype=np.int64) * limit) // chunks
    stop = bounds[1:]
    first = [0]                                   # the first records, walked one by one
    for _ in range(min(count, 32)):
        nxt = int(advance(np.array([first[-1]]))[0])
        if nxt > limit:
            raise IndexError("records do not fit")
        first.append(nxt)
    sizes = np.unique(np.diff(first))
    pos = _plausible_starts(bounds, sizes, limit, advance)
    pos[0] = 0
    history = [pos.copy()]
    active = pos < stop
    while active.any():
        moving = np.flatnonzero(active)
        nxt = advance(pos[moving])
        pos[moving] = nxt
        active[moving] = nxt < stop[moving]
        history.append(pos.copy())
    walked = np.stack(history)                              # (steps, chunks)
    lengths = np.argmax(walked >= stop, axis=0) + 1         # each path ends past its chunk
    parts: list[np.ndarray] = []
    total, entry, lone_steps = 0, 0, 0
    while total < count and entry < limit:
        i = int(np.searchsorted(bounds, entry, side="right")) - 1
        path = walked[:lengths[i], i]
        prefix: list[int] = []
        p = entry
        j = int(np.searchsorted(path, p))
        while not (j < len(path) and path[j] == p) and p < stop[i]:
            prefix.append(p)
            lone_steps += 1
            if lone_steps > 4096:
                return walk_records_exhaustively(count, limit, advance)
            p = int(advance(np.array([p]))[0])
            j = int(np.searchsorted(path, p))
        if p >= stop[i]:
            within, entry = np.array(prefix, dtype=np.int64), p
        else:
            within, entry = np.concatenate([np.array(prefix, dtype=np.int64), path[j:-1]]), int(path[-1])
        parts.append(within)
        total += len(within)
    starts = np.concatenate(parts)[:count] if parts else np.zeros(0, dtype=np.int64)
    if len(starts) < count:
        raise IndexError("records do not fit")
    end = int(advance(starts[-1:])[0])
    if end > limit:
        raise IndexError("records do not fit")
    return starts, end


def _plausible_starts(bounds: np.ndarray, sizes: np.ndarray, limit: int,
                      advance: Step) -> np.ndarray:
    """For each chunk, the position in its first 32 units whose next 6 record sizes are
    most often ones seen among the first records."""
    chunks = len(bounds) - 1
    window = int(min(32, max(1, limit // chunks)))
    cand = np.minimum(bounds[:-1, None] + np.arange(window), limit - 1).reshape(-1)
    score = np.zeros(len(cand), dtype=np.int64)
    alive = np.ones(len(cand), dtype=bool)
    p = cand.copy()
    for _ in range(6):
        nxt = advance(p)
        alive &= nxt <= limit
        score += alive & np.isin(nxt - p, sizes)
        p = np.where(alive, nxt, p)
    best = np.argmax(score.reshape(chunks, window), axis=1)
    return cand.reshape(chunks, window)[np.arange(chunks), best]


def walk_records_exhaustively(count: int, limit: int, advance: Step
                              ) -> tuple[NDArray[np.int64], int]:
    """:func:`walk_records` by brute force, for when the chunked walk fails.

    Prune the positions no chain reaches, then pointer doubling over the survivors:
    O(limit) memory and a few passes over it.

    Parameters
    ----------
    count : int
        How many records.
    limit : int
        How many units they may span.
    advance : callable
        ``advance(positions)``: (k,) int64 -> (k,) int64, where a record starting at each
        position ends; ``limit + 1`` where no record can start.

    Returns
    -------
    starts : (count,) int64
        Where each record starts.
    end : int
        Where the last record ends.

    Raises
    ------
    IndexError
        When the records do not fit in ``limit`` units.
    """
    jump = np.concatenate([advance(np.arange(limit, dtype=np.int64)), [limit, limit + 1]])
    alive = np.arange(limit + 2, dtype=np.int64)
    for _ in range(200):
        mark = np.zeros(limit + 2, dtype=bool)
        mark[jump[alive]] = True
        mark[0] = mark[limit] = mark[limit + 1] = True
        survivors = np.flatnonzero(mark)
        shrunk = len(survivors) < 0.95 * len(alive)
        alive = survivors
        if not shrunk:
            break
    index = np.full(limit + 2, -1, dtype=np.int64)
    index[alive] = np.arange(len(alive))
    far = index[jump[alive]]                   # survivors are closed under jump
    starts = np.zeros(1, dtype=np.int64)       # local index of position 0
    while starts.size < count:
        starts = np.concatenate([starts, far[starts]])
        if starts.size < count:
            far = far[far]
    starts = alive[starts[:count]]
    end = int(jump[starts[-1]])
    if starts[-1] >= limit or end > limit:
        raise IndexError("records do not fit")
    return starts, end


# --------------------------------------------------------------------------------------------
# PLY

_PLY_TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1",
    "short": "i2", "int16": "i2", "ushort": "u2", "uint16": "u2",
    "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4", "double": "f8", "float64": "f8",
}


class _PlyProperty:
    __slots__ = ("name", "dtype", "count_dtype")

    def __init__(self, name: str, dtype: np.dtype, count_dtype: np.dtype | None) -> None:
        self.name = name
        self.dtype = dtype
        self.count_dtype = count_dtype   # None for a scalar property


class _PlyElement:
    __slots__ = ("name", "count", "properties")

    def __init__(self, name: str, count: int) -> None:
        self.name = name
        self.count = count
        self.properties: list[_PlyProperty] = []


def _ply_header(data: bytes, name: str) -> tuple[str, list[_PlyElement], int]:
    match = re.search(rb"end_header[ \t]*\r?\n", data[:1 << 20])
    if match is None:
        raise ScanError(f"{name!r} has a broken PLY header: expected an 'end_header' line, "
                        "found none; the file is truncated or not a PLY scan")
    try:
        lines = data[:match.start()].decode("ascii").splitlines()
    except UnicodeDecodeError:
        raise ScanError(f"{name!r} has a broken PLY header: expected ASCII text before "
                        "'end_header', got binary bytes; re-export the scan") from None
    fmt = None
    elements: list[_PlyElement] = []

    def bad(line: str, why: str) -> ScanError:
        return ScanError(f"{name!r} has a broken PLY header line {line.strip()[:60]!r}: {why}; "
                         "re-export the scan")

    for line in lines[1:]:
        words = line.split()
        if not words or words[0] in ("comment", "obj_info"):
            continue
        key = words[0]
        if key == "format":
            if len(words) < 2 or words[1] not in ("ascii", "binary_little_endian",
                                                  "binary_big_endian"):
                raise bad(line, "expected ascii, binary_little_endian or binary_big_endian")
            fmt = words[1]
        elif key == "element":
            if len(words) != 3 or not words[2].isdigit():
                raise bad(line, "expected 'element NAME COUNT'")
            elements.append(_PlyElement(words[1], int(words[2])))
        elif key == "property":
            if not elements:
                raise bad(line, "a property before any element")
            if len(words) == 5 and words[1] == "list":
                if words[2] not in _PLY_TYPES or words[3] not in _PLY_TYPES:
                    raise bad(line, f"unknown type; expected one of {', '.join(_PLY_TYPES)}")
                if _PLY_TYPES[words[2]][0] == "f":
                    raise bad(line, "a list count must be an integer type")
                elements[-1].properties.append(
                    _PlyProperty(words[4], np.dtype(_PLY_TYPES[words[3]]),
                                 np.dtype(_PLY_TYPES[words[2]])))
            elif len(words) == 3 and words[1] in _PLY_TYPES:
                elements[-1].properties.append(
                    _PlyProperty(words[2], np.dtype(_PLY_TYPES[words[1]]), None))
            else:
                raise bad(line, f"expected 'property TYPE NAME' or 'property list TYPE TYPE "
                                f"NAME' with TYPE one of {', '.join(_PLY_TYPES)}")
        else:
            raise bad(line, "unknown keyword")
    if fmt is None:
        raise ScanError(f"{name!r} has a broken PLY header: expected a 'format' line, found "
                        "none; re-export the scan")
    return fmt, elements, match.end()


class _BinaryUnits:
    """Record walking in bytes of a binary PLY body."""

    def __init__(self, body: bytes, byteorder: str) -> None:
        self.buf = np.frombuffer(body, dtype=np.uint8)
        self.body = body
        self.size = len(body)
        self.order = byteorder

    def dtype(self, dt: np.dtype) -> np.dtype:
        return dt.newbyteorder(self.order)

    def width(self, dt: np.dtype) -> int:
        return dt.itemsize

    def gather(self, offsets: np.ndarray, dt: np.dtype) -> tuple[np.ndarray, np.ndarray]:
        """Values of type ``dt`` at arbitrary byte offsets, and which offsets were in range."""
        dt = self.dtype(dt)
        width = dt.itemsize
        ok = (offsets >= 0) & (offsets + width <= self.size)
        safe = np.where(ok, offsets, 0)
        if width == 1:
            return self.buf[safe].view(dt), ok
        return self.buf[safe[:, None] + np.arange(width)].view(dt).reshape(-1), ok

    def uniform(self, pos: int, count: int, elem: _PlyElement, lens: Sequence[int]
                ) -> dict[str, np.ndarray] | None:
        fields = []
        for i, prop in enumerate(elem.properties):
            if prop.count_dtype is None:
                fields.append((f"p{i}", self.dtype(prop.dtype)))
            else:
                fields.append((f"c{i}", self.dtype(prop.count_dtype)))
                fields.append((f"p{i}", self.dtype(prop.dtype), (lens[i],)))
        rec = np.dtype(fields)
        if pos + count * rec.itemsize > self.size:
            return None
        arr = np.frombuffer(self.body, dtype=rec, count=count, offset=pos)
        out: dict[str, np.ndarray] = {}
        for i, prop in enumerate(elem.properties):
            if prop.count_dtype is not None and not (arr[f"c{i}"] == lens[i]).all():
                return None
            out[prop.name] = arr[f"p{i}"]
        out[""] = np.array(pos + count * rec.itemsize)
        return out


class _AsciiUnits:
    """Record walking in whitespace-separated tokens of an ascii PLY body."""

    def __init__(self, body: bytes) -> None:
        self.values = _numbers(body, len(_token_starts(body)))
        self.size = len(self.values)

    def width(self, dt: np.dtype) -> int:
        return 1

    def gather(self, offsets: np.ndarray, dt: np.dtype):
        ok = (offsets >= 0) & (offsets < self.size)
        vals = self.values[np.where(ok, offsets, 0)] if self.size else np.zeros(len(offsets))
        return vals, ok

    def uniform(self, pos: int, count: int, elem: _PlyElement, lens: Sequence[int]
                ) -> dict[str, np.ndarray] | None:
        width = sum(1 if p.count_dtype is None else 1 + lens[i]
                    for i, p in enumerate(elem.properties))
        if pos + count * width > self.size:
            return None
        table = self.values[pos:pos + count * width].reshape(count, width)
        out: dict[str, np.ndarray] = {}
        col = 0
        for i, prop in enumerate(elem.properties):
            if prop.count_dtype is None:
                out[prop.name] = table[:, col]
                col += 1
            else:
                if not (table[:, col] == lens[i]).all():
                    return None
                out[prop.name] = table[:, col + 1:col + 1 + lens[i]]
                col += 1 + lens[i]
        out[""] = np.array(pos + count * width)
        return out


def _ply_record_ends(units, elem: _PlyElement, starts: np.ndarray,
                     keep: bool = False):
    """Ends of records starting at ``starts``; with keep, also each property's data."""
    off = starts.astype(np.int64)
    valid = np.ones(len(off), dtype=bool)
    found: dict[str, tuple] = {}
    for prop in elem.properties:
        if prop.count_dtype is None:
            if keep:
                found[prop.name] = units.gather(off, prop.dtype)[0]
            off = off + units.width(prop.dtype)
            continue
        counts, ok = units.gather(off, prop.count_dtype)
        counts = counts.astype(np.float64)
        ok &= (counts >= 0) & (counts <= units.size) & (counts == np.floor(counts))
        valid &= ok
        counts = np.where(ok, counts, 0).astype(np.int64)
        first = off + units.width(prop.count_dtype)
        if keep:
            total = int(counts.sum())
            rank = np.arange(total) - np.repeat(np.cumsum(counts) - counts, counts)
            items, ok_items = units.gather(np.repeat(first, counts)
                                           + rank * units.width(prop.dtype), prop.dtype)
            if not ok_items.all():
                raise IndexError("list runs past the end")
            found[prop.name] = (counts, items)
        off = first + counts * units.width(prop.dtype)
    ends = np.where(valid, off, units.size + 1)
    return ends, found


def _ply_element(units, pos: int, elem: _PlyElement, name: str) -> tuple[dict, int]:
    """Read one element starting at unit ``pos``; returns (property data, end position).

    Scalar properties come back as (count,) arrays, list properties as (count, k) arrays when
    every list has k items and as (counts (count,), flat items) otherwise.
    """
    count = elem.count
    if count == 0:
        return {}, pos
    lens: list[int] = []
    if any(p.count_dtype is not None for p in elem.properties):
        probe, _ = _ply_record_ends(units, elem, np.array([pos]))
        if probe[0] > units.size:
            raise _truncated(name, "PLY", f"{count} {elem.name} records")
        _, found = _ply_record_ends(units, elem, np.array([pos]), keep=True)
        lens = [0 if p.count_dtype is None else int(found[p.name][0][0])
                for p in elem.properties]
    got = units.uniform(pos, count, elem, lens)
    if got is not None:
        end = int(got.pop(""))
        return got, end
    if all(p.count_dtype is None for p in elem.properties):
        raise _truncated(name, "PLY", f"{count} {elem.name} records")
    limit = units.size - pos
    try:
        rel, end = walk_records(count, limit,
                         lambda p: _ply_record_ends(units, elem, p + pos)[0] - pos)
    except IndexError:
        raise _truncated(name, "PLY", f"{count} {elem.name} records") from None
    _, found = _ply_record_ends(units, elem, rel + pos, keep=True)
    return found, pos + end


def _read_ply(data: bytes, name: str) -> tuple[np.ndarray, np.ndarray]:
    fmt, elements, body_start = _ply_header(data, name)
    body = data[body_start:]
    if fmt == "ascii":
        try:
            units = _AsciiUnits(body)
        except ValueError:
            raise ScanError(f"{name!r} is an ascii PLY with a token that is not a number in its "
                            "data; re-export the scan") from None
    else:
        units = _BinaryUnits(body, "<" if fmt == "binary_little_endian" else ">")
    vertex = next((e for e in elements if e.name == "vertex"), None)
    if vertex is None:
        raise ScanError(f"{name!r} has no 'element vertex' in its PLY header: expected vertices "
                        "with x, y, z; re-export the scan")
    names = [p.name for p in vertex.properties]
    missing = [axis for axis in "xyz" if axis not in names]
    if missing:
        raise ScanError(f"{name!r}: expected PLY vertex properties x, y, z, got "
                        f"{', '.join(names) or 'none'}; re-export the scan")
    face = next((e for e in elements if e.name == "face"), None)
    pos = 0
    vertices = faces = None
    for elem in elements:
        if elem is not vertex and elem is not face:
            _, pos = _ply_element(units, pos, elem, name)
            continue
        got, pos = _ply_element(units, pos, elem, name)
        if elem is vertex:
            if elem.count == 0:
                vertices = np.zeros((0, 3))
            else:                               # ascii tokens take the declared precision
                types = {p.name: p.dtype for p in elem.properties}
                vertices = np.stack([np.asarray(got[a]).astype(types[a]).astype(np.float64)
                                     for a in "xyz"], axis=1)
        else:
            faces = _ply_faces(elem, got, name)
        if vertices is not None and (face is None or faces is not None):
            break
    if faces is None:
        faces = np.zeros((0, 3), dtype=np.int64)
    return vertices, faces


def _ply_faces(elem: _PlyElement, got: dict, name: str) -> np.ndarray:
    lists = [p for p in elem.properties if p.count_dtype is not None]
    prop = next((p for p in lists if p.name in ("vertex_indices", "vertex_index")), None)
    if prop is None and len(lists) == 1:
        prop = lists[0]
    if prop is None:
        raise ScanError(f"{name!r}: expected a PLY face list property 'vertex_indices', got "
                        f"{', '.join(p.name for p in elem.properties) or 'none'}; "
                        "re-export the scan")
    if elem.count == 0:
        return np.zeros((0, 3), dtype=np.int64)
    value = got[prop.name]
    if isinstance(value, tuple):
        counts, flat = value
    else:
        counts = np.full(len(value), value.shape[1], dtype=np.int64)
        flat = value.reshape(-1)
    return _fan(counts, _as_indices(flat, name, "PLY"))


# --------------------------------------------------------------------------------------------
# OBJ


def _read_obj(data: bytes, name: str) -> tuple[np.ndarray, np.ndarray]:
    lines = re.sub(rb"#[^\n\r]*", b"", data).splitlines()
    vlines: list[bytes] = []
    flines: list[bytes] = []
    fbase: list[int] = []          # vertices defined before each face line (negative indices)
    for line in lines:
        head = line[:2]
        if head == b"v " or head == b"v\t":
            vlines.append(line)
        elif head == b"f " or head == b"f\t":
            flines.append(line)
            fbase.append(len(vlines))
    if vlines:
        try:
            text = b"\n".join(line[2:] for line in vlines)
            per_line = _tokens_per_line(text, len(vlines))
            if (per_line < 3).any():
                raise ValueError("a vertex line with fewer than 3 numbers")
            values = _numbers(text, int(per_line.sum()))
            vertices = values[(np.cumsum(per_line) - per_line)[:, None] + np.arange(3)]
        except ValueError:
            bad = next((i for i, line in enumerate(vlines) if not _obj_vertex_ok(line)), 0)
            raise ScanError(f"{name!r} has a bad OBJ vertex line {vlines[bad][:60]!r}: expected "
                            "'v x y z' with three numbers; re-export the scan") from None
    else:
        raise ScanError(f"{name!r} is not a readable OBJ: expected 'v x y z' vertex lines, found "
                        f"none (content starts with {_describe_start(data[:16])}); "
                        "re-export the scan")
    if not flines:
        return vertices, np.zeros((0, 3), dtype=np.int64)
    text = re.sub(rb"/[^\s]*", b"", b"\n".join(line[2:] for line in flines))
    counts = _tokens_per_line(text, len(flines))
    try:
        flat = np.array(text.split()).astype(np.int64)
    except ValueError:
        raise ScanError(f"{name!r} has an OBJ face with a token that is not a vertex index: "
                        "expected 'f i j k' (or i/t/n forms); re-export the scan") from None
    if (flat == 0).any():
        raise ScanError(f"{name!r} has OBJ face index 0: expected indices from 1 (or negative, "
                        "counted back from the last vertex); re-export the scan")
    base = np.repeat(np.asarray(fbase, dtype=np.int64), counts)
    flat = np.where(flat > 0, flat - 1, base + flat)
    return vertices, _fan(counts, flat)


def _obj_vertex_ok(line: bytes) -> bool:
    words = line.split()[1:4]
    try:
        np.array(words).astype(np.float64)
    except ValueError:
        return False
    return len(words) == 3


def _numbers(text: bytes, expected: int) -> np.ndarray:
    """Parse ``expected`` whitespace-separated numbers (float64) or raise ValueError."""
    if expected == 0:
        return np.zeros(0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")              # numpy warns where it stops on junk
        values = np.fromstring(text, dtype=np.float64, sep=" ")
    if len(values) != expected:
        raise ValueError(f"expected {expected} numbers, parsed {len(values)}")
    return values


def _token_starts(text: bytes) -> np.ndarray:
    """Byte positions where the whitespace-separated tokens of ``text`` start."""
    b = np.frombuffer(text, dtype=np.uint8)
    space = (b == 32) | ((b >= 9) & (b <= 13))
    starts = ~space
    starts[1:] &= space[:-1]
    return np.flatnonzero(starts)


def _tokens_per_line(text: bytes, nlines: int) -> np.ndarray:
    """How many whitespace-separated tokens each '\\n'-separated line of ``text`` has."""
    newlines = np.flatnonzero(np.frombuffer(text, dtype=np.uint8) == 10)
    line = np.searchsorted(newlines, _token_starts(text))
    return np.bincount(line, minlength=nlines)[:nlines].astype(np.int64)


# --------------------------------------------------------------------------------------------
# STL


def _is_binary_stl(data: bytes) -> bool:
    return len(data) >= 84 and len(data) == 84 + 50 * struct.unpack_from("<I", data, 80)[0]


def _read_stl(data: bytes, name: str) -> tuple[np.ndarray, np.ndarray]:
    if _is_binary_stl(data):
        n = struct.unpack_from("<I", data, 80)[0]
        rec = np.dtype([("normal", "<f4", 3), ("corners", "<f4", (3, 3)), ("attr", "<u2")])
        corners = np.frombuffer(data, dtype=rec, count=n, offset=84)["corners"].reshape(-1, 3)
    elif data.lstrip().startswith(b"solid"):
        found = re.findall(rb"vertex[ \t]+(\S+[ \t]+\S+[ \t]+\S+)", data)
        promised = data.count(b"vertex")
        if len(found) != promised or promised % 3:
            raise ScanError(f"{name!r} is a truncated or malformed ascii STL: expected three "
                            f"'vertex x y z' lines per facet, got {promised} vertex lines, "
                            f"{len(found)} of them complete; re-export the scan")
        try:
            corners = _numbers(b" ".join(found), 3 * len(found)).astype(np.float32)
        except ValueError:
            raise ScanError(f"{name!r} is a malformed ascii STL: a 'vertex' line without three "
                            "numbers; re-export the scan") from None
    else:
        size = len(data)
        expect = 84 + 50 * struct.unpack_from("<I", data, 80)[0] if size >= 84 else 84
        raise ScanError(f"{name!r} is not a readable STL: an ascii STL starts with 'solid' and a "
                        f"binary one of this header is {expect} bytes long, got {size} bytes "
                        f"starting with {_describe_start(data[:16])}; the file is truncated or "
                        "not an STL")
    return _weld(corners)


def _weld(corners: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(3t, 3) triangle corners -> (unique vertices, (t, 3) faces) by exact equality."""
    corners = np.ascontiguousarray(corners, dtype=np.float32).reshape(-1, 3) + np.float32(0)
    if corners.size == 0:                                  # (+ 0: -0.0 and 0.0 become one)
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64)
    bits = corners.view(np.uint32).astype(np.uint64)
    _, xy = np.unique((bits[:, 0] << np.uint64(32)) | bits[:, 1], return_inverse=True)
    key = (xy.reshape(-1).astype(np.uint64) << np.uint64(32)) | bits[:, 2]
    order = np.argsort(key, kind="stable")
    ordered = key[order]
    new = np.empty(len(key), dtype=bool)
    new[0] = True
    new[1:] = ordered[1:] != ordered[:-1]
    inverse = np.empty(len(key), dtype=np.int64)
    inverse[order] = np.cumsum(new) - 1
    return corners[order[new]].astype(np.float64), inverse.reshape(-1, 3)


# --------------------------------------------------------------------------------------------
# OFF


def _read_off(data: bytes, name: str) -> tuple[np.ndarray, np.ndarray]:
    text = re.sub(rb"#[^\n\r]*", b"", data)
    lines = [line for line in text.splitlines() if line.strip()]
    first = lines[0].split() if lines else [b"nothing"]
    if not re.fullmatch(rb"(ST)?C?N?OFF", first[0]):
        raise ScanError(f"{name!r} is not an ascii 3D OFF file: expected a first line 'OFF' "
                        f"(or COFF, NOFF, STOFF), got {_describe_start(lines[0] if lines else data)}; "
                        "convert the scan to OFF or PLY")
    rest = first[1:]
    cursor = 1
    if not rest:
        if len(lines) < 2:
            raise _truncated(name, "OFF", "a 'vertices faces edges' count line")
        rest = lines[1].split()
        cursor = 2
    if len(rest) < 2 or not all(w.isdigit() for w in rest[:2]):
        raise ScanError(f"{name!r} has a bad OFF count line {b' '.join(rest)[:40]!r}: expected "
                        "'NVERTICES NFACES NEDGES'; re-export the scan")
    nv, nf = int(rest[0]), int(rest[1])
    if cursor + nv + nf > len(lines):
        raise _truncated(name, "OFF", f"{nv} vertex and {nf} face lines")
    body = b"\n".join(lines[cursor:cursor + nv + nf])
    per_line = _tokens_per_line(body, nv + nf)
    try:
        values = _numbers(body, int(per_line.sum()))
    except ValueError:
        raise ScanError(f"{name!r} has an OFF line with a token that is not a number; "
                        "re-export the scan") from None
    line_start = np.cumsum(per_line) - per_line
    vcount, fcount = per_line[:nv], per_line[nv:]
    if (vcount < 3).any():
        raise ScanError(f"{name!r} has {int((vcount < 3).sum())} OFF vertex lines with fewer "
                        "than 3 numbers: expected 'x y z'; re-export the scan")
    vertices = values[line_start[:nv, None] + np.arange(3)] if nv else np.zeros((0, 3))
    fstart = line_start[nv:]
    sides = values[fstart] if nf else np.zeros(0)
    if nf and ((sides < 0) | (sides != np.floor(sides)) | (sides > fcount - 1)).any():
        raise ScanError(f"{name!r} has an OFF face line whose count does not match its indices: "
                        "expected 'K i1 .. iK'; re-export the scan")
    counts = sides.astype(np.int64)
    rank = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
    flat = values[np.repeat(fstart + 1, counts) + rank]
    return vertices, _fan(counts, _as_indices(flat, name, "OFF"))


# --------------------------------------------------------------------------------------------
# legacy VTK


_VTK_TYPES = {
    "float": "f4", "double": "f8", "int": "i4", "unsigned_int": "u4", "long": "i8",
    "unsigned_long": "u8", "short": "i2", "unsigned_short": "u2", "char": "i1",
    "unsigned_char": "u1", "vtktypeint64": "i8", "vtktypeint32": "i4", "vtkidtype": "i8",
}


_VTK_ARITY = {b"POINTS": 3, b"VERTICES": 3, b"LINES": 3, b"POLYGONS": 3,
              b"TRIANGLE_STRIPS": 3, b"OFFSETS": 2, b"CONNECTIVITY": 2, b"POINT_DATA": 2,
              b"CELL_DATA": 2}


class _VtkCursor:
    """Reads a legacy VTK body: keyword lines, then ascii numbers or big-endian binary blocks.

    In ASCII mode the body is one token stream (line breaks carry no meaning there), and a
    keyword 'line' is the keyword and its known number of arguments.
    """

    def __init__(self, data: bytes, pos: int, binary: bool, name: str) -> None:
        self.data, self.pos, self.binary, self.name = data, pos, binary, name
        self.tokens: list[bytes] = [] if binary else data[pos:].split()
        self.at = 0

    def mark(self) -> int:
        return self.pos if self.binary else self.at

    def rewind(self, mark: int) -> None:
        if self.binary:
            self.pos = mark
        else:
            self.at = mark

    def line(self) -> list[bytes] | None:
        if not self.binary:
            if self.at >= len(self.tokens):
                return None
            arity = _VTK_ARITY.get(self.tokens[self.at].upper(), 1)
            words = self.tokens[self.at:self.at + arity]
            self.at += arity
            return words
        while self.pos < len(self.data):
            end = self.data.find(b"\n", self.pos)
            end = len(self.data) if end < 0 else end
            words = self.data[self.pos:end].split()
            self.pos = end + 1
            if words:
                return words
        return None

    def numbers(self, count: int, vtk_type: bytes, what: str) -> np.ndarray:
        key = vtk_type.decode("ascii", "replace").lower()
        if key not in _VTK_TYPES:
            raise ScanError(f"{self.name!r} has VTK data type {key!r} for {what}: expected one "
                            f"of {', '.join(_VTK_TYPES)}; re-export the scan")
        if count < 0:
            raise ScanError(f"{self.name!r} has a negative VTK {what} count; re-export the scan")
        if self.binary:
            dt = np.dtype(_VTK_TYPES[key]).newbyteorder(">")
            nbytes = count * dt.itemsize
            if self.pos + nbytes > len(self.data):
                raise _truncated(self.name, "legacy VTK", f"{count} {what} values")
            values = np.frombuffer(self.data, dtype=dt, count=count, offset=self.pos)
            self.pos += nbytes
            return values
        if self.at + count > len(self.tokens):
            raise _truncated(self.name, "legacy VTK", f"{count} {what} values")
        chunk = self.tokens[self.at:self.at + count]
        self.at += count
        try:
            return np.array(chunk).astype(np.float64) if count else np.zeros(0)
        except ValueError:
            raise ScanError(f"{self.name!r} has a VTK {what} value that is not a number; "
                            "re-export the scan") from None


def _read_vtk(data: bytes, name: str) -> tuple[np.ndarray, np.ndarray]:
    start = data.find(b"# vtk DataFile")
    lines = data[start:].split(b"\n", 4)
    if len(lines) < 5:
        raise _truncated(name, "legacy VTK", "four header lines")
    mode, dataset = lines[2].split(), lines[3].split()
    if not mode or mode[0].upper() not in (b"ASCII", b"BINARY"):
        raise ScanError(f"{name!r}: expected 'ASCII' or 'BINARY' on the legacy VTK header's "
                        "third line; re-export the scan")
    if len(dataset) < 2 or dataset[1].upper() != b"POLYDATA":
        got = b" ".join(dataset or [b"nothing"]).decode("ascii", "replace")[:40]
        raise ScanError(f"{name!r}: expected a legacy VTK 'DATASET POLYDATA', got {got!r}; "
                        "extract the surface (e.g. ParaView's Extract Surface) and save it as "
                        "POLYDATA")
    body = start + sum(len(line) + 1 for line in lines[:4])
    cur = _VtkCursor(data, body, mode[0].upper() == b"BINARY", name)
    vertices = np.zeros((0, 3))
    faces = np.zeros((0, 3), dtype=np.int64)
    while True:
        words = cur.line()
        if words is None:
            break
        key = words[0].upper()
        if key in _VTK_ARITY and len(words) < _VTK_ARITY[key]:
            raise _truncated(name, "legacy VTK", f"a complete {key.decode()} line")
        if key == b"POINTS":
            n = _vtk_count(words, 1, name)
            vertices = cur.numbers(3 * n, words[2], "POINTS").reshape(n, 3)
        elif key in (b"VERTICES", b"LINES", b"POLYGONS", b"TRIANGLE_STRIPS"):
            cells = _vtk_cells(cur, _vtk_count(words, 1, name), _vtk_count(words, 2, name),
                               key.decode())
            if key == b"POLYGONS":
                faces = np.concatenate([faces, _fan(*cells)])
            elif key == b"TRIANGLE_STRIPS":
                faces = np.concatenate([faces, _strips(*cells)])
        elif key in (b"POINT_DATA", b"CELL_DATA"):
            break                                   # attributes: nothing the mesh needs
    return vertices, faces


def _vtk_count(words: list[bytes], i: int, name: str) -> int:
    if len(words) <= i or not words[i].isdigit():
        raise ScanError(f"{name!r} has a bad legacy VTK line {b' '.join(words)[:40]!r}: "
                        "expected a count; re-export the scan")
    return int(words[i])


def _vtk_cells(cur: _VtkCursor, n: int, size: int, what: str) -> tuple[np.ndarray, np.ndarray]:
    """A legacy cell block -> (counts (cells,), flat point ids)."""
    save = cur.mark()
    words = cur.line()
    if words and words[0].upper() == b"OFFSETS" and len(words) == 2:
        # VTK 5 layout: 'KIND n size' then OFFSETS (n values) and CONNECTIVITY (size values)
        offsets = _as_indices(cur.numbers(n, words[1], f"{what} offsets"), cur.name, "VTK")
        words = cur.line()
        if not words or words[0].upper() != b"CONNECTIVITY" or len(words) != 2:
            raise ScanError(f"{cur.name!r}: expected a VTK CONNECTIVITY block after {what} "
                            "OFFSETS; re-export the scan")
        conn = _as_indices(cur.numbers(size, words[1], f"{what} connectivity"), cur.name, "VTK")
        if n == 0:
            return np.zeros(0, dtype=np.int64), conn[:0]
        counts = np.diff(offsets)
        if offsets[0] != 0 or (counts < 0).any() or offsets[-1] != size:
            raise ScanError(f"{cur.name!r} has inconsistent VTK {what} OFFSETS: expected "
                            f"0 rising to {size}; re-export the scan")
        return counts, conn
    cur.rewind(save)
    values = _as_indices(cur.numbers(size, b"int", what), cur.name, "VTK")
    try:
        starts, end = walk_records(
            n, size, lambda p: p + 1 + np.clip(values[np.minimum(p, size - 1)], -1, size))
    except IndexError:
        raise ScanError(f"{cur.name!r} has a malformed VTK {what} block: {n} cells do not fit "
                        f"in its {size} numbers; re-export the scan") from None
    counts = values[starts]
    items = np.repeat(starts + 1, counts) + (np.arange(counts.sum())
                                             - np.repeat(np.cumsum(counts) - counts, counts))
    return counts, values[items]


def _strips(counts: np.ndarray, flat: np.ndarray) -> np.ndarray:
    """Triangle strips (counts, flat ids) -> (t, 3) int64 triangles with consistent winding."""
    counts = np.asarray(counts, dtype=np.int64)
    starts = np.cumsum(counts) - counts
    ntri = np.maximum(counts - 2, 0)
    strip = np.repeat(np.arange(counts.size), ntri)
    j = np.arange(strip.size) - np.repeat(np.cumsum(ntri) - ntri, ntri)
    base = starts[strip] + j
    odd = (j % 2).astype(bool)
    a, b, c = flat[base], flat[base + 1], flat[base + 2]
    return np.stack([a, np.where(odd, c, b), np.where(odd, b, c)], axis=1).astype(np.int64)


# --------------------------------------------------------------------------------------------
# VTP (VTK XML PolyData)

_VTP_TYPES = {
    "Int8": "i1", "UInt8": "u1", "Int16": "i2", "UInt16": "u2", "Int32": "i4", "UInt32": "u4",
    "Int64": "i8", "UInt64": "u8", "Float32": "f4", "Float64": "f8",
}


def _read_vtp(data: bytes, name: str) -> tuple[np.ndarray, np.ndarray]:
    appended = b""
    at = data.find(b"<AppendedData")
    if at >= 0:
        open_end = data.find(b">", at)
        tag = data[at:open_end + 1].decode("ascii", "replace")
        close = data.rfind(b"</AppendedData>")
        if open_end < 0 or close < open_end:
            raise _truncated(name, "VTP", "an AppendedData section")
        blob = data[open_end + 1:close]
        under = blob.find(b"_")
        if under < 0:
            raise ScanError(f"{name!r}: expected '_' to open the VTP AppendedData; "
                            "re-export the scan")
        blob = blob[under + 1:]
        appended_base64 = 'encoding="base64"' in tag
        appended = blob.rstrip() if appended_base64 else blob
        xml = data[:at] + b"</VTKFile>"
    else:
        appended_base64 = False
        xml = data
    root = ElementTree.fromstring(xml)
    if root.tag != "VTKFile" or root.get("type") != "PolyData":
        raise ScanError(f"{name!r}: expected a VTKFile of type PolyData, got "
                        f"{root.tag} type={root.get('type')!r}; save the surface as .vtp")
    if root.get("byte_order", "LittleEndian") not in ("LittleEndian", "BigEndian"):
        raise ScanError(f"{name!r}: unknown VTP byte_order {root.get('byte_order')!r}")
    ctx = _VtpContext(
        name=name,
        order="<" if root.get("byte_order", "LittleEndian") == "LittleEndian" else ">",
        header=np.dtype(_VTP_TYPES.get(root.get("header_type", "UInt32"), "")),
        compressed=root.get("compressor") is not None,
        appended=appended,
        appended_base64=appended_base64,
    )
    if root.get("compressor") not in (None, "vtkZLibDataCompressor"):
        raise ScanError(f"{name!r} uses VTP compressor {root.get('compressor')!r}: expected none "
                        "or vtkZLibDataCompressor; save it again with zlib compression")
    pieces = root.findall("./PolyData/Piece")
    if not pieces:
        raise ScanError(f"{name!r}: expected a PolyData Piece in the VTP file, found none; "
                        "re-export the scan")
    all_vertices, all_faces, shift = [], [], 0
    for piece in pieces:
        n = int(piece.get("NumberOfPoints", "0"))
        points = piece.find("./Points/DataArray")
        if points is None:
            vertices = np.zeros((0, 3))
        else:
            vertices = ctx.array(points, 3 * n, "Points").astype(np.float64).reshape(n, 3)
        faces = np.zeros((0, 3), dtype=np.int64)
        for section, convert in (("Polys", _fan), ("Strips", _strips)):
            m = int(piece.get(f"NumberOf{section}", "0"))
            cell = piece.find(f"./{section}")
            if cell is None or m == 0:
                continue
            arrays = {a.get("Name"): a for a in cell.findall("DataArray")}
            if "offsets" not in arrays or "connectivity" not in arrays:
                raise ScanError(f"{name!r}: expected connectivity and offsets arrays in VTP "
                                f"{section}; re-export the scan")
            offsets = _as_indices(ctx.array(arrays["offsets"], m, f"{section} offsets"), name, "VTP")
            size = int(offsets[-1]) if m else 0
            counts = np.diff(np.concatenate(([0], offsets)))
            if (counts < 0).any() or size < 0:
                raise ScanError(f"{name!r} has VTP {section} offsets that do not rise; "
                                "re-export the scan")
            conn = _as_indices(ctx.array(arrays["connectivity"], size, f"{section} connectivity"),
                               name, "VTP")
            faces = np.concatenate([faces, convert(counts, conn)])
        all_vertices.append(vertices)
        all_faces.append(faces + shift)
        shift += n
    return np.concatenate(all_vertices), np.concatenate(all_faces)


class _VtpContext:
    def __init__(self, *, name: str, order: str, header: np.dtype, compressed: bool,
                 appended: bytes, appended_base64: bool) -> None:
        self.name, self.order, self.header = name, order, header.newbyteorder(order)
        self.compressed, self.appended, self.appended_base64 = compressed, appended, appended_base64

    def array(self, node: ElementTree.Element, count: int, what: str) -> np.ndarray:
        """The ``count`` values of a DataArray, whatever its format."""
        type_name = node.get("type", "")
        if type_name not in _VTP_TYPES:
            raise ScanError(f"{self.name!r}: VTP {what} has type {type_name!r}, expected one of "
                            f"{', '.join(_VTP_TYPES)}; re-export the scan")
        dt = np.dtype(_VTP_TYPES[type_name]).newbyteorder(self.order)
        fmt = node.get("format", "ascii")
        if fmt == "ascii":
            text = (node.text or "").encode("ascii")
            values = _numbers(text, len(_token_starts(text)))[:count].astype(dt)
        elif fmt == "binary":
            raw = self._decode_inline((node.text or "").strip().encode("ascii"))
            values = self._values(raw, dt, count, what)
        elif fmt == "appended":
            offset = int(node.get("offset", "0"))
            values = self._values(self._decode_appended(offset), dt, count, what)
        else:
            raise ScanError(f"{self.name!r}: VTP {what} has format {fmt!r}, expected ascii, "
                            "binary or appended; re-export the scan")
        if len(values) < count:
            raise _truncated(self.name, "VTP", f"{count} {what} values")
        return values[:count]

    def _values(self, raw: bytes, dt: np.dtype, count: int, what: str) -> np.ndarray:
        if len(raw) < count * dt.itemsize:
            raise _truncated(self.name, "VTP", f"{count} {what} values")
        return np.frombuffer(raw, dtype=dt, count=count)

    def _header_len(self, first: int) -> int:
        return (3 + first) * self.header.itemsize if self.compressed else self.header.itemsize

    def _decode_inline(self, text: bytes) -> bytes:
        """Inline base64: the header and data encoded together or one after the other."""
        width = self.header.itemsize
        chars = 4 * ((width + 2) // 3)
        first = int(np.frombuffer(base64.b64decode(text[:chars])[:width], self.header)[0])
        if not self.compressed:
            if b"=" in text[:chars]:                    # header encoded on its own
                return base64.b64decode(text[chars:])
            return base64.b64decode(text)[width:]
        head_bytes = self._header_len(min(first, 1 << 24))
        head_chars = 4 * ((head_bytes + 2) // 3)
        header = np.frombuffer(base64.b64decode(text[:head_chars])[:head_bytes], self.header)
        return self._inflate(header, base64.b64decode(text[head_chars:]))

    def _decode_appended(self, offset: int) -> bytes:
        blob = self.appended
        if self.appended_base64:
            return self._decode_inline(blob[offset:])
        width = self.header.itemsize
        if offset < 0 or offset + width > len(blob):
            raise _truncated(self.name, "VTP", "appended data at its offsets")
        first = int(np.frombuffer(blob, self.header, 1, offset)[0])
        if not self.compressed:
            return blob[offset + width:offset + width + first]
        head_bytes = self._header_len(min(first, 1 << 24))
        if offset + head_bytes > len(blob):
            raise _truncated(self.name, "VTP", "appended data at its offsets")
        header = np.frombuffer(blob, self.header, head_bytes // width, offset)
        return self._inflate(header, blob[offset + head_bytes:])

    def _inflate(self, header: np.ndarray, body: bytes) -> bytes:
        nblocks = int(header[0])
        sizes = header[3:3 + nblocks].astype(np.int64)
        if len(sizes) != nblocks or sizes.sum() > len(body):
            raise _truncated(self.name, "VTP", "compressed blocks")
        ends = np.cumsum(sizes)
        return b"".join(zlib.decompress(body[e - s:e]) for s, e in zip(sizes, ends))


_READERS: dict[str, Callable[[bytes, str], tuple[np.ndarray, np.ndarray]]] = {
    "PLY": _read_ply,
    "OBJ": _read_obj,
    "STL": _read_stl,
    "OFF": _read_off,
    "legacy VTK": _read_vtk,
    "VTP": _read_vtp,
}


# --------------------------------------------------------------------------------------------
# writers (atomic)


def _mesh_arrays(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    if v.ndim != 2 or v.shape[1] != 3 or f.ndim != 2 or f.shape[1] != 3:
        raise ScanError(f"expected vertices (n, 3) and faces (m, 3), got {v.shape} and "
                        f"{f.shape}; pass triangle meshes")
    return v, f


def write_ply(path: str | os.PathLike, vertices: ArrayLike, faces: ArrayLike, *,
              binary: bool = True, double: bool = False) -> None:
    """Write a triangle mesh as PLY, atomically.

    Parameters
    ----------
    path : str or os.PathLike
        The target file.
    vertices : (n, 3) float
        Written as float32 (``double=False``) or float64.
    faces : (m, 3) int
        Written as 'list uchar int vertex_indices'.
    binary : bool
        Binary little endian (True) or ascii.
    double : bool
        Write the vertices as float64 instead of float32.

    Raises
    ------
    ScanError
        If the arrays are not (n, 3) and (m, 3).
    """
    v, f = _mesh_arrays(vertices, faces)
    vtype, vdt = ("double", "<f8") if double else ("float", "<f4")
    header = ("ply\nformat {} 1.0\ncomment written by scanrig\nelement vertex {}\n"
              "property {t} x\nproperty {t} y\nproperty {t} z\nelement face {}\n"
              "property list uchar int vertex_indices\nend_header\n").format(
        "binary_little_endian" if binary else "ascii", len(v), len(f), t=vtype)
    with atomic_open(path, "wb") as fh:
        fh.write(header.encode("ascii"))
        if binary:
            fh.write(np.ascontiguousarray(v, dtype=vdt).tobytes())
            rec = np.zeros(len(f), dtype=[("n", "u1"), ("i", "<i4", 3)])
            rec["n"] = 3
            rec["i"] = f
            fh.write(rec.tobytes())
        else:
            number = "%.17g" if double else "%.9g"
            values = v if double else v.astype(np.float32).astype(np.float64)
            fh.write(_rows(values, " ".join([number] * 3)))
            fh.write(_rows(np.column_stack([np.full(len(f), 3), f]), "%d %d %d %d"))


def write_obj(path: str | os.PathLike, vertices: ArrayLike, faces: ArrayLike) -> None:
    """Write a triangle mesh as Wavefront OBJ (exact float64 text), atomically.

    Parameters
    ----------
    path : str or os.PathLike
        The target file.
    vertices : (n, 3) float
        Vertex positions.
    faces : (m, 3) int
        Triangles (0-based here; written 1-based).

    Raises
    ------
    ScanError
        If the arrays are not (n, 3) and (m, 3).
    """
    v, f = _mesh_arrays(vertices, faces)
    with atomic_open(path, "wb") as fh:
        fh.write(b"# written by scanrig\n")
        fh.write(_rows(v, "v %.17g %.17g %.17g"))
        fh.write(_rows(f + 1, "f %d %d %d"))


def write_off(path: str | os.PathLike, vertices: ArrayLike, faces: ArrayLike) -> None:
    """Write a triangle mesh as ascii OFF (exact float64 text), atomically.

    Parameters
    ----------
    path : str or os.PathLike
        The target file.
    vertices : (n, 3) float
        Vertex positions.
    faces : (m, 3) int
        Triangles.

    Raises
    ------
    ScanError
        If the arrays are not (n, 3) and (m, 3).
    """
    v, f = _mesh_arrays(vertices, faces)
    with atomic_open(path, "wb") as fh:
        fh.write(f"OFF\n{len(v)} {len(f)} 0\n".encode("ascii"))
        fh.write(_rows(v, "%.17g %.17g %.17g"))
        fh.write(_rows(np.column_stack([np.full(len(f), 3), f]), "%d %d %d %d"))


def write_stl(path: str | os.PathLike, vertices: ArrayLike, faces: ArrayLike, *,
              binary: bool = True) -> None:
    """Write a triangle mesh as STL, atomically.

    STL keeps no connectivity: reading it back welds identical corners, so unreferenced or
    duplicated vertices do not survive a round trip.

    Parameters
    ----------
    path : str or os.PathLike
        The target file.
    vertices : (n, 3) float
        Vertex positions (written as float32).
    faces : (m, 3) int
        Triangles; each is written with its unit normal (0 for a degenerate one).
    binary : bool
        Binary (True) or ascii.

    Raises
    ------
    ScanError
        If the arrays are not (n, 3) and (m, 3).
    """
    v, f = _mesh_arrays(vertices, faces)
    tri = v[f]
    normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    normals = np.divide(normals, length, out=np.zeros_like(normals), where=length > 0)
    with atomic_open(path, "wb") as fh:
        if binary:
            rec = np.zeros(len(f), dtype=[("normal", "<f4", 3), ("corners", "<f4", (3, 3)),
                                          ("attr", "<u2")])
            rec["normal"] = normals
            rec["corners"] = tri
            fh.write(b"binary STL written by scanrig".ljust(80, b" "))
            fh.write(struct.pack("<I", len(f)))
            fh.write(rec.tobytes())
        else:
            corners = tri.astype(np.float32).astype(np.float64)
            fh.write(b"solid scanrig\n")
            block = np.concatenate([normals, corners.reshape(-1, 9)], axis=1)
            fh.write(_rows(block, "facet normal %.9g %.9g %.9g\n outer loop\n"
                                  "  vertex %.9g %.9g %.9g\n  vertex %.9g %.9g %.9g\n"
                                  "  vertex %.9g %.9g %.9g\n endloop\nendfacet"))
            fh.write(b"endsolid scanrig\n")


def _rows(values: np.ndarray, fmt: str) -> bytes:
    if len(values) == 0:
        return b""
    return ("\n".join(fmt % tuple(row) for row in values.tolist()) + "\n").encode("ascii")


def file_sha256(path: str | os.PathLike) -> str:
    """The SHA-256 of a file's bytes (read in 1 MiB chunks).

    Parameters
    ----------
    path : str or os.PathLike
        The file.

    Returns
    -------
    str
        64 hex digits.
    """
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()
