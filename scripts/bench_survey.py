"""Scans per minute of a survey on a Dask LocalCluster of 1 and 2 worker processes.

    python scripts/bench_survey.py [--workers 1 2] [SCAN ...]

Without scans it rigs the twelve that tests/core/test_survey.py uses (../shared/scans and
the bundled sample). For each worker count it starts a LocalCluster (one thread a worker),
rigs the set into a fresh folder with ``scanrig.survey.run_survey``, then runs it again
(every scan skipped), and prints a Markdown table.
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TWELVE = ["adult_male", "adult_female", "child", "older_heavy_female", "tall_muscular_tpose",
          "thin_female_metres_yup", "male_floor_outliers_yaw30", "female_arms_close",
          "adult_male_dense", "male_hair_hole_seams", "male_coarse_25k_floor"]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scans", nargs="*")
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    args = ap.parse_args()
    from distributed import LocalCluster
    from scanrig.survey import RigOptions, expand_inputs, run_survey
    scans = expand_inputs(args.scans or [ROOT.parent / "shared" / "scans" / f"{n}.ply"
                                         for n in TWELVE]
                          + ([] if args.scans else [ROOT / "resources" / "sample_person.ply"]))
    print(f"{len(scans)} scans", file=sys.stderr)
    table = []
    for n in args.workers:
        with LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                          dashboard_address=":0") as cluster, \
                tempfile.TemporaryDirectory() as out:
            opts = RigOptions(out_dir=out)
            t0 = time.perf_counter()
            res = run_survey(scans, opts, scheduler=cluster.scheduler_address)
            rig_s = time.perf_counter() - t0
            t0 = time.perf_counter()
            again = run_survey(scans, opts, scheduler=cluster.scheduler_address)
            skip_s = time.perf_counter() - t0
            rigged = sum(r.status == "rigged" for r in res)
            skipped = sum(r.skipped for r in again)
            table.append((n, rigged, rig_s, 60 * rigged / rig_s, skipped, skip_s))
            print(f"{n} workers: {rigged} rigged in {rig_s:.1f} s, rerun skipped {skipped} in "
                  f"{skip_s:.1f} s", file=sys.stderr)
    print("| workers | scans rigged | wall time | scans/minute | rerun: skipped, wall time |")
    print("|---|---|---|---|---|")
    for n, rigged, rig_s, rate, skipped, skip_s in table:
        print(f"| {n} | {rigged} | {rig_s:.1f} s | {rate:.1f} | {skipped}, {skip_s:.1f} s |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
