#!/usr/bin/env python3
"""How far a raised arm drags the trunk's side with it: the web below the armpit (issue 10).

For one scan and one side, rigged by ``scanrig.jobs.rig_scan`` (automatic landmarks), it
prints three figures of the rig's trunk-region vertices (hips, lower and upper trunk) on
that side of the body:

- ``weight by depth``: the mean weight of that arm's bones (upper arm, forearm, hand) on
  them, by depth below the upper arm's joint, in bands of 5 cm (scaled by the body's height
  over 1.75 m);
- ``weight by hops``: the same on those more than 10 cm (scaled) below the joint, by how
  many mesh edges separate them from that arm's chain (clavicle, upper arm, forearm and
  hand regions): the ramp the weights take down the trunk's side from the armpit;
- ``drag``: at one frame of the CMU walk, by the same depth bands, the distance (mm; mean,
  90th percentile, max) between each vertex posed by the skin and posed with that arm's
  weights given to the upper trunk instead, with linear blend skinning and with optimized
  centres of rotation.  It is what the arm's weights move the trunk's side by: at frame 859
  of ../shared/motion/cmu_131_01_walk.bvh the right arm is raised 108-116 degrees.

``--skin`` takes the weights from a ``NAME.skin.npz`` that ``scanrig rig`` wrote (another
version's, for a before/after on the same rig: joints and regions must be the same).

    python3 scripts/arm_web.py [SCAN.ply] [--side right] [--frame 859] [--skin OTHER.skin.npz]
"""
from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
SHARED = Path(os.environ.get("SCANRIG_SHARED", ROOT.parent / "shared"))
sys.path.insert(0, str(ROOT / "scripts"))

BANDS = (0.0, 0.05, 0.10, 0.15, 0.20)
HOPS = 16


def arm_bones(bones: np.ndarray, side: str) -> np.ndarray:
    """(n, k) bool: which of ``bones`` are ``side``'s upper arm, forearm or hand."""
    from scanrig.skeleton_def import JOINT_INDEX
    return np.isin(bones, [JOINT_INDEX[f"{side}_{p}"] for p in ("upperarm", "lowerarm", "hand")])


def hops_from(faces: np.ndarray, n: int, sources: np.ndarray, most: int) -> np.ndarray:
    """(n,) int the number of mesh edges from each vertex to the nearest of ``sources``
    (bool (n,)), -1 beyond ``most`` or unreachable."""
    from scipy.sparse.csgraph import dijkstra

    from scanrig.rigging.mapping import vertex_adjacency
    d = dijkstra(vertex_adjacency(n, faces), unweighted=True, min_only=True,
                 indices=np.flatnonzero(sources), limit=most + 0.5)
    return np.where(d <= most, d, -1).astype(np.int64)


def web_figures(rig, bones: np.ndarray, weights: np.ndarray, side: str, frame: int,
                motion: Path) -> dict:
    """The three figures (see the module docstring) of ``rig`` skinned by bones/weights.

    rig     : a Rig (``scanrig.jobs.rig_scan``): its vertices, faces, regions and skeleton
    bones, weights : (n, 4) int and (n, 4) float the skin to measure (the rig's, or another
                     version's on the same regions)
    side    : "left" or "right", the arm; frame : int, a frame of ``motion`` (a BVH file)
    Returns a dict: ``depth`` (list of band starts, m), ``weight`` (mean arm weight per
    band), ``hops`` (mean arm weight at 1..HOPS edges from the arm's chain), ``drag``
    (skinning -> per band (mean, p90, max) in mm).
    """
    from walk_creases import posed_frames

    from scanrig.skeleton_def import JOINT_INDEX
    V = rig.vertices
    region = np.asarray(rig.skin.region)
    scale = float(np.ptp(V[rig.kept, 1])) / 1.75
    joint = rig.joints[JOINT_INDEX[f"{side}_upperarm"]]
    depth = (joint[1] - V[:, 1]) / scale
    trunk = np.isin(region, [JOINT_INDEX[r] for r in ("hips", "lowertrunk", "uppertrunk")])
    mine = trunk & (np.sign(V[:, 0]) == np.sign(joint[0]))
    arm = arm_bones(bones, side)
    aw = np.where(arm, weights, 0.0).sum(axis=1)
    bands = [mine & (depth >= lo) & (depth < lo + 0.05) for lo in BANDS]
    chain = np.isin(region, [JOINT_INDEX[f"{side}_{p}"]
                             for p in ("shoulder", "upperarm", "lowerarm", "hand")])
    hop = hops_from(rig.faces[rig.kept[rig.faces].all(1)], len(V), chain, HOPS)
    below = mine & (depth > 0.10)
    out = {"depth": list(BANDS),
           "weight": [float(aw[m].mean()) if m.any() else float("nan") for m in bands],
           "hops": [float(aw[below & (hop == k)].mean()) if (below & (hop == k)).any()
                    else float("nan") for k in range(1, HOPS + 1)],
           "drag": {}}
    trunk_bones = np.where(arm, JOINT_INDEX["uppertrunk"], bones).astype(bones.dtype)
    for skinning in ("lbs", "cor"):
        posed = posed_frames(rig, bones, weights, [frame], motion, skinning)[0][0]
        rigid = posed_frames(rig, trunk_bones, weights, [frame], motion, skinning)[0][0]
        d = 1000.0 * np.linalg.norm(posed - rigid, axis=1)
        out["drag"][skinning] = [(float(d[m].mean()), float(np.percentile(d[m], 90)),
                                  float(d[m].max())) if m.any() else (float("nan"),) * 3
                                 for m in bands]
    return out


def main() -> None:
    """Print the figures of one scan (see the module docstring)."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("scan", nargs="?", type=Path, default=SHARED / "scans" / "adult_male.ply")
    p.add_argument("--side", choices=("left", "right"), default="right")
    p.add_argument("--frame", type=int, default=859)
    p.add_argument("--skin", type=Path, help="weights from this NAME.skin.npz instead")
    p.add_argument("--motion", type=Path, default=SHARED / "motion" / "cmu_131_01_walk.bvh")
    args = p.parse_args()
    sys.path.insert(0, str(ROOT))
    from scanrig.jobs import rig_scan
    rig = rig_scan(args.scan)
    if args.skin is not None:
        skin = np.load(args.skin)
        if not np.array_equal(skin["region"], np.asarray(rig.skin.region)):
            sys.exit(f"{args.skin}: its regions are not this rig's")
        bones, weights = skin["bones"], skin["weights"]
    else:
        bones, weights = np.asarray(rig.skin.bones), np.asarray(rig.skin.weights)
    f = web_figures(rig, bones, weights, args.side, args.frame, args.motion)
    label = f"{args.scan.stem} {args.side}" + (f" ({args.skin})" if args.skin else "")
    bands = [f"{lo * 100:.0f}-{lo * 100 + 5:.0f} cm" for lo in f["depth"]]
    print(f"{label}: arm weight on the trunk's side by depth below the shoulder joint")
    print("  " + "  ".join(f"{b}: {w:.3f}" for b, w in zip(bands, f["weight"])))
    print(f"{label}: the same more than 10 cm below it, by edges from the arm's chain")
    print("  " + " ".join(f"{k}:{w:.2f}" for k, w in enumerate(f["hops"], 1)))
    for skinning, rows in f["drag"].items():
        print(f"{label}: drag at frame {args.frame} ({skinning.upper()}), mm mean/p90/max")
        print("  " + "  ".join(f"{b}: {m:.0f}/{q:.0f}/{x:.0f}" for b, (m, q, x) in
                               zip(bands, rows)))


if __name__ == "__main__":
    main()
