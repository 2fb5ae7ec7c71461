"""Small synthetic rigs for tests that must not wait for the pipeline.

``mannequin_rig()``   a procedural 1.75 m figure: a closed tube per bone, 1-2 influences per
                      vertex, plus a dropped floor plate (and a face joining it to the body).
``truth_rig(path)``   the same kind of tube body on the reference joints of a shared scan's
                      ``*.truth.json`` (Z-up millimetre scans: internal = (x, z, -y) / 1000).
``walk_animation(rig)`` a short made-up walk in the shape of ``scanrig.motion.retarget.Animation``.
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from scanrig.frame import Frame
from scanrig.rig import Rig, Skin
from scanrig.skeleton_def import BONE_TAIL, JOINT_NAMES, JOINT_PARENT_INDEX

SHARED_SCANS = Path(__file__).resolve().parents[1].parent / "shared" / "scans"

_MANNEQUIN = {                      # internal frame, metres; the left side is +X
    "hips": (0.0, 0.95, 0.0), "lowertrunk": (0.0, 1.05, 0.0), "uppertrunk": (0.0, 1.25, 0.0),
    "neck": (0.0, 1.45, 0.0), "head": (0.0, 1.55, 0.0), "head_top": (0.0, 1.75, 0.0),
    "left_shoulder": (0.03, 1.42, 0.0), "left_upperarm": (0.18, 1.40, 0.0),
    "left_lowerarm": (0.22, 1.12, 0.0), "left_hand": (0.26, 0.86, 0.02),
    "left_fingertip": (0.28, 0.68, 0.03),
    "left_thigh": (0.09, 0.92, 0.0), "left_calf": (0.10, 0.50, 0.01),
    "left_foot": (0.10, 0.09, -0.02), "left_toe": (0.11, 0.03, 0.14),
}
_RADIUS = {"hips": 0.14, "lowertrunk": 0.13, "uppertrunk": 0.15, "neck": 0.05, "head": 0.09,
           "shoulder": 0.04, "upperarm": 0.045, "lowerarm": 0.035, "hand": 0.03,
           "thigh": 0.075, "calf": 0.05, "foot": 0.035}


def _mirror(points: dict) -> dict:
    out = dict(points)
    for name, p in points.items():
        if name.startswith("left_"):
            out["right_" + name[5:]] = (-p[0], p[1], p[2])
    return out


def _radius(bone: str) -> float:
    return _RADIUS[bone.split("_", 1)[-1]]


def _tube(head: np.ndarray, tail: np.ndarray, radius: float, rings: int, segments: int):
    """A closed tube from head to tail: vertices (n, 3), faces (m, 3), u (n,), r, theta."""
    axis = tail - head
    length = float(np.linalg.norm(axis))
    d = axis / length
    helper = np.array([0.0, 0.0, 1.0]) if abs(d[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    e1 = np.cross(d, helper)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(d, e1)
    u = np.repeat(np.linspace(0.0, 1.0, rings), segments)
    theta = np.tile(np.linspace(0.0, 2 * np.pi, segments, endpoint=False), rings)
    ring = radius * (np.cos(theta)[:, None] * e1 + np.sin(theta)[:, None] * e2)
    verts = head + u[:, None] * axis + ring
    verts = np.vstack([verts, head - 0.3 * radius * d, tail + 0.3 * radius * d])
    u = np.concatenate([u, [0.0, 1.0]])
    r = np.concatenate([np.full(rings * segments, radius), [0.0, 0.0]])
    theta = np.concatenate([theta, [0.0, 0.0]])
    faces = []
    for i in range(rings - 1):
        for s in range(segments):
            a, b = i * segments + s, i * segments + (s + 1) % segments
            faces += [(a, b, a + segments), (b, b + segments, a + segments)]
    bottom, top = rings * segments, rings * segments + 1
    last = (rings - 1) * segments
    for s in range(segments):
        faces.append((bottom, (s + 1) % segments, s))
        faces.append((top, last + s, last + (s + 1) % segments))
    return verts, np.array(faces, dtype=np.int64), u, r, theta


def tube_rig(joints: np.ndarray, tails: np.ndarray, *, rings: int = 8, segments: int = 12,
             floor: bool = True, source_file: str = "mannequin") -> Rig:
    """A rig whose body is one closed tube per bone, weights blended with the parent near
    each joint (1-2 influences), and optionally a dropped floor plate under the feet."""
    parts_v, parts_f, region, bones, weights, us, rs, ts = [], [], [], [], [], [], [], []
    base = 0
    for j, name in enumerate(JOINT_NAMES):
        v, f, u, r, t = _tube(joints[j], tails[j], _radius(name), rings, segments)
        parts_v.append(v)
        parts_f.append(f + base)
        base += len(v)
        parent = JOINT_PARENT_INDEX[j]
        w_parent = np.where(u < 0.25, 0.5 * (1.0 - u / 0.25), 0.0) if parent >= 0 else 0 * u
        b = np.zeros((len(v), 4), dtype=np.int16)
        w = np.zeros((len(v), 4), dtype=np.float32)
        b[:, 0], w[:, 0] = j, 1.0 - w_parent
        b[:, 1], w[:, 1] = np.where(w_parent > 0, max(parent, 0), 0), w_parent
        region.append(np.full(len(v), j))
        bones.append(b)
        weights.append(w)
        us.append(u)
        rs.append(r)
        ts.append(t)
    vertices = np.vstack(parts_v)
    faces = np.vstack(parts_f)
    kept = np.ones(len(vertices), dtype=bool)
    if floor:                        # a 4x4 floor plate, dropped, and one face bridging to it
        y0 = float(vertices[:, 1].min()) - 0.01
        gx, gz = np.meshgrid(np.linspace(-0.5, 0.5, 4), np.linspace(-0.5, 0.5, 4))
        plate = np.column_stack([gx.ravel(), np.full(16, y0), gz.ravel()])
        pf = [(base + i * 4 + k, base + i * 4 + k + 1, base + (i + 1) * 4 + k)
              for i in range(3) for k in range(3)]
        pf.append((0, base, base + 1))
        vertices = np.vstack([vertices, plate])
        faces = np.vstack([faces, np.array(pf, dtype=np.int64)])
        kept = np.concatenate([kept, np.zeros(16, dtype=bool)])
        region.append(np.full(16, -1))
        bones.append(np.zeros((16, 4), dtype=np.int16))
        weights.append(np.zeros((16, 4), dtype=np.float32))
        for lst in (us, rs, ts):
            lst.append(np.zeros(16))
    skin = Skin(region=np.concatenate(region), bones=np.vstack(bones),
                weights=np.vstack(weights), u=np.concatenate(us), r=np.concatenate(rs),
                theta=np.concatenate(ts))
    return Rig(frame=Frame(), vertices=vertices, faces=faces, kept=kept, joints=joints,
               tails=tails, landmarks={}, planes=(), skin=skin, source_file=source_file,
               source_sha256="0" * 64)


def _joints_and_tails(points: dict) -> tuple[np.ndarray, np.ndarray]:
    joints = np.array([points[n] for n in JOINT_NAMES], dtype=np.float64)
    tails = np.array([points[BONE_TAIL[n]] for n in JOINT_NAMES], dtype=np.float64)
    return joints, tails


def mannequin_rig(*, lift: float = 0.0, floor: bool = True, rings: int = 8,
                  segments: int = 12) -> Rig:
    """The procedural mannequin; ``lift`` moves it up (metres) so its feet are off y = 0."""
    pts = {k: (p[0], p[1] + lift, p[2]) for k, p in _mirror(_MANNEQUIN).items()}
    joints, tails = _joints_and_tails(pts)
    return tube_rig(joints, tails, rings=rings, segments=segments, floor=floor)


def truth_points(truth_json: Path) -> dict[str, np.ndarray]:
    """Reference joints and landmarks of a shared Z-up millimetre scan, internal frame."""
    truth = json.loads(Path(truth_json).read_text())
    if truth["up"] != "z" or truth["units"] != "mm":
        raise ValueError(f"truth_points handles Z-up mm scans: got {truth['up']}, {truth['units']}")
    pts = {k: np.array([v[0], v[2], -v[1]]) / 1000.0 for k, v in truth["joints"].items()}
    for side in ("left", "right"):   # no fingertip in the truth: extend the forearm
        hand, elbow = pts[f"{side}_hand"], pts[f"{side}_lowerarm"]
        d = hand - elbow
        pts[f"{side}_fingertip"] = hand + 0.19 * d / np.linalg.norm(d)
    return pts


def truth_rig(truth_json: Path | None = None) -> Rig:
    """Tubes along the reference joints of ``adult_male`` (or another Z-up mm scan)."""
    path = truth_json or SHARED_SCANS / "adult_male.truth.json"
    joints, tails = _joints_and_tails(truth_points(path))
    return tube_rig(joints, tails, rings=10, segments=16, source_file=str(path))


@dataclass(frozen=True)
class FakeAnimation:
    """The shape of scanrig.motion.retarget.Animation: times (F,), rotations (F, 19, 4)
    (x, y, z, w), root_translation (F, 3) metres."""
    times: np.ndarray
    rotations: np.ndarray
    root_translation: np.ndarray


def _about_x(angle: np.ndarray) -> np.ndarray:
    """(F,) radians -> (F, 4) quaternions (x, y, z, w) about +X."""
    return np.stack([np.sin(angle / 2), 0 * angle, 0 * angle, np.cos(angle / 2)], axis=1)


def walk_animation(rig: Rig, *, frames: int = 31, fps: float = 30.0) -> FakeAnimation:
    """Legs and arms swing about X, the hips move 0.4 m forward (+Z) and bob 2 cm."""
    t = np.arange(frames) / fps
    phase = 2 * np.pi * t / t[-1]
    rot = np.zeros((frames, len(JOINT_NAMES), 4))
    rot[:, :, 3] = 1.0
    swing = 0.5 * np.sin(phase)
    for name, sign in (("left_thigh", 1), ("right_thigh", -1), ("left_upperarm", -0.6),
                       ("right_upperarm", 0.6)):
        rot[:, JOINT_NAMES.index(name)] = _about_x(-sign * swing)
    for name in ("left_calf", "right_calf"):
        rot[:, JOINT_NAMES.index(name)] = _about_x(0.4 * (1 - np.cos(phase)))
    hips = rig.joint("hips")
    root = np.tile(hips, (frames, 1))
    root[:, 2] += 0.4 * t / t[-1]
    root[:, 1] += 0.02 * np.sin(2 * phase)
    return FakeAnimation(times=t, rotations=rot, root_translation=root)
