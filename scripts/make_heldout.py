#!/usr/bin/env python3
"""Held-out test scans: the shared reference scans re-proportioned, turned, re-meshed and
exported in other units and up axes, with their truth and labels carried along.

    python3 scripts/make_heldout.py [OUT_DIR] [--count N] [--seed S]

Each variant scales the body independently in width, height and depth (0.85-1.2, in the
body's own frame from its truth joints; its stature kept within STATURE_M, 1.0-2.4 m), turns
it about the vertical, optionally decimates it to 18-40K triangles (coarse scanner meshes),
and writes it as binary PLY in mm, cm or m with Z or Y up.  It keeps the scan's traits
(touching thighs, arms against the body, parts, holes), so the variants are scans of the
same kinds that nothing was fitted on.  Writes
NAME.ply, NAME.truth.json (joints in the variant's frame and units) and NAME.labels.npy
(by nearest source vertex when re-meshed).  Nothing here is committed data: regenerate.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

ROOT = Path(__file__).resolve().parent.parent
SHARED = ROOT.parent / "shared"
UNITS = {"mm": 1000.0, "cm": 100.0, "m": 1.0}
#: the statures a variant may have (m): issue 9's range of bodies
STATURE_M = (1.0, 2.4)


def read_ply(path: Path) -> tuple[np.ndarray, np.ndarray]:
    sys.path.insert(0, str(ROOT))
    from scanrig.io.mesh import load_mesh
    return load_mesh(path)


def write_ply(path: Path, V: np.ndarray, F: np.ndarray) -> None:
    head = (f"ply\nformat binary_little_endian 1.0\nelement vertex {len(V)}\n"
            "property float x\nproperty float y\nproperty float z\n"
            f"element face {len(F)}\nproperty list uchar int vertex_indices\nend_header\n")
    faces = np.zeros(len(F), dtype=[("n", "u1"), ("i", "<i4", 3)])
    faces["n"] = 3
    faces["i"] = F
    path.write_bytes(head.encode() + V.astype("<f4").tobytes() + faces.tobytes())


def body_frame(truth: dict) -> tuple[np.ndarray, float]:
    """Rows: the body's left, up, forward axes in the scan's frame; metres per unit."""
    J = {k: np.asarray(v, float) for k, v in truth["joints"].items()}
    up = np.zeros(3)
    up["xyz".index(truth["up"])] = 1.0
    if (J["head"] - J["hips"]) @ up < 0:
        up = -up
    left = J["left_thigh"] - J["right_thigh"]
    left -= up * (left @ up)
    left /= np.linalg.norm(left)
    fwd = np.cross(left, up)
    return np.stack([left, up, fwd]), 1.0 / UNITS[truth["units"]]


def variant(scan: Path, rng: np.random.Generator, out: Path, name: str) -> None:
    truth = json.loads(scan.with_name(scan.stem + ".truth.json").read_text())
    labels = np.load(scan.with_name(scan.stem + ".labels.npy"))
    V, F = read_ply(scan)
    R, m_per_unit = body_frame(truth)
    origin = np.asarray(truth["joints"]["hips"], float)

    def to_body(P):
        return (np.asarray(P, float) - origin) @ R.T * m_per_unit

    scale = rng.uniform(0.85, 1.2, 3)
    # the stature kept within issue 9's range of bodies, 1.0-2.4 m (a 2.36 m scan scaled by
    # 1.2 is no person: the scan's units check refuses it, as it should)
    stature = float(truth["height"]) * m_per_unit
    scale[1] = np.clip(scale[1], STATURE_M[0] / stature, STATURE_M[1] / stature)
    yaw = rng.uniform(-np.pi, np.pi)
    c, s = np.cos(yaw), np.sin(yaw)
    turn = np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    units = rng.choice(list(UNITS))
    up = rng.choice(["y", "z"])
    # body frame (left, up, forward) -> output axes
    axes = np.eye(3) if up == "y" else np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]], float)

    def to_out(P):
        return (to_body(P) * scale) @ turn.T @ axes.T * UNITS[units]

    Vo = to_out(V)
    Fo = np.asarray(F)
    lab = labels
    if rng.random() < 0.4:
        import fast_simplification
        target = int(rng.uniform(18000, 40000))
        if len(Fo) > target * 1.2:
            sv, sf = fast_simplification.simplify(Vo.astype(np.float32), Fo.astype(np.int32),
                                                  target_count=target)
            _, nearest = cKDTree(Vo).query(sv)
            Vo, Fo, lab = np.asarray(sv, float), np.asarray(sf, np.int64), labels[nearest]
    joints = {k: [float(x) for x in to_out(np.asarray(v, float)[None])[0]]
              for k, v in truth["joints"].items()}
    t = dict(truth, units=str(units), up=str(up), joints=joints,
             height=float(truth["height"]) * scale[1] * m_per_unit * UNITS[units],
             heldout={"from": scan.stem, "scale_lr_ud_fb": [float(x) for x in scale],
                      "yaw_deg": float(np.degrees(yaw)), "triangles": int(len(Fo))})
    write_ply(out / f"{name}.ply", Vo, Fo)
    (out / f"{name}.truth.json").write_text(json.dumps(t))
    np.save(out / f"{name}.labels.npy", lab.astype(np.int8))


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("out", nargs="?", type=Path, default=Path("/tmp/scanrig_heldout"),
                    help="folder to write the variants to (default /tmp/scanrig_heldout)")
    ap.add_argument("--count", type=int, default=28, help="variants (default 28)")
    ap.add_argument("--seed", type=int, default=2026, help="random seed (default 2026)")
    args = ap.parse_args(argv)
    scans = sorted((SHARED / "scans").glob("*.ply"))
    if not scans:
        print(f"make_heldout: no reference scans in {SHARED / 'scans'}", file=sys.stderr)
        return 1
    out, count = args.out, args.count
    out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(args.seed)
    for i in range(count):
        scan = scans[i % len(scans)]
        name = f"heldout_{i:02d}_{scan.stem}"
        variant(scan, rng, out, name)
        print(name)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
