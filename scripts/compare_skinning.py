"""Time LBS playback frames of another revision's skinning module beside this tree's.

    python scripts/compare_skinning.py [--rev main] [--rounds 10] [--bench N] [SCAN]

Loads ``core/motion/skinning.py`` as it is at git revision REV (``git show``) as a module of
its own beside this tree's ``scanrig.motion.skinning``, rigs SCAN (default: the bundled
sample, as ``scanrig bench`` does), tiles its skin to 200K vertices
(``skinning.tiled_skin``) and poses the benchmark's 30 random frames with each module's
``SkinningPlan.apply(plan_order=True)`` into preallocated arrays, as playback does (each
with its own default threads).  In each round both pose the 30 frames, the order of the two
reversed every other round, so that the machine's other load weighs on them alike.  Prints
the largest difference between their frames (input order), then per module the median, 10th percentile
and fastest wall time of a frame and the median and 10th percentile CPU time (all threads),
and the load average.  With ``--bench N``, also runs each module's
``benchmark_skinning`` (what ``scanrig bench`` reports) N times in turn.
"""
from __future__ import annotations

import argparse
import importlib.util
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def load_revision(rev: str):
    """The skinning module of git revision ``rev``, loaded under its own name."""
    source = subprocess.run(["git", "-C", str(ROOT), "show", f"{rev}:core/motion/skinning.py"],
                            check=True, capture_output=True, text=True).stdout
    path = Path(tempfile.mkdtemp()) / f"skinning_{rev.replace('/', '_')}.py"
    path.write_text(source)
    spec = importlib.util.spec_from_file_location(path.stem, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[path.stem] = module             # its dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scan", nargs="?")
    ap.add_argument("--rev", default="main")
    ap.add_argument("--rounds", type=int, default=10)
    ap.add_argument("--bench", type=int, default=0)
    args = ap.parse_args()
    from scanrig import bench
    from scanrig.jobs import rig_scan
    from scanrig.motion import skinning
    modules = {args.rev: load_revision(args.rev), "this tree": skinning}
    rig = rig_scan(str(args.scan or bench.bench_scans()[0]))
    v, nrm, bones, weights = skinning.tiled_skin(rig, 200_000)
    mats = skinning.random_poses(rig, 30, 0)
    plans = {k: m.SkinningPlan.from_skin(bones, weights, v, nrm) for k, m in modules.items()}
    outs = {k: p.allocate() for k, p in plans.items()}
    (rev_v, rev_n), (new_v, new_n) = outs.values()
    diff = 0.0
    for m in mats:                       # in the input order: the plans' orders may differ
        for k, p in plans.items():
            p.apply(m, out=outs[k])
        diff = max(diff, float(np.abs(rev_v - new_v).max()), float(np.abs(rev_n - new_n).max()))
    wall = {k: [] for k in plans}
    cpu = {k: [] for k in plans}
    load = [os.getloadavg()[0]]
    for i in range(args.rounds):
        for k in (list(plans) if i % 2 else list(plans)[::-1]):
            for m in mats:
                t, c = time.perf_counter(), time.process_time()
                plans[k].apply(m, out=outs[k], plan_order=True)
                cpu[k].append(time.process_time() - c)
                wall[k].append(time.perf_counter() - t)
    load.append(os.getloadavg()[0])
    print(f"{len(v)} vertices; frames differ by at most {diff:.2g}; load average "
          f"{load[0]:.2f} -> {load[1]:.2f}; {args.rounds} rounds of {len(mats)} frames")
    print("| skinning.py | wall median ms | wall p10 ms | fastest ms | "
          "CPU median ms | CPU p10 ms |")
    print("|---|---|---|---|---|---|")
    for k, x in wall.items():
        x, c = 1e3 * np.array(x), 1e3 * np.array(cpu[k])
        print(f"| {k} | {np.median(x):.3f} | {np.percentile(x, 10):.3f} | "
              f"{x.min():.3f} | {np.median(c):.3f} | {np.percentile(c, 10):.3f} |")
    for i in range(args.bench):
        for k in (list(modules) if i % 2 == 0 else list(modules)[::-1]):
            r = modules[k].benchmark_skinning(rig)
            print(f"benchmark_skinning, {k}: lbs_ms {r['lbs_ms']:.3f} "
                  f"({r['lbs_vertices_per_s'] / 1e6:.1f} M vertices/s), CPU {r['lbs_cpu_ms']:.3f}, "
                  f"best frame {r['lbs_best_ms']:.3f}; load {r['load_average']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
