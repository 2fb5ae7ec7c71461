"""glTF 2.0 binary (.glb) export of a rig: the skinned body, its skeleton, optionally a motion
and a coarser level of detail.  Written with struct and json only.

glTF's frame is scanrig's internal frame (metres, +Y up, subject facing +Z), so positions go
out as they are, except that everything (vertices, joints, the hips' motion) is lifted or
lowered together so that the lowest kept vertex is at y = 0.

Layout of what is written:

- nodes 0..18: the joints, named by JOINT_NAMES, hierarchy from JOINT_PARENT_INDEX, rest
  translation = joint - parent joint (the root: its own position), rest rotation identity, so
  the bind pose is the scanned pose; inverse bind matrices = translation(-joint);
- node 19 "body": the full-resolution mesh (kept vertices only) skinned to that skeleton;
- node 20 "body_lod" (with ``lod_triangles``): the simplified mesh, same skin;
- the scene holds the skeleton root and the mesh node(s).
"""
from __future__ import annotations

import json
import os
import struct
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from scanrig.errors import ExportError
from scanrig.geometry import kept_faces, vertex_normals
from scanrig.io.atomic import atomic_write_bytes
from scanrig.io.lod import simplify_skinned
from scanrig.rig import Rig

__all__ = ["MAX_INFLUENCES", "limit_influences", "write_glb"]

#: bone influences per vertex glTF's JOINTS_0 / WEIGHTS_0 attributes hold
MAX_INFLUENCES = 4

_GLB_MAGIC = 0x46546C67          # "glTF"
_CHUNK_JSON = 0x4E4F534A         # "JSON"
_CHUNK_BIN = 0x004E4942          # "BIN\0"
_FLOAT, _USHORT, _UINT = 5126, 5123, 5125
_ARRAY_BUFFER, _ELEMENT_ARRAY_BUFFER = 34962, 34963
_TYPE_OF_WIDTH = {1: "SCALAR", 3: "VEC3", 4: "VEC4", 16: "MAT4"}


def limit_influences(bones: ArrayLike, weights: ArrayLike, *,
                     max_influences: int = MAX_INFLUENCES
                     ) -> tuple[NDArray[np.uint16], NDArray[np.float32]]:
    """Keep the largest ``max_influences`` weights per vertex and renormalise them to sum 1.

    Parameters
    ----------
    bones : (n, k) int
        Bone indices (a bone listed twice has its weights added), in 0..65535.
    weights : (n, k) float
        Non-negative weights.
    max_influences : int
        How many influences to keep per vertex.

    Returns
    -------
    bones : (n, max_influences) uint16
        Largest weight first, 0 in unused slots.
    weights : (n, max_influences) float32
        Summing to 1 per vertex up to float32 rounding (a weight below 1e-7 of its vertex's
        total is dropped: it could not change the sum).

    Raises
    ------
    ExportError
        For bones and weights of different shapes, a negative or non-finite weight, a bone
        index out of range, or a vertex whose weights are all zero (it would not move with
        any bone).
    """
    b = np.array(bones, dtype=np.int64, ndmin=2, copy=True)
    w = np.array(weights, dtype=np.float64, ndmin=2, copy=True)
    if b.shape != w.shape or b.ndim != 2:
        raise ExportError(f"bones and weights must have the same (n, k) shape: got "
                          f"{b.shape} and {w.shape}")
    if not np.isfinite(w).all() or (w < 0).any():
        raise ExportError("skin weights must be finite and non-negative: got "
                          f"{int((~np.isfinite(w) | (w < 0)).sum())} bad values")
    b[w == 0] = 0                            # an unused slot's bone does not matter
    if b.size and (b.min() < 0 or b.max() > np.iinfo(np.uint16).max):
        raise ExportError(f"bone indices must be in 0..65535: got {b.min()}..{b.max()}")
    k = b.shape[1]
    for i in range(k):                       # merge repeated bones into their first slot
        for j in range(i + 1, k):
            same = (b[:, j] == b[:, i]) & (w[:, i] > 0) & (w[:, j] > 0)
            w[same, i] += w[same, j]
            w[same, j] = 0.0
    if k < max_influences:
        b = np.pad(b, ((0, 0), (0, max_influences - k)))
        w = np.pad(w, ((0, 0), (0, max_influences - k)))
    order = np.argsort(-w, axis=1, kind="stable")[:, :max_influences]
    b = np.take_along_axis(b, order, axis=1)
    w = np.take_along_axis(w, order, axis=1)
    total = w.sum(axis=1)
    empty = np.flatnonzero(total <= 0)
    if len(empty):
        raise ExportError(f"every written vertex needs a bone weight: {len(empty)} of {len(w)} "
                          f"vertices have all-zero weights (first: vertex {empty[0]})")
    w = w / total[:, None]
    w[w < 1e-7] = 0.0                        # below float32 resolution of the sum: no influence
    w = (w / w.sum(axis=1, keepdims=True)).astype(np.float32)
    rest = w[:, 1:].astype(np.float64).sum(axis=1)          # make the float32 sum exact-ish
    w[:, 0] = (1.0 - rest).astype(np.float32)
    b[w == 0] = 0
    return b.astype(np.uint16), w


class _Buffer:
    """The BIN chunk being built, with its bufferViews and accessors."""

    def __init__(self) -> None:
        self.parts: list[bytes] = []
        self.size = 0
        self.views: list[dict] = []
        self.accessors: list[dict] = []

    def view(self, data: bytes, *, target: int | None = None, stride: int | None = None) -> int:
        view: dict[str, Any] = {"buffer": 0, "byteOffset": self.size, "byteLength": len(data)}
        if target is not None:
            view["target"] = target
        if stride is not None:
            view["byteStride"] = stride
        pad = (-len(data)) % 4
        self.parts.append(data + b"\0" * pad)
        self.size += len(data) + pad
        self.views.append(view)
        return len(self.views) - 1

    def accessor(self, array: np.ndarray, component: int, *, view: int | None = None,
                 offset: int = 0, bounds: bool = False, target: int | None = None,
                 stride: bool = False) -> int:
        """Add ``array`` ((count,) or (count, width)) as an accessor, in a new view unless one
        is given; ``bounds`` writes min/max taken from the stored values themselves."""
        a = np.ascontiguousarray(array)
        width = 1 if a.ndim == 1 else int(np.prod(a.shape[1:]))
        if view is None:
            view = self.view(a.tobytes(), target=target,
                             stride=a.itemsize * width if stride else None)
        acc: dict[str, Any] = {"bufferView": view, "componentType": component,
                               "count": int(a.shape[0]), "type": _TYPE_OF_WIDTH[width]}
        if offset:
            acc["byteOffset"] = offset
        if bounds:
            flat = a.reshape(len(a), width)
            acc["min"] = [float(x) for x in flat.min(axis=0)]
            acc["max"] = [float(x) for x in flat.max(axis=0)]
        self.accessors.append(acc)
        return len(self.accessors) - 1

    def data(self) -> bytes:
        return b"".join(self.parts)


def _primitive(buf: _Buffer, vertices: np.ndarray, faces: np.ndarray, bones: np.ndarray,
               weights: np.ndarray) -> dict:
    normals = vertex_normals(vertices, faces)
    attrs = {
        "POSITION": buf.accessor(vertices.astype(np.float32), _FLOAT, bounds=True,
                                 target=_ARRAY_BUFFER, stride=True),
        "NORMAL": buf.accessor(normals.astype(np.float32), _FLOAT, target=_ARRAY_BUFFER,
                               stride=True),
        "JOINTS_0": buf.accessor(bones.astype(np.uint16), _USHORT, target=_ARRAY_BUFFER,
                                 stride=True),
        "WEIGHTS_0": buf.accessor(weights.astype(np.float32), _FLOAT, target=_ARRAY_BUFFER,
                                  stride=True),
    }
    indices = buf.accessor(faces.astype(np.uint32).ravel(), _UINT,
                           target=_ELEMENT_ARRAY_BUFFER)
    return {"attributes": attrs, "indices": indices, "mode": 4, "material": 0}


def _body(rig: Rig) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, float]:
    """Kept vertices (lifted to y = 0), remapped faces, limited bones and weights, the lift."""
    n = len(rig.vertices)
    kept = np.asarray(rig.kept, dtype=bool)
    skin = rig.skin
    if kept.shape != (n,) or len(skin.bones) != n or len(skin.weights) != n:
        raise ExportError(f"rig arrays disagree: {n} vertices, kept {kept.shape}, skin bones "
                          f"{skin.bones.shape}, weights {skin.weights.shape}")
    if not kept.any():
        raise ExportError(f"rig has no kept vertices: all {n} are marked dropped")
    faces = np.asarray(rig.faces, dtype=np.int64).reshape(-1, 3)
    if len(faces) and (faces.min() < 0 or faces.max() >= n):
        raise ExportError(f"face indices must be in 0..{n - 1}: got {faces.min()}..{faces.max()}")
    faces = kept_faces(faces, kept)
    if len(faces) == 0:
        raise ExportError("rig has no triangle made only of kept vertices: nothing to export")
    zero = np.flatnonzero(kept & ~(np.asarray(skin.weights) > 0).any(axis=1))
    if len(zero):
        raise ExportError(f"every kept vertex needs a bone weight: {len(zero)} of "
                          f"{int(kept.sum())} kept vertices have all-zero weights (first: rig "
                          f"vertex {zero[0]}); mark them dropped or weight them")
    vertices = rig.vertices[kept]
    if not np.isfinite(vertices).all():
        raise ExportError(f"kept vertices must be finite: "
                          f"{int((~np.isfinite(vertices)).any(axis=1).sum())} have NaN or infinity")
    lift = -float(vertices[:, 1].min())
    vertices = vertices + (0.0, lift, 0.0)
    bones, weights = limit_influences(skin.bones[kept], skin.weights[kept])
    assert (weights.sum(axis=1) > 0).all(), "an unweighted vertex would be written"
    return vertices, faces, bones, weights, lift


def _skeleton_nodes(rig: Rig, joints: np.ndarray) -> list[dict]:
    names, parents = tuple(rig.joint_names), tuple(rig.parents)
    if joints.shape != (len(names), 3) or len(parents) != len(names):
        raise ExportError(f"rig has {len(names)} joint names, {len(parents)} parents and "
                          f"joints of shape {joints.shape}: they must agree")
    if not np.isfinite(joints).all():
        raise ExportError("rig joints must be finite: got NaN or infinity")
    if any(not (-1 <= p < j) for j, p in enumerate(parents)) or parents[0] != -1:
        raise ExportError(f"joint parents must come before their children with the root "
                          f"first: got {parents}")
    nodes: list[dict] = []
    for j, (name, p) in enumerate(zip(names, parents)):
        offset = joints[j] - (joints[p] if p >= 0 else 0.0)
        nodes.append({"name": name, "translation": [float(x) for x in offset]})
    for j, p in enumerate(parents):
        if p >= 0:
            nodes[p].setdefault("children", []).append(j)
    return nodes


def _animation(buf: _Buffer, animation: Any, joint_names: tuple, lift: float) -> dict:
    n_joints = len(joint_names)
    try:
        times = np.asarray(animation.times, dtype=np.float64)
        rotations = np.asarray(animation.rotations, dtype=np.float64)
        root = np.asarray(animation.root_translation, dtype=np.float64)
    except (AttributeError, TypeError, ValueError) as exc:
        raise ExportError(f"animation must have numeric times, rotations and root_translation: "
                          f"{exc}") from None
    names = tuple(getattr(animation, "joint_names", joint_names))
    if names != joint_names:                  # same joints in another order: follow the rig's
        if sorted(names) != sorted(joint_names) or rotations.ndim != 3:
            raise ExportError(f"animation joints must be the rig's {n_joints} joints: got "
                              f"{len(names)} joints, e.g. {sorted(set(names) - set(joint_names))[:3]}")
        rotations = rotations[:, [names.index(n) for n in joint_names]]
    f = len(times) if times.ndim == 1 else -1
    if f < 1 or rotations.shape != (f, n_joints, 4) or root.shape != (f, 3):
        raise ExportError(f"animation needs times (F,), rotations (F, {n_joints}, 4) and "
                          f"root_translation (F, 3) with F >= 1: got {times.shape}, "
                          f"{rotations.shape}, {root.shape}")
    if not (np.isfinite(times).all() and np.isfinite(rotations).all() and np.isfinite(root).all()):
        raise ExportError("animation values must be finite: got NaN or infinity")
    times32 = times.astype(np.float32)
    if times32[0] < 0 or (np.diff(times32) <= 0).any():
        raise ExportError(f"animation times must start at >= 0 s and increase strictly (in "
                          f"float32): got {times[0]:.6g} s first, "
                          f"{int((np.diff(times32) <= 0).sum())} non-increasing steps")
    norm = np.linalg.norm(rotations, axis=2, keepdims=True)
    if (norm < 1e-8).any():
        raise ExportError(f"animation rotations must be unit quaternions: "
                          f"{int((norm < 1e-8).sum())} are zero")
    q = rotations / norm
    step = np.einsum("fjc,fjc->fj", q[1:], q[:-1])    # keep each joint on one hemisphere
    sign = np.cumprod(np.where(step < 0, -1.0, 1.0), axis=0)
    q[1:] *= sign[:, :, None]
    q = q / np.linalg.norm(q, axis=2, keepdims=True)

    t_acc = buf.accessor(times32, _FLOAT, bounds=True)
    per_joint = np.ascontiguousarray(q.transpose(1, 0, 2).astype(np.float32))  # (J, F, 4)
    rot_view = buf.view(per_joint.tobytes())
    samplers, channels = [], []
    for j in range(n_joints):
        out = buf.accessor(per_joint[j], _FLOAT, view=rot_view, offset=j * f * 16)
        samplers.append({"input": t_acc, "output": out, "interpolation": "LINEAR"})
        channels.append({"sampler": j, "target": {"node": j, "path": "rotation"}})
    out = buf.accessor((root + (0.0, lift, 0.0)).astype(np.float32), _FLOAT)
    samplers.append({"input": t_acc, "output": out, "interpolation": "LINEAR"})
    channels.append({"sampler": n_joints, "target": {"node": 0, "path": "translation"}})
    return {"name": str(getattr(animation, "name", "") or "motion"),
            "samplers": samplers, "channels": channels}


def _glb(document: dict, binary: bytes) -> bytes:
    text = json.dumps(document, separators=(",", ":"), allow_nan=False).encode("utf-8")
    text += b" " * ((-len(text)) % 4)
    binary += b"\0" * ((-len(binary)) % 4)
    total = 12 + 8 + len(text) + 8 + len(binary)
    return b"".join([struct.pack("<III", _GLB_MAGIC, 2, total),
                     struct.pack("<II", len(text), _CHUNK_JSON), text,
                     struct.pack("<II", len(binary), _CHUNK_BIN), binary])


def write_glb(path: str | os.PathLike, rig: Rig, *, animation: Any = None,
              lod_triangles: int | None = None) -> Path:
    """Write a rig as a glTF 2.0 binary file.

    Parameters
    ----------
    path : str or os.PathLike
        The target ``.glb`` (written atomically).
    rig : Rig
        A complete rig; only its kept vertices are written, faces touching a dropped vertex
        are dropped, and every written vertex must have a bone weight.
    animation : scanrig.motion.retarget.Animation, optional
        Any object with ``times (F,)`` seconds (>= 0, increasing), ``rotations (F, 19, 4)``
        unit quaternions (x, y, z, w), each joint's local rotation relative to the rest pose,
        and ``root_translation (F, 3)`` metres, the hips position in the internal frame.
        Written as one animation: a LINEAR rotation channel per joint and a translation
        channel on the hips; other joints keep their rest offsets.
    lod_triangles : int, optional
        Adds a second mesh of about that many triangles, skinned to the same skeleton (each
        simplified vertex takes the weights of the nearest full-resolution vertex).

    Returns
    -------
    Path
        The path written.

    Raises
    ------
    ExportError
        When the rig or the animation cannot be written.
    """
    vertices, faces, bones, weights, lift = _body(rig)
    joints = np.asarray(rig.joints, dtype=np.float64) + (0.0, lift, 0.0)
    nodes = _skeleton_nodes(rig, joints)
    n_joints = len(nodes)
    if bones.max() >= n_joints:
        raise ExportError(f"skin refers to bone {int(bones.max())} but the rig has only "
                          f"{n_joints} joints")
    buf = _Buffer()
    meshes = [{"name": "body", "primitives": [_primitive(buf, vertices, faces, bones, weights)]}]
    if lod_triangles is not None:
        lod = simplify_skinned(vertices, faces, bones, weights,
                               target_triangles=int(lod_triangles))
        meshes.append({"name": "body_lod", "primitives": [
            _primitive(buf, lod.vertices, lod.faces, lod.bones, lod.weights)]})
    ibm = np.tile(np.eye(4), (n_joints, 1, 1))
    ibm[:, :3, 3] = -joints
    ibm_acc = buf.accessor(ibm.transpose(0, 2, 1).reshape(n_joints, 16).astype(np.float32),
                           _FLOAT)                          # column-major
    mesh_nodes = []
    for m, mesh in enumerate(meshes):
        mesh_nodes.append(len(nodes))
        nodes.append({"name": mesh["name"], "mesh": m, "skin": 0})
    document: dict[str, Any] = {
        "asset": {"version": "2.0", "generator": "scanrig",
                  "extras": {"source_file": os.path.basename(rig.source_file),
                             "source_sha256": rig.source_sha256, "lift_y_m": lift}},
        "scene": 0,
        "scenes": [{"name": "scan", "nodes": [0] + mesh_nodes}],
        "nodes": nodes,
        "meshes": meshes,
        "materials": [{"name": "skin", "doubleSided": True, "pbrMetallicRoughness": {
            "baseColorFactor": [0.8, 0.62, 0.52, 1.0], "metallicFactor": 0.0,
            "roughnessFactor": 0.8}}],
        "skins": [{"name": "skeleton", "joints": list(range(n_joints)), "skeleton": 0,
                   "inverseBindMatrices": ibm_acc}],
    }
    if animation is not None:
        document["animations"] = [_animation(buf, animation, tuple(rig.joint_names), lift)]
    binary = buf.data()
    document["accessors"] = buf.accessors
    document["bufferViews"] = buf.views
    document["buffers"] = [{"byteLength": len(binary)}]
    out = Path(path)
    atomic_write_bytes(out, _glb(document, binary))
    return out
