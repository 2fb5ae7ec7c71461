#!/usr/bin/env python3
"""The missing-arm check's measure on scans: how far the body's two sides reach from its
midline (``scanrig.rigging.normalize.arm_side_ratio``), and where ARM_SIDE_RATIO lies.

    python3 scripts/arm_side_ratio.py [--refused SCAN ...] SCAN...

Prints each scan's ratio, measured without the check refusing anything, then the lowest
ratio of the bodies and the highest of the ``--refused`` scans (those that must be refused:
tests/corpus.py's one_arm.ply), and the midpoint between them.  With no scans: the shared
reference scans, and one_arm.ply made in a temporary folder as the refused one.
"""
from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
SHARED = ROOT.parent / "shared"
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

import scanrig.rigging.normalize as normalize  # noqa: E402
from scanrig.errors import ScanError  # noqa: E402
from scanrig.io.mesh import load_mesh  # noqa: E402


def ratio(scan: Path) -> float | None:
    """The scan's ratio, or None when normalisation refuses it before the arm check."""
    v, f = load_mesh(scan)
    check = normalize.check_body
    normalize.check_body = lambda s: None          # measure, never refuse
    try:
        return normalize.arm_side_ratio(normalize.normalize_scan(v, f))
    except ScanError:
        return None
    finally:
        normalize.check_body = check


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("scans", nargs="*", type=Path, help="bodies (default: ../shared/scans)")
    ap.add_argument("--refused", nargs="*", type=Path, default=None,
                    help="scans the check must refuse (default: one_arm.ply)")
    args = ap.parse_args(argv)
    bodies = args.scans or sorted((SHARED / "scans").glob("*.ply"))
    with tempfile.TemporaryDirectory() as tmp:
        refused = args.refused
        if refused is None:
            import corpus
            refused = [corpus.make_one_arm(Path(tmp))]
        got = {}
        for group, scans in (("body", bodies), ("refused", refused)):
            for scan in scans:
                r = ratio(scan)
                print(f"{group:8s} {scan.name:50s} {'not measured' if r is None else f'{r:.2f}'}")
                if r is not None:
                    got.setdefault(group, []).append(r)
    if "body" not in got or "refused" not in got:
        print("need a measured body and a measured refused scan", file=sys.stderr)
        return 1
    lo, hi = min(got["body"]), max(got["refused"])
    print(f"\nbodies {lo:.2f}-{max(got['body']):.2f} (median {np.median(got['body']):.2f}); "
          f"refused up to {hi:.2f}; midpoint {(lo + hi) / 2:.2f}; "
          f"ARM_SIDE_RATIO {normalize.ARM_SIDE_RATIO}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
