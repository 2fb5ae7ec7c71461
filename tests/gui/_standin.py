"""TEST-ONLY stand-in for ``scanrig.session.RigSession`` until the real one lands.

Builds a rig from a reference scan's truth joints and labels, so the window, its layers and
its handles can be exercised.  Delete this file once ``core/session.py`` exists.
"""
from __future__ import annotations

import hashlib
import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from scanrig.errors import LandmarkError, RigFileError, ScanError, ScanFileNotFound
from scanrig.frame import Frame
from scanrig.rig import Landmark, Plane, Rig, Skin
from scanrig.skeleton_def import JOINT_NAMES, JOINT_PARENT, LANDMARK_NAMES

_REGION_MAP = {"torso_upper": "uppertrunk", "torso_lower": "lowertrunk", "pelvis": "hips"}
#: landmark -> joint it moves (stand-in dependency)
_DRIVES = {f"{s}_{lm}": f"{s}_{j}" for s in ("left", "right")
           for lm, j in (("elbow", "lowerarm"), ("wrist", "hand"), ("knee", "calf"),
                         ("ankle", "foot"), ("acromion", "upperarm"), ("hip", "thigh"))}
_NEAR = {"head_top": "head_top", "neck": "neck", "chest": "uppertrunk", "waist": "lowertrunk",
         "crotch": "hips"}


def read_ply(path: Path) -> tuple[np.ndarray, np.ndarray]:
    data = Path(path).read_bytes()
    end = data.find(b"end_header\n")
    if end < 0:
        raise ScanError(f"{path}: not a PLY file")
    header = data[:end].decode("ascii").splitlines()
    nv = nf = 0
    for line in header:
        if line.startswith("element vertex"):
            nv = int(line.split()[-1])
        elif line.startswith("element face"):
            nf = int(line.split()[-1])
    if nv == 0 or nf == 0:
        raise ScanError(f"scan has no faces: got {nv} vertices and {nf} faces in {path}")
    off = end + len(b"end_header\n")
    v = np.frombuffer(data, np.float32, nv * 3, off).reshape(nv, 3).astype(np.float64)
    rec = np.dtype([("n", "u1"), ("i", "<i4", 3)])
    f = np.frombuffer(data, rec, nf, off + nv * 12)["i"].astype(np.int64)
    return v, f


@dataclass(frozen=True)
class Change:
    recomputed: frozenset = frozenset()
    landmarks: frozenset = frozenset()
    joints: frozenset = frozenset()
    regions_changed: bool = False
    seconds: float = 0.0


class StandInSession:
    SCAN_PRODUCTS = frozenset({"slices", "simplified", "medial_axes"})

    @classmethod
    def open(cls, path, *, units=None, up=None, landmarks=None, progress=None):
        path = Path(path)
        if not path.exists():
            raise ScanFileNotFound(f"no such file: {path}")
        saved = None
        if path.name.endswith(".rig.json"):
            try:
                saved = json.loads(path.read_text())
            except ValueError as e:
                raise RigFileError(f"{path}: not a rig.json ({e})") from None
            rig_path, path = path, path.parent / saved["scan"]
        else:
            rig_path = None
        if progress:
            progress(0.1, "reading scan")
        s = cls(path)
        s.rig_path = rig_path
        if saved:
            for name, xyz in saved["manual"].items():
                s._set(name, s.frame.to_internal(np.asarray(xyz)), "manual")
            s._build()
            s._saved_state = dict(s._lm)
        if progress:
            progress(1.0, "done")
        return s

    def __init__(self, path: Path):
        verts, faces = read_ply(path)
        truth_path = path.with_name(path.name[:-4] + ".truth.json")
        if not truth_path.exists():
            raise ScanError(f"stand-in needs {truth_path.name} beside the scan")
        truth = json.loads(truth_path.read_text())
        labels = np.load(path.with_name(path.name[:-4] + ".labels.npy")).astype(np.int16)
        self.scan_path = path
        self.rig_path = None
        self.units = truth["units"]
        self.frame = Frame(rotation=np.array([[1, 0, 0], [0, 0, 1], [0, -1, 0]], float),
                           scale=1e-3, units="mm", up="z")
        iv = self.frame.to_internal(verts)
        self._tree = cKDTree(iv)
        tj = {k: self.frame.to_internal(np.asarray(v)) for k, v in truth["joints"].items()}
        self._auto_joints = np.array([tj[n] for n in JOINT_NAMES])
        names = [_REGION_MAP.get(r, r) for r in truth["regions"]]
        lut = np.array([JOINT_NAMES.index(n) for n in names], np.int16)
        region = np.where(labels >= 0, lut[np.maximum(labels, 0)], -1).astype(np.int16)
        self._auto_region = region
        rng = np.random.default_rng(0)
        auto = {}
        for lm in LANDMARK_NAMES:
            if lm in _DRIVES:
                target = tj[_DRIVES[lm]]
            elif lm in _NEAR:
                target = tj[_NEAR[lm]]
            else:
                side, part = lm.split("_", 1)
                target = tj.get(lm, tj.get(f"{side}_{'hand' if part == 'fingertip' else 'shoulder'}"))
            p = iv[self._tree.query(target)[1]]
            conf = 0.3 if lm == "right_knee" else float(rng.uniform(0.6, 1.0))
            auto[lm] = Landmark(p, "auto", conf)
        self._auto = auto
        self._lm = dict(auto)
        self._faces = faces
        self._verts = iv
        self._undo: list = []
        self._redo: list = []
        self._subs: list = []
        self._saved_state = dict(self._lm)
        self._sha = hashlib.sha256(path.read_bytes()).hexdigest()
        self._build()
        self.medial_axes = {"left_arm": self._auto_joints[[6, 7, 8]],
                            "right_arm": self._auto_joints[[10, 11, 12]],
                            "trunk": self._auto_joints[[0, 1, 2, 3, 4]],
                            "left_leg": self._auto_joints[[13, 14, 15]],
                            "right_leg": self._auto_joints[[16, 17, 18]]}
        self.simplified = (iv[:0], faces[:0])
        self.region_names = JOINT_NAMES

    # -- products ---------------------------------------------------------------------------
    def _build(self) -> None:
        joints = self._auto_joints.copy()
        for lm, j in _DRIVES.items():
            d = self._lm[lm].position - self._auto[lm].position
            joints[JOINT_NAMES.index(j)] += d
        planes = []
        for i, n in enumerate(JOINT_NAMES):
            p = JOINT_PARENT[n]
            if p is None:
                continue
            kind = ("shoulder" if n.endswith("upperarm") else
                    "three_fifths" if n.endswith("_shoulder") else "bisector")
            d = joints[i] - joints[JOINT_NAMES.index(p)]
            planes.append(Plane(n, kind, joints[i], d / (np.linalg.norm(d) or 1)))
        region = self._auto_region.copy()
        for side in ("left", "right"):
            for up, low, end in (("upperarm", "lowerarm", "hand"), ("thigh", "calf", "foot")):
                ua, la = (JOINT_NAMES.index(f"{side}_{b}") for b in (up, low))
                limb = np.isin(region, (ua, la))
                n = joints[JOINT_NAMES.index(f"{side}_{end}")] - joints[ua]
                region[limb] = np.where((self._verts[limb] - joints[la]) @ n > 0, la, ua)
        tails = joints.copy()
        self.rig = Rig(frame=self.frame, vertices=self._verts, faces=self._faces,
                       kept=region >= 0, joints=joints, tails=tails, landmarks=dict(self._lm),
                       planes=tuple(planes),
                       skin=Skin(region, np.zeros((len(region), 4)), np.zeros((len(region), 4)),
                                 np.zeros(len(region)), np.zeros(len(region)), np.zeros(len(region))),
                       source_file=str(self.scan_path), source_sha256=self._sha)

    @property
    def landmark_info(self):
        return dict(self._lm)

    @property
    def landmarks(self):
        return {k: self.frame.to_source(v.position) for k, v in self._lm.items()}

    @property
    def joints(self):
        return {n: self.frame.to_source(p) for n, p in zip(JOINT_NAMES, self.rig.joints)}

    @property
    def vertex_regions(self):
        return self.rig.skin.region

    @property
    def region_counts(self):
        r = self.rig.skin.region
        return {n: int(np.count_nonzero(r == i)) for i, n in enumerate(JOINT_NAMES)}

    @property
    def warnings(self):
        return [f"{n}: empty region" for n, c in self.region_counts.items() if c == 0]

    @property
    def can_undo(self):
        return bool(self._undo)

    @property
    def can_redo(self):
        return bool(self._redo)

    @property
    def dirty(self):
        return any(self._lm[k] is not self._saved_state[k] for k in self._lm)

    def closest_surface_point(self, xyz):
        return self._verts[self._tree.query(np.asarray(xyz, float))[1]].copy()

    # -- edits --------------------------------------------------------------------------------
    def _set(self, name, internal_xyz, source):
        if name not in self._lm:
            raise LandmarkError(f"unknown landmark {name!r}")
        old = self._lm[name]
        self._lm[name] = Landmark(self.closest_surface_point(internal_xyz), source, 1.0)
        return old

    def _commit(self, names, t0):
        before = self.rig
        self._build()
        ch = Change(frozenset({"joints", "planes", "regions"}), frozenset(names),
                    frozenset(n for i, n in enumerate(JOINT_NAMES)
                              if not np.array_equal(before.joints[i], self.rig.joints[i])),
                    not np.array_equal(before.skin.region, self.rig.skin.region),
                    time.perf_counter() - t0)
        for cb in list(self._subs):
            cb(ch)
        return ch

    def move_landmark(self, name, xyz, *, internal=False, drag_id=None):
        t0 = time.perf_counter()
        p = np.asarray(xyz, float) if internal else self.frame.to_internal(np.asarray(xyz, float))
        if not np.all(np.isfinite(p)):
            raise LandmarkError(f"{name}: position must be finite, got {xyz}")
        old = self._set(name, p, "manual")
        top = self._undo[-1] if self._undo else None
        if drag_id is not None and top and top[0] == drag_id and top[1] == name:
            pass
        else:
            self._undo.append((drag_id, name, old))
        self._redo.clear()
        return self._commit({name}, t0)

    def reset_landmark(self, name):
        t0 = time.perf_counter()
        self._undo.append((None, name, self._lm[name]))
        self._lm[name] = self._auto[name]
        self._redo.clear()
        return self._commit({name}, t0)

    def new_drag_id(self):
        self._drag = getattr(self, "_drag", 0) + 1
        return self._drag

    def undo(self):
        if not self._undo:
            return None
        t0 = time.perf_counter()
        d, name, old = self._undo.pop()
        self._redo.append((d, name, self._lm[name]))
        self._lm[name] = old
        return self._commit({name}, t0)

    def redo(self):
        if not self._redo:
            return None
        t0 = time.perf_counter()
        d, name, new = self._redo.pop()
        self._undo.append((d, name, self._lm[name]))
        self._lm[name] = new
        return self._commit({name}, t0)

    def save(self, out_dir=None):
        out = Path(out_dir) if out_dir else self.scan_path.parent
        out.mkdir(parents=True, exist_ok=True)
        stem = self.scan_path.name[:-4]
        rp = out / f"{stem}.rig.json"
        manual = {k: self.frame.to_source(v.position).tolist()
                  for k, v in self._lm.items() if v.source == "manual"}
        scan = Path(self.scan_path)
        rp.write_text(json.dumps({"scan": str(scan.resolve()), "manual": manual}))
        self._saved_state = dict(self._lm)
        self.rig_path = rp
        return {"rig": rp}

    def subscribe(self, cb):
        self._subs.append(cb)

    def unsubscribe(self, cb):
        if cb in self._subs:
            self._subs.remove(cb)

    def edits(self):
        return {"manual": {k: self.frame.to_source(v.position).tolist()
                           for k, v in self._lm.items() if v.source == "manual"}}

    def apply_edits(self, d):
        t0 = time.perf_counter()
        for k, xyz in d["manual"].items():
            self._undo.append((None, k, self._set(k, self.frame.to_internal(np.asarray(xyz)), "manual")))
        return self._commit(set(d["manual"]), t0)
