#!/usr/bin/env python3
"""A horizontal band lost right round the whole body, as a ring scanner's seam between two
sensors' fields can lose one: is the scan still rigged, and does the QA say where it is wrong?

    python3 scripts/eval_seam_bands.py [SCAN.ply ...] [--fractions 0.25,0.35,...]
            [--width 0.01]

For each scan (default ../shared/scans/*.ply, NAME.truth.json beside it) and each height
(``--fractions`` x the stature above the scan's lowest point), deletes the faces with a
vertex within ``--width`` / 2 x the stature of that level, rigs the rest automatically (as
``scanrig rig`` does) and prints the worst evaluated joint and the QA's warning codes, or
what was missing or refused.  Then the count of rigs with an evaluated joint 50 mm or more
off, missing landmarks or refused, and how many of those the QA warned; and of the rigs
with every evaluated joint under 25 mm, how many carry a warning.  Nothing is fitted here.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
SHARED = ROOT.parent / "shared"
sys.path.insert(0, str(ROOT / "scripts"))

from eval_band_gaps import rig_banded, row_text  # noqa: E402
from make_stress import Scan, compact  # noqa: E402


def banded(s: Scan, fraction: float, width: float):
    """(V, F, labels) of ``s`` with the band at ``fraction`` x H above its lowest point,
    ``width`` x H high, deleted (unreferenced vertices dropped)."""
    h = s.height_of(s.V)
    level = h.min() + fraction * s.H
    gone = np.abs(h - level) < 0.5 * width * s.H
    return compact(s.V, s.F[~gone[s.F].any(axis=1)], s.labels)


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("scans", nargs="*", type=Path,
                    default=sorted((SHARED / "scans").glob("*.ply")),
                    help="scans with NAME.truth.json beside them (default the shared scans)")
    ap.add_argument("--fractions", default="0.25,0.35,0.45,0.55,0.65,0.75",
                    help="band heights, x stature above the lowest point")
    ap.add_argument("--width", type=float, default=0.01, help="band height, x stature")
    args = ap.parse_args(argv)
    fractions = [float(f) for f in args.fractions.split(",") if f]
    rows = []
    for path in args.scans:
        s = Scan(path)
        for f in fractions:
            V, F, _ = banded(s, f, args.width)
            row = {"scan": path.stem, "fraction": f, **rig_banded(V, F, s.truth)}
            row.pop("errors", None)
            rows.append(row)
            print(f"{path.stem:32s} {f:.2f}  {row_text(row)}", flush=True)
    done = [r for r in rows if "worst" in r]
    bad = [r for r in done if r["worst"] >= 50.0]
    good = [r for r in done if r["worst"] < 25.0]
    print(f"{len(rows)} rigs: refused {sum('error' in r for r in rows)}, landmarks missing "
          f"{sum(bool(r.get('missing')) for r in rows)}; an evaluated joint >= 50 mm "
          f"{len(bad)} (warned {sum(bool(r['warnings']) for r in bad)}); every evaluated joint "
          f"< 25 mm {len(good)} (warned {sum(bool(r['warnings']) for r in good)})")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
