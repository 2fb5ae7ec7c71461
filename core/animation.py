"""Put a motion capture file on a rig and write the result: the ``scanrig animate`` logic.

``animate_command`` loads a rig (``scanrig.rigfile.load_rig``), reads a BVH, retargets it
(``scanrig.retarget``) and writes either

- ``.bvh``: the retargeted motion on the scan's own 19-joint skeleton (joint names from
  JOINT_NAMES), in the scan's units (``rig.frame.units``) and scanrig's axes (+Y up, facing
  +Z: BVH's usual axes), rest pose = the scanned pose; or
- ``.glb``: the skinned rig with the motion, through ``scanrig.gltf.write_glb``.

There is no skinning choice: a ``.glb`` stores the skin (joints, weights, inverse bind
matrices) and the joint animation, and every glTF viewer skins it linearly, as the glTF 2.0
specification defines; dual-quaternion skinning could only be stored as baked per-frame
vertex positions, which glTF has no standard way to animate (morph targets are blended, not
sequenced), and a ``.bvh`` has no mesh.  DQS stays where it changes what is seen: the
window's playback and :class:`scanrig.skinning.SkinBinding`.
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import Callable, Mapping

import numpy as np

from . import quaternion as quat
from .bvh import BVHMotion, read_bvh, write_bvh
from .errors import ExportError
from .retarget import Animation, RestSkeleton, load_joint_map, retarget
from .skeleton_def import BONE_TAIL, JOINT_NAMES, JOINT_PARENT_INDEX

Progress = Callable[[float, str], None] | None

#: output extensions animate_command writes
FORMATS: tuple[str, ...] = (".bvh", ".glb")


def animation_to_bvh(animation: Animation, skeleton, *, units_per_metre: float = 1.0,
                     rotation_order: str = "ZXY") -> BVHMotion:
    """The animation as BVH on the rig's skeleton.

    animation       : Animation (internal frame, metres)
    skeleton        : RestSkeleton or a Rig (joints, tails (19, 3))
    units_per_metre : file units per metre (1000 for millimetres)
    rotation_order  : Euler order of every joint's CHANNELS, e.g. "ZXY"
    Returns a BVHMotion: 19 joints in JOINT_NAMES order (OFFSET = joint - parent, the root's
    OFFSET 0 and its position channels the hips' position, so readers that add or replace
    the root OFFSET agree), an End Site at each leaf bone's tail, frame time from the
    animation's frame rate.
    """
    rest = skeleton if isinstance(skeleton, RestSkeleton) else RestSkeleton.from_rig(skeleton)
    order = rotation_order.upper()
    if sorted(order) != ["X", "Y", "Z"]:
        raise ExportError(f"rotation order must be a permutation of XYZ, got {rotation_order!r}")
    if animation.n_frames < 1:
        raise ExportError("the animation has no frames: nothing to write")
    scale = float(units_per_metre)
    offsets = np.zeros((len(JOINT_NAMES), 3))
    for k, p in enumerate(JOINT_PARENT_INDEX):
        if p >= 0:
            offsets[k] = (rest.joints[k] - rest.joints[p]) * scale
    rot_channels = tuple(f"{a}rotation" for a in order)
    channels = tuple((("Xposition", "Yposition", "Zposition") + rot_channels) if p < 0
                     else rot_channels for p in JOINT_PARENT_INDEX)
    leaves = [k for k, n in enumerate(JOINT_NAMES) if BONE_TAIL[n] not in JOINT_NAMES]
    euler = quat.to_euler(animation.rotations, order)                 # (F, 19, 3)
    frames = np.concatenate([animation.root_translation * scale,
                             euler.reshape(animation.n_frames, -1)], axis=1)
    step = 1.0 / animation.fps if animation.n_frames > 1 else 1.0 / 30.0
    return BVHMotion(names=JOINT_NAMES, parents=np.array(JOINT_PARENT_INDEX),
                     offsets=offsets, channels=channels,
                     end_site_parents=np.array(leaves, dtype=np.int64),
                     end_site_offsets=(rest.tails[leaves] - rest.joints[leaves]) * scale,
                     frame_time=step, frames=frames)


def _load_rig(path: Path):
    """The one place a rig file is loaded (``scanrig.rigfile.load_rig``, the lead's)."""
    from .rigfile import load_rig
    return load_rig(path)


def _write_glb(path: Path, rig, animation: Animation) -> None:
    from .gltf import write_glb
    write_glb(path, rig, animation=animation)


def animate_command(rig_path: str | os.PathLike, motion_path: str | os.PathLike,
                    out_path: str | os.PathLike, *, fps: float | None = None,
                    progress: Progress = None,
                    joint_map: str | os.PathLike | Mapping[str, str | None] | None = None
                    ) -> Path:
    """Retarget a BVH onto a saved rig and write the animated result.

    rig_path    : a rig (anything ``scanrig.rigfile.load_rig`` reads)
    motion_path : a BVH file
    out_path    : ".bvh" (motion on the scan's skeleton, scan units) or ".glb" (skinned rig
                  with the motion)
    fps         : resample to this rate (slerp); None keeps the BVH's rate
    progress    : optional callback (fraction in [0, 1], text)
    joint_map   : optional {rig_joint: bvh_joint} (None leaves a rig joint unmapped) for the
                  BVH joints the name schemes miss: a JSON file's path, or the dict itself
                  (what the window's Motion panel passes)
    Returns the written path.  Raises ExportError for an unknown extension, MotionError for
    a bad BVH or map (naming the rig joints left unmapped and the file's joints),
    ScanFileNotFound for a missing input.
    """
    out = Path(out_path)
    ext = out.suffix.lower()
    if ext not in FORMATS:
        raise ExportError(f"cannot write {out.name!r}: expected an output ending in "
                          f"{' or '.join(FORMATS)}, got {out.suffix or 'no extension'!r}")

    def report(f: float, text: str) -> None:
        if progress is not None:
            progress(f, text)

    report(0.0, f"reading rig {Path(rig_path).name}")
    rig = _load_rig(Path(rig_path))
    report(0.2, f"reading motion {Path(motion_path).name}")
    motion = read_bvh(motion_path)
    if joint_map is None or isinstance(joint_map, Mapping):
        mapping = dict(joint_map) if joint_map is not None else None
    else:
        mapping = load_joint_map(joint_map)
    report(0.4, "retargeting")
    anim = retarget(motion, RestSkeleton.from_rig(rig), joint_map=mapping, fps=fps)
    report(0.7, f"writing {out.name}")
    if ext == ".bvh":
        write_bvh(out, animation_to_bvh(anim, rig, units_per_metre=1.0 / rig.frame.scale))
    else:
        _write_glb(out, rig, anim)
    report(1.0, "done")
    return out
