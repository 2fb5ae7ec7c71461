"""The ``scanrig`` command: ``rig``, ``animate`` and ``bench``.

Exit status: 0 all good, 2 bad input (one line on stderr, nothing written for that scan),
1 a bug (with its traceback, so it can be reported) or a survey scan that crashed its worker,
4 when no scan failed so but some are incomplete (a body whose landmarks detection could not
all place: one line naming them, nothing written; the window opens it), 3 with ``rig
--strict`` when every scan rigged but some rig carries QA warnings.
"""
from __future__ import annotations

import argparse
import errno
import os
import sys
import traceback
from pathlib import Path
from typing import TYPE_CHECKING, Callable, Sequence

from scanrig.errors import ScanRigError

if TYPE_CHECKING:                   # imported where used: `scanrig --help` stays light
    from scanrig.survey import RigOptions, ScanResult

__all__ = ["cmd_rig", "cmd_animate", "cmd_bench", "package_version", "build_parser", "main"]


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


def _bar(done: int, total: int, name: str) -> None:
    if not sys.stderr.isatty():
        return
    width = 30
    fill = int(width * done / max(total, 1))
    sys.stderr.write(f"\r[{'#' * fill}{'.' * (width - fill)}] {done}/{total} {name[:40]:<40}")
    sys.stderr.flush()


def _check_output_folder(out: str) -> None:
    """Refuse an output folder that is a file or cannot be created, before any scan is rigged.

    A missing folder is created to prove it can be, then removed again (the rig creates it
    when it writes), so a refused scan still leaves nothing behind.
    """
    path = Path(out)
    if path.is_dir():
        if not os.access(path, os.W_OK | os.X_OK):
            raise ScanRigError(f"cannot write into the output folder {out!r}: permission denied; "
                               "pass a folder you can write to with -o")
        return
    if path.exists():
        raise ScanRigError(f"the output folder {out!r} is a file; pass a folder with -o")
    missing = []
    p = path.absolute()
    while not p.exists():
        missing.append(p)
        p = p.parent
    try:
        for d in reversed(missing):
            d.mkdir()
    except OSError as exc:
        why = ("a file is in the way" if exc.errno in (errno.ENOTDIR, errno.EEXIST)
               else exc.strerror or str(exc))
        raise ScanRigError(f"cannot create the output folder {out!r}: {why}; pass a folder "
                           "you can write to with -o") from None
    finally:
        for d in missing:
            try:
                d.rmdir()
            except OSError:
                pass


class _InOrder:
    """Per-scan lines in input order, each as soon as every scan before it is done."""

    def __init__(self, emit: Callable[[ScanResult], None]) -> None:
        self._emit = emit
        self._waiting: dict[int, ScanResult] = {}
        self._next = 0

    def add(self, index: int, result: ScanResult) -> None:
        self._waiting[index] = result
        while self._next in self._waiting:
            self._emit(self._waiting.pop(self._next))
            self._next += 1


def _print_result(result: ScanResult, *, newline_first: bool) -> None:
    """The scan's line: ``rigged PATH (notes)`` or ``skipped: ...`` on stdout, else its one
    line on stderr. ``result.warnings`` holds the rig's QA warning lines (``code: message``)
    and ``result.warning_count`` their number, for a per-scan warning line."""
    if newline_first:
        sys.stderr.write("\r\033[K")
    if result.skipped:
        print(result.message)
    elif result.status == "rigged":
        print(f"rigged {result.message}")
    else:
        print(result.message, file=sys.stderr)
    sys.stdout.flush()


def _bug_result(scan: str, exc: BaseException) -> ScanResult:
    """A scan whose rig raised an unexpected exception: its traceback, then an error row."""
    from scanrig.survey import ScanResult
    traceback.print_exception(type(exc), exc, exc.__traceback__, file=sys.stderr)
    return ScanResult(scan, "error", f"{Path(scan).name}: {type(exc).__name__}: {exc}")


def _rig_local(scans: Sequence[str], options: RigOptions, jobs: int,
               on_result: Callable[[int, ScanResult], None]) -> None:
    from scanrig.survey import rig_one
    if jobs > 1 and len(scans) > 1:
        from concurrent.futures import ProcessPoolExecutor, as_completed
        with ProcessPoolExecutor(max_workers=min(jobs, len(scans))) as ex:
            futs = {ex.submit(rig_one, s, options): i for i, s in enumerate(scans)}
            for f in as_completed(futs):
                i = futs[f]
                try:
                    res = f.result()
                except Exception as exc:    # a bug in one scan: report it, rig the others
                    res = _bug_result(scans[i], exc)
                on_result(i, res)
        return
    from scanrig.machine import has_free_core
    for i, s in enumerate(scans):
        if len(scans) > 1:
            _bar(i, len(scans), Path(s).name)
        progress = _stage_bar(Path(s).name) if len(scans) == 1 else None
        try:
            # one scan at a time: its simplification runs on the other core if one is free
            res = rig_one(s, options, progress=progress, parallel=has_free_core())
        except Exception as exc:            # a bug in one scan: report it, rig the others
            res = _bug_result(s, exc)
        on_result(i, res)


def cmd_rig(args: argparse.Namespace) -> int:
    """``scanrig rig``: rig the scans, serially, in ``-j N`` processes or on a Dask cluster.

    Parameters
    ----------
    args : argparse.Namespace
        The ``rig`` subcommand's arguments (:func:`build_parser`).

    Returns
    -------
    int
        The exit status: 0 all rigged, 2 any refused, 1 any error (a bug or a crashed
        worker), 4 when none failed so but some are incomplete (landmarks detection could not
        place: an operator finishes them), 3 with --strict when all rigged but some with QA
        warnings.

    Raises
    ------
    ScanRigError
        For bad options (``-j`` below 1, ``--scheduler`` without ``-o``, ``--force``
        without ``--scheduler``, a bad ``--max-memory``), an unusable output folder, inputs
        with no scans, or two scans that would write the same outputs.
    """
    from scanrig.survey import RigOptions, check_output_names, expand_inputs, parse_size, run_survey
    if args.jobs < 1:
        raise ScanRigError(f"-j/--jobs must be 1 or more, got {args.jobs}")
    max_memory = parse_size(args.max_memory) if args.max_memory else None
    if args.scheduler and not args.output:
        raise ScanRigError("--scheduler needs -o DIR: a folder the workers can write to")
    if args.force and not args.scheduler:
        raise ScanRigError("--force applies to a survey (--scheduler); without it every scan "
                           "is rigged anyway")
    scans = expand_inputs(args.scans)
    if args.output:
        _check_output_folder(args.output)
        check_output_names(scans)
    options = RigOptions(out_dir=args.output, landmarks=args.landmarks, units=args.units,
                         up=args.up, lod=args.lod, max_memory=max_memory)
    results: list[ScanResult | None] = [None] * len(scans)
    tty = sys.stderr.isatty()
    printer = _InOrder(lambda r: _print_result(r, newline_first=tty))
    done = 0

    def on_result(i: int, res: ScanResult) -> None:
        nonlocal done
        done += 1
        results[i] = res
        printer.add(i, res)
        if len(scans) > 1:
            _bar(done, len(scans), res.name)

    if args.scheduler:
        run_survey(scans, options, scheduler=args.scheduler, force=args.force,
                   on_result=on_result)
    else:
        _rig_local(scans, options, args.jobs, on_result)
    if tty:
        sys.stderr.write("\n")
    got = [r for r in results if r is not None]
    failed = [r for r in got if r.status != "rigged"]
    waiting = [r for r in failed if r.status == "incomplete"]
    broken = [r for r in failed if r.status != "incomplete"]
    if len(scans) > 1:
        skipped = sum(r.skipped for r in got)
        print(f"{len(got) - len(failed)} of {len(scans)} scans rigged"
              + (f" ({skipped} up to date, not rigged again)" if skipped else "")
              + (f"; incomplete (landmarks to place, in scanrig-gui or with --landmarks): "
                 f"{', '.join(r.name for r in waiting)}" if waiting else "")
              + (f"; failed: {', '.join(r.name for r in broken)}" if broken else ""))
    if any(r.status == "error" for r in got):
        return 1
    if any(r.status == "refused" for r in got) or len(got) < len(scans):
        return 2
    if failed:                              # incomplete: bodies that wait for an operator
        return 4
    if args.strict and any(r.warning_count for r in got):
        return 3
    return 0


def cmd_animate(args: argparse.Namespace) -> int:
    """``scanrig animate``: put a BVH motion on a saved rig and write it.

    Parameters
    ----------
    args : argparse.Namespace
        The ``animate`` subcommand's arguments (:func:`build_parser`).

    Returns
    -------
    int
        0 (the path written is printed).

    Raises
    ------
    ScanRigError
        As :func:`scanrig.motion.animation.animate_command`.
    """
    from scanrig.motion.animation import animate_command
    out = animate_command(args.rig, args.motion, args.output, fps=args.fps,
                          joint_map=args.joint_map)
    print(f"wrote {out}")
    return 0


def cmd_bench(args: argparse.Namespace) -> int:
    """``scanrig bench``: time the stages and measure joint accuracy.

    Parameters
    ----------
    args : argparse.Namespace
        The ``bench`` subcommand's arguments (:func:`build_parser`).

    Returns
    -------
    int
        The benchmark's exit status.
    """
    from scanrig.bench import run_bench
    return run_bench(json_out=args.json, quick=args.quick, large=args.large, gui=args.gui)


def package_version() -> str:
    """The version ``scanrig --version`` prints.

    Returns
    -------
    str
        The installed distribution's version, or ``scanrig.__version__`` from a source tree.
    """
    from importlib.metadata import PackageNotFoundError, version
    try:
        return version("scanrig")
    except PackageNotFoundError:
        from scanrig import __version__
        return __version__


class _VersionAction(argparse.Action):
    """``--version``: reads the version only when asked (importlib.metadata is not free)."""

    def __init__(self, option_strings, dest=argparse.SUPPRESS, default=argparse.SUPPRESS,
                 help="print the version and exit"):
        super().__init__(option_strings, dest=dest, default=default, nargs=0, help=help)

    def __call__(self, parser, namespace, values, option_string=None):
        print(f"scanrig {package_version()}")
        parser.exit()


def build_parser() -> argparse.ArgumentParser:
    """The ``scanrig`` command line: ``--version``; the ``rig``, ``animate``, ``bench`` commands.

    Returns
    -------
    argparse.ArgumentParser
        Each subcommand's namespace carries its handler as ``func``.
    """
    p = argparse.ArgumentParser(prog="scanrig", description="Turn whole-body scans into "
                                "animatable rigs (Oliveira et al., WSCG 2003).")
    p.add_argument("--version", action=_VersionAction)
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("rig", help="rig one or more scans")
    r.add_argument("scans", nargs="+", metavar="SCAN", help="scan files, folders of scans, or "
                   "text files (.txt, .lst) listing scan paths one a line")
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
    r.add_argument("--scheduler", metavar="ADDRESS", help="rig on a Dask distributed cluster "
                   "(tcp://host:8786): the workers read the scans and write into -o DIR, which "
                   "they must reach; writes DIR/summary.csv and skips scans already rigged "
                   "(needs pip install \"scanrig[cluster]\")")
    r.add_argument("--force", action="store_true", help="with --scheduler: rig again the scans "
                   "whose outputs in DIR are complete")
    r.add_argument("--max-memory", metavar="SIZE", help="refuse, before reading it, a scan "
                   "whose rig would need more than SIZE (e.g. 2GB) above the process's own; "
                   "a survey task's default is its worker's memory limit")
    r.add_argument("--strict", action="store_true", help="exit 3 when every scan is rigged "
                   "but some rig has QA warnings")
    r.set_defaults(func=cmd_rig)
    a = sub.add_parser("animate", help="apply BVH motion capture to a rig")
    a.add_argument("rig", metavar="NAME.rig.json")
    a.add_argument("motion", metavar="MOTION.bvh")
    a.add_argument("-o", "--output", required=True, metavar="OUT.glb|OUT.bvh")
    a.add_argument("--fps", type=float, help="resample to this frame rate")
    a.add_argument("--joint-map", metavar="FILE", help="JSON {rig_joint: bvh_joint} for BVH "
                   "joints the name schemes do not recognise (null leaves a rig joint unmapped)")
    a.set_defaults(func=cmd_animate)
    b = sub.add_parser("bench", help="time the stages and measure joint accuracy")
    b.add_argument("--json", action="store_true", help="print JSON instead of tables")
    b.add_argument("--quick", action="store_true", help="bundled sample only")
    b.add_argument("--large", action="store_true", help="also the 2M-triangle case")
    b.add_argument("--gui", action="store_true", help="also the window: drag step to pixels "
                   "and playback frame rate (python -m scanrig_gui.bench_gui, under Xvfb)")
    b.set_defaults(func=cmd_bench)
    return p


def main(argv: list[str] | None = None) -> int:
    """Run the ``scanrig`` command.

    Parameters
    ----------
    argv : list of str, optional
        The arguments; ``sys.argv[1:]`` by default.

    Returns
    -------
    int
        The exit status: the subcommand's, 2 after a ScanRigError (its one line printed on
        stderr), 130 when interrupted.
    """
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
