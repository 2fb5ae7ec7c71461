#!/usr/bin/env python3
"""The chest section that places the uppertrunk joint: the contour piece the rig takes, and
the whole trunk's contour between the armpits where the scan split it (issue 9).

Where the arms lie against the trunk at chest height, no sensor sees the trunk's flanks and
the horizontal contour there falls apart into a front and a back arc; the rig's section
(the piece passing nearest the chest landmark, cut to the band between the armpits) is then
the front arc alone: open (coverage under ``OPEN_COVERAGE``), its centre from a circle fit,
its depth a third to a half of the chest's.  For each scan this prints, on the plane nearest
the chest landmark's height (the rig interpolates two planes; this looks at one):

- the pieces with points in the band, and the rig's piece: width, depth, coverage;
- the same with the band's other arcs joined (the pieces with at least half of their points
  in the band), where the rig's piece is open;
- the uppertrunk joint's error (mm, and its front-back part dz, + to the front) with each:
  the rule's base point and offset (``CONSTANTS.offset("uppertrunk")``) fed by that
  section;
- where the reference joint lies front to back, in units of the section's depth from its
  box centre: ``(ref_z - centre_z) / depth`` (the fitted offset's z is what the rule uses).

    python3 scripts/chest_sections.py [--auto] [SCAN.ply ...]

Without scans: the 20 shared scans and the sample.  ``--auto``: detected landmarks (as
``scanrig rig``), else the operator's (../shared/tools/make_landmarks.py).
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

from eval_joints import load_scan  # noqa: E402

from scanrig.rigging.sections import OPEN_COVERAGE, section_centre  # noqa: E402
from scanrig.rigging.skeleton import CONSTANTS, place_joints  # noqa: E402

UP = np.array([0.0, 1.0, 0.0])


def auto_scan(scan: Path):
    """(BodySurface, detected landmarks, reference joints), internal frame."""
    from scanrig.jobs import open_scan
    from scanrig.rigging.pipeline import landmarks_from_model
    truth = json.loads(scan.with_name(scan.stem + ".truth.json").read_text())
    model = open_scan(scan)
    lm = {k: np.asarray(v.position, float) for k, v in landmarks_from_model(model).items()}
    ref = {n: model.frame.to_internal(np.asarray(p, float)) for n, p in truth["joints"].items()}
    return model.body, lm, ref


def band_sections(body, landmarks: dict) -> dict:
    """The rig's chest piece and the band's arcs joined to it, on the plane nearest the chest
    landmark: {"pieces": n, "rig": (centre, w, d, cov), "arcs": (centre, w, d, cov)}."""
    chest = landmarks["chest"]
    lo, hi = sorted((landmarks["left_armpit"][0], landmarks["right_armpit"][0]))
    pts, pcs, _ = body.sections.plane_points(chest[1])
    inband = (pts[:, 0] >= lo) & (pts[:, 0] <= hi)
    ids, inv = np.unique(pcs, return_inverse=True)
    share = np.bincount(inv, weights=inband.astype(float), minlength=len(ids)) / np.bincount(
        inv, minlength=len(ids))
    d = np.where(inband, np.linalg.norm(pts - chest, axis=1), np.inf)
    own = inv[int(np.argmin(d))]
    rig = section_centre(pts[inband & (inv == own)], UP)
    arcs = rig
    if rig[3] < OPEN_COVERAGE:
        keep = share >= 0.5
        keep[own] = True
        joined = section_centre(pts[inband & keep[inv]], UP)
        if joined[3] > rig[3]:
            arcs = joined
    return {"pieces": int((np.bincount(inv, weights=inband.astype(float)) > 0).sum()),
            "rig": rig, "arcs": arcs}


def main(argv: list[str]) -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--auto", action="store_true", help="landmarks from detection")
    ap.add_argument("scans", nargs="*", type=Path,
                    help="scans with NAME.truth.json (default: ../shared/scans and the sample)")
    args = ap.parse_args(argv)
    auto = args.auto
    scans = args.scans or sorted((SHARED / "scans").glob("*.ply")) + [
        SHARED / "sample" / "sample_person.ply"]
    off = CONSTANTS.offset("uppertrunk")
    print(f"{'scan':28s} pieces | rig's piece: w     d     cov   err   dz  | band's arcs: w"
          f"     d     cov   err   dz  | (ref-centre)/depth")
    for scan in scans:
        if auto:
            body, L, ref = auto_scan(scan)
        else:
            _, body, L, ref = load_scan(scan)
        record: dict = {}
        place_joints(L, body, record=record)
        base = record["uppertrunk"][1]
        H = body.height
        s = band_sections(body, L)
        cells = []
        for key in ("rig", "arcs"):
            c, w, dep, cov = s[key]
            joint = np.array([base[0], base[1], c[2]]) + off * np.array([w, H, dep])
            e = (joint - ref["uppertrunk"]) * 1000.0
            cells.append(f"{w:.3f} {dep:.3f} {cov:.2f} {np.linalg.norm(e):5.1f} {e[2]:6.1f}")
        c, _, dep, _ = s["arcs"]
        print(f"{scan.stem[:28]:28s} {s['pieces']:6d} | {cells[0]:31s} | {cells[1]:31s} | "
              f"{(ref['uppertrunk'][2] - c[2]) / dep:6.3f}", flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
