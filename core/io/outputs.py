"""The files ``scanrig rig`` writes for one rig: rig.json + skin.npz, and the interchange
files (glTF 2.0, BVH, 3D Slicer markups)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from scanrig.io.bvh import BVHMotion, skeleton_motion, write_bvh
from scanrig.io.gltf import write_glb
from scanrig.io.markups import write_markups
from scanrig.io.rigfile import save_rig
from scanrig.rig import Rig
from scanrig.skeleton_def import JOINT_NAMES

__all__ = ["rest_pose_bvh", "save_outputs"]


def rest_pose_bvh(rig: Rig) -> BVHMotion:
    """The rig's skeleton as a BVH motion of one rest frame.

    Parameters
    ----------
    rig : Rig
        The rig whose joints and bone tails make the skeleton.

    Returns
    -------
    BVHMotion
        One frame (1/30 s) of identity rotations; offsets in the scan's units, axes +Y up
        and facing +Z, as BVH files usually are.
    """
    q = np.zeros((1, len(JOINT_NAMES), 4))
    q[..., 3] = 1.0
    return skeleton_motion(rig.joints, rig.tails, q, rig.joints[:1], frame_time=1.0 / 30.0,
                           units_per_metre=1.0 / rig.frame.scale)


def save_outputs(rig: Rig, out_dir: str | Path, *, name: str,
                 lod_triangles: int | None = None) -> dict[str, Path]:
    """Write every file ``scanrig rig`` writes for one rig, each atomically.

    Parameters
    ----------
    rig : Rig
        The rig to write.
    out_dir : str or Path
        Folder to write into (made if missing).
    name : str
        The files' stem: ``NAME.rig.json``, ``NAME.skin.npz``, ``NAME.glb`` (glTF 2.0 with
        skin), ``NAME.bvh`` (the skeleton with one rest frame) and ``NAME.mrk.json`` (3D Slicer
        landmarks).
    lod_triangles : int, optional
        Also put a simplified mesh of about this many triangles in ``NAME.glb``.

    Returns
    -------
    dict of str to Path
        The paths written, by kind: ``rig``, ``skin``, ``glb``, ``bvh``, ``markups``.
    """
    out_dir = Path(out_dir)
    others: dict[str, Path] = {}

    def write_others() -> None:
        # while the skin is compressed on another thread (save_rig)
        others["glb"] = Path(write_glb(out_dir / f"{name}.glb", rig,
                                       lod_triangles=lod_triangles))
        others["bvh"] = Path(write_bvh(out_dir / f"{name}.bvh", rest_pose_bvh(rig)))
        f = rig.frame
        others["markups"] = out_dir / f"{name}.mrk.json"
        write_markups(others["markups"],
                      {n: f.to_source(l.position) for n, l in rig.landmarks.items()},
                      units=f.units)

    paths = save_rig(rig, out_dir, name=name, meanwhile=write_others)
    paths.update(others)
    return paths
