"""Close-ups of a rig walking, to look for creases at the chest, the shoulders and the waist.

    python3 scripts/walk_creases.py [SCAN.ply] [--skin OTHER.skin.npz] [--out DIR]
                                    [--skinning lbs|dqs|cor ...]

Rigs SCAN (default: the bundled sample), retargets ../shared/motion/cmu_131_01_walk.bvh (found
as ``scanrig bench`` finds it, ``$SCANRIG_SHARED`` included; else the bundled clip, whose
frames differ: the walk used is printed) and poses the body by linear blend skinning (or each
``--skinning``: ``dqs`` dual quaternions, ``cor`` optimized centres of rotation) at the frames
where the upper arm swings farthest forward and where the thigh is raised highest. For each it
renders, with a plain off-screen pyvista plotter (no X server needed), the chest and shoulders
from the front, the shoulder from the side and the waist from the side, and writes one PNG per
frame: DIR/walk_<frame>.png (DIR/walk_<frame>_<skinning>.png for another skinning). ``--skin``
poses the same rig with other weights (a NAME.skin.npz written by ``scanrig rig``, e.g. by an
older version) and writes DIR/walk_<frame>_other.png.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def posed_frames(rig, bones: np.ndarray, weights: np.ndarray, frames: list[int], motion: Path,
                 skinning: str = "lbs") -> tuple[np.ndarray, list[int]]:
    """(len(frames), n, 3) positions of the rig's vertices at ``frames`` of ``motion``, skinned
    by ``skinning`` ("lbs", "dqs" or "cor"; negative frames: -1 = the upper arm's widest
    forward swing, -2 = the highest thigh)."""
    from scanrig.geometry import vertex_normals
    from scanrig.io.bvh import read_bvh
    from scanrig.motion.retarget import retarget
    from scanrig.motion.skinning import SkinBinding, animation_transforms
    from scanrig.skeleton_def import JOINT_NAMES
    mats = animation_transforms(retarget(read_bvh(motion), rig), rig.joints)
    pick = []
    for f in frames:
        if f >= 0:
            pick.append(min(f, len(mats) - 1))
            continue
        name = "left_lowerarm" if f == -1 else "left_calf"
        j = JOINT_NAMES.index(name)
        rest = np.append(rig.joints[j], 1.0)
        pos = np.einsum("fij,j->fi", mats[:, JOINT_NAMES.index(
            "left_upperarm" if f == -1 else "left_thigh")], rest)[:, :3]
        pick.append(int(np.argmax(pos[:, 2] if f == -1 else pos[:, 1] + pos[:, 2])))
    normals = vertex_normals(rig.vertices, rig.faces)
    if skinning == "cor":
        from scanrig.motion.cor import CorBinding, rotation_centers
        faces = rig.faces[rig.kept[rig.faces].all(1)]
        pose = CorBinding.build(rig.vertices, normals, bones, weights,
                                rotation_centers(rig.vertices, faces, bones, weights)).apply
    else:
        pose = getattr(SkinBinding.build(rig.vertices, normals, bones, weights), skinning)
    return np.stack([pose(mats[f])[0] for f in pick]), pick


def render(rig, positions: np.ndarray, path: Path, title: str) -> None:
    """Four close-ups of one posed frame in one image."""
    import pyvista as pv

    from scanrig.skeleton_def import JOINT_NAMES
    faces = rig.faces[rig.kept[rig.faces].all(1)]
    mesh = pv.PolyData(np.asarray(positions, float),
                       np.hstack([np.full((len(faces), 1), 3), faces]).ravel())
    mesh = mesh.compute_normals(split_vertices=False, auto_orient_normals=False)
    H = float(np.ptp(rig.vertices[rig.kept, 1]))
    hips = positions[np.argmin(np.linalg.norm(rig.vertices - rig.joints[0], axis=1))]
    ut = rig.joints[JOINT_NAMES.index("uppertrunk")]
    shift = hips - rig.joints[0]
    chest = ut + shift
    shoulder = rig.joints[JOINT_NAMES.index("left_upperarm")] + shift
    waist = rig.joints[JOINT_NAMES.index("lowertrunk")] + shift
    # fixed directions of the internal frame (the walker turns: +Z is the rest pose's front)
    views = [("chest and shoulders from +Z", chest + [0, 0.05 * H, 0], [0, 0, 1], 0.45 * H),
             ("left shoulder from +X", shoulder, [1, 0, 0], 0.3 * H),
             ("left shoulder from -Z", shoulder, [0.3, 0, -1], 0.3 * H),
             ("waist from +X", waist, [1, 0, 0.2], 0.4 * H)]
    p = pv.Plotter(off_screen=True, shape=(2, 2), window_size=(1400, 1400))
    for k, (name, focus, direction, span) in enumerate(views):
        p.subplot(k // 2, k % 2)
        p.add_mesh(mesh, color="#d9c2b0", smooth_shading=True, specular=0.3)
        d = np.asarray(direction, float)
        d /= np.linalg.norm(d)
        p.camera.focal_point = focus
        p.camera.position = focus + d * span * 2.2
        p.camera.up = (0, 1, 0)
        p.camera.view_angle = 30
        p.add_text(f"{title}: {name}", font_size=9)
    p.screenshot(str(path))
    p.close()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("scan", nargs="?", type=Path, default=ROOT / "resources" / "sample_person.ply")
    ap.add_argument("--skin", type=Path)
    ap.add_argument("--out", type=Path, default=Path("walk_creases"))
    ap.add_argument("--frames", type=int, nargs="*", default=[-1, -2])
    ap.add_argument("--skinning", nargs="+", choices=("lbs", "dqs", "cor"), default=["lbs"])
    a = ap.parse_args(argv)
    from scanrig.bench import walk_motion
    from scanrig.jobs import rig_scan
    motion = walk_motion()              # the shared CMU walk (../shared or $SCANRIG_SHARED)
    if motion is None:
        print("walk_creases: no walk found (../shared/motion or resources/motion)",
              file=sys.stderr)
        return 1
    print(f"walk: {motion}", file=sys.stderr)     # the bundled clip has other frames
    rig = rig_scan(a.scan)
    a.out.mkdir(parents=True, exist_ok=True)
    sets = [("", rig.skin.bones, rig.skin.weights)]
    if a.skin:
        z = np.load(a.skin)
        sets.append(("_other", z["bones"], z["weights"]))
    for suffix, bones, weights in sets:
        for skinning in a.skinning:
            posed, pick = posed_frames(rig, bones, weights, a.frames, motion, skinning)
            tag = "" if skinning == "lbs" else f"_{skinning}"
            for f, pos in zip(pick, posed):
                out = a.out / f"walk_{f}{suffix}{tag}.png"
                render(rig, pos, out, f"{a.scan.stem} frame {f} {skinning.upper()}"
                       f"{' (other weights)' if suffix else ''}")
                print(out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
