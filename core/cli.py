"""The ``scanrig`` command: ``rig``, ``animate`` and ``bench``.

Exit status: 0 all good, 2 bad input (one line on stderr, nothing written for that scan),
1 a bug (with its traceback, so it can be reported).
"""
from __future__ import annotations

import argparse
import sys
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

from .errors import ScanRigError


def _stage_bar(name: str):
    """A progress callback drawing one line per scan on a terminal (None elsewhere)."""
    if not sys.stderr.isatty():
        return None

    def show(fraction: float, text: str) -> None:
        width = 30
        fill = int(width * max(0.0, min(1.0, fraction)))
        sys.stderr.write(f"\r{name[:30]:<30} [{'#' * fill}{'.' * (width - fill)}] {text[:30]:<30}")
        sys.stderr.flush()
    return show


def _rig_one(scan: str, out_dir: str | None, landmarks_file: str | None, units: str | None,
             up: str | None, lod: int | None, show_stages: bool = False) -> tuple[str, int, str]:
    """Rig one scan; returns (scan, status, message)."""
    from .pipeline import rig_scan
    from .rigfile import scan_stem
    from .session import save_outputs
    try:
        progress = _stage_bar(Path(scan).name) if show_stages else None
        rig = rig_scan(scan, units=units, up=up, landmarks=landmarks_file, progress=progress)
        if progress:
            progress(0.95, "writing")
        out = Path(out_dir) if out_dir else Path(scan).parent
        paths = save_outputs(rig, out, name=scan_stem(scan))
        if lod:
            from .gltf import write_glb
            write_glb(paths["glb"], rig, lod_triangles=lod)
        what = {"floor": "floor-plate", "specks": "stray-speck"}
        notes = [f"dropped {v} {what.get(k, k)} vertices" for k, v in rig.dropped.items() if v]
        low = [n for n, l in rig.landmarks.items() if l.confidence < 0.5 and l.source == "auto"]
        if low:
            notes.append(f"check {', '.join(low)} (low confidence)")
        note = f" ({'; '.join(notes)})" if notes else ""
        return scan, 0, f"{paths['rig']}{note}"
    except ScanRigError as e:
        return scan, 2, f"{Path(scan).name}: {e}"
    except MemoryError:
        return scan, 2, f"{Path(scan).name}: out of memory: the scan is too large for this machine"


def _bar(done: int, total: int, name: str) -> None:
    if not sys.stderr.isatty():
        return
    width = 30
    fill = int(width * done / max(total, 1))
    sys.stderr.write(f"\r[{'#' * fill}{'.' * (width - fill)}] {done}/{total} {name[:40]:<40}")
    sys.stderr.flush()


def cmd_rig(args: argparse.Namespace) -> int:
    scans = args.scans
    results = []
    if args.jobs > 1 and len(scans) > 1:
        with ProcessPoolExecutor(max_workers=args.jobs) as ex:
            futs = [ex.submit(_rig_one, s, args.output, args.landmarks, args.units, args.up,
                              args.lod) for s in scans]
            for i, f in enumerate(as_completed(futs), 1):
                results.append(f.result())
                _bar(i, len(scans), Path(results[-1][0]).name)
    else:
        for i, s in enumerate(scans, 1):
            if len(scans) > 1:
                _bar(i - 1, len(scans), Path(s).name)
            results.append(_rig_one(s, args.output, args.landmarks, args.units, args.up, args.lod,
                                    show_stages=len(scans) == 1))
            if len(scans) > 1:
                _bar(i, len(scans), Path(s).name)
    if sys.stderr.isatty():
        sys.stderr.write("\n")
    for scan, status, msg in results:
        if status == 0:
            print(f"rigged {msg}")
        else:
            print(msg, file=sys.stderr)
    failed = [r for r in results if r[1] != 0]
    if len(scans) > 1:
        print(f"{len(scans) - len(failed)} of {len(scans)} scans rigged"
              + (f"; failed: {', '.join(Path(r[0]).name for r in failed)}" if failed else ""))
    return 2 if failed else 0


def cmd_animate(args: argparse.Namespace) -> int:
    from .animation import animate_command
    out = animate_command(args.rig, args.motion, args.output, fps=args.fps,
                          skinning=args.skinning)
    print(f"wrote {out}")
    return 0


def cmd_bench(args: argparse.Namespace) -> int:
    from .bench import run_bench
    return run_bench(json_out=args.json, quick=args.quick, large=args.large)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="scanrig", description="Turn whole-body scans into "
                                "animatable rigs (Oliveira et al., WSCG 2003).")
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("rig", help="rig one or more scans")
    r.add_argument("scans", nargs="+", metavar="SCAN")
    r.add_argument("-o", "--output", metavar="DIR", help="output folder (default: beside each scan)")
    r.add_argument("--landmarks", metavar="FILE", help="landmarks placed by hand (JSON, rig.json "
                   "or 3D Slicer .mrk.json), in the scan's frame and units")
    r.add_argument("--units", choices=("mm", "cm", "m"), help="the scan's units (default: from "
                   "the body's height)")
    r.add_argument("--up", choices=("x", "y", "z", "-x", "-y", "-z"),
                   help="the scan's up axis (default: detected)")
    r.add_argument("-j", "--jobs", type=int, default=1, metavar="N", help="processes")
    r.add_argument("--lod", type=int, metavar="N", help="add a simplified mesh of about N "
                   "triangles to NAME.glb")
    r.set_defaults(func=cmd_rig)
    a = sub.add_parser("animate", help="apply BVH motion capture to a rig")
    a.add_argument("rig", metavar="NAME.rig.json")
    a.add_argument("motion", metavar="MOTION.bvh")
    a.add_argument("-o", "--output", required=True, metavar="OUT.glb|OUT.bvh")
    a.add_argument("--fps", type=float, help="resample to this frame rate")
    a.add_argument("--skinning", choices=("lbs", "dqs"), default="lbs")
    a.set_defaults(func=cmd_animate)
    b = sub.add_parser("bench", help="time the stages and measure joint accuracy")
    b.add_argument("--json", action="store_true", help="print JSON instead of tables")
    b.add_argument("--quick", action="store_true", help="bundled sample only")
    b.add_argument("--large", action="store_true", help="also the 2M-triangle case")
    b.set_defaults(func=cmd_bench)
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args))
    except ScanRigError as e:
        print(f"scanrig: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("scanrig: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
