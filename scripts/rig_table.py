#!/usr/bin/env python3
"""Rig scans with the ``scanrig rig`` command, one whole process per scan as a user runs it,
and tabulate exit code, first error line, QA warnings and joint errors against the truth.

    python3 scripts/rig_table.py SCAN... [-o DIR] [--save FILE.json] [--compare FILE.json]

For each scan (with NAME.truth.json beside it, as make_heldout.py and make_stress.py write):
the exit code, the first line on stderr, the rig's QA warning count, and the median / max
over the evaluated joints (limb joints, hips, neck, head; as eval_joints.py) with the worst
one; and the joints 50 mm or more off that no QA warning names a landmark of (the
landmarks each joint is placed from: docs/CONTRACTS.md).  ``--save`` keeps the per-joint
errors; ``--compare`` lists every joint that moved by more than 5 mm against a saved run,
and the exit codes that changed.
"""
from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from scanrig.frame import UNIT_METRES  # noqa: E402

EVAL = tuple(f"{s}_{p}" for s in ("left", "right")
             for p in ("upperarm", "lowerarm", "hand", "thigh", "calf", "foot")) + (
    "hips", "neck", "head")


def rig_one(scan: Path, out: Path) -> dict:
    """Run ``scanrig rig`` on one scan; its exit code, first error line and joint errors."""
    out.mkdir(parents=True, exist_ok=True)
    p = subprocess.run([sys.executable, "-m", "scanrig", "rig", str(scan), "-o", str(out)],
                       check=False, capture_output=True, text=True)
    err = [ln for ln in p.stderr.splitlines() if ln.strip()]
    first = next((ln for ln in err if "Error" in ln and not ln.startswith(" ")), err[0]
                 if err else "")
    row = {"scan": f"{scan.parent.name}/{scan.name}", "rc": p.returncode, "error": first[:160], "joints": {},
           "warnings": None}
    rig = out / f"{scan.stem}.rig.json"
    truth_path = scan.with_name(scan.stem + ".truth.json")
    if p.returncode == 0 and rig.exists() and truth_path.exists():
        r = json.loads(rig.read_text())
        t = json.loads(truth_path.read_text())
        mm = 1000.0 * UNIT_METRES[t["units"]]
        row["joints"] = {n: float(np.linalg.norm(np.asarray(r["joints"][n]["position"])
                                                 - np.asarray(t["joints"][n])) * mm)
                         for n in r["joints"] if n in t["joints"]}
        row["warnings"] = len(r.get("warnings", []))
        row["warned"] = sorted({n for w in r.get("warnings", []) for n in w.get("landmarks", [])})
        row["trait"] = t.get("stress", {}).get("trait", "heldout" if "heldout" in t else "")
    return row


def joint_landmarks() -> dict[str, set[str]]:
    """Joint -> the landmarks it is placed from (docs/CONTRACTS.md's table)."""
    out: dict[str, set[str]] = {}
    text = (ROOT / "docs" / "CONTRACTS.md").read_text()
    for name, joints in re.findall(r"^\| `(\w+)` \| ([^|]*) \|$", text, flags=re.M):
        for j in joints.split(","):
            out.setdefault(j.strip(), set()).add(name)
    return out


def unnamed(row: dict, uses: dict[str, set[str]]) -> list[str]:
    """The evaluated joints >= 50 mm off whose landmarks no QA warning names."""
    warned = set(row.get("warned", []))
    return [j for j in EVAL if row["joints"].get(j, 0) >= 50 and not uses.get(j, set()) & warned]


def line(row: dict) -> str:
    ev = {j: row["joints"][j] for j in EVAL if j in row["joints"]}
    if ev:
        worst = max(ev, key=ev.get)
        fig = (f"{np.median(list(ev.values())):6.1f} {ev[worst]:6.1f} {worst:15s} "
               f"w{row['warnings']}")
    else:
        fig = f"{'-':>6} {'-':>6} {'-':15s}   "
    return f"{row['scan']:56s} rc {row['rc']}  {fig}  {row['error']}"


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("scans", nargs="+", type=Path, help="scan files with truth beside them")
    ap.add_argument("-o", "--out", type=Path, default=Path("/tmp/rig_table"),
                    help="folder for the rigs (default /tmp/rig_table)")
    ap.add_argument("--save", type=Path, help="write the rows as JSON here")
    ap.add_argument("--compare", type=Path, help="a saved run to compare with")
    args = ap.parse_args(argv)
    rows = []
    print(f"{'scan':56s} rc    median    max worst           QA  first error line")
    for scan in args.scans:
        row = rig_one(scan, args.out / scan.parent.name / scan.stem)   # variants share names
        rows.append(row)
        print(line(row), flush=True)
    ev = [r["joints"][j] for r in rows for j in EVAL if j in r["joints"]]
    codes = {}
    for r in rows:
        codes[r["rc"]] = codes.get(r["rc"], 0) + 1
    print(f"\n{len(rows)} scans; exit codes {dict(sorted(codes.items()))}")
    if ev:
        over = sum(any(r["joints"].get(j, 0) >= 50 for j in EVAL) for r in rows)
        silent = sum(any(r["joints"].get(j, 0) >= 50 for j in EVAL) and not r["warnings"]
                     for r in rows)
        uses = joint_landmarks()
        blind = [f"{r['scan']} {j}" for r in rows for j in unnamed(r, uses)]
        print(f"evaluated joints: median {np.median(ev):.1f} p95 {np.percentile(ev, 95):.1f} "
              f"max {max(ev):.1f} mm; {over} rigs with a joint >= 50 mm ({silent} without a "
              f"QA warning; joints >= 50 mm no warning names a landmark of: "
              f"{', '.join(blind) or 'none'})")
    if args.save:
        args.save.write_text(json.dumps(rows, indent=1))
    if args.compare:
        old = {r["scan"]: r for r in json.loads(args.compare.read_text())}
        print(f"\nagainst {args.compare}: exit codes changed, joints moved > 5 mm")
        for r in rows:
            o = old.get(r["scan"])
            if o is None:
                continue
            if o["rc"] != r["rc"]:
                print(f"  {r['scan']}: exit {o['rc']} -> {r['rc']}")
            for j in EVAL + ("lowertrunk", "uppertrunk", "left_shoulder", "right_shoulder"):
                if j in r["joints"] and j in o["joints"] and \
                        abs(r["joints"][j] - o["joints"][j]) > 5:
                    print(f"  {r['scan']} {j}: {o['joints'][j]:.1f} -> {r['joints'][j]:.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
