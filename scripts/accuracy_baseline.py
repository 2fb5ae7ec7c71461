#!/usr/bin/env python3
"""Write tests/data/accuracy_baseline.json: the measured joint accuracy of every shared scan
and the sample, automatic and with operator-placed landmarks, that the accuracy tests pin.

    python3 scripts/accuracy_baseline.py

Rerun it when the accuracy changes on purpose (and say why in the commit); the tests allow a
small margin over these figures, so a real regression fails them.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from eval_joints import EVAL, SHARED, TRUNK, evaluate, evaluate_auto  # noqa: E402

OUT = Path(__file__).resolve().parent.parent / "tests" / "data" / "accuracy_baseline.json"


def summary(errs: dict[str, float]) -> dict:
    ev = [errs[j] for j in EVAL]
    return {"median_mm": round(float(np.median(ev)), 1), "max_mm": round(float(max(ev)), 1),
            "worst": max(EVAL, key=lambda j: errs[j]),
            "trunk_median_mm": round(float(np.median([errs[j] for j in TRUNK])), 1)}


def main() -> None:
    scans = sorted((SHARED / "scans").glob("*.ply")) + [SHARED / "sample" / "sample_person.ply"]
    out = {}
    for scan in scans:
        row = {"operator": summary(evaluate(scan))}
        try:
            e = evaluate_auto(scan)
            e.pop("_warnings", None)
            row["auto"] = summary(e)
        except Exception as exc:        # an incomplete detection is a measured outcome too
            row["auto"] = {"incomplete": str(exc)}
        out[scan.stem] = row
        print(scan.stem, row)
    OUT.write_text(json.dumps(out, indent=1, sort_keys=True) + "\n")
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
