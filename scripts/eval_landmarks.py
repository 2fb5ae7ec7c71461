#!/usr/bin/env python3
"""Landmark detection against the operator's clicks (../shared/tools/make_landmarks.py).

Usage: scripts/eval_landmarks.py [SCAN.ply ...] [--per-scan] [--json OUT.json]

For every scan (default: every ``../shared/scans/*.ply`` and the sample), runs detection
(load, normalise, :func:`scanrig.rigging.landmarks.analyse_body`) and compares each detected
landmark with the position ``make_landmarks.py`` gives, in the internal frame (metres,
+Y up): the distance, and separately the height difference (detected minus clicked, along
+Y).  Prints per scan the landmarks over 30 mm and the missing ones (with --per-scan, every
landmark), then per landmark the median / p95 / max of the distance and the median absolute
height difference, the number found, and the median confidence of the landmarks within and
beyond 30 mm (confidence should be low where the error is large).
"""
from __future__ import annotations

import argparse
import importlib.util
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared"


def _make_landmarks_module():
    spec = importlib.util.spec_from_file_location("make_landmarks",
                                                  SHARED / "tools" / "make_landmarks.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def default_scans() -> list[Path]:
    return sorted((SHARED / "scans").glob("*.ply")) + sorted((SHARED / "sample").glob("*.ply"))


def detect(path: Path):
    """(NormalizedScan, BodyAnalysis or the error raised, seconds for analyse_body)."""
    from scanrig.io.mesh import load_mesh
    from scanrig.rigging.landmarks import analyse_body
    from scanrig.rigging.normalize import normalize_scan
    from scanrig.rigging.slicing import unique_edges
    v, f = load_mesh(path)
    ns = normalize_scan(v, f)
    body_faces = ns.faces[ns.kept[ns.faces].all(axis=1)]
    edges = unique_edges(body_faces)
    t0 = time.perf_counter()
    try:
        analysis = analyse_body(ns.vertices, edges, ns.kept, ns.height)
    except Exception as exc:                       # noqa: BLE001 - reported, not hidden
        analysis = exc
    return ns, analysis, time.perf_counter() - t0


def evaluate(paths: list[Path], *, per_scan: bool = False) -> dict:
    """name -> list of (scan, distance m, dy m, confidence); also 'missing' and 'refused'."""
    ml = _make_landmarks_module()
    rows: dict[str, list] = {}
    missing: dict[str, list] = {}
    refused: dict[str, str] = {}
    for path in paths:
        try:
            ns, analysis, dt = detect(path)
        except Exception as exc:                   # noqa: BLE001
            refused[path.stem] = f"{type(exc).__name__}: {exc}"
            print(f"{path.stem:28s} REFUSED by normalise: {exc}")
            continue
        if isinstance(analysis, Exception):
            refused[path.stem] = f"{type(analysis).__name__}: {analysis}"
            print(f"{path.stem:28s} REFUSED by detection: {analysis}")
            continue
        ref = ml.landmarks(str(path))
        bad = []
        for name, d in ref.items():
            truth = ns.frame.to_internal(np.asarray(d["position"], float))
            lm = analysis.landmarks.get(name)
            if lm is None:
                continue
            p = np.asarray(lm.position, float)
            dist = float(np.linalg.norm(p - truth))
            dy = float(p[1] - truth[1])
            rows.setdefault(name, []).append((path.stem, dist, dy, float(lm.confidence)))
            if per_scan or dist > 0.03:
                bad.append(f"{name} {dist * 1000:.0f}mm(dy {dy * 1000:+.0f}, "
                           f"c {lm.confidence:.2f})")
        miss = dict(getattr(analysis, "missing", {}) or {})
        for name, why in miss.items():
            missing.setdefault(name, []).append(path.stem)
        print(f"{path.stem:28s} {dt:5.2f}s  off>30mm: {', '.join(bad) or '-'}")
        if miss:
            print(f"{'':28s} missing: " + "; ".join(f"{k} ({v})" for k, v in miss.items()))
    return {"rows": rows, "missing": missing, "refused": refused}


def summary(result: dict) -> str:
    rows, missing = result["rows"], result["missing"]
    out = [f"{'landmark':18s} {'n':>3s} {'miss':>4s} {'median':>7s} {'p95':>7s} {'max':>7s} "
           f"{'|dy|med':>7s} {'conf<=30':>8s} {'conf>30':>8s}"]
    names = sorted(set(rows) | set(missing))
    all_d = []
    for name in names:
        r = rows.get(name, [])
        d = np.array([x[1] for x in r]) * 1000
        dy = np.abs([x[2] for x in r]) * 1000
        c = np.array([x[3] for x in r])
        all_d.extend(d.tolist())
        good, bad = c[d <= 30], c[d > 30]
        fmt = lambda a: f"{np.median(a):8.2f}" if len(a) else f"{'-':>8s}"   # noqa: E731
        if len(d):
            out.append(f"{name:18s} {len(d):3d} {len(missing.get(name, [])):4d} "
                       f"{np.median(d):7.1f} {np.percentile(d, 95):7.1f} {d.max():7.1f} "
                       f"{np.median(dy):7.1f} {fmt(good)} {fmt(bad)}")
        else:
            out.append(f"{name:18s} {0:3d} {len(missing.get(name, [])):4d}")
    a = np.array(all_d)
    if a.size:
        out.append(f"{'ALL':18s} {a.size:3d} {sum(map(len, missing.values())):4d} "
                   f"{np.median(a):7.1f} {np.percentile(a, 95):7.1f} {a.max():7.1f}")
    out.append(f"refused: {len(result['refused'])}"
               + "".join(f"\n  {k}: {v}" for k, v in result["refused"].items()))
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scans", nargs="*", type=Path)
    ap.add_argument("--per-scan", action="store_true", help="print every landmark per scan")
    ap.add_argument("--json", type=Path, help="write the raw rows here")
    a = ap.parse_args(argv)
    res = evaluate(a.scans or default_scans(), per_scan=a.per_scan)
    print()
    print("distances in mm; dy = detected minus clicked height; conf = median confidence of "
          "the landmarks within / beyond 30 mm")
    print(summary(res))
    if a.json:
        a.json.write_text(json.dumps(res, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
