#!/usr/bin/env python3
"""QA recall: does every bad rig carry a warning, and how many good ones do?

Rigs every scan there is, and variants of them, then runs ``scanrig.rigging.qa.check_rig`` on each
rig and compares with the reference joints:

- the bundled sample and ``../shared/scans/*.ply``, each rigged twice: by detection (the
  landmarks detection could not place are taken from ``../shared/tools/make_landmarks.py``,
  as an operator would place them; a scan detection refuses outright is rigged from all of
  them, and listed) and from those 23 landmarks alone;
- held-out variants written to ``--work``: each scan re-proportioned (width, height and depth
  scaled independently by 0.85-1.25), turned about the vertical, re-expressed in other units
  and another up axis, with its truth and labels carried along;
- the held-out scans of ``scripts/make_heldout.py`` in ``--heldout`` (default /tmp/heldout,
  28 variants, some re-meshed to 18-40K triangles), rigged the same two ways;
- broken rigs: from each rig of the first kind, one landmark moved 8-15 cm along the surface
  (a geodesic distance on the simplified mesh) to a wrong place, the detected landmarks
  that read it following it (``pipeline.follow_placed``, as in the window and with
  ``--landmarks``), and the rig solved again.

A rig is *bad* when an evaluated joint (``scanrig.bench.EVAL_JOINTS``) is 50 mm or more off
its reference, *good* when every joint with a reference is under 25 mm.  The targets: every
bad rig warned, at most 10 % of the good ones.  Beside that literal figure the summary gives
the same with the leaf bones' tails counted (``LEAF_TAILS``: the toe tips, fingertips and the
head top, which the 19 joints do not include; the head's against the truth's own
``head_top``, the head bone's end; the truth's toes are the toes' bases and it has no
fingertips, so those tails are measured against the operator's click of their landmark,
make_landmarks.py): good only if the joints and the tails are under 25 mm, bad if a joint or
a tail is 50 mm or more off; it also prints how far the operator's rigs' clicked tails are
from the clicks (0 when the measure is sound).  Each rig belongs to the split of the scan it
was made from (``fit_qa_confidence.TRAIN_SOURCES``: the scans the calibrated confidences
were fitted on); the summary is printed for all rigs, the training part and the held-out
part.  ``--json`` keeps every rig's joint errors, warnings and landmark evidence, which
``scripts/fit_qa_confidence.py`` fits the calibrated confidences on.

Usage: python3 scripts/eval_qa.py [--work DIR] [--heldout DIR] [--variants N] [--broken N]
                                  [--seed S] [--only NAME,...] [--json OUT.json]
                                  [--keep-rigs DIR] [--recheck DIR]
Prints one line per rig and the summary; takes some minutes.
"""
from __future__ import annotations

import argparse
import json
import pickle
import subprocess
import sys
import tempfile
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared"
MAKE_LANDMARKS = SHARED / "tools" / "make_landmarks.py"

from fit_qa_confidence import split_of

from scanrig.bench import EVAL_JOINTS, joint_errors
from scanrig.errors import ScanRigError
from scanrig.frame import UNIT_METRES
from scanrig.io.rigfile import read_landmark_file
from scanrig.jobs import open_scan
from scanrig.rig import Landmark
from scanrig.rigging.pipeline import follow_placed, landmarks_from_model, make_rig, solve_rig
from scanrig.rigging.qa import EVIDENCE, check_rig, landmark_evidence
from scanrig.skeleton_def import BONE_TAIL, JOINT_INDEX, LANDMARK_NAMES

BAD_MM = 50.0
GOOD_MM = 25.0
#: the leaf bones, whose tail is a landmark (the toe tip, fingertip, head top), not a joint:
#: the truth's ``left_toe`` is the toe's base, so the tails are measured against where the
#: operator clicks that landmark (make_landmarks.py), beside the 19 joints
LEAF_TAILS: dict[str, str] = {j: t for j, t in BONE_TAIL.items() if t not in JOINT_INDEX}
#: the leaf bones whose end the truth holds itself (its ``head_top`` is the head bone's end,
#: where a clicked head top on an open crown lies on the hole's rim): measured against it
TRUTH_TAILS: dict[str, str] = {"head": "head_top"}
#: codes that come from detection's own doubts rather than from the rig's shape
CONFIDENCE_CODES = {"low_confidence", "missing_landmarks"}
UNITS = {"mm": 1000.0, "cm": 100.0, "m": 1.0}


@dataclass(frozen=True)
class Outcome:
    """One rig: where it came from (``source``: the shared scan it was made from; ``split``:
    "train" or "test"), its worst errors (mm), its warning codes; ``errors`` joint -> mm,
    ``warnings`` [{code, message, landmarks}], ``evidence`` landmark -> its evidence row
    (scanrig.rigging.qa.landmark_evidence) for the detected landmarks."""
    name: str
    kind: str
    eval_max: float
    worst: str
    all_max: float
    codes: tuple[str, ...]
    source: str = ""
    split: str = ""
    errors: dict = field(default_factory=dict)
    warnings: tuple = ()
    evidence: dict = field(default_factory=dict)
    tails: dict = field(default_factory=dict)

    @property
    def tail_max(self) -> float:
        """The worst leaf bone tail's distance (mm) to the operator's click (0 if unknown)."""
        return max(self.tails.values(), default=0.0)

    @property
    def bad(self) -> bool:
        return self.eval_max >= BAD_MM

    @property
    def bad_tails(self) -> bool:
        """Bad with the tails counted: an evaluated joint or a leaf tail >= BAD_MM off."""
        return self.bad or self.tail_max >= BAD_MM

    @property
    def good_tails(self) -> bool:
        """Good with the tails counted: every joint and every leaf tail < GOOD_MM off."""
        return self.good and self.tail_max < GOOD_MM

    @property
    def good(self) -> bool:
        return self.all_max < GOOD_MM

    @property
    def good_eval(self) -> bool:
        return self.eval_max < GOOD_MM


def base_scans(only: set[str] | None, heldout: Path | None = None) -> list[Path]:
    scans = sorted((ROOT / "resources").glob("*.ply"))
    if (SHARED / "scans").is_dir():
        scans += sorted((SHARED / "scans").glob("*.ply"))
    if heldout is not None and heldout.is_dir():
        scans += sorted(heldout.glob("*.ply"))
    scans = [s for s in scans if s.with_name(s.stem + ".truth.json").exists()]
    return [s for s in scans if not only or s.stem in only]


def source_of(truth: dict, name: str) -> str:
    """The shared scan a scan was made from (itself for a shared scan)."""
    spec = truth.get("spec", {})
    return (spec.get("variant", {}).get("of") or truth.get("heldout", {}).get("from")
            or truth.get("name") or name)


def truth_of(scan: Path) -> dict:
    return json.loads(scan.with_name(scan.stem + ".truth.json").read_text())


def landmark_file(scan: Path, work: Path) -> Path:
    out = work / f"{scan.stem}.landmarks.json"
    if not out.exists():
        subprocess.run([sys.executable, str(MAKE_LANDMARKS), str(scan), str(out)], check=True,
                       stdout=subprocess.DEVNULL)
    return out


def read_clicks(path: Path) -> dict[str, np.ndarray]:
    """A make_landmarks file's landmarks: name -> (3,) position, the scan's own frame."""
    doc = json.loads(path.read_text())
    return {k: np.asarray(v["position"], float) for k, v in doc["landmarks"].items()}


def tail_errors(rig, truth: dict, clicks: dict) -> dict[str, float]:
    """Each leaf bone's tail (LEAF_TAILS) -> its distance (mm) to the truth's own end of it
    (TRUTH_TAILS) or else to the operator's click of that landmark (``clicks``: name ->
    position in the scan's own frame and units)."""
    scale_mm = 1000.0 * UNIT_METRES[truth["units"]]
    out = {}
    for j, t in LEAF_TAILS.items():
        ref = truth["joints"].get(TRUTH_TAILS[j]) if j in TRUTH_TAILS else None
        ref = clicks.get(t) if ref is None else ref
        if ref is not None:
            out[j] = float(np.linalg.norm(rig.frame.to_source(rig.tails[JOINT_INDEX[j]])
                                          - np.asarray(ref, float)) * scale_mm)
    return out


def kept_clicks(kept: dict, work: Path) -> dict[str, np.ndarray]:
    """The operator's clicks for the scan of a ``--keep-rigs`` pickle: those it holds, else
    make_landmarks.py's on the scan, written again into ``work`` from the rig's vertices with
    its truth and its source scan's labels where the scan's file is gone (a variant's)."""
    if "clicks" in kept:
        return {k: np.asarray(v, float) for k, v in kept["clicks"].items()}
    rig = kept["rigs"][0][1]
    scan = Path(rig.source_file)
    if not all(scan.with_name(scan.stem + ext).exists()
               for ext in (".ply", ".truth.json", ".labels.npy")):
        name, truth = kept["name"], kept["truth"]
        of = source_of(truth, name)
        labels = [d / f"{of}.labels.npy" for d in (ROOT / "resources", SHARED / "scans")
                  if (d / f"{of}.labels.npy").exists()]
        if not labels:
            return {}
        scan = work / f"{name}.ply"
        write_ply(scan, rig.frame.to_source(rig.vertices), rig.faces)
        (work / f"{name}.truth.json").write_text(json.dumps(truth))
        np.save(work / f"{name}.labels.npy", np.load(labels[0]))
    return read_clicks(landmark_file(scan, work))


def _outcome(rig, truth: dict, name: str, kind: str, clicks: dict | None = None) -> Outcome:
    errors = joint_errors(rig, truth)
    worst = max(EVAL_JOINTS, key=lambda j: errors.get(j, 0.0))
    warnings = check_rig(rig)
    codes = tuple(sorted({w.code for w in warnings}))
    source = source_of(truth, name)
    evidence = {n: dict(zip(EVIDENCE, e.tolist())) for n, e in landmark_evidence(rig).items()}
    return Outcome(name, kind, errors.get(worst, 0.0), worst, max(errors.values()), codes,
                   source=source, split=split_of(source), errors=errors,
                   warnings=tuple(w.to_json() for w in warnings), evidence=evidence,
                   tails=tail_errors(rig, truth, clicks or {}))


# ---------------------------------------------------------------------------- variants


def write_ply(path: Path, vertices: np.ndarray, faces: np.ndarray) -> None:
    """Binary little-endian PLY: float32 x y z, uchar-int triangle lists."""
    head = (f"ply\nformat binary_little_endian 1.0\nelement vertex {len(vertices)}\n"
            "property float x\nproperty float y\nproperty float z\n"
            f"element face {len(faces)}\nproperty list uchar int vertex_indices\n"
            "end_header\n").encode()
    rec = np.zeros(len(faces), dtype=[("n", "u1"), ("i", "<i4", (3,))])
    rec["n"] = 3
    rec["i"] = faces
    path.write_bytes(head + np.asarray(vertices, "<f4").tobytes() + rec.tobytes())


def make_variant(scan: Path, frame, rng: np.random.Generator, work: Path, k: int) -> Path:
    """A re-proportioned, turned copy of ``scan`` in other units and up axis, with its
    truth and labels, written into ``work``; ``frame`` is the scan's internal frame."""
    from scanrig.io.mesh import load_mesh
    v, f = load_mesh(scan)
    truth = truth_of(scan)
    scale = rng.uniform(0.85, 1.25, 3)                      # width, height, depth
    stature = float(truth["height"]) / UNITS[truth["units"]]
    scale[1] = min(scale[1], 2.45 / stature)                # people of 1.0-2.4 m (issue 9)
    yaw = rng.uniform(0.0, 2 * np.pi)
    units = str(rng.choice([u for u in UNITS if u != truth["units"]]))
    up = "z" if truth.get("up", "y").lstrip("-") == "y" else "y"
    c, s = np.cos(yaw), np.sin(yaw)
    turn = np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    offset = rng.uniform(-0.4, 0.4, 3) * [1, 0, 1]

    def to_variant(p: np.ndarray) -> np.ndarray:
        q = (frame.to_internal(np.asarray(p, float)) * scale) @ turn.T + offset
        if up == "z":                                       # Z up, facing -Y (as the scans)
            q = np.stack([q[..., 0], -q[..., 2], q[..., 1]], axis=-1)
        return q * UNITS[units]

    name = f"{scan.stem}_v{k}"
    out = work / f"{name}.ply"
    write_ply(out, to_variant(v), f)
    joints = {n: to_variant(np.asarray(p, float)).tolist() for n, p in truth["joints"].items()}
    height = float(truth["height"]) / UNITS[truth["units"]] * scale[1] * UNITS[units]
    spec = dict(truth.get("spec", {}), variant={"of": scan.stem, "scale_xyz": scale.tolist(),
                                                "yaw_deg": float(np.degrees(yaw))})
    doc = dict(truth, units=units, up=up, height=height, joints=joints, spec=spec)
    (work / f"{name}.truth.json").write_text(json.dumps(doc))
    labels = scan.with_name(scan.stem + ".labels.npy")
    if labels.exists():
        np.save(work / f"{name}.labels.npy", np.load(labels))
    return out


# ---------------------------------------------------------------------------- rigging


def rig_from(model, given: dict | None):
    state, _, _ = solve_rig(model, landmarks_from_model(model, given))
    return make_rig(model, state), state


def given_landmarks(model, path: Path) -> dict:
    got = read_landmark_file(path, expect_units=model.frame.units)
    return {k: model.frame.to_internal(v) for k, v in got.items()}


def surface_graph(model) -> csr_matrix:
    V, F = model.simp_vertices, model.simp_faces
    e = np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]])
    w = np.linalg.norm(V[e[:, 0]] - V[e[:, 1]], axis=1)
    n = len(V)
    return csr_matrix((np.r_[w, w], (np.r_[e[:, 0], e[:, 1]], np.r_[e[:, 1], e[:, 0]])),
                      shape=(n, n))


def broken_rigs(model, state, n: int, rng: np.random.Generator, start: int):
    """``n`` rigs with one landmark each moved 8-15 cm along the surface; yields
    (landmark, distance m, rig)."""
    graph = surface_graph(model)
    V = model.simp_vertices
    for k in range(n):
        name = LANDMARK_NAMES[(start + k) % len(LANDMARK_NAMES)]
        p = state.landmarks[name].position
        src = int(np.argmin(np.linalg.norm(V - p, axis=1)))
        d = dijkstra(graph, indices=src, limit=0.16)
        cand = np.flatnonzero((d >= 0.08) & (d <= 0.15))
        if cand.size == 0:
            continue
        to = int(rng.choice(cand))
        lms = dict(state.landmarks)
        lms[name] = Landmark(model.closest_surface_point(V[to]), "manual", 1.0)
        # as the window and --landmarks take a placed landmark: the detected ones that
        # read it (the hips, waist, chest and neck) follow it
        lms = follow_placed(model, lms, frozenset({name}))
        try:
            new, _, _ = solve_rig(model, lms)
        except ScanRigError:
            continue
        yield name, float(d[to]), make_rig(model, new)


def evaluate(scan: Path, work: Path, *, broken: int, rng: np.random.Generator, start: int,
             report, keep: Path | None = None) -> tuple[list[Outcome], object]:
    """The outcomes of one scan's rigs, and the scan's frame (None if it does not open)."""
    try:
        model = open_scan(scan)
    except ScanRigError as e:
        report(f"{scan.stem:34s} SKIPPED: the scan does not open ({str(e)[:90]})")
        return [], None
    return _evaluate_model(scan, model, work, broken=broken, rng=rng, start=start,
                           report=report, keep=keep), model.frame


def _evaluate_model(scan: Path, model, work: Path, *, broken: int, rng: np.random.Generator,
                    start: int, report, keep: Path | None = None) -> list[Outcome]:
    truth = truth_of(scan)
    name = scan.stem
    out: list[Outcome] = []
    rigs: list = []
    clicks = read_clicks(landmark_file(scan, work))

    def outcome(rig, truth: dict, name: str, kind: str) -> Outcome:
        rigs.append((kind, rig))
        return _outcome(rig, truth, name, kind, clicks)

    try:
        return _rig_all(scan, model, work, truth, name, out, outcome, broken=broken, rng=rng,
                        start=start, report=report)
    finally:
        if keep is not None and rigs:
            # one pickle per scan: its rigs share the scan's arrays, so it holds them once
            with open(keep / f"{name}.rigs.pkl", "wb") as fh:
                pickle.dump({"name": name, "truth": truth, "rigs": rigs,
                             "clicks": {k: v.tolist() for k, v in clicks.items()}}, fh,
                            protocol=pickle.HIGHEST_PROTOCOL)


def _rig_all(scan: Path, model, work: Path, truth: dict, name: str, out: list, outcome, *,
             broken: int, rng: np.random.Generator, start: int, report) -> list[Outcome]:
    lm_file = landmark_file(scan, work)
    given = given_landmarks(model, lm_file)
    missing = dict(getattr(model, "missing", None) or {})
    try:
        # what detection could not place, the operator places (from make_landmarks)
        placed = {k: given[k] for k in missing if k in given} or None
        rig, base_state = rig_from(model, placed)
        kind = f"auto+{len(placed)} placed" if placed else "auto"
    except ScanRigError as e:
        report(f"{name:34s} detection refused ({str(e)[:70]}): landmarks from make_landmarks")
        try:
            rig, base_state = rig_from(model, given)
        except ScanRigError as e2:
            report(f"{name:34s} SKIPPED: even with all landmarks ({str(e2)[:80]})")
            return out
        kind = "auto->given"
    out.append(outcome(rig, truth, name, kind))
    report(_line(out[-1]))
    try:
        rig, _ = rig_from(model, given)
        out.append(outcome(rig, truth, name, "given"))
        report(_line(out[-1]))
    except ScanRigError as e:
        report(f"{name:34s} given landmarks refused: {str(e)[:80]}")
    for lm, dist, rig in broken_rigs(model, base_state, broken, rng, start):
        out.append(outcome(rig, truth, name, f"broken {lm} {dist * 100:.0f}cm"))
        report(_line(out[-1]))
    return out


def _line(o: Outcome) -> str:
    tag = "BAD " if o.bad else ("good" if o.good else ("ok  " if o.good_eval else "    "))
    miss = "  <- MISSED" if o.bad and not o.codes else ""
    miss_t = "  <- MISSED (tail)" if o.bad_tails and not o.bad and not o.codes else ""
    return (f"{o.name:34s} {o.kind:28s} {tag} {o.worst:15s} {o.eval_max:6.0f} mm  "
            f"all {o.all_max:5.0f}  tails {o.tail_max:5.0f}  {','.join(o.codes) or '-'}"
            f"{miss}{miss_t}")


def summary(results: list[Outcome]) -> dict:
    bad = [o for o in results if o.bad]
    good = [o for o in results if o.good]
    good_eval = [o for o in results if o.good_eval]
    bad_t = [o for o in results if o.bad_tails]
    good_t = [o for o in results if o.good_tails]
    given_t = [t for o in results if o.kind == "given" for j, t in o.tails.items()
               if j not in TRUTH_TAILS]
    codes: dict[str, int] = {}
    for o in results:
        for c in o.codes:
            codes[c] = codes.get(c, 0) + 1

    def by_shape(o: Outcome) -> bool:
        return bool(set(o.codes) - CONFIDENCE_CODES)

    return {
        "rigs": len(results),
        "bad": len(bad), "bad_warned": sum(bool(o.codes) for o in bad),
        "good": len(good), "good_warned": sum(bool(o.codes) for o in good),
        "bad_warned_by_shape": sum(by_shape(o) for o in bad),
        "good_warned_by_shape": sum(by_shape(o) for o in good),
        "good_eval": len(good_eval), "good_eval_warned": sum(bool(o.codes) for o in good_eval),
        "missed": [f"{o.name} ({o.kind}): {o.worst} {o.eval_max:.0f} mm" for o in bad
                   if not o.codes],
        "codes": dict(sorted(codes.items())),
        # the same with the leaf bones' tails counted (LEAF_TAILS against the operator's click)
        "bad_tails": len(bad_t), "bad_tails_warned": sum(bool(o.codes) for o in bad_t),
        "good_tails": len(good_t), "good_tails_warned": sum(bool(o.codes) for o in good_t),
        "missed_tails": [f"{o.name} ({o.kind}): {max(o.tails, key=o.tails.get)} "
                         f"{o.tail_max:.0f} mm" for o in bad_t if not o.codes],
        "given_tail_mm": {"median": float(np.median(given_t)) if given_t else 0.0,
                          "max": max(given_t, default=0.0)},
    }


def print_summary(s: dict, title: str) -> None:
    print(f"{title}: {s['rigs']} rigs")
    print(f"  bad (an evaluated joint >= {BAD_MM:.0f} mm): {s['bad']}, warned {s['bad_warned']}"
          f" (recall {s['bad_warned'] / max(s['bad'], 1):.0%})")
    print(f"  good (every joint < {GOOD_MM:.0f} mm): {s['good']}, warned {s['good_warned']}"
          f" ({s['good_warned'] / max(s['good'], 1):.0%})")
    print(f"  good on the evaluated joints (< {GOOD_MM:.0f} mm): {s['good_eval']}, warned "
          f"{s['good_eval_warned']} ({s['good_eval_warned'] / max(s['good_eval'], 1):.0%})")
    print(f"  by the rig's shape alone (not counting {', '.join(sorted(CONFIDENCE_CODES))}): "
          f"bad warned {s['bad_warned_by_shape']} of {s['bad']}, good warned "
          f"{s['good_warned_by_shape']} of {s['good']}")
    print("  missed:", "; ".join(s["missed"]) or "none")
    print(f"  with the leaf bones' tails counted (toe tips and fingertips against the "
          f"operator's click, the head top against the truth's): bad {s['bad_tails']}, "
          f"warned {s['bad_tails_warned']}; good {s['good_tails']}, warned "
          f"{s['good_tails_warned']} ({s['good_tails_warned'] / max(s['good_tails'], 1):.1%})")
    print(f"    missed: {'; '.join(s['missed_tails']) or 'none'}; the operator rigs' clicked "
          f"tails: median {s['given_tail_mm']['median']:.1f} mm, "
          f"max {s['given_tail_mm']['max']:.1f}")
    print("  rigs per warning code:", s["codes"])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--work", type=Path, default=None,
                    help="where variants and landmark files go (default: a temporary folder)")
    ap.add_argument("--heldout", type=Path, default=Path("/tmp/heldout"),
                    help="scripts/make_heldout.py's scans (default /tmp/heldout; skipped "
                         "with a note when absent)")
    ap.add_argument("--variants", type=int, default=1, help="held-out variants per scan")
    ap.add_argument("--broken", type=int, default=4, help="broken rigs per rig")
    ap.add_argument("--seed", type=int, default=9)
    ap.add_argument("--only", default="", help="comma-separated scan names")
    ap.add_argument("--json", type=Path, default=None, help="write every outcome here")
    ap.add_argument("--keep-rigs", type=Path, default=None,
                    help="also pickle every scan's rigs here (NAME.rigs.pkl), for --recheck")
    ap.add_argument("--recheck", type=Path, default=None,
                    help="rig nothing: run the QA again on the rigs --keep-rigs pickled here "
                         "(after a change to the QA alone; seconds a scan, not minutes)")
    args = ap.parse_args(argv)
    if args.keep_rigs is not None:
        args.keep_rigs.mkdir(parents=True, exist_ok=True)
    only = {s for s in args.only.split(",") if s} or None
    rng = np.random.default_rng(args.seed)
    tmp = None
    if args.work is None:
        tmp = tempfile.TemporaryDirectory(prefix="eval_qa_")
        work = Path(tmp.name)
    else:
        work = args.work
        work.mkdir(parents=True, exist_ok=True)
    if not args.heldout.is_dir():
        print(f"note: no held-out scans in {args.heldout} (python scripts/make_heldout.py "
              f"{args.heldout} writes them)")
    t0 = time.perf_counter()
    results: list[Outcome] = []
    start = 0

    def report(text: str) -> None:
        print(text, flush=True)

    for path in (sorted(args.recheck.glob("*.rigs.pkl")) if args.recheck else []):
        with open(path, "rb") as fh:
            kept = pickle.load(fh)
        if only and kept["name"] not in only:
            continue
        clicks = kept_clicks(kept, work)
        for kind, rig in kept["rigs"]:
            results.append(_outcome(rig, kept["truth"], kept["name"], kind, clicks))
            report(_line(results[-1]))
    for scan in ([] if args.recheck else base_scans(only, args.heldout)):
        got, frame = evaluate(scan, work, broken=args.broken, rng=rng, start=start,
                              report=report, keep=args.keep_rigs)
        results += got
        start += args.broken
        if scan.parent == args.heldout:
            continue                                # a held-out scan is a variant already
        for k in range(args.variants if frame is not None else 0):
            variant = make_variant(scan, frame, rng, work, k)
            got, _ = evaluate(variant, work, broken=args.broken, rng=rng, start=start,
                              report=report, keep=args.keep_rigs)
            results += got
            start += args.broken
    print(f"\n{len(results)} rigs in {time.perf_counter() - t0:.0f} s")
    s = summary(results)
    print_summary(s, "all rigs")
    parts = {}
    for split in ("train", "test"):
        parts[split] = summary([o for o in results if o.split == split])
        print_summary(parts[split], {"train": "training part (the scans the confidences were "
                                              "fitted on, and rigs made from them)",
                                     "test": "held-out part (scans left out of the fit, and "
                                             "rigs made from them)"}[split])
    if args.json:
        args.json.write_text(json.dumps({"summary": s, "splits": parts,
                                         "rigs": [asdict(o) for o in results]}, indent=1))
    if tmp is not None:
        tmp.cleanup()
    return 0


if __name__ == "__main__":
    sys.exit(main())
