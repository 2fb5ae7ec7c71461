#!/usr/bin/env python3
"""A band lost right round an arm: is the arm still found, and how far off are its joints?

    python3 scripts/eval_band_gaps.py [SCAN.ply ...]
            [--bones left_lowerarm,right_lowerarm,left_upperarm] [--widths 0.015,0.025]
            [--fraction 0.5] [--json OUT]

Cuts a band right round each bone of each scan given (default ../shared/scans/*.ply) as
make_stress.py's ``band_gap`` does (``--widths`` x the stature wide, at ``--fraction`` of the
bone's length; the hand, or the arm below, is then a piece of its own), rigs the scan
automatically (as ``scanrig rig`` does) and prints, per band: the landmarks detection left
missing (the scan would exit 4), the largest distance to the truth of that limb's three
joints (shoulder, elbow, wrist; or hip, knee, ankle for ``SIDE_thigh`` and ``SIDE_calf``),
the worst evaluated joint, and the QA's warning codes.
Then the counts: missing, an evaluated joint 50 mm or more off (and how many of those are
warned), and the rest, per bone kind.  Nothing is fitted here.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
SHARED = ROOT.parent / "shared"
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "scripts"))

from make_stress import Scan, band_gap  # noqa: E402

from scanrig.bench import EVAL_JOINTS, joint_errors  # noqa: E402
from scanrig.errors import ScanRigError  # noqa: E402
from scanrig.rigging.pipeline import (  # noqa: E402
    build_scan_model,
    landmarks_from_model,
    make_rig,
    solve_rig,
)

#: an evaluated joint this far off (mm) makes a rig bad (issue 9's QA line)
BAD_MM = 50.0
#: the joints of the limb a band round each bone kind cuts
LIMB_JOINTS = {"lowerarm": ("upperarm", "lowerarm", "hand"),
               "upperarm": ("upperarm", "lowerarm", "hand"),
               "thigh": ("thigh", "calf", "foot"), "calf": ("thigh", "calf", "foot")}


def rig_banded(V: np.ndarray, F: np.ndarray, truth: dict) -> dict:
    """Rig a scan automatically (as ``scanrig rig`` does) and measure it.

    Returns ``missing`` (the landmarks detection left out); when none is, ``errors`` (joint
    -> mm against ``truth``), ``worst_joint`` and ``worst`` (the worst evaluated joint) and
    ``warnings`` (the QA's codes); ``error`` (its first line) when the scan is refused.
    """
    row: dict = {}
    try:
        model = build_scan_model(V, F)
        row["missing"] = sorted(model.missing)
        if not model.missing:
            state, _, _ = solve_rig(model, landmarks_from_model(model))
            rig = make_rig(model, state)
            e = joint_errors(rig, truth)
            worst = max(EVAL_JOINTS, key=lambda j: e[j])
            row.update(errors=e, worst_joint=worst, worst=e[worst],
                       warnings=sorted({w.code for w in rig.warnings}))
    except ScanRigError as exc:
        row["error"] = str(exc).splitlines()[0]
    return row


def row_text(row: dict, lead: str = "") -> str:
    """A rig_banded row as the eval scripts print it after its tag: refused, the landmarks
    missing, or ``lead`` then the worst evaluated joint and the QA's warning codes."""
    if "error" in row:
        return f"refused: {row['error']}"
    if row["missing"]:
        return f"missing {', '.join(row['missing'])}"
    return (f"{lead}worst {row['worst_joint']} {row['worst']:.1f} mm  warned "
            f"{', '.join(row['warnings']) or '-'}")


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("scans", nargs="*", type=Path,
                    default=sorted((SHARED / "scans").glob("*.ply")),
                    help="scans with NAME.truth.json beside them (default the shared scans)")
    ap.add_argument("--bones", default="left_lowerarm,right_lowerarm,left_upperarm",
                    help="bones to cut round (SIDE_lowerarm or SIDE_upperarm)")
    ap.add_argument("--widths", default="0.015,0.025",
                    help="band widths, x stature (default 0.015,0.025)")
    ap.add_argument("--fraction", type=float, default=0.5,
                    help="where along the bone the band is (default 0.5)")
    ap.add_argument("--json", type=Path, help="write the rows to this file too")
    args = ap.parse_args(argv)
    bones = [b for b in args.bones.split(",") if b]
    widths = [float(w) for w in args.widths.split(",") if w]
    rows = []
    for path in args.scans:
        s = Scan(path)
        for bone in bones:
            side, kind = bone.split("_", 1)
            for width in widths:
                V, F, _ = band_gap(s.V, s.F, s.labels, s.J, bone, args.fraction, width * s.H,
                                   s.H)
                row = {"scan": path.stem, "bone": bone, "width": width,
                       **rig_banded(V, F, s.truth)}
                e = row.pop("errors", None)
                if e is not None:
                    row["arm"] = max(e[f"{side}_{j}"] for j in LIMB_JOINTS[kind])
                rows.append(row)
                lead = f"arm {row['arm']:6.1f}  " if "arm" in row else ""
                print(f"{path.stem:32s} {bone:15s} {width:.3f}  {row_text(row, lead)}",
                      flush=True)
    for kind in LIMB_JOINTS:
        rr = [r for r in rows if r["bone"].endswith(kind)]
        if not rr:
            continue
        done = [r for r in rr if "worst" in r]
        bad = [r for r in done if r["worst"] >= BAD_MM]
        arm = np.array([r["arm"] for r in done if r["worst"] < BAD_MM])
        warned = sum(bool(r["warnings"]) for r in bad)
        print(f"{kind}: {len(rr)} bands; missing or refused {len(rr) - len(done)}; an evaluated "
              f"joint >= {BAD_MM:.0f} mm {len(bad)} (warned {warned}); within "
              f"{len(done) - len(bad)}" +
              (f" (their limb's joints median {np.median(arm):.1f}, max {arm.max():.1f} mm)"
               if arm.size else ""))
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
