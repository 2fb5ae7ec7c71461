"""Seams and walk deformation of scanrig's weights against Blender's bone heat.

    python3 scripts/weight_continuity.py [SCAN.ply ...] [--landmarks-from-truth] [--no-blender]
                                         [--json OUT.json] [--skin-out DIR]

For each scan (default: adult_male, adult_female, heavy_female_thighs_touch and
tall_muscular_tpose from ../shared/scans): rig it with scanrig, then give Blender the same
mesh (the body's kept vertices, in the same order) and the rig's own skeleton, and let it
weight the mesh by bone heat (scripts/blender_bone_heat.py, ``ARMATURE_AUTO``).  For both
sets of weights it prints

- seams: the share of mesh edges whose weight vector jumps by more than 0.25 (total
  variation, as ../shared/tools/weight_seams.py) and the 99.9th-percentile jump;
- the walk: the largest relative volume change of each limb region, shoulders included,
  over ../shared/motion/cmu_131_01_walk.bvh retargeted to the rig (60 sampled frames, LBS
  and DQS), measured as the benchmark does (:func:`scanrig.motion.skinning.limb_volume_change`).

The shared folder is $SCANRIG_SHARED, or ../shared beside the checkout.
``--landmarks-from-truth`` rigs with every landmark given, placed by
../shared/tools/make_landmarks.py (for scans whose automatic detection fails).

``--skin-out DIR`` also writes Blender's weights as skin files of the rig (the body piece's
vertices take them, any other vertex keeps scanrig's): DIR/NAME.blender.skin.npz as Blender
gave them, and DIR/NAME.blender_limited.skin.npz after scanrig's seam limit
(:func:`scanrig.rigging.weights.limit_jumps`, then four influences).  ``scripts/arm_web.py
--skin`` and ``scripts/walk_creases.py --skin`` pose the same rig with them.

``--fit-arm-along`` chooses :data:`scanrig.rigging.weights.ARM_ALONG` instead: for each candidate
ramp it reweights adult_male and adult_female (the fit set) and prints their seams and walk
volumes (LBS), picks the candidate with the smallest sum of the upper arms' volume change
among those whose 99.9th-percentile jump is no worse than the current constant's, and
reports the same figures on heavy_female_thighs_touch and tall_muscular_tpose (left out).

``--fit-seams`` chooses the seam limit's constants (:data:`scanrig.rigging.weights.SEAM_JUMP`,
``SEAM_TARGET``, ``SEAM_RELAX``, ``SEAM_STEPS``) the same way: the 99.9th-percentile jump of
each candidate on the fit set, the lowest chosen, then every candidate on the scans left out.
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("SCANRIG_SHARED", ROOT.parent / "shared"))
DEFAULT_SCANS = ("adult_male", "adult_female", "heavy_female_thighs_touch",
                 "tall_muscular_tpose")
WALK = SHARED / "motion" / "cmu_131_01_walk.bvh"
VOLUME_REGIONS = tuple(f"{s}_{p}" for s in ("left", "right")
                       for p in ("shoulder", "upperarm", "lowerarm", "thigh", "calf"))


def dense(bones: np.ndarray, weights: np.ndarray, n_bones: int = 19) -> np.ndarray:
    """(n, 19) weight matrix from (n, k) bones and weights."""
    out = np.zeros((len(bones), n_bones), dtype=np.float64)
    for k in range(bones.shape[1]):
        np.add.at(out, (np.arange(len(bones)), bones[:, k].astype(np.int64)), weights[:, k])
    return out


def top_influences(W: np.ndarray, k: int = 4) -> tuple[np.ndarray, np.ndarray]:
    """The k largest weights of each row of W (n, 19), renormalised, as (bones, weights)."""
    order = np.argsort(-W, axis=1, kind="stable")[:, :k]
    w = np.take_along_axis(W, order, 1)
    s = w.sum(1, keepdims=True)
    return order, np.where(s > 0, w / np.where(s > 0, s, 1.0), 0.0)


def seams(faces: np.ndarray, W: np.ndarray) -> dict:
    """Share of edges with a weight jump > 0.25 and the 99.9th-percentile jump."""
    e = np.unique(np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]],
                                          faces[:, [2, 0]]]), 1), axis=0)
    jump = np.abs(W[e[:, 0]] - W[e[:, 1]]).sum(1) / 2
    return {"edges": int(len(e)), "hard_pct": float((jump > 0.25).mean() * 100),
            "p999": float(np.percentile(jump, 99.9))}


def walk_volumes(rig, V: np.ndarray, faces: np.ndarray, region: np.ndarray,
                 W: np.ndarray, method: str = "lbs") -> dict:
    """Largest |relative volume change| of each VOLUME_REGIONS region over the walk, skinned
    by ``method`` ("lbs" or "dqs")."""
    from scanrig.geometry import vertex_normals
    from scanrig.io.bvh import read_bvh
    from scanrig.motion.retarget import retarget
    from scanrig.motion.skinning import SkinBinding, animation_transforms, limb_volume_change
    bones, weights = top_influences(W)
    bind = SkinBinding.build(V, vertex_normals(V, faces), bones, weights)
    mats = animation_transforms(retarget(read_bvh(WALK), rig), rig.joints)
    pick = np.linspace(0, len(mats) - 1, min(60, len(mats))).astype(int)
    posed = np.stack([getattr(bind, method)(mats[f])[0] for f in pick])
    ch = limb_volume_change(V, posed, faces, region, regions=VOLUME_REGIONS)
    return {k: float(np.nanmax(np.abs(v))) for k, v in ch.items()}


def bone_heat(V: np.ndarray, faces: np.ndarray, rig) -> np.ndarray:
    """Blender's bone heat weights (n, 19) for the mesh on the rig's skeleton."""
    from scanrig.skeleton_def import JOINT_NAMES, JOINT_PARENT_INDEX
    with tempfile.TemporaryDirectory() as tmp:
        src, dst = Path(tmp) / "in.npz", Path(tmp) / "out.npz"
        np.savez(src, vertices=V, faces=faces, joints=rig.joints, tails=rig.tails,
                 names=np.array(JOINT_NAMES), parents=np.array(JOINT_PARENT_INDEX))
        exe = shutil.which("blender") or "blender"
        # Blender's embedded Python takes its standard library from the first python3 on
        # PATH (a pyenv or venv one has no numpy for it): the system's PATH, no Python vars
        env = {k: v for k, v in os.environ.items()
               if not k.startswith(("PYENV", "PYTHON", "VIRTUAL_ENV", "CONDA"))}
        env["PATH"] = os.pathsep.join([os.path.dirname(exe), "/usr/bin", "/bin"])
        run = subprocess.run([exe, "-b", "--factory-startup", "--python",
                              str(ROOT / "scripts" / "blender_bone_heat.py"), "--",
                              str(src), str(dst)], capture_output=True, text=True,
                             timeout=1800, env=env)
        if not dst.exists():
            raise RuntimeError(f"blender failed: {run.stdout[-2000:]}{run.stderr[-2000:]}")
        for line in run.stdout.splitlines():
            if line.startswith("bone heat") or "Heat" in line:
                print("   ", line.strip())
        return np.load(dst)["weights"].astype(np.float64)


def write_skins(rig, kept: np.ndarray, W: np.ndarray, out: Path, stem: str) -> None:
    """Write ``W`` (the body piece's (k, 19) weights, at the rig's vertices ``kept``) as two
    skin files of ``rig`` (see the module docstring): as given, and seam-limited."""
    from scanrig.rigging.weights import capped_influences, limit_jumps
    full = dense(rig.skin.bones, rig.skin.weights)
    full[kept] = W
    full[~np.asarray(rig.kept)] = 0.0
    out.mkdir(parents=True, exist_ok=True)
    limited = limit_jumps(full, body_graph(rig))
    for tag, weights in (("blender", full), ("blender_limited", limited)):
        bones, w = capped_influences(weights)
        np.savez(out / f"{stem}.{tag}.skin.npz", bones=bones, weights=w,
                 region=np.asarray(rig.skin.region))
        print(f"    wrote {out / f'{stem}.{tag}.skin.npz'}")


def body_piece(rig) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The body's largest connected piece: Blender's heat solver fails on the whole mesh when
    a loose fragment sees no bone, so both weightings are compared on this piece.
    Returns its vertex indices into the rig (k,), its faces (m, 3) in those, the vertices
    (k, 3) and their regions (k,)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    body_faces = rig.faces[rig.kept[rig.faces].all(1)]
    n_all = len(rig.kept)
    e = np.concatenate([body_faces[:, [0, 1]], body_faces[:, [1, 2]]])
    _, comp = connected_components(coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])),
                                              shape=(n_all, n_all)), directed=False)
    used = np.zeros(n_all, dtype=bool)
    used[body_faces.ravel()] = True
    kept = np.flatnonzero(used & (comp == np.argmax(np.bincount(comp[used]))))
    remap = np.full(n_all, -1, dtype=np.int64)
    remap[kept] = np.arange(kept.size)
    faces = remap[rig.faces]
    faces = faces[(faces >= 0).all(1)]
    return kept, faces, np.asarray(rig.vertices[kept], dtype=np.float64), \
        np.asarray(rig.skin.region[kept])


def rig_for(scan: Path, from_truth: bool):
    from scanrig.jobs import rig_scan
    if not from_truth:
        return rig_scan(scan)
    with tempfile.TemporaryDirectory() as tmp:
        lm = Path(tmp) / "lm.json"
        subprocess.run([sys.executable, str(SHARED / "tools" / "make_landmarks.py"), str(scan),
                        str(lm)], check=True, capture_output=True)
        return rig_scan(scan, landmarks=lm)


FIT_SCANS = ("adult_male", "adult_female")
LEFT_OUT = ("heavy_female_thighs_touch", "tall_muscular_tpose")
ARM_ALONG_CANDIDATES = ((0.1, 0.3), (0.0, 0.3), (0.0, 0.4), (-0.1, 0.4), (-0.2, 0.4),
                        (-0.1, 0.5))


def body_graph(rig):
    """The vertex adjacency along the body's edges, as compute_skin limits seams on."""
    from scanrig.rigging.slicing import mesh_edges
    from scanrig.rigging.weights import vertex_graph
    return vertex_graph(mesh_edges(rig.faces[rig.kept[rig.faces].all(1)])[0], len(rig.vertices))


def reweighted(rig):
    """The rig's skin weights recomputed with the weights module's current constants."""
    from dataclasses import replace

    from scanrig.rigging.weights import blend_weights, planes_by_joint
    s = rig.skin
    bones, weights = blend_weights(rig.vertices, s.region, s.u.astype(np.float64), rig.joints,
                                   rig.tails, planes=planes_by_joint(rig.planes),
                                   graph=body_graph(rig))
    return replace(rig, skin=replace(s, bones=bones, weights=weights))


#: (SEAM_JUMP, SEAM_TARGET, SEAM_RELAX, SEAM_STEPS) candidates for --fit-seams
SEAM_CANDIDATES = ((0.08, 0.08, 1.0, 32), (0.08, 0.08, 1.5, 32), (0.08, 0.07, 1.5, 32),
                   (0.085, 0.07, 1.5, 32), (0.085, 0.075, 1.5, 32), (0.09, 0.07, 1.5, 32),
                   (0.085, 0.075, 1.5, 16), (0.085, 0.075, 1.8, 32))


def seam_figures(rigs: dict, candidate: tuple) -> dict:
    """99.9th-percentile jump and the limit's CPU ms of each rig with ``candidate``."""
    import time

    from scanrig.rigging.weights import (
        capped_influences,
        dense_weights,
        limit_jumps,
        planes_by_joint,
    )
    jump, target, relax, steps = candidate
    out = {}
    for name, rig in rigs.items():
        W = dense_weights(rig.vertices, rig.skin.region, rig.joints, rig.tails,
                          planes=planes_by_joint(rig.planes))
        t = time.process_time()
        W = limit_jumps(W, body_graph(rig), jump=jump, target=target, relax=relax, steps=steps)
        ms = 1e3 * (time.process_time() - t)
        kept, faces, _, _ = body_piece(rig)
        s = seams(faces, dense(*capped_influences(W[kept])))
        out[name] = {"p999": s["p999"], "hard_pct": s["hard_pct"], "cpu_ms": ms}
    return out


def fit_seams() -> int:
    """Choose the seam limit's constants on FIT_SCANS: the candidate with the lowest worst
    99.9th-percentile jump there (fewer steps first on a tie within 0.002), then report
    every candidate on LEFT_OUT."""
    rigs = {n: rig_for(SHARED / "scans" / f"{n}.ply", False) for n in FIT_SCANS + LEFT_OUT}

    def show(candidate, figures):
        print(f"  {str(candidate):<26} " + "  ".join(
            f"{n[:14]} p99.9 {f['p999']:.4f} hard {f['hard_pct']:.3f} % ({f['cpu_ms']:.0f} ms)"
            for n, f in figures.items()))

    print(f"fit on {', '.join(FIT_SCANS)} (jump, target, relax, steps):")
    scores = {}
    for c in SEAM_CANDIDATES:
        figures = seam_figures({n: rigs[n] for n in FIT_SCANS}, c)
        show(c, figures)
        scores[c] = max(f["p999"] for f in figures.values())
    low = min(scores.values())
    best = min((c for c in scores if scores[c] <= low + 0.002), key=lambda c: (c[3], scores[c]))
    print(f"chosen (SEAM_JUMP, SEAM_TARGET, SEAM_RELAX, SEAM_STEPS) = {best}")
    print(f"left out ({', '.join(LEFT_OUT)}):")
    for c in SEAM_CANDIDATES:
        show(c, seam_figures({n: rigs[n] for n in LEFT_OUT}, c))
    return 0


def step_budget(counts: list[int]) -> int:
    """The seam limit's 99.9th-percentile jump on FIT_SCANS and LEFT_OUT with each step
    budget in ``counts`` (the other constants as they are): where the figures stop changing,
    the limit has converged."""
    from scanrig.rigging.weights import SEAM_JUMP, SEAM_RELAX, SEAM_TARGET
    rigs = {n: rig_for(SHARED / "scans" / f"{n}.ply", False) for n in FIT_SCANS + LEFT_OUT}
    for steps in counts:
        figures = seam_figures(rigs, (SEAM_JUMP, SEAM_TARGET, SEAM_RELAX, steps))
        print(f"{steps:4d} steps  " + "  ".join(
            f"{n[:14]} p99.9 {f['p999']:.4f} ({f['cpu_ms']:.0f} ms)" for n, f in figures.items()),
            flush=True)
    return 0


def along_figures(rigs: dict, along: tuple[float, float]) -> dict:
    """Seams and LBS walk volume of each rig reweighted with ARM_ALONG = ``along``."""
    from unittest import mock

    from scanrig.rigging import weights
    out = {}
    with mock.patch.object(weights, "ARM_ALONG", along):
        for name, rig in rigs.items():
            r = reweighted(rig)
            kept, faces, V, region = body_piece(r)
            W = dense(r.skin.bones[kept], r.skin.weights[kept])
            out[name] = {"seams": seams(faces, W),
                         "lbs": walk_volumes(r, V, faces, region, W, "lbs")}
    return out


def fit_arm_along() -> int:
    rigs = {n: rig_for(SHARED / "scans" / f"{n}.ply", False) for n in FIT_SCANS + LEFT_OUT}
    fit = {n: rigs[n] for n in FIT_SCANS}

    def show(along, figures):
        for name, f in figures.items():
            v = f["lbs"]
            print(f"  {str(along):<12} {name:<28} p99.9 {f['seams']['p999']:.3f}  upper arms "
                  f"{100 * v['left_upperarm']:.1f} / {100 * v['right_upperarm']:.1f} %  "
                  f"shoulders {100 * v['left_shoulder']:.1f} / {100 * v['right_shoulder']:.1f} %")

    from scanrig.rigging.weights import ARM_ALONG
    print(f"fit on {', '.join(FIT_SCANS)}:")
    scores = {}
    for along in ARM_ALONG_CANDIDATES:
        figures = along_figures(fit, along)
        show(along, figures)
        scores[along] = (max(f["seams"]["p999"] for f in figures.values()),
                         sum(f["lbs"]["left_upperarm"] + f["lbs"]["right_upperarm"]
                             for f in figures.values()))
    limit = scores[tuple(ARM_ALONG)][0] if tuple(ARM_ALONG) in scores else 1.0
    best = min((a for a in scores if scores[a][0] <= limit + 1e-9), key=lambda a: scores[a][1])
    print(f"chosen ARM_ALONG = {best}")
    print(f"left out ({', '.join(LEFT_OUT)}), current constant {tuple(ARM_ALONG)} and chosen:")
    left = {n: rigs[n] for n in LEFT_OUT}
    for along in dict.fromkeys([tuple(ARM_ALONG), best]):
        show(along, along_figures(left, along))
    return 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("scans", nargs="*", type=Path)
    ap.add_argument("--landmarks-from-truth", action="store_true")
    ap.add_argument("--no-blender", action="store_true")
    ap.add_argument("--json", type=Path)
    ap.add_argument("--skin-out", type=Path, metavar="DIR",
                    help="also write Blender's weights as skin files of the rig")
    ap.add_argument("--fit-arm-along", action="store_true")
    ap.add_argument("--fit-seams", action="store_true")
    ap.add_argument("--steps", type=int, nargs="+", metavar="N",
                    help="the seam limit's figures with each step budget N")
    a = ap.parse_args(argv)
    if a.steps:
        return step_budget(a.steps)
    if a.fit_arm_along:
        return fit_arm_along()
    if a.fit_seams:
        return fit_seams()
    scans = a.scans or [SHARED / "scans" / f"{s}.ply" for s in DEFAULT_SCANS]
    report = {}
    for scan in scans:
        print(scan.name, flush=True)
        rig = rig_for(scan, a.landmarks_from_truth)
        kept, faces, V, region = body_piece(rig)
        kinds = {"scanrig": dense(rig.skin.bones[kept], rig.skin.weights[kept])}
        if not a.no_blender:
            kinds["blender bone heat"] = bone_heat(V, faces, rig)
            if a.skin_out:
                write_skins(rig, kept, kinds["blender bone heat"], a.skin_out, scan.stem)
        report[scan.name] = {}
        for kind, W in kinds.items():
            s = seams(faces, W)
            vol = {m: walk_volumes(rig, V, faces, region, W, m) for m in ("lbs", "dqs")}
            report[scan.name][kind] = {"seams": s, "walk_volume": vol}
            print(f"  {kind:<18} hard {s['hard_pct']:.3f} %  p99.9 {s['p999']:.3f}")
            for m, v in vol.items():
                print(f"    {m} volume " + " ".join(
                    f"{k.replace('left_', 'L').replace('right_', 'R')} {100 * x:.1f}%"
                    for k, x in v.items()), flush=True)
    if a.json:
        a.json.write_text(json.dumps(report, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
