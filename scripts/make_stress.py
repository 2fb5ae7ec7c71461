#!/usr/bin/env python3
"""Stress scans: the shared reference scans (and any variants given) with the traits of real
scanner exports that make_heldout.py does not make, with their truth carried along.

    python3 scripts/make_stress.py OUT_DIR [--seed S] [--per-trait N] [--traits T,T]
                                   [--sources SCAN.ply ...]

Each trait is applied to ``--per-trait`` sources drawn (by the seed) from the shared scans and
the ``--sources`` given (e.g. make_heldout.py's variants).  The traits:

- ``noise``: Gaussian noise along the vertex normals, sigma 1-3 mm;
- ``hole_scalp``, ``hole_soles``, ``hole_armpits``, ``hole_crotch``, ``hole_random``: faces
  deleted in balls about the top of the head, under the feet, below both shoulders, between
  the thighs, or about 2-4 random surface points (unreferenced vertices dropped);
- ``soup_ply``, ``soup_stl``, ``stl_ascii``, ``obj``, ``ply_ascii``: the same mesh as an
  unwelded triangle soup (every triangle its own three vertices, as STL exports are) in a
  binary PLY, as binary STL, ASCII STL, OBJ and ASCII PLY;
- ``flip_all``, ``flip_random``: every face's winding reversed, or 30 % of them at random;
- ``dup_faces``: 10 % of the faces written twice (one copy reversed);
- ``fragments``: 20-120 loose specks (small icosahedra) about the head (hair) and in the
  scan's box (noise);
- ``crop_hand``, ``crop_toes``: one hand cut across its middle, or both feet's toes cut off in
  front of the balls of the feet (the scanner's volume);
- ``band_gap``: a band 0.015-0.025 of the stature wide lost right round one forearm or upper
  arm (where two sensors' fields meet): the hand, or the arm below, is a piece of its own;
- ``remesh15k``: decimated to about 15K triangles (fast_simplification's edge collapses,
  dense where curved, coarse on the flats);
- ``stature_1m``, ``stature_2m3``: scaled uniformly to 1.0 m and 2.3 m tall;
- ``tilt``: turned 3-6 degrees off vertical about a random horizontal axis.

Vertex-level traits keep the truth joints; rigid and scale ones move them with the body.
Writes NAME.EXT, NAME.truth.json (``stress`` says what was done) and NAME.labels.npy (per
vertex, -1 for added specks).  Nothing here is committed data: regenerate.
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

from make_heldout import body_frame  # noqa: E402

from scanrig.io.mesh import load_mesh, write_obj, write_ply, write_stl  # noqa: E402

TRAITS = ("noise", "hole_scalp", "hole_soles", "hole_armpits", "hole_crotch", "hole_random",
          "soup_ply", "soup_stl", "stl_ascii", "obj", "ply_ascii", "flip_all", "flip_random",
          "dup_faces", "fragments", "crop_hand", "crop_toes", "remesh15k", "stature_1m",
          "stature_2m3", "tilt", "band_gap")
#: (band_gap last: the traits draw from one random sequence, so the sets made before it was
#: added come out the same)


class Scan:
    """One scan in its own frame and units, with its truth and per-vertex labels."""

    def __init__(self, path: Path) -> None:
        self.truth = json.loads(path.with_name(path.stem + ".truth.json").read_text())
        lab = path.with_name(path.stem + ".labels.npy")
        self.V, self.F = load_mesh(path)
        self.labels = np.load(lab) if lab.exists() else np.full(len(self.V), -1, np.int8)
        R, m_per_unit = body_frame(self.truth)
        self.left, self.up, self.fwd = R
        self.mm = 0.001 / m_per_unit                  # one millimetre in the scan's units
        self.H = float(self.truth["height"])
        self.J = {k: np.asarray(v, float) for k, v in self.truth["joints"].items()}

    def height_of(self, P: np.ndarray) -> np.ndarray:
        return np.asarray(P) @ self.up


def vertex_normals(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """(n, 3) unit area-weighted vertex normals (0 for a vertex no face uses)."""
    fn = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    n = np.zeros_like(V)
    for k in range(3):
        np.add.at(n, F[:, k], fn)
    length = np.linalg.norm(n, axis=1, keepdims=True)
    return np.divide(n, length, out=np.zeros_like(n), where=length > 0)


def compact(V: np.ndarray, F: np.ndarray, labels: np.ndarray):
    """Drop the vertices no face uses."""
    used = np.unique(F)
    m = np.full(len(V), -1, np.int64)
    m[used] = np.arange(len(used))
    return V[used], m[F], labels[used]


def delete_balls(s: Scan, centres: list[np.ndarray], radius: float):
    """Delete every face with a vertex within ``radius`` of a centre (snapped to the surface)."""
    gone = np.zeros(len(s.V), bool)
    for c in centres:
        c = s.V[np.argmin(np.linalg.norm(s.V - c, axis=1))]
        gone |= np.linalg.norm(s.V - c, axis=1) < radius
    keep = ~gone[s.F].any(axis=1)
    return compact(s.V, s.F[keep], s.labels)


def icosahedron() -> tuple[np.ndarray, np.ndarray]:
    t = (1 + 5 ** 0.5) / 2
    V = np.array([[-1, t, 0], [1, t, 0], [-1, -t, 0], [1, -t, 0], [0, -1, t], [0, 1, t],
                  [0, -1, -t], [0, 1, -t], [t, 0, -1], [t, 0, 1], [-t, 0, -1], [-t, 0, 1]],
                 float)
    F = np.array([[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9],
                  [5, 11, 4], [11, 10, 2], [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2],
                  [3, 2, 6], [3, 6, 8], [3, 8, 9], [4, 9, 5], [2, 4, 11], [6, 2, 10],
                  [8, 6, 7], [9, 8, 1]])
    return V / np.linalg.norm(V[0]), F


def cut_beyond(V: np.ndarray, F: np.ndarray, labels: np.ndarray, point: np.ndarray,
               normal: np.ndarray, near: np.ndarray, reach: float):
    """Delete the faces with a vertex beyond the plane (point, normal) within ``reach`` of
    ``near`` (so a plane across one hand does not cut the other)."""
    beyond = ((V - point) @ normal > 0) & (np.linalg.norm(V - near, axis=1) < reach)
    keep = ~beyond[F].any(axis=1)
    return compact(V, F[keep], labels)


def crop_hand(V: np.ndarray, F: np.ndarray, labels: np.ndarray, joints: dict, side: str,
              height: float, past: float = 0.05):
    """One hand cut across its palm, as a scanner's volume crops it: the faces beyond the
    plane across the forearm's axis (elbow -> wrist joint) ``past`` x ``height`` past the
    wrist joint (the middle of the palm), within 0.2 ``height`` of it, deleted (the rim left
    open).

    V : (n, 3), F : (m, 3), labels : (n,) the scan; joints : name -> (3,) its truth joints
    (``{side}_hand``, ``{side}_lowerarm``), in the scan's frame and units, as is ``height``.
    Returns the cropped (V, F, labels), unreferenced vertices dropped."""
    wrist = np.asarray(joints[f"{side}_hand"], float)
    elbow = np.asarray(joints[f"{side}_lowerarm"], float)
    axis = (wrist - elbow) / np.linalg.norm(wrist - elbow)
    return cut_beyond(V, F, labels, wrist + axis * past * height, axis, wrist, 0.2 * height)


def band_gap(V: np.ndarray, F: np.ndarray, labels: np.ndarray, joints: dict, bone: str,
             fraction: float, width: float, height: float):
    """A band lost right round a limb: the faces with a vertex within ``width`` / 2 of the
    plane across the bone ``bone`` -> its child joint at ``fraction`` of its length, and
    within 0.08 ``height`` of the bone's line (so only this limb is cut), deleted.  For an
    arm's ``{side}_lowerarm`` or ``{side}_upperarm``; ``width`` and ``height`` in the scan's
    units.  Also ``{side}_thigh`` and ``{side}_calf`` (a leg).  Returns (V, F, labels),
    unreferenced vertices dropped."""
    child = {"lowerarm": "hand", "upperarm": "lowerarm", "thigh": "calf",
             "calf": "foot"}[bone.split("_", 1)[1]]
    a = np.asarray(joints[bone], float)
    b = np.asarray(joints[f"{bone.split('_', 1)[0]}_{child}"], float)
    axis = (b - a) / np.linalg.norm(b - a)
    c = a + fraction * (b - a)
    h = (V - c) @ axis
    off = np.linalg.norm((V - c) - np.outer(h, axis), axis=1)
    gone = (np.abs(h) < 0.5 * width) & (off < 0.08 * height)
    keep = ~gone[F].any(axis=1)
    return compact(V, F[keep], labels)


def rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    a = axis / np.linalg.norm(axis)
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


def apply(trait: str, s: Scan, rng: np.random.Generator, out: Path, name: str) -> str:
    """Write ``name`` with ``trait`` applied to ``s``; returns the file name written."""
    V, F, lab, J = s.V, s.F, s.labels, dict(s.J)
    ext, how, info = ".ply", "binary", {}
    H, mm = s.H, s.mm
    if trait == "noise":
        sigma = rng.uniform(1, 3)
        V = V + vertex_normals(V, F) * rng.normal(0, sigma * mm, (len(V), 1))
        info["sigma_mm"] = sigma
    elif trait == "hole_scalp":
        V, F, lab = delete_balls(s, [J["head_top"]], 0.045 * H)
    elif trait == "hole_soles":
        floor = s.height_of(V).min()
        low = s.height_of(V) < floor + 12 * mm
        keep = ~low[F].all(axis=1)
        V, F, lab = compact(V, F[keep], lab)
    elif trait == "hole_armpits":
        cs = [J[f"{side}_upperarm"] - s.up * 0.05 * H + (J[f"{side}_shoulder"]
              - J[f"{side}_upperarm"]) * 0.4 for side in ("left", "right")]
        V, F, lab = delete_balls(s, cs, 0.03 * H)
    elif trait == "hole_crotch":
        c = (J["left_thigh"] + J["right_thigh"]) / 2 - s.up * 0.06 * H
        V, F, lab = delete_balls(s, [c], 0.03 * H)
    elif trait == "hole_random":
        k = int(rng.integers(2, 5))
        cs = [V[i] for i in rng.choice(len(V), k, replace=False)]
        r = rng.uniform(0.01, 0.025) * H
        V, F, lab = delete_balls(s, cs, r)
        info.update(patches=k, radius_mm=r / mm)
    elif trait in ("soup_ply", "soup_stl", "stl_ascii"):
        V, F, lab = V[F].reshape(-1, 3), np.arange(3 * len(F)).reshape(-1, 3), lab[F].ravel()
        if trait != "soup_ply":
            ext, how = ".stl", "binary" if trait == "soup_stl" else "ascii"
    elif trait == "obj":
        ext = ".obj"
    elif trait == "ply_ascii":
        how = "ascii"
    elif trait == "flip_all":
        F = F[:, ::-1]
    elif trait == "flip_random":
        F = F.copy()
        pick = rng.random(len(F)) < 0.3
        F[pick] = F[pick][:, ::-1]
    elif trait == "dup_faces":
        pick = rng.choice(len(F), len(F) // 10, replace=False)
        F = np.vstack([F, F[pick][:, ::-1]])
    elif trait == "fragments":
        iv, if_ = icosahedron()
        n = int(rng.integers(20, 120))
        lo, hi = V.min(axis=0), V.max(axis=0)
        hair = J["head_top"] + rng.normal(0, 0.03 * H, (n // 2, 3))
        noise = lo + rng.random((n - n // 2, 3)) * (hi - lo)
        centres = np.vstack([hair, noise])
        radii = rng.uniform(1, 6, len(centres)) * mm
        # a speck inside the body is no fragment: keep those at least 5 mm off the surface
        from scipy.spatial import cKDTree
        d, _ = cKDTree(V).query(centres)
        ok = d > radii + 5 * mm
        centres, radii = centres[ok], radii[ok]
        addV = (iv[None] * radii[:, None, None] + centres[:, None]).reshape(-1, 3)
        addF = (if_[None] + (len(V) + 12 * np.arange(len(centres)))[:, None, None]).reshape(-1, 3)
        V, F = np.vstack([V, addV]), np.vstack([F, addF])
        lab = np.concatenate([lab, np.full(len(addV), -1, lab.dtype)])
        info["fragments"] = len(centres)
    elif trait == "crop_hand":
        side = str(rng.choice(["left", "right"]))
        V, F, lab = crop_hand(V, F, lab, J, side, H)
        info["side"] = side
    elif trait == "band_gap":
        side = str(rng.choice(["left", "right"]))
        bone = f"{side}_{rng.choice(['lowerarm', 'upperarm'])}"
        frac, width = float(rng.uniform(0.3, 0.7)), float(rng.uniform(0.015, 0.025))
        V, F, lab = band_gap(V, F, lab, J, bone, frac, width * H, H)
        info.update(bone=bone, fraction=round(frac, 3), width=round(width, 4))
    elif trait == "crop_toes":
        for side in ("left", "right"):
            V, F, lab = cut_beyond(V, F, lab, J[f"{side}_toe"] + s.fwd * 5 * mm, s.fwd,
                                   J[f"{side}_toe"], 0.1 * H)
    elif trait == "remesh15k":
        import fast_simplification
        from scipy.spatial import cKDTree
        sv, sf = fast_simplification.simplify(V.astype(np.float32), F.astype(np.int32),
                                              target_count=15000)
        _, nearest = cKDTree(V).query(sv)
        V, F, lab = np.asarray(sv, float), np.asarray(sf, np.int64), lab[nearest]
    elif trait in ("stature_1m", "stature_2m3", "tilt"):
        floor_pt = J["hips"] - s.up * (s.height_of(J["hips"]) - s.height_of(V).min())
        if trait == "tilt":
            axis = np.cross(s.up, rng.normal(size=3))
            angle = np.radians(rng.uniform(3, 6))
            M = rotation(axis, angle)
            info["tilt_deg"] = float(np.degrees(angle))
        else:
            want = (1.0 if trait == "stature_1m" else 2.3) * mm * 1000.0
            M = np.eye(3) * (want / H)
            info["scale"] = float(want / H)

        def move(P):
            return (np.asarray(P, float) - floor_pt) @ M.T + floor_pt
        V = move(V)
        J = {k: move(v) for k, v in J.items()}
    else:
        raise ValueError(f"unknown trait {trait!r}")
    path = out / f"{name}{ext}"
    if ext == ".stl":
        write_stl(path, V, F, binary=how == "binary")
    elif ext == ".obj":
        write_obj(path, V, F)
    else:
        write_ply(path, V, F, binary=how == "binary")
    height = s.H * (info.get("scale", 1.0))
    truth = dict(s.truth, joints={k: [float(x) for x in v] for k, v in J.items()}, height=height,
                 stress={"trait": trait, "from": s.truth.get("name", ""), **info,
                         "vertices": len(V), "triangles": len(F)})
    (out / f"{name}.truth.json").write_text(json.dumps(truth))
    np.save(out / f"{name}.labels.npy", np.asarray(lab, np.int8))
    return path.name


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("out", type=Path, help="folder to write the stress scans to")
    ap.add_argument("--seed", type=int, default=21, help="random seed (default 21)")
    ap.add_argument("--per-trait", type=int, default=3,
                    help="sources each trait is applied to (default 3)")
    ap.add_argument("--traits", default=",".join(TRAITS),
                    help=f"comma-separated traits (default all: {', '.join(TRAITS)})")
    ap.add_argument("--sources", nargs="*", type=Path, default=[],
                    help="more source scans with NAME.truth.json beside them (e.g. "
                         "make_heldout.py's variants), drawn from with the shared scans")
    args = ap.parse_args(argv)
    traits = [t for t in args.traits.split(",") if t]
    bad = [t for t in traits if t not in TRAITS]
    if bad:
        print(f"make_stress: unknown trait(s) {', '.join(bad)}; known: {', '.join(TRAITS)}",
              file=sys.stderr)
        return 2
    pool = sorted((SHARED / "scans").glob("*.ply")) + list(args.sources)
    if not pool:
        print(f"make_stress: no source scans (none in {SHARED / 'scans'})", file=sys.stderr)
        return 1
    args.out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(args.seed)
    cache: dict[Path, Scan] = {}
    for trait in traits:
        for src in rng.choice(len(pool), min(args.per_trait, len(pool)), replace=False):
            path = pool[int(src)]
            if path not in cache:
                if len(cache) > 4:
                    cache.pop(next(iter(cache)))
                cache[path] = Scan(path)
            name = f"{trait}__{path.stem}"
            print(apply(trait, cache[path], rng, args.out, name))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
