"""``NAME.rig.json`` (version 1) and ``NAME.skin.npz``: reading, checking and writing.

Every position in rig.json is in the source scan's own frame and units, so the rig lines up
with the scan in any other tool.  The skin holds, per source vertex: region, bone indices,
weights, u, r, theta.
"""
from __future__ import annotations

import io
import json
import math
import threading
import zipfile
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from scanrig.errors import RigFileError, ScanFileNotFound
from scanrig.frame import Frame
from scanrig.io.atomic import atomic_write_bytes, atomic_write_text
from scanrig.rig import Landmark, Plane, Rig, Skin
from scanrig.rigging.qa import QAWarning
from scanrig.rigging.skeleton import bone_tails
from scanrig.skeleton_def import JOINT_NAMES, JOINT_PARENT, LANDMARK_NAMES

__all__ = ["FORMAT", "VERSION", "PLANE_KINDS", "rig_paths", "scan_stem", "rig_to_dict",
           "skin_bytes", "save_rig", "read_rig_document", "scan_path_of", "load_skin",
           "load_rig", "read_landmark_file"]

#: rig.json's ``format`` field
FORMAT = "scanrig.rig"
#: the newest rig.json version this scanrig writes and reads
VERSION = 1
#: the plane kinds a rig.json may hold
PLANE_KINDS = ("bisector", "shoulder", "three_fifths", "midline", "jaw")


def rig_paths(out_dir: str | Path, name: str) -> dict[str, Path]:
    """Where a rig named ``name`` is written in a folder.

    Parameters
    ----------
    out_dir : str or Path
        The folder.
    name : str
        The files' stem.

    Returns
    -------
    dict of str to Path
        ``rig``: ``out_dir/NAME.rig.json``, ``skin``: ``out_dir/NAME.skin.npz``.
    """
    d = Path(out_dir)
    return {"rig": d / f"{name}.rig.json", "skin": d / f"{name}.skin.npz"}


def scan_stem(path: str | Path) -> str:
    """The name a scan's (or a rig.json's) outputs are given.

    Parameters
    ----------
    path : str or Path
        A scan file or a ``NAME.rig.json``.

    Returns
    -------
    str
        The file name without its suffix (``NAME`` for ``NAME.rig.json``).
    """
    n = Path(path).name
    for suffix in (".rig.json",):
        if n.endswith(suffix):
            return n[: -len(suffix)]
    return Path(n).stem


def rig_to_dict(rig: Rig, *, skin_name: str, out_dir: Path | None = None) -> dict:
    """The JSON document of a rig (rig.json, version :data:`VERSION`).

    Parameters
    ----------
    rig : Rig
        The rig.
    skin_name : str
        The file name of its skin (``NAME.skin.npz``), written as ``skin``.
    out_dir : Path, optional
        The folder the document goes into: ``source.file`` is then the scan's path relative
        to it (absolute if the scan is elsewhere).  Without it, the scan's file name only.

    Returns
    -------
    dict
        The JSON-able document; every position in the source scan's frame and units.
    """
    f = rig.frame
    src = Path(rig.source_file) if rig.source_file else None
    if src is not None and out_dir is not None:
        try:
            file_field = str(src.resolve().relative_to(out_dir.resolve()))
        except ValueError:
            file_field = str(src.resolve())
    else:
        file_field = src.name if src else ""
    to_src = f.to_source
    counts = np.bincount(rig.skin.region[rig.skin.region >= 0], minlength=len(JOINT_NAMES))
    return {
        "format": FORMAT,
        "version": VERSION,
        "source": {"file": file_field, "sha256": rig.source_sha256, "units": f.units,
                   "up": f.up},
        "units": f.units,
        "frame": f.to_dict(),
        "landmarks": {n: {"position": _r(to_src(l.position)), "source": l.source,
                          "confidence": round(float(l.confidence), 4)}
                      for n, l in sorted(rig.landmarks.items())},
        "joints": {n: {"position": _r(to_src(rig.joints[i])), "parent": JOINT_PARENT[n]}
                   for i, n in enumerate(JOINT_NAMES)},
        "planes": [{"joint": p.joint, "kind": p.kind, "origin": _r(to_src(p.origin)),
                    "normal": _r(_unit(f.directions_to_source(p.normal)), 9)}
                   for p in rig.planes],
        "regions": {n: int(counts[i]) for i, n in enumerate(JOINT_NAMES)},
        "dropped": {k: int(v) for k, v in rig.dropped.items()},
        "skin": skin_name,
        "warnings": [w.to_json() for w in rig.warnings],
    }


def _unit(v: NDArray[np.float64]) -> NDArray[np.float64]:
    return v / max(float(np.linalg.norm(v)), 1e-300)


def _r(v: NDArray[np.float64], digits: int = 9) -> list[float]:
    return [float(round(float(x), digits)) for x in np.asarray(v).ravel()]


def skin_bytes(skin: Skin) -> bytes:
    """A skin as the bytes of a compressed ``.npz``.

    Parameters
    ----------
    skin : Skin
        The skin.

    Returns
    -------
    bytes
        An ``.npz`` with the arrays ``region``, ``bones``, ``weights``, ``u``, ``r``,
        ``theta``, as :func:`load_skin` reads them.
    """
    buf = io.BytesIO()
    arrays = {"region": skin.region, "bones": skin.bones, "weights": skin.weights,
              "u": skin.u, "r": skin.r, "theta": skin.theta}
    # what np.savez_compressed writes, at zlib's fastest level instead of its default 6: the
    # same arrays in a file some 3 % larger, compressed in two thirds of the time (adult_male)
    with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_DEFLATED, compresslevel=1) as z:
        for key, value in arrays.items():
            with z.open(f"{key}.npy", "w", force_zip64=True) as member:
                np.lib.format.write_array(member, np.asanyarray(value), allow_pickle=False)
    return buf.getvalue()


def save_rig(rig: Rig, out_dir: str | Path, *, name: str | None = None,
             meanwhile: Callable[[], object] | None = None) -> dict[str, Path]:
    """Write ``NAME.rig.json`` and ``NAME.skin.npz`` into a folder, each atomically.

    The skin is written first, so a rig.json never names a skin that is not there.  It is
    compressed and written on a thread of its own (zlib lets go of the GIL), while
    ``meanwhile`` runs on the calling thread.

    Parameters
    ----------
    rig : Rig
        The rig.
    out_dir : str or Path
        The folder (made if missing).
    name : str, optional
        The files' stem; by default the scan's (:func:`scan_stem` of ``rig.source_file``,
        ``"rig"`` without one).
    meanwhile : callable, optional
        Called with no argument once the folder exists, while the skin is being written
        (``save_outputs`` writes the other files then).  The rig.json is written after both,
        also when it raises; its exception is raised after the rig.json is written.

    Returns
    -------
    dict of str to Path
        The paths written: ``rig`` and ``skin``.

    Raises
    ------
    RigFileError
        When a file to write would overwrite the input scan (then nothing is written and
        ``meanwhile`` is not called).
    OSError
        When the skin cannot be written (then no rig.json is written).
    """
    out = Path(out_dir)
    name = name or scan_stem(rig.source_file or "rig")
    paths = rig_paths(out, name)
    if rig.source_file and any(Path(rig.source_file).resolve() == p.resolve()
                               for p in paths.values()):
        raise RigFileError(f"refusing to overwrite the input scan {rig.source_file}")
    out.mkdir(parents=True, exist_ok=True)
    failed: list[BaseException] = []

    def write_skin() -> None:
        try:
            atomic_write_bytes(paths["skin"], skin_bytes(rig.skin))
        except BaseException as exc:  # noqa: BLE001 - raised on the calling thread, below
            failed.append(exc)

    error = None
    if meanwhile is None:
        write_skin()
    else:
        worker = threading.Thread(target=write_skin, name="scanrig-skin", daemon=True)
        worker.start()
        try:
            meanwhile()
        except BaseException as exc:  # noqa: BLE001 - raised once the rig.json is written
            error = exc
        finally:
            worker.join()
    if failed:
        raise failed[0]
    doc = rig_to_dict(rig, skin_name=paths["skin"].name, out_dir=out)
    atomic_write_text(paths["rig"], json.dumps(doc, indent=1) + "\n")
    if error is not None:
        raise error
    return paths


# ---------------------------------------------------------------------------- reading


def _fail(path: Path, what: str) -> RigFileError:
    return RigFileError(f"{path.name}: {what}")


def _vec3(path: Path, value: Any, where: str) -> NDArray[np.float64]:
    if not (isinstance(value, (list, tuple)) and len(value) == 3 and
            all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in value)):
        raise _fail(path, f"{where} must be a list of 3 numbers, got {str(value)[:60]}")
    a = np.asarray(value, dtype=np.float64)
    if not np.all(np.isfinite(a)):
        raise _fail(path, f"{where} has a non-finite number: {value}")
    return a


def read_rig_document(path: str | Path) -> dict:
    """Read and check a rig.json.

    Parameters
    ----------
    path : str or Path
        A ``NAME.rig.json`` (any version up to :data:`VERSION`).

    Returns
    -------
    dict
        ``version``, ``source`` (as in the file), ``units``; ``frame`` (a Frame, None for a
        file without one); ``landmarks``: name -> (position (3,) float64, source,
        confidence); ``joints``: name -> (3,) float64 (empty or all 19); ``planes``: a list of
        (joint, kind, origin (3,) float64, normal (3,) float64); ``skin`` (the skin's file
        name, or None); ``warnings`` (a tuple of QAWarning, () without any).  Positions are
        in the source scan's frame and units, as in the file.

    Raises
    ------
    ScanFileNotFound
        For a missing file.
    RigFileError
        One line, for unreadable JSON, another format, a newer version, missing or mistyped
        fields, unknown names, non-finite numbers, or parents that are not the fixed tree.
    """
    path = Path(path)
    if not path.exists():
        raise ScanFileNotFound(f"rig file not found: {path}")
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        raise _fail(path, f"not valid JSON ({e.__class__.__name__}: {str(e)[:80]})") from None
    except OSError as e:
        raise _fail(path, f"cannot be read: {e.strerror}") from None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise _fail(path, f"not a scanrig rig: expected format {FORMAT!r}")
    ver = doc.get("version")
    if not isinstance(ver, int) or isinstance(ver, bool) or ver < 1:
        raise _fail(path, f"version must be a positive integer, got {ver!r}")
    if ver > VERSION:
        raise _fail(path, f"written by a newer scanrig (rig version {ver}); this scanrig reads "
                          f"version {VERSION} and older: upgrade scanrig")
    for key, typ in (("source", dict), ("landmarks", dict), ("joints", dict), ("planes", list),
                     ("units", str)):
        if not isinstance(doc.get(key), typ):
            raise _fail(path, f"field {key!r} missing or not a {typ.__name__}")
    if doc["units"] not in ("mm", "cm", "m"):
        raise _fail(path, f"units must be mm, cm or m, got {doc['units']!r}")
    lms = {}
    for n, v in doc["landmarks"].items():
        if n not in LANDMARK_NAMES:
            raise _fail(path, f"unknown landmark {n!r}")
        if not isinstance(v, dict):
            raise _fail(path, f"landmark {n!r} must be an object")
        pos = _vec3(path, v.get("position"), f"landmark {n!r} position")
        src = v.get("source", "auto")
        if src not in ("auto", "manual"):
            raise _fail(path, f"landmark {n!r} source must be auto or manual, got {src!r}")
        conf = v.get("confidence", 1.0)
        if not isinstance(conf, (int, float)) or isinstance(conf, bool) or not (0 <= conf <= 1):
            raise _fail(path, f"landmark {n!r} confidence must be in [0, 1], got {conf!r}")
        lms[n] = (pos, src, float(conf))
    joints = {}
    for n, v in doc["joints"].items():
        if n not in JOINT_NAMES:
            raise _fail(path, f"unknown joint {n!r}")
        if not isinstance(v, dict):
            raise _fail(path, f"joint {n!r} must be an object")
        joints[n] = _vec3(path, v.get("position"), f"joint {n!r} position")
        if v.get("parent") != JOINT_PARENT[n]:
            raise _fail(path, f"joint {n!r} has parent {v.get('parent')!r}, expected "
                              f"{JOINT_PARENT[n]!r}: the joints must form scanrig's tree")
    if joints and set(joints) != set(JOINT_NAMES):
        missing = sorted(set(JOINT_NAMES) - set(joints))
        raise _fail(path, f"joints missing: {', '.join(missing)}")
    planes = []
    for i, p in enumerate(doc["planes"]):
        if not isinstance(p, dict) or p.get("kind") not in PLANE_KINDS or \
                not isinstance(p.get("joint"), str):
            raise _fail(path, f"plane {i} must have a joint name and a kind in {PLANE_KINDS}")
        planes.append((p["joint"], p["kind"], _vec3(path, p.get("origin"), f"plane {i} origin"),
                       _vec3(path, p.get("normal"), f"plane {i} normal")))
    frame = None
    if "frame" in doc:
        fr = doc["frame"]
        try:
            rot = np.asarray(fr["rotation"], dtype=np.float64)
            scale = float(fr["scale"])
            off = np.asarray(fr["offset"], dtype=np.float64)
            if rot.shape != (3, 3) or off.shape != (3,) or not (np.all(np.isfinite(rot)) and
                                                               np.all(np.isfinite(off)) and
                                                               math.isfinite(scale) and scale > 0):
                raise ValueError
            if not np.allclose(rot @ rot.T, np.eye(3), atol=1e-6):
                raise ValueError
            frame = Frame(rotation=rot, scale=scale, offset=off, units=str(fr["units"]),
                          up=str(fr["up"]))
        except (KeyError, TypeError, ValueError):
            raise _fail(path, "field 'frame' must hold a rotation (3x3 orthonormal), a positive "
                              "scale and an offset of 3 finite numbers") from None
    skin = doc.get("skin")
    if skin is not None and (not isinstance(skin, str) or "/" in skin or "\\" in skin):
        raise _fail(path, f"skin must be a file name beside the rig, got {skin!r}")
    src = doc["source"]
    if not isinstance(src.get("file", ""), str):
        raise _fail(path, "source.file must be a string")
    return {"version": ver, "source": src, "units": doc["units"], "frame": frame,
            "landmarks": lms, "joints": joints, "planes": planes, "skin": skin,
            "warnings": _read_warnings(path, doc.get("warnings", []))}


def _read_warnings(path: Path, value: Any) -> tuple[QAWarning, ...]:
    """The optional ``warnings`` list: [{"code", "message", "landmarks": [names]}]."""
    if not isinstance(value, list):
        raise _fail(path, f"warnings must be a list, got {type(value).__name__}")
    out = []
    for i, w in enumerate(value):
        if not (isinstance(w, dict) and isinstance(w.get("code"), str) and
                isinstance(w.get("message"), str) and isinstance(w.get("landmarks", []), list)):
            raise _fail(path, f"warning {i} must hold a code and a message (strings) and a list "
                              "of landmarks")
        names = w.get("landmarks", [])
        unknown = [n for n in names if n not in LANDMARK_NAMES]
        if unknown:
            raise _fail(path, f"warning {i} names unknown landmarks: {str(unknown)[:60]}")
        out.append(QAWarning(w["code"], w["message"], tuple(names)))
    return tuple(out)


def scan_path_of(rig_path: str | Path, doc: Mapping) -> Path:
    """The scan a rig.json was made from.

    Parameters
    ----------
    rig_path : str or Path
        The rig.json's path.
    doc : mapping
        Its document (:func:`read_rig_document`).

    Returns
    -------
    Path
        Its ``source.file``, relative to the rig's folder (or absolute); failing that, a
        file of that name beside the rig.

    Raises
    ------
    ScanFileNotFound
        When neither exists (or the document names no scan).
    """
    rp = Path(rig_path)
    f = Path(doc["source"].get("file", ""))
    cand = f if f.is_absolute() else rp.parent / f
    if not f.name or not cand.exists():
        alt = rp.parent / f.name
        if f.name and alt.exists():
            return alt
        raise ScanFileNotFound(f"{rp.name}: its scan {str(f) or '(none named)'} is not beside "
                               "it; put the scan next to the rig.json")
    return cand


def load_skin(path: str | Path, n_vertices: int) -> Skin:
    """Read a ``NAME.skin.npz`` written by :func:`save_rig`.

    Parameters
    ----------
    path : str or Path
        The skin file.
    n_vertices : int
        The scan's vertex count, which the skin must fit.

    Returns
    -------
    Skin
        The skin.

    Raises
    ------
    ScanFileNotFound
        For a missing file.
    RigFileError
        For a file that is not a scanrig skin, or one that does not fit the scan.
    """
    path = Path(path)
    if not path.exists():
        raise ScanFileNotFound(f"skin file not found: {path}")
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in ("region", "bones", "weights", "u", "r", "theta")}
    except (OSError, ValueError, KeyError, EOFError) as e:
        raise _fail(path, f"not a scanrig skin ({e.__class__.__name__})") from None
    if arrays["region"].shape != (n_vertices,) or arrays["weights"].shape != (n_vertices, 4) \
            or arrays["bones"].shape != (n_vertices, 4):
        raise _fail(path, f"skin does not fit the scan: {arrays['region'].shape[0]} vertices "
                          f"for a scan of {n_vertices}")
    return Skin(**arrays)


def load_rig(path: str | Path) -> Rig:
    """Load a saved rig from its rig.json, its skin and its scan.

    Parameters
    ----------
    path : str or Path
        A ``NAME.rig.json``; its skin and its scan are found from it.

    Returns
    -------
    Rig
        The rig in the internal frame; the bone tails rebuilt from its joints and landmarks.

    Raises
    ------
    ScanFileNotFound
        For a missing rig.json, skin or scan.
    RigFileError
        For a malformed rig.json or skin, or one with no ``frame`` or ``skin`` field.
    """
    from scanrig.io.mesh import file_sha256, load_mesh
    path = Path(path)
    doc = read_rig_document(path)
    if doc["frame"] is None:
        raise _fail(path, "no 'frame' field: re-save it with this scanrig")
    if not doc["skin"]:
        raise _fail(path, "no 'skin' field naming its NAME.skin.npz")
    scan = scan_path_of(path, doc)
    v, f = load_mesh(scan)
    frame = doc["frame"]
    V = frame.to_internal(v)
    skin = load_skin(path.parent / doc["skin"], len(v))
    lms = {n: Landmark(frame.to_internal(p), s, c) for n, (p, s, c) in doc["landmarks"].items()}
    J = np.stack([frame.to_internal(doc["joints"][n]) for n in JOINT_NAMES])
    tails = bone_tails(J, {n: l.position for n, l in lms.items()})
    planes = tuple(Plane(j, k, frame.to_internal(o), _unit(n @ frame.rotation.T))
                   for j, k, o, n in doc["planes"])
    return Rig(frame=frame, vertices=V, faces=f, kept=skin.region >= 0, joints=J, tails=tails,
               landmarks=lms, planes=planes, skin=skin, source_file=str(scan),
               source_sha256=doc["source"].get("sha256", "") or file_sha256(scan),
               warnings=doc["warnings"])


def read_landmark_file(path: str | Path, *, expect_units: str | None = None
                       ) -> dict[str, NDArray[np.float64]]:
    """Read landmarks given by hand.

    Parameters
    ----------
    path : str or Path
        ``{"landmarks": {name: {"position": [x, y, z]}}}`` (a rig.json works too; a bare
        ``[x, y, z]`` per name is accepted) or a 3D Slicer ``.mrk.json``; positions in the
        scan's own frame and units.
    expect_units : str, optional
        The scan's units; a file that states other units (a .mrk.json's
        ``coordinateUnits``, a rig.json's ``units``) is refused rather than misread.

    Returns
    -------
    dict of str to (3,) float64
        Landmark name -> position, in the scan's own frame and units.

    Raises
    ------
    ScanFileNotFound
        For a missing file.
    RigFileError
        For a file that is not such a landmark file, units other than ``expect_units``, or
        unknown landmark names.
    """
    path = Path(path)
    if not path.exists():
        raise ScanFileNotFound(f"landmark file not found: {path}")
    if path.name.endswith(".mrk.json"):
        from scanrig.io.markups import read_markups
        got = read_markups(path, expect_units=expect_units)
    else:
        try:
            doc = json.loads(path.read_text(encoding="utf-8"))
        except (UnicodeDecodeError, json.JSONDecodeError, OSError) as e:
            raise _fail(path, f"not valid JSON ({e.__class__.__name__})") from None
        if not isinstance(doc, dict) or not isinstance(doc.get("landmarks"), dict):
            raise _fail(path, 'expected {"landmarks": {name: {"position": [x, y, z]}}}')
        units = doc.get("units")
        if expect_units and isinstance(units, str) and units != expect_units:
            raise _fail(path, f"landmarks are in {units} but the scan is in {expect_units}: "
                              "give them in the scan's units")
        got = {}
        for n, v in doc["landmarks"].items():
            pos = v.get("position") if isinstance(v, dict) else v
            got[n] = _vec3(path, pos, f"landmark {n!r} position")
    unknown = sorted(set(got) - set(LANDMARK_NAMES))
    if unknown:
        raise _fail(path, f"unknown landmark names: {', '.join(unknown)} (expected names such "
                          "as left_elbow, right_knee)")
    return {k: np.asarray(v, dtype=np.float64) for k, v in got.items()}
