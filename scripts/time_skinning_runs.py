"""Time LBS playback frames for several run counts on two threads (skinning._FRAME_JOBS).

    python scripts/time_skinning_runs.py [--runs 2 3 4 6 8 16] [--rounds 8] [SCAN]

Rigs SCAN (default: the bundled sample, as ``scanrig bench`` does), tiles its skin to 200K
vertices (``skinning.tiled_skin``) and poses the benchmark's 30 random frames with
``SkinningPlan.apply(plan_order=True)`` into preallocated arrays, as playback does.  Each
run count has its own plan; in every round each one poses the 30 frames on one thread, then
on two, the order of the variants reversed every other round so that the machine's other
load weighs on them alike.  Prints, per run count and thread count, the median and 10th
percentile wall time of a frame, the median CPU time (all threads) and the load average.
One thread always runs ``_RUNS_ONE_THREAD`` runs; it is printed as a control.
"""
from __future__ import annotations

import argparse
import os
import time

import numpy as np


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scan", nargs="?")
    ap.add_argument("--runs", type=int, nargs="+", default=[2, 3, 4, 6, 8, 16])
    ap.add_argument("--rounds", type=int, default=8)
    args = ap.parse_args()
    from scanrig import bench
    from scanrig.jobs import rig_scan
    from scanrig.motion import skinning as sk
    rig = rig_scan(str(args.scan or bench.bench_scans()[0]))
    v, nrm, bones, weights = sk.tiled_skin(rig, 200_000)
    mats = sk.random_poses(rig, 30, 0)
    plans = {r: sk.SkinningPlan.from_skin(bones, weights, v, nrm) for r in args.runs}
    outs = {r: p.allocate() for r, p in plans.items()}
    wall = {(r, t): [] for r in plans for t in (1, 2)}
    cpu = {(r, t): [] for r in plans for t in (1, 2)}
    load = [os.getloadavg()[0]]
    for i in range(args.rounds + 1):                      # round 0 warms up, untimed
        order = list(plans) if i % 2 else list(plans)[::-1]
        for threads in (1, 2):
            for r in order:
                sk._FRAME_JOBS = r
                for m in mats:
                    t, c = time.perf_counter(), time.process_time()
                    plans[r].apply(m, out=outs[r], plan_order=True, threads=threads)
                    if i:
                        cpu[r, threads].append(time.process_time() - c)
                        wall[r, threads].append(time.perf_counter() - t)
    load.append(os.getloadavg()[0])
    print(f"{len(v)} vertices, {plans[args.runs[0]].n_groups} groups, load average "
          f"{load[0]:.2f} -> {load[1]:.2f}")
    print("| runs | threads | wall median ms | wall p10 ms | CPU median ms | M vertices/s |")
    print("|---|---|---|---|---|---|")
    for (r, threads), x in sorted(wall.items(), key=lambda kv: (kv[0][1], kv[0][0])):
        w = 1e3 * np.median(x)
        print(f"| {r} | {threads} | {w:.3f} | "
              f"{1e3 * np.percentile(x, 10):.3f} | {1e3 * np.median(cpu[r, threads]):.3f} | "
              f"{len(v) / w / 1e3:.0f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
