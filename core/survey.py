"""Rig many scans: the per-scan step shared by ``scanrig rig`` (one scan, ``-j N``) and a survey
on a Dask distributed cluster (``--scheduler ADDRESS``).

A survey writes, into its output folder ``DIR`` (on a filesystem that the client and every
worker reach):

- each scan's outputs (``NAME.rig.json``, ``.skin.npz``, ``.glb``, ``.bvh``, ``.mrk.json``),
  every one atomically;
- ``DIR/summary.csv``, one row per scan (``scan, sha256, status, seconds, warnings, message``),
  rewritten atomically as results arrive, so an interrupted survey leaves a valid file;
- ``DIR/.survey/NAME.done``: written once every output of the scan is in place; a rerun skips
  a scan whose outputs are all there and whose done-mark and rig.json record the scan's
  current sha256 and the same options (``force=True`` redoes it);
- ``DIR/.survey/NAME.attempt`` while a task runs: a task that finds it left by two earlier
  attempts (both killed with their worker) marks the scan ``error`` instead of a third try.

Nothing here imports Qt; Dask is imported only by :func:`run_survey`.
"""
from __future__ import annotations

import csv
import glob
import hashlib
import io
import json
import math
import os
import re
import signal
import threading
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Callable, Iterable, Sequence

from scanrig.errors import IncompleteRigError, ScanError, ScanFileNotFound, ScanRigError
from scanrig.io.atomic import atomic_write_text

__all__ = [
    "BYTES_PER_TRIANGLE", "TASK_BASE_BYTES", "WORKER_BASE_BYTES", "STATUSES", "SUMMARY_COLUMNS",
    "LIST_SUFFIXES", "RigOptions", "ScanResult", "SurveySummary", "read_summary",
    "expand_inputs", "check_output_names", "scan_triangle_count", "memory_needed", "parse_size",
    "format_size", "output_paths", "outputs_complete", "rig_one", "survey_task", "run_survey",
]

#: Peak resident memory a rig needs above its process's baseline, per triangle of the scan.
#: Measured with ``resource.getrusage`` around ``rig_scan`` + ``save_outputs`` in a fresh
#: process (2026-12-15): adult_male_dense (394,276 triangles) 297 MB, adult_male (100K) 78 MB,
#: male_coarse_25k_floor (26K) 31 MB; 297 MB / 394,276 = 752 bytes, rounded up with a margin.
BYTES_PER_TRIANGLE = 800
#: The part of that peak that does not grow with the scan (the 26K-triangle scan's 31 MB less
#: 26K x 752 bytes, rounded up).
TASK_BASE_BYTES = 25_000_000
#: Resident memory of a ``dask worker`` process with scanrig loaded, before its first scan,
#: left out of the worker's budget (measured on a LocalCluster worker with every module the
#: rig uses imported: 104 MB; 65 MB bare), rounded up.
WORKER_BASE_BYTES = 150_000_000

#: The states of a scan in ``summary.csv``.
STATUSES = ("rigged", "incomplete", "refused", "error")
#: The columns of ``summary.csv``, in order.
SUMMARY_COLUMNS = ("scan", "sha256", "status", "seconds", "warnings", "message")
#: Suffixes of a text file that lists scans, one path a line.
LIST_SUFFIXES = (".txt", ".lst", ".list")
_STATE_DIR = ".survey"
_OUTPUT_SUFFIXES = (".rig.json", ".skin.npz", ".glb", ".bvh", ".mrk.json")
_CRASHES_ALLOWED = 2

Progress = Callable[[float, str], None] | None


# ---------------------------------------------------------------------------- value types


@dataclass(frozen=True, slots=True)
class RigOptions:
    """How every scan of a batch is rigged (the same for each scan).

    Parameters
    ----------
    out_dir : str, optional
        The output folder; None to write beside each scan (a survey needs one).
    landmarks : str, optional
        A landmark file applied to every scan (JSON, rig.json or .mrk.json).
    units, up : str, optional
        The scans' units and up axis; None to detect them.
    lod : int, optional
        Add a simplified mesh of about this many triangles to NAME.glb.
    max_memory : int, optional
        Bytes a rig may use above its process's baseline; a larger scan is refused before it
        is read.  None: no limit (a survey task then uses its worker's).
    """
    out_dir: str | None = None
    landmarks: str | None = None
    units: str | None = None
    up: str | None = None
    lod: int | None = None
    max_memory: int | None = None

    def fingerprint(self) -> str:
        """A digest of everything that changes a rig's outputs.

        Not where they go, not the memory limit; a landmark file counts by its content (its
        path, if it is not a file).

        Returns
        -------
        str
            16 hex digits.
        """
        lm = None
        if self.landmarks:
            p = Path(self.landmarks)
            lm = hashlib.sha256(p.read_bytes()).hexdigest() if p.is_file() else str(p)
        doc = json.dumps({"landmarks": lm, "units": self.units, "up": self.up,
                          "lod": self.lod}, sort_keys=True)
        return hashlib.sha256(doc.encode()).hexdigest()[:16]


@dataclass(frozen=True, slots=True)
class ScanResult:
    """What became of one scan.

    Parameters
    ----------
    scan : str
        The scan's path as the batch was given it (folders and lists expanded).
    status : str
        ``"rigged"``, ``"incomplete"`` (a body whose landmarks detection could not all
        place: it waits for an operator, in the window or with a landmark file; nothing
        written for it), ``"refused"`` (bad input or too large: nothing written for it) or
        ``"error"`` (a crash: an unexpected exception, or its worker killed twice);
        ValueError for anything else.
    message : str
        One line: for a rigged scan its rig.json and notes, else what went wrong.
    sha256 : str
        The scan file's sha256 ("" when it could not be read).
    seconds : float
        Wall time of the rig (of the earlier rig, for a skipped scan).
    warnings : tuple of str
        The rig's QA warnings, one line each ("code: message").
    warning_count : int
        How many warnings; at least ``len(warnings)`` (raised to it), more for a skipped
        scan, whose texts are not kept.
    skipped : bool
        True when a survey found the scan's outputs complete and did not rig it again.
    """
    scan: str
    status: str
    message: str
    sha256: str = ""
    seconds: float = 0.0
    warnings: tuple[str, ...] = ()
    warning_count: int = 0
    skipped: bool = False

    def __post_init__(self) -> None:
        if self.status not in STATUSES:
            raise ValueError(f"status must be one of {STATUSES}, got {self.status!r}")
        if self.warning_count < len(self.warnings):
            object.__setattr__(self, "warning_count", len(self.warnings))

    @property
    def name(self) -> str:
        """The scan's file name."""
        return Path(self.scan).name

    def row(self) -> dict[str, str]:
        """The scan's summary.csv row.

        Returns
        -------
        dict of str to str
            Keys SUMMARY_COLUMNS; the message on one line, the seconds to 2 decimals.
        """
        return {"scan": self.scan, "sha256": self.sha256, "status": self.status,
                "seconds": f"{self.seconds:.2f}", "warnings": str(self.warning_count),
                "message": " ".join(self.message.split())}


# ---------------------------------------------------------------------------- inputs


def _scan_suffixes() -> tuple[str, ...]:
    from scanrig.io.mesh import SUPPORTED_FORMATS
    return tuple(s for exts in SUPPORTED_FORMATS.values() for s in exts)


def expand_inputs(items: Iterable[str | os.PathLike]) -> list[str]:
    """The scans named by command-line arguments, in order, each once.

    Parameters
    ----------
    items : iterable of str or os.PathLike
        Scan paths; folders (their scan files, by extension, sorted by name, not
        recursive); text files ending in .txt/.lst/.list that list scan paths, one a line
        (blank lines and lines starting with # ignored; relative paths are relative to the
        list file's folder).

    Returns
    -------
    list of str
        Absolute paths (not resolved through links).  A path that does not exist is kept:
        rigging it reports it.

    Raises
    ------
    ScanError
        For a folder or list with no scans in it, or a list that cannot be read.
    """
    out: list[str] = []
    seen: set[str] = set()

    def add(path: Path) -> None:
        key = os.path.abspath(path)
        if key not in seen:
            seen.add(key)
            out.append(key)

    for item in items:
        p = Path(item)
        if p.is_dir():
            suffixes = _scan_suffixes()
            found = sorted(c for c in p.iterdir() if c.is_file() and c.suffix.lower() in suffixes)
            if not found:
                raise ScanError(f"folder {str(p)!r} holds no scan files (expected "
                                f"{', '.join(suffixes)}); pass the folder the scans are in")
            for c in found:
                add(c)
        elif p.suffix.lower() in LIST_SUFFIXES and p.is_file():
            try:
                lines = p.read_text(encoding="utf-8").splitlines()
            except (OSError, UnicodeDecodeError) as exc:
                raise ScanError(f"cannot read the scan list {str(p)!r}: {exc}; it must be a "
                                "UTF-8 text file with one scan path a line") from None
            listed = [s.strip() for s in lines if s.strip() and not s.strip().startswith("#")]
            if not listed:
                raise ScanError(f"scan list {str(p)!r} names no scans; write one scan path a line")
            for s in listed:
                q = Path(s).expanduser()
                add(q if q.is_absolute() else p.parent / q)
        else:
            add(p)
    return out


def check_output_names(scans: Sequence[str]) -> None:
    """Refuse two scans that would write the same outputs into one folder (same file stem).

    Parameters
    ----------
    scans : sequence of str
        The scans of a batch.

    Raises
    ------
    ScanRigError
        Naming the first two that clash.
    """
    from scanrig.io.rigfile import scan_stem
    first: dict[str, str] = {}
    for s in scans:
        stem = scan_stem(s)
        if stem in first:
            raise ScanRigError(f"{first[stem]} and {s} would both write {stem}.rig.json into "
                               "one output folder; rename one, or rig them into different -o "
                               "folders")
        first[stem] = s


# ---------------------------------------------------------------------------- memory


_SIZE_RE = re.compile(r"^\s*(\d+(?:\.\d*)?|\.\d+)\s*([kmgt]?)(i?)b?\s*$", re.IGNORECASE)


def parse_size(text: str) -> int:
    """Bytes from a size such as ``4GB``, ``1.5G``, ``500MiB`` or ``800000000``.

    Parameters
    ----------
    text : str
        A number with an optional k, M, G or T (decimal; ``i`` for binary) and an optional
        B, any case.

    Returns
    -------
    int
        Bytes.

    Raises
    ------
    ScanRigError
        For anything else.
    """
    m = _SIZE_RE.match(text)
    if not m:
        raise ScanRigError(f"expected a memory size such as 4GB, 1.5G or 500MB, got {text!r}")
    base = 1024 if m.group(3) else 1000
    power = "kmgt".find(m.group(2).lower()) + 1 if m.group(2) else 0
    return int(float(m.group(1)) * base ** power)


def format_size(n: float) -> str:
    """Bytes as a short decimal size: 340 MB, 1.6 GB.

    Parameters
    ----------
    n : float
        Bytes.

    Returns
    -------
    str
        One decimal below 10 of a unit, none above; plain bytes below 1 kB.
    """
    for unit, scale in (("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if n >= scale:
            v = n / scale
            return f"{v:.1f} {unit}" if v < 10 else f"{v:.0f} {unit}"
    return f"{int(n)} B"


def memory_needed(triangles: int) -> int:
    """The memory a rig of a scan needs above its process's baseline.

    Parameters
    ----------
    triangles : int
        The scan's triangle count.

    Returns
    -------
    int
        Bytes: TASK_BASE_BYTES + BYTES_PER_TRIANGLE per triangle.
    """
    return TASK_BASE_BYTES + BYTES_PER_TRIANGLE * int(triangles)


def scan_triangle_count(path: str | os.PathLike) -> int | None:
    """The number of faces a scan file declares, without building any array.

    Read from its header where it has one (PLY, OFF, binary STL, legacy VTK, VTP) or by
    counting face lines (OBJ, ASCII STL).

    Parameters
    ----------
    path : str or os.PathLike
        A scan file.

    Returns
    -------
    int or None
        The face count; None when the file cannot be read or says nothing usable (the
        reader reports those files properly).
    """
    p = Path(path)
    try:
        size = p.stat().st_size
        with open(p, "rb") as fh:
            head = fh.read(1 << 16)
            if head.startswith(b"ply"):
                m = re.search(rb"\n\s*element\s+face\s+(\d+)", head.split(b"end_header")[0])
                return int(m.group(1)) if m else None
            words = b" ".join(ln.split(b"#")[0] for ln in head.splitlines()[:64]).split()
            if words and re.fullmatch(rb"[A-Z0-9]*OFF", words[0]):     # OFF, COFF, NOFF...
                counts = words[1:4]
                return int(counts[1]) if len(counts) == 3 and all(
                    c.isdigit() for c in counts) else None
            if len(head) >= 84 and not head.lstrip().startswith(b"solid"):
                n = int.from_bytes(head[80:84], "little")
                if 84 + 50 * n == size:                   # binary STL
                    return n
            if b"<VTKFile" in head:
                found = re.findall(rb'NumberOf(?:Polys|Strips)="(\d+)"', head)
                return sum(map(int, found)) if found else None
            rest = head + fh.read()
    except OSError:
        return None
    if rest.startswith(b"# vtk DataFile"):
        m = re.search(rb"\n\s*(?:POLYGONS|TRIANGLE_STRIPS)\s+(\d+)", rest)
        return int(m.group(1)) if m else None
    if rest.lstrip().startswith(b"solid"):
        return rest.count(b"facet normal") or None
    body = b"\n" + rest.replace(b"\r", b"\n")   # OBJ: face lines ("f " at a line start)
    n = body.count(b"\nf ") + body.count(b"\nf\t")
    return n or None


def _check_memory(scan: str, limit: int | None) -> None:
    if not limit:
        return
    triangles = scan_triangle_count(scan)
    if triangles is None:
        return
    need = memory_needed(triangles)
    if need > limit:
        raise ScanError(f"{triangles:,} triangles need about {format_size(need)} to rig, over "
                        f"the {format_size(limit)} allowed per scan (--max-memory, or the "
                        "worker's memory limit); simplify the scan or raise the limit")


def _worker_budget() -> int | None:
    """Bytes one task may use on the Dask worker running it: its memory limit shared by its
    threads, less the worker's own baseline, up to Dask's pause threshold (80 %)."""
    try:
        from distributed import get_worker
        worker = get_worker()
    except (ImportError, ValueError):            # not running in a Dask worker
        return None
    limit = getattr(getattr(worker, "memory_manager", None), "memory_limit", None)
    threads = getattr(getattr(worker, "state", None), "nthreads", None) or 1
    if not limit:
        return None
    return max(int(0.8 * limit / threads) - WORKER_BASE_BYTES, TASK_BASE_BYTES)


# ---------------------------------------------------------------------------- one scan


def output_paths(out_dir: str | os.PathLike, name: str) -> list[Path]:
    """The files ``scanrig rig`` writes for a scan.

    Parameters
    ----------
    out_dir : str or os.PathLike
        The output folder.
    name : str
        The scan's stem.

    Returns
    -------
    list of Path
        rig.json first, then the skin, .glb, .bvh and .mrk.json.
    """
    return [Path(out_dir) / f"{name}{s}" for s in _OUTPUT_SUFFIXES]


def _notes(rig) -> list[str]:
    """What the scan's ``rigged`` line adds: dropped vertices, the arms proposed unseen
    (``arm_proposed``), and the QA's findings with the landmarks they name (the same
    warnings the window shows, and rig.json keeps)."""
    what = {"floor": "floor-plate", "specks": "stray-speck"}
    notes = [f"dropped {v} {what.get(k, k)} vertices" for k, v in rig.dropped.items() if v]
    warnings = tuple(getattr(rig, "warnings", ()))
    proposed = [w.landmarks[0].split("_")[0] for w in warnings
                if getattr(w, "code", "") == "arm_proposed" and w.landmarks]
    if proposed:
        notes.append(f"{' and '.join(proposed)} arm{'s' if len(proposed) > 1 else ''} "
                     f"proposed, not seen")
    if warnings:
        named = dict.fromkeys(n for w in warnings for n in getattr(w, "landmarks", ()))
        notes.append(f"{len(warnings)} QA warning{'s' if len(warnings) > 1 else ''}"
                     + (f": check {', '.join(named)}" if named else ""))
    return notes


def rig_one(scan: str, options: RigOptions, *, progress: Progress = None,
            parallel: bool = False) -> ScanResult:
    """Rig one scan and write its outputs: what ``scanrig rig`` does for each scan.

    Bad input (a ScanRigError), a scan over ``options.max_memory``, running out of memory and
    an output folder that cannot be written give a ``refused`` result with one line; a body
    whose landmarks detection could not all place (IncompleteRigError) an ``incomplete``
    one, naming them; nothing is written for either.  Any other exception is a bug and
    propagates.

    Parameters
    ----------
    scan : str
        The scan file.
    options : RigOptions
        How to rig it and where to write.
    progress : callable, optional
        ``progress(fraction in [0, 1], text)``.
    parallel : bool
        Simplify on another core while the landmarks are detected (see
        :func:`scanrig.jobs.open_scan`): for one scan at a time on a machine with a free core.

    Returns
    -------
    ScanResult
        ``rigged`` (its rig.json and notes in the message, its QA warnings), ``incomplete``
        or ``refused``.
    """
    from threadpoolctl import threadpool_limits

    from scanrig.io.mesh import file_sha256
    from scanrig.io.outputs import save_outputs
    from scanrig.io.rigfile import scan_stem
    from scanrig.jobs import rig_scan
    t0 = time.perf_counter()
    name = Path(scan).name
    sha = ""
    try:
        _check_memory(scan, options.max_memory)
        # one BLAS thread: the rig's products are thin (n, 3) ones that threads only slow
        # (OpenBLAS's threads spin against each other and against the other scans' processes
        # under -j N or a Dask worker); 0.1 s less CPU a scan, measured on adult_male
        with threadpool_limits(limits=1, user_api="blas"):
            rig = rig_scan(scan, units=options.units, up=options.up,
                           landmarks=options.landmarks, progress=progress, parallel=parallel)
            sha = rig.source_sha256
            if progress:
                progress(0.95, "writing")
            out = Path(options.out_dir) if options.out_dir else Path(scan).parent
            paths = save_outputs(rig, out, name=scan_stem(scan), lod_triangles=options.lod)
    except (ScanRigError, MemoryError, OSError) as exc:
        if isinstance(exc, MemoryError):
            why = "out of memory: the scan is too large for this machine (see --max-memory)"
        elif isinstance(exc, ScanRigError):
            why = str(exc)
        else:
            why = (f"cannot write the outputs: {exc.strerror or exc}"
                   + (f" ({exc.filename})" if exc.filename else ""))
        if not sha and not isinstance(exc, ScanFileNotFound):
            try:
                sha = file_sha256(scan)
            except OSError:
                sha = ""
        if isinstance(exc, IncompleteRigError):
            return ScanResult(scan, "incomplete", f"{name}: incomplete: {why}", sha256=sha,
                              seconds=time.perf_counter() - t0)
        return ScanResult(scan, "refused", f"{name}: {why}", sha256=sha,
                          seconds=time.perf_counter() - t0)
    # QA warnings: objects with .code and .message (absent from rigs made before they existed)
    warnings = tuple(f"{getattr(w, 'code', 'warning')}: {getattr(w, 'message', w)}"
                     for w in getattr(rig, "warnings", ()))
    notes = _notes(rig)
    note = f" ({'; '.join(notes)})" if notes else ""
    return ScanResult(scan, "rigged", f"{paths['rig']}{note}", sha256=sha,
                      seconds=time.perf_counter() - t0, warnings=warnings)


# ---------------------------------------------------------------------------- survey tasks


def _state_path(out_dir: str | os.PathLike, name: str, kind: str) -> Path:
    return Path(out_dir) / _STATE_DIR / f"{name}.{kind}"


def outputs_complete(out_dir: str | os.PathLike, name: str, sha256: str, fingerprint: str
                     ) -> dict | None:
    """The done-mark of a scan whose outputs in a folder are complete.

    Complete: every output file present, rig.json's ``source.sha256`` and the done-mark's
    sha256 equal to ``sha256``, and the done-mark's options the same ``fingerprint``.

    Parameters
    ----------
    out_dir : str or os.PathLike
        The survey's output folder.
    name : str
        The scan's stem.
    sha256 : str
        The scan file's current sha256.
    fingerprint : str
        The options' :meth:`RigOptions.fingerprint`.

    Returns
    -------
    dict or None
        The done-mark (``sha256``, ``options``, ``seconds``, ``warnings``); None when the
        outputs are not complete.
    """
    paths = output_paths(out_dir, name)
    mark_path = _state_path(out_dir, name, "done")
    if not mark_path.is_file() or not all(p.is_file() for p in paths):
        return None
    try:
        mark = json.loads(mark_path.read_text(encoding="utf-8"))
        doc = json.loads(paths[0].read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if (not isinstance(mark, dict) or mark.get("sha256") != sha256
            or mark.get("options") != fingerprint
            or not isinstance(doc, dict) or doc.get("source", {}).get("sha256") != sha256):
        return None
    return mark


def _read_attempts(path: Path) -> int:
    try:
        return int(path.read_text(encoding="utf-8").split()[0])
    except (OSError, ValueError, IndexError):
        return 0


def survey_task(scan: str, options: RigOptions, fingerprint: str, force: bool = False
                ) -> ScanResult:
    """One survey task, run on a Dask worker.

    Skip the scan if its outputs are complete, refuse it if it is over the task's memory
    budget, else rig it.  ``DIR/.survey/NAME.attempt`` counts the attempts that did not
    return (their worker died); the third attempt returns ``error`` without rigging.

    Parameters
    ----------
    scan : str
        The scan file.
    options : RigOptions
        With ``out_dir`` set (ValueError otherwise); ``max_memory`` None takes the worker's
        budget.
    fingerprint : str
        The options' :meth:`RigOptions.fingerprint`.
    force : bool
        Rig the scan even if its outputs are complete.

    Returns
    -------
    ScanResult
        As :func:`rig_one`, or a skipped ``rigged`` result, or ``error`` after two crashes.
    """
    from scanrig.io.mesh import file_sha256
    from scanrig.io.rigfile import scan_stem
    out_dir = options.out_dir
    if out_dir is None:
        raise ValueError("a survey needs an output folder (options.out_dir)")
    name = scan_stem(scan)
    try:
        sha = file_sha256(scan)
    except OSError:
        sha = ""
    if sha and not force:
        mark = outputs_complete(out_dir, name, sha, fingerprint)
        if mark is not None:
            rig_json = output_paths(out_dir, name)[0]
            return ScanResult(scan, "rigged", f"skipped: up to date ({rig_json})", sha256=sha, seconds=float(mark.get("seconds", 0.0)),
                              warning_count=int(mark.get("warnings", 0)), skipped=True)
    attempt_path = _state_path(out_dir, name, "attempt")
    crashes = _read_attempts(attempt_path)
    if crashes >= _CRASHES_ALLOWED:
        attempt_path.unlink(missing_ok=True)
        return ScanResult(scan, "error", f"{Path(scan).name}: crashed its worker {crashes} times "
                          "(killed while rigging it: out of memory?); not tried again",
                          sha256=sha)
    if crashes:
        # an attempt killed while writing leaves atomic_open's temporaries (never a partial
        # output): remove them before trying again
        for target in output_paths(out_dir, name):
            for tmp in target.parent.glob(f".{glob.escape(target.name)}.*.tmp"):
                tmp.unlink(missing_ok=True)
    if options.max_memory is None:
        options = replace(options, max_memory=_worker_budget())
    done_path = _state_path(out_dir, name, "done")
    try:
        done_path.unlink(missing_ok=True)
        atomic_write_text(attempt_path, f"{crashes + 1} {os.getpid()}\n")
        result = rig_one(scan, options)
        if result.status == "rigged":
            atomic_write_text(done_path, json.dumps({
                "sha256": result.sha256, "options": fingerprint,
                "seconds": round(result.seconds, 3), "warnings": result.warning_count}) + "\n")
        return result
    finally:
        # reached on every return and exception; not when the worker process is killed
        attempt_path.unlink(missing_ok=True)


# ---------------------------------------------------------------------------- summary.csv


class SurveySummary:
    """``DIR/summary.csv``: one row per scan, rewritten atomically as results arrive.

    The file is written at most every ``min_interval`` seconds, and on :meth:`flush`.  Rows
    of an earlier run are kept until this run replaces them: first the scans of this run in
    input order, then any others the file already listed.

    Parameters
    ----------
    path : str or os.PathLike
        The summary.csv (read now, if it is there).
    scans : sequence of str
        This run's scans, in input order.
    min_interval : float
        Seconds between writes.
    """

    def __init__(self, path: str | os.PathLike, scans: Sequence[str], *,
                 min_interval: float = 0.5) -> None:
        self.path = Path(path)
        self.min_interval = min_interval
        self._order = list(scans)
        self._rows: dict[str, dict[str, str]] = {}
        previous = read_summary(self.path)
        for row in previous:
            self._rows.setdefault(row["scan"], row)
        ours = set(self._order)
        self._order += [r["scan"] for r in previous if r["scan"] not in ours]
        self._listed = set(self._order)
        self._last = -math.inf
        self._pending = False

    def record(self, result: ScanResult) -> None:
        """Add or replace a scan's row; write the file if the last write is old enough.

        Parameters
        ----------
        result : ScanResult
            The scan's result.
        """
        if result.scan not in self._rows and result.scan not in self._listed:
            self._order.append(result.scan)
            self._listed.add(result.scan)
        self._rows[result.scan] = result.row()
        self._pending = True
        if time.monotonic() - self._last >= self.min_interval:
            self.flush()

    def flush(self) -> None:
        """Write the file now, if anything changed since the last write."""
        if not self._pending:
            return
        buf = io.StringIO()
        writer = csv.DictWriter(buf, fieldnames=SUMMARY_COLUMNS, lineterminator="\n")
        writer.writeheader()
        writer.writerows(self._rows[s] for s in self._order if s in self._rows)
        atomic_write_text(self.path, buf.getvalue())
        self._last = time.monotonic()
        self._pending = False


def read_summary(path: str | os.PathLike) -> list[dict[str, str]]:
    """The rows of a summary.csv.

    Parameters
    ----------
    path : str or os.PathLike
        The file.

    Returns
    -------
    list of dict of str to str
        Rows with the keys SUMMARY_COLUMNS (rows without a scan left out); [] if there is no
        file or it is not a summary.
    """
    try:
        text = Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError):
        return []
    reader = csv.DictReader(io.StringIO(text))
    if tuple(reader.fieldnames or ()) != SUMMARY_COLUMNS:
        return []
    return [row for row in reader if row.get("scan")]


# ---------------------------------------------------------------------------- the survey


def _connect(address: str, timeout: float | None):
    try:
        from distributed import Client
        from distributed.comm import parse_address, parse_host_port
        from distributed.comm.registry import get_backend
    except ImportError:
        raise ScanRigError('--scheduler needs Dask distributed: pip install "scanrig[cluster]"'
                           ) from None
    try:            # checked here: a Client that fails on its address lingers until exit
        scheme, location = parse_address(address)
        get_backend(scheme)
        if scheme in ("tcp", "tls") and not parse_host_port(location)[0]:
            raise ValueError("no host")
    except ValueError as exc:
        raise ScanRigError(f"expected a Dask scheduler address such as tcp://HOST:8786, got "
                           f"{address!r} ({exc})") from None
    try:
        # timeout None: Dask's distributed.comm.timeouts.connect (30 s unless configured)
        kwargs = {} if timeout is None else {"timeout": timeout}
        return Client(address, set_as_default=False, **kwargs)
    except (OSError, TimeoutError) as exc:
        detail = " ".join(str(exc).split())[:160]
        raise ScanRigError(f"cannot reach the Dask scheduler at {address}: {detail}; start one "
                           "with `dask scheduler` and workers with `dask worker ADDRESS`"
                           ) from None


def _task_key(scan: str, fingerprint: str, force: bool, out_dir: str) -> str:
    # the output folder is part of the task: Dask runs a key once, so two surveys of the
    # same scans into two folders on one scheduler at once would otherwise share the tasks,
    # and the second folder would get no files
    from scanrig.io.rigfile import scan_stem
    try:
        st = os.stat(scan)
        stamp = f"{st.st_size}:{st.st_mtime_ns}"
    except OSError:
        stamp = "missing"
    digest = hashlib.sha256(f"{scan}|{stamp}|{fingerprint}|{force}|{out_dir}".encode()
                            ).hexdigest()[:16]
    return f"scanrig-rig-{scan_stem(scan)}-{digest}"


class _Interrupted(BaseException):
    """Ctrl-C during a survey on a scheduler (see :func:`_interruptible`): a BaseException,
    as KeyboardInterrupt is, so that no ``except Exception`` takes it for a task's error."""


def _raise_interrupted(signum, frame) -> None:
    raise _Interrupted


def _interruptible():
    """Ctrl-C as :class:`_Interrupted` instead of KeyboardInterrupt while a survey waits on
    Dask, restoring the handler after: a KeyboardInterrupt that reaches Dask's ``sync`` before
    its coroutine has started makes the cancel it schedules raise NameError in the event
    loop's thread (``future`` not yet assigned), which tornado logs with a traceback on
    stderr, after the survey's own one line.  Only from the main thread, and only where
    Ctrl-C has Python's default handler (a survey started with SIGINT ignored keeps it so).
    Returns the handler to restore, or None."""
    if threading.current_thread() is not threading.main_thread() or \
            signal.getsignal(signal.SIGINT) is not signal.default_int_handler:
        return None
    return signal.signal(signal.SIGINT, _raise_interrupted)


def run_survey(scans: Sequence[str], options: RigOptions, *, scheduler: str,
               force: bool = False, on_result: Callable[[int, ScanResult], None] | None = None,
               connect_timeout: float | None = None) -> list[ScanResult]:
    """Rig scans as tasks on a Dask scheduler.

    Each task runs :func:`survey_task` on a worker, which reads the scan and writes its
    outputs into ``options.out_dir`` (which the workers must reach under the same path).  A
    task whose worker dies is rescheduled by Dask; one that raises is retried once.  Results
    go into ``DIR/summary.csv`` as they arrive, and to ``on_result``.

    Parameters
    ----------
    scans : sequence of str
        The scan files.
    options : RigOptions
        With ``out_dir`` set (made absolute, as is ``landmarks``).
    scheduler : str
        The scheduler's address, e.g. ``tcp://host:8786``.
    force : bool
        Rig every scan, even those whose outputs are complete.
    on_result : callable, optional
        ``on_result(index, result)`` as each result arrives.
    connect_timeout : float, optional
        Seconds to wait for the scheduler; Dask's own default (30 s unless configured) by
        default.

    Returns
    -------
    list of ScanResult
        In input order; a task that raised (or whose worker was killed) gives ``error``.

    Raises
    ------
    ScanRigError
        Without ``options.out_dir``, if Dask is not installed, for a bad address, or if the
        scheduler cannot be reached.
    """
    if not options.out_dir:
        raise ScanRigError("--scheduler needs -o DIR: a folder the workers can write to")
    out_dir = os.path.abspath(options.out_dir)
    landmarks = os.path.abspath(options.landmarks) if options.landmarks else None
    options = replace(options, out_dir=out_dir, landmarks=landmarks)
    fingerprint = options.fingerprint()
    summary = SurveySummary(Path(out_dir) / "summary.csv", scans)
    results: list[ScanResult | None] = [None] * len(scans)
    client = _connect(scheduler, connect_timeout)
    previous = _interruptible()
    try:
        from distributed import as_completed
        keys = [_task_key(s, fingerprint, force, out_dir) for s in scans]
        index = {k: i for i, k in enumerate(keys)}
        futures = client.map(survey_task, list(scans), options=options, fingerprint=fingerprint,
                             force=force, key=keys, retries=1, pure=False)
        for fut in as_completed(futures, loop=client.loop):
            i = index[fut.key]
            try:
                res = fut.result()
            except Exception as exc:            # the task's own error, or KilledWorker
                text = " ".join(str(exc).split())[:200]
                res = ScanResult(scans[i], "error", f"{Path(scans[i]).name}: "
                                 f"{type(exc).__name__}: {text}")
            fut.release()
            results[i] = res
            summary.record(res)
            if on_result is not None:
                on_result(i, res)
    except _Interrupted:
        raise KeyboardInterrupt from None
    finally:
        if previous is not None:
            signal.signal(signal.SIGINT, previous)
        summary.flush()
        client.close()
    return [r for r in results if r is not None]
