"""Put a motion capture file on a rig and write the result: the ``scanrig animate`` logic.

``animate_command`` loads a rig (``scanrig.io.rigfile.load_rig``), reads a BVH, retargets it
(``scanrig.motion.retarget``) and writes either

- ``.bvh``: the retargeted motion on the scan's own 19-joint skeleton (joint names from
  JOINT_NAMES), in the scan's units (``rig.frame.units``) and scanrig's axes (+Y up, facing
  +Z: BVH's usual axes), rest pose = the scanned pose; or
- ``.glb``: the skinned rig with the motion, through ``scanrig.io.gltf.write_glb``.

There is no skinning choice: a ``.glb`` stores the skin (joints, weights, inverse bind
matrices) and the joint animation, and every glTF viewer skins it linearly, as the glTF 2.0
specification defines; dual-quaternion skinning could only be stored as baked per-frame
vertex positions, which glTF has no standard way to animate (morph targets are blended, not
sequenced), and a ``.bvh`` has no mesh.  DQS stays where it changes what is seen: the
window's playback and :class:`scanrig.motion.skinning.SkinBinding`.
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import Callable, Mapping

from scanrig.errors import ExportError
from scanrig.io.bvh import BVHMotion, read_bvh, skeleton_motion, write_bvh
from scanrig.io.gltf import write_glb
from scanrig.io.rigfile import load_rig
from scanrig.motion.retarget import Animation, RestSkeleton, load_joint_map, retarget

__all__ = ["FORMATS", "animation_to_bvh", "animate_command"]

Progress = Callable[[float, str], None] | None

#: output extensions animate_command writes
FORMATS: tuple[str, ...] = (".bvh", ".glb")


def animation_to_bvh(animation: Animation, skeleton, *, units_per_metre: float = 1.0,
                     rotation_order: str = "ZXY") -> BVHMotion:
    """The animation as BVH on the rig's skeleton.

    Parameters
    ----------
    animation : Animation
        Motion in the internal frame, metres.
    skeleton : RestSkeleton or Rig
        Anything with ``joints`` and ``tails``, (19, 3) float64.
    units_per_metre : float
        File units per metre (1000 for millimetres).
    rotation_order : str
        Euler order of every joint's CHANNELS, e.g. ``"ZXY"``.

    Returns
    -------
    BVHMotion
        See :func:`scanrig.io.bvh.skeleton_motion`; the frame time is the animation's
        (1/30 s for a single frame).

    Raises
    ------
    ExportError
        For an animation with no frames, or a rotation order that is not a permutation of
        XYZ.
    """
    rest = skeleton if isinstance(skeleton, RestSkeleton) else RestSkeleton.from_rig(skeleton)
    if animation.n_frames < 1:
        raise ExportError("the animation has no frames: nothing to write")
    step = 1.0 / animation.fps if animation.n_frames > 1 else 1.0 / 30.0
    return skeleton_motion(rest.joints, rest.tails, animation.rotations,
                           animation.root_translation, frame_time=step,
                           units_per_metre=units_per_metre, rotation_order=rotation_order)


def animate_command(rig_path: str | os.PathLike, motion_path: str | os.PathLike,
                    out_path: str | os.PathLike, *, fps: float | None = None,
                    progress: Progress = None,
                    joint_map: str | os.PathLike | Mapping[str, str | None] | None = None
                    ) -> Path:
    """Retarget a BVH onto a saved rig and write the animated result.

    Parameters
    ----------
    rig_path : str or os.PathLike
        A rig (anything :func:`scanrig.io.rigfile.load_rig` reads).
    motion_path : str or os.PathLike
        A BVH file.
    out_path : str or os.PathLike
        ``.bvh`` (the motion on the scan's skeleton, in the scan's units) or ``.glb`` (the
        skinned rig with the motion).
    fps : float, optional
        Resample to this rate (slerp); None keeps the BVH's rate.
    progress : callable, optional
        ``progress(fraction in [0, 1], text)``.
    joint_map : str, os.PathLike or mapping of str to str or None, optional
        ``{rig_joint: bvh_joint}`` (None leaves a rig joint unmapped) for the BVH joints the
        name schemes miss: a JSON file's path, or the dict itself (what the window's Motion
        panel passes).

    Returns
    -------
    Path
        The path written.

    Raises
    ------
    ExportError
        For an unknown output extension.
    MotionError
        For a bad BVH or joint map (naming the rig joints left unmapped and the file's
        joints).
    ScanFileNotFound
        For a missing input.
    RigFileError
        For a malformed rig.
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
    rig = load_rig(Path(rig_path))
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
        write_glb(out, rig, animation=anim)
    report(1.0, "done")
    return out
