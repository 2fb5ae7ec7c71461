"""glTF 2.0 binary export: our own parse of the file, then Khronos glTF-Validator and Blender.

The client checks run when their tools are installed (CI installs them):
    npm install --prefix tests/tools                      (gltf-validator, pinned)
    apt-get install -y --no-install-recommends blender python3-numpy
"""
from __future__ import annotations

import json
import os
import shutil
import struct
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from helpers import skip_without_shared  # noqa: E402
from rigs_for_tests import SHARED_SCANS, FakeAnimation, mannequin_rig, truth_rig, walk_animation  # noqa: E402

from scanrig.errors import ExportError  # noqa: E402
from scanrig.io.gltf import limit_influences, write_glb  # noqa: E402
from scanrig.rig import Skin  # noqa: E402
from scanrig.skeleton_def import JOINT_NAMES, JOINT_PARENT_INDEX  # noqa: E402

TOOLS = Path(__file__).resolve().parents[1] / "tools"
_DTYPE = {5126: np.float32, 5125: np.uint32, 5123: np.uint16, 5121: np.uint8}
_WIDTH = {"SCALAR": 1, "VEC3": 3, "VEC4": 4, "MAT4": 16}


# ---- a small, strict GLB reader -------------------------------------------------------

class Glb:
    def __init__(self, path: Path) -> None:
        data = Path(path).read_bytes()
        magic, version, total = struct.unpack_from("<III", data, 0)
        assert magic == 0x46546C67 and version == 2 and total == len(data)
        jlen, jtype = struct.unpack_from("<II", data, 12)
        assert jtype == 0x4E4F534A and jlen % 4 == 0
        text = data[20:20 + jlen]
        self.json = json.loads(text.decode("utf-8"))
        assert len(text) - len(text.rstrip(b" ")) < 4          # padded with at most 3 spaces
        blen, btype = struct.unpack_from("<II", data, 20 + jlen)
        assert btype == 0x004E4942 and blen % 4 == 0
        assert 28 + jlen + blen == total
        self.bin = data[28 + jlen:28 + jlen + blen]
        assert self.json["buffers"][0]["byteLength"] <= blen <= self.json["buffers"][0][
            "byteLength"] + 3
        assert self.bin[self.json["buffers"][0]["byteLength"]:].strip(b"\0") == b""

    def accessor(self, index: int) -> np.ndarray:
        acc = self.json["accessors"][index]
        view = self.json["bufferViews"][acc["bufferView"]]
        width = _WIDTH[acc["type"]]
        dtype = np.dtype(_DTYPE[acc["componentType"]])
        start = view.get("byteOffset", 0) + acc.get("byteOffset", 0)
        assert start % dtype.itemsize == 0 and view.get("byteOffset", 0) % 4 == 0
        stride = view.get("byteStride", width * dtype.itemsize)
        assert stride == width * dtype.itemsize            # we write tightly packed views
        end = start + acc["count"] * stride
        assert end <= view.get("byteOffset", 0) + view["byteLength"]
        a = np.frombuffer(self.bin, dtype=dtype, count=acc["count"] * width, offset=start)
        return a.reshape(acc["count"], width) if width > 1 else a

    def primitive(self, mesh: int = 0) -> dict:
        return self.json["meshes"][mesh]["primitives"][0]

    def attribute(self, name: str, mesh: int = 0) -> np.ndarray:
        return self.accessor(self.primitive(mesh)["attributes"][name])


def _expected_body(rig):
    kept = rig.kept
    faces = rig.faces[kept[rig.faces].all(axis=1)]
    return int(kept.sum()), len(faces), -float(rig.vertices[kept][:, 1].min())


def _quat_matrix(q: np.ndarray) -> np.ndarray:
    x, y, z, w = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def _sample(times: np.ndarray, values: np.ndarray, t: float, rotation: bool) -> np.ndarray:
    """glTF LINEAR sampling at time t (slerp for rotations)."""
    i = int(np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(times) - 1))
    if i == len(times) - 1 or t <= times[0]:
        return values[i if t > times[0] else 0]
    a, b = values[i], values[i + 1]
    s = (t - times[i]) / (times[i + 1] - times[i])
    if not rotation:
        return (1 - s) * a + s * b
    dot = float(np.dot(a, b))
    if dot < 0:
        b, dot = -b, -dot
    if dot > 0.9995:
        q = (1 - s) * a + s * b
    else:
        th = np.arccos(dot)
        q = (np.sin((1 - s) * th) * a + np.sin(s * th) * b) / np.sin(th)
    return q / np.linalg.norm(q)


def gltf_skinned_positions(glb: Glb, t: float, mesh: int = 0) -> np.ndarray:
    """The mesh's vertices as a glTF viewer poses them at time t (spec semantics, LBS)."""
    doc = glb.json
    nodes = doc["nodes"]
    skin = doc["skins"][0]
    trs = {j: [np.asarray(nodes[j].get("translation", [0, 0, 0]), float),
               np.asarray(nodes[j].get("rotation", [0, 0, 0, 1]), float)] for j in skin["joints"]}
    for anim in doc.get("animations", [])[:1]:
        for c in anim["channels"]:
            smp = anim["samplers"][c["sampler"]]
            rotation = c["target"]["path"] == "rotation"
            value = _sample(glb.accessor(smp["input"]).astype(float),
                            glb.accessor(smp["output"]).astype(float), t, rotation)
            trs[c["target"]["node"]][1 if rotation else 0] = value
    world = {}
    for j in skin["joints"]:                                # parents come first
        local = np.eye(4)
        local[:3, :3] = _quat_matrix(trs[j][1])
        local[:3, 3] = trs[j][0]
        parent = next((p for p in skin["joints"] if j in nodes[p].get("children", [])), None)
        world[j] = (world[parent] if parent is not None else np.eye(4)) @ local
    ibm = glb.accessor(skin["inverseBindMatrices"]).astype(float).reshape(-1, 4, 4)
    joint_mats = np.stack([world[j] @ ibm[k].T for k, j in enumerate(skin["joints"])])
    pos = glb.attribute("POSITION", mesh).astype(float)
    bones = glb.attribute("JOINTS_0", mesh).astype(int)
    weights = glb.attribute("WEIGHTS_0", mesh).astype(float)
    homog = np.column_stack([pos, np.ones(len(pos))])
    mats = np.einsum("vk,vkab->vab", weights, joint_mats[bones])
    return np.einsum("vab,vb->va", mats, homog)[:, :3]


def _check_skin(glb: Glb, mesh: int = 0) -> tuple[np.ndarray, np.ndarray]:
    joints = glb.attribute("JOINTS_0", mesh)
    weights = glb.attribute("WEIGHTS_0", mesh).astype(np.float64)
    assert joints.dtype == np.uint16 and weights.shape[1] == 4
    assert np.abs(weights.sum(axis=1) - 1.0).max() < 1e-6
    assert (weights >= 0).all() and (weights.max(axis=1) > 0).all()   # no unweighted vertex
    assert (joints < len(JOINT_NAMES)).all()
    assert ((weights > 0).sum(axis=1) <= 4).all()
    return joints, weights


# ---- fixtures --------------------------------------------------------------------------

@pytest.fixture(scope="module")
def lifted_rig():
    return mannequin_rig(lift=0.1)                      # feet 10 cm above the floor


@pytest.fixture(scope="module")
def animated_glb(tmp_path_factory, lifted_rig):
    path = tmp_path_factory.mktemp("glb") / "walk.glb"
    write_glb(path, lifted_rig, animation=walk_animation(lifted_rig), lod_triangles=300)
    return path


@pytest.fixture(scope="module")
def truth_glb(tmp_path_factory):
    skip_without_shared(SHARED_SCANS / "adult_male.truth.json")
    rig = truth_rig()
    path = tmp_path_factory.mktemp("glb") / "truth.glb"
    write_glb(path, rig, animation=walk_animation(rig), lod_triangles=500)
    return path


def test_export_modules_import_no_gui() -> None:
    code = ("import sys, scanrig.io.gltf, scanrig.io.markups, scanrig.io.lod; "
            "bad = [m for m in ('PySide6', 'pyvista', 'pyvistaqt', 'vtk') if m in sys.modules]; "
            "print(','.join(bad))")
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    assert run.stdout.strip() == ""


# ---- our own parse ---------------------------------------------------------------------

def test_file_structure_and_body(tmp_path: Path, lifted_rig) -> None:
    path = write_glb(tmp_path / "static.glb", lifted_rig)
    assert path == tmp_path / "static.glb"
    glb = Glb(path)
    doc = glb.json
    assert doc["asset"]["version"] == "2.0"
    n_kept, n_faces, lift = _expected_body(lifted_rig)
    assert n_kept < len(lifted_rig.vertices) and n_faces < len(lifted_rig.faces)
    prim = glb.primitive()
    pos = glb.attribute("POSITION")
    acc = doc["accessors"][prim["attributes"]["POSITION"]]
    assert acc["count"] == n_kept and pos.shape == (n_kept, 3)
    assert acc["min"] == pos.min(axis=0).tolist() and acc["max"] == pos.max(axis=0).tolist()
    assert acc["min"][1] == 0.0                                        # feet on y = 0
    expected = (lifted_rig.vertices[lifted_rig.kept] + (0, lift, 0)).astype(np.float32)
    np.testing.assert_array_equal(pos, expected)
    idx = glb.accessor(prim["indices"])
    assert idx.dtype == np.uint32 and len(idx) == 3 * n_faces and idx.max() < n_kept
    normals = glb.attribute("NORMAL")
    np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0, atol=1e-6)
    _check_skin(glb)
    for view in doc["bufferViews"]:
        assert view["byteOffset"] % 4 == 0
        assert view.get("byteStride", 4) % 4 == 0


def test_normals_point_outwards_on_a_tube(tmp_path: Path) -> None:
    rig = mannequin_rig(floor=False)
    glb = Glb(write_glb(tmp_path / "n.glb", rig))
    pos, nrm = glb.attribute("POSITION").astype(float), glb.attribute("NORMAL").astype(float)
    j = JOINT_NAMES.index("left_calf")                  # a vertical tube: normals radial
    on = (rig.skin.region[rig.kept] == j) & (rig.skin.u[rig.kept] > 0.2) & (
        rig.skin.u[rig.kept] < 0.8)
    lift = -rig.vertices[:, 1].min()
    head, tail = rig.joints[j] + (0, lift, 0), rig.tails[j] + (0, lift, 0)
    d = (tail - head) / np.linalg.norm(tail - head)
    radial = pos[on] - head
    radial -= (radial @ d)[:, None] * d
    radial /= np.linalg.norm(radial, axis=1, keepdims=True)
    assert np.einsum("ij,ij->i", radial, nrm[on]).min() > 0.9


def test_skeleton_nodes_skin_and_scene(tmp_path: Path, lifted_rig) -> None:
    glb = Glb(write_glb(tmp_path / "s.glb", lifted_rig))
    doc = glb.json
    _, _, lift = _expected_body(lifted_rig)
    nodes = doc["nodes"]
    assert [n["name"] for n in nodes[:19]] == list(JOINT_NAMES)
    for j, p in enumerate(JOINT_PARENT_INDEX):
        if p >= 0:
            assert j in nodes[p]["children"]
        assert "rotation" not in nodes[j] and "mesh" not in nodes[j]
    world = np.zeros((19, 3))
    for j, p in enumerate(JOINT_PARENT_INDEX):           # parents come first
        world[j] = np.asarray(nodes[j]["translation"]) + (world[p] if p >= 0 else 0.0)
    np.testing.assert_allclose(world, lifted_rig.joints + (0, lift, 0), atol=1e-12)
    (skin,) = doc["skins"]
    assert skin["joints"] == list(range(19)) and skin["skeleton"] == 0
    ibm = glb.accessor(skin["inverseBindMatrices"]).reshape(19, 4, 4).transpose(0, 2, 1)
    for j in range(19):                                   # translation(-joint), column-major
        expect = np.eye(4)
        expect[:3, 3] = -world[j]
        np.testing.assert_allclose(ibm[j], expect, atol=1e-6)
    body = nodes[19]
    assert body["mesh"] == 0 and body["skin"] == 0 and "translation" not in body
    assert doc["scenes"][doc["scene"]]["nodes"] == [0, 19]


def test_animation_channels(animated_glb: Path, lifted_rig) -> None:
    glb = Glb(animated_glb)
    anim = walk_animation(lifted_rig)
    _, _, lift = _expected_body(lifted_rig)
    (a,) = glb.json["animations"]
    assert len(a["channels"]) == 20
    rot = {c["target"]["node"]: a["samplers"][c["sampler"]] for c in a["channels"]
           if c["target"]["path"] == "rotation"}
    trans = [(c["target"]["node"], a["samplers"][c["sampler"]]) for c in a["channels"]
             if c["target"]["path"] == "translation"]
    assert sorted(rot) == list(range(19)) and [n for n, _ in trans] == [0]
    for sampler in list(rot.values()) + [trans[0][1]]:
        assert sampler["interpolation"] == "LINEAR"
        times_acc = glb.json["accessors"][sampler["input"]]
        assert times_acc["min"] == [0.0] and times_acc["max"] == [float(np.float32(anim.times[-1]))]
    np.testing.assert_allclose(glb.accessor(rot[0]["input"]), anim.times, atol=1e-6)
    thigh = JOINT_NAMES.index("left_thigh")
    q = glb.accessor(rot[thigh]["output"])
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-6)
    np.testing.assert_allclose(q, anim.rotations[:, thigh], atol=1e-6)
    hips = glb.accessor(trans[0][1]["output"])
    np.testing.assert_allclose(hips, anim.root_translation + (0, lift, 0), atol=1e-6)


def test_file_poses_like_scanrig_skinning(animated_glb: Path, lifted_rig) -> None:
    """A glTF viewer and scanrig.motion.skinning (the contract's LBS) pose the rig alike."""
    from scanrig.motion import skinning
    glb = Glb(animated_glb)
    anim = walk_animation(lifted_rig)
    kept = lifted_rig.kept
    _, _, lift = _expected_body(lifted_rig)
    matrices = skinning.global_transforms(lifted_rig.joints, JOINT_PARENT_INDEX,
                                          anim.rotations, anim.root_translation)
    normals = glb.attribute("NORMAL").astype(float)
    for f in (0, 7, len(anim.times) - 1):
        ours, _ = skinning.skin_lbs(lifted_rig.vertices[kept], normals, lifted_rig.skin.bones[kept],
                                    lifted_rig.skin.weights[kept], matrices[f])
        viewer = gltf_skinned_positions(glb, float(np.float32(anim.times[f])))
        assert np.abs(viewer - (np.asarray(ours, float) + (0, lift, 0))).max() < 1e-4


def test_quaternions_kept_on_one_hemisphere(tmp_path: Path, lifted_rig) -> None:
    anim = walk_animation(lifted_rig)
    rot = anim.rotations.copy()
    rot[1::2] *= -1.0                                     # the same rotations, signs flipped
    glb = Glb(write_glb(tmp_path / "h.glb", lifted_rig, animation=FakeAnimation(
        anim.times, rot, anim.root_translation)))
    a = glb.json["animations"][0]
    for c in a["channels"][:19]:
        q = glb.accessor(a["samplers"][c["sampler"]]["output"]).astype(float)
        assert (np.einsum("ij,ij->i", q[1:], q[:-1]) > 0).all()


@pytest.mark.parametrize("change, match", [
    (lambda a: FakeAnimation(a.times[::-1], a.rotations, a.root_translation),
     r"increase strictly"),
    (lambda a: FakeAnimation(a.times - 1.0, a.rotations, a.root_translation), r"start at >= 0"),
    (lambda a: FakeAnimation(a.times, a.rotations[:, :18], a.root_translation),
     r"rotations \(F, 19, 4\)"),
    (lambda a: FakeAnimation(a.times, a.rotations * 0, a.root_translation), r"are zero"),
    (lambda a: FakeAnimation(a.times, a.rotations, a.root_translation * np.nan), r"finite"),
    (lambda a: object(), r"must have numeric times"),
])
def test_bad_animation_raises(tmp_path: Path, lifted_rig, change, match) -> None:
    path = tmp_path / "bad.glb"
    with pytest.raises(ExportError, match=match):
        write_glb(path, lifted_rig, animation=change(walk_animation(lifted_rig)))
    assert not path.exists()


def test_retarget_animation_type_and_joint_order(tmp_path: Path, lifted_rig) -> None:
    from scanrig.motion import retarget
    walk = walk_animation(lifted_rig)
    anim = retarget.Animation(times=walk.times, rotations=walk.rotations,
                              root_translation=walk.root_translation)
    plain = Glb(write_glb(tmp_path / "a.glb", lifted_rig, animation=anim))
    order = list(reversed(range(19)))                     # the same motion, joints reversed

    @dataclass(frozen=True)
    class Reordered:
        times: np.ndarray
        rotations: np.ndarray
        root_translation: np.ndarray
        joint_names: tuple

    shuffled = Reordered(walk.times, walk.rotations[:, order], walk.root_translation,
                         tuple(JOINT_NAMES[i] for i in order))
    again = Glb(write_glb(tmp_path / "b.glb", lifted_rig, animation=shuffled))
    assert plain.bin == again.bin
    bad = Reordered(walk.times, walk.rotations, walk.root_translation,
                    ("pelvis",) + JOINT_NAMES[1:])
    with pytest.raises(ExportError, match=r"rig's 19 joints.*'pelvis'"):
        write_glb(tmp_path / "c.glb", lifted_rig, animation=bad)


def _with_skin(rig, **changes):
    fields = {k: getattr(rig.skin, k) for k in ("region", "bones", "weights", "u", "r", "theta")}
    fields.update(changes)
    from dataclasses import replace
    return replace(rig, skin=Skin(**fields))


def test_unweighted_kept_vertex_is_refused(tmp_path: Path, lifted_rig) -> None:
    w = lifted_rig.skin.weights.copy()
    w[5] = 0.0
    with pytest.raises(ExportError, match=r"1 of \d+ kept vertices have all-zero weights "
                                          r"\(first: rig vertex 5\)"):
        write_glb(tmp_path / "z.glb", _with_skin(lifted_rig, weights=w))


def test_non_finite_vertex_is_refused(tmp_path: Path, lifted_rig) -> None:
    from dataclasses import replace
    v = lifted_rig.vertices.copy()
    v[3, 1] = np.nan
    with pytest.raises(ExportError, match=r"1 have NaN or infinity"):
        write_glb(tmp_path / "nan.glb", replace(lifted_rig, vertices=v))


def test_rig_with_nothing_kept_is_refused(tmp_path: Path, lifted_rig) -> None:
    from dataclasses import replace
    rig = replace(lifted_rig, kept=np.zeros(len(lifted_rig.vertices), dtype=bool))
    with pytest.raises(ExportError, match=r"no kept vertices"):
        write_glb(tmp_path / "e.glb", rig)


def test_more_than_four_influences_trimmed_smoothly() -> None:
    bones = np.array([[1, 2, 3, 4, 5, 6], [7, 7, 0, 0, 0, 0], [3, 0, 0, 0, 0, 0]])
    weights = np.array([[0.05, 0.3, 0.1, 0.2, 0.25, 0.1], [0.25, 0.25, 0, 0, 0, 0],
                        [0.0, 0.0, 0, 0, 0, 0.0]])
    weights[2, 0] = 2.0
    b, w = limit_influences(bones, weights)
    assert b.shape == w.shape == (3, 4) and b.dtype == np.uint16 and w.dtype == np.float32
    assert b[0].tolist() == [2, 5, 4, 3]                  # the 4 largest, largest first
    np.testing.assert_allclose(w[0], np.array([0.3, 0.25, 0.2, 0.1]) / 0.85, rtol=1e-6)
    assert b[1].tolist() == [7, 0, 0, 0] and w[1].tolist() == [1.0, 0, 0, 0]  # repeats merged
    assert b[2].tolist() == [3, 0, 0, 0] and w[2, 0] == 1.0


@settings(max_examples=200, deadline=None)
@given(k=st.integers(1, 8), data=st.data())
def test_limit_influences_property(k: int, data) -> None:
    n = data.draw(st.integers(1, 20))
    bones = data.draw(arrays(np.int64, (n, k), elements=st.integers(0, 18)))
    weights = data.draw(arrays(np.float64, (n, k), elements=st.floats(0, 1)))
    weights[:, 0] += 1e-3                                 # every vertex has some weight
    b, w = limit_influences(bones, weights)
    assert np.abs(w.astype(np.float64).sum(axis=1) - 1.0).max() < 1e-6
    assert (w >= 0).all() and (b < 19).all()
    dense = np.zeros((n, 19))
    np.add.at(dense, (np.repeat(np.arange(n), k), bones.ravel()), weights.ravel())
    top = -np.sort(-dense, axis=1)[:, :4]                 # what a smooth trim keeps
    np.testing.assert_allclose(w, top / top.sum(axis=1, keepdims=True), rtol=1e-5, atol=1e-6)
    for i in range(n):                                     # the bones kept carry those weights
        used = w[i] > 0
        assert len(set(b[i][used].tolist())) == used.sum()
        np.testing.assert_allclose(dense[i, b[i][used]] / top[i].sum(), w[i][used], rtol=1e-5,
                                   atol=1e-6)
        assert (w[i][used] >= 1e-7).all()


def test_limit_influences_refuses_bad_weights() -> None:
    with pytest.raises(ExportError, match=r"finite and non-negative"):
        limit_influences(np.zeros((2, 4)), np.array([[1.0, -0.5, 0, 0], [1, 0, 0, 0]]))
    with pytest.raises(ExportError, match=r"2 of 2 vertices have all-zero weights"):
        limit_influences(np.zeros((2, 4)), np.zeros((2, 4)))


# ---- level of detail -------------------------------------------------------------------

@pytest.mark.parametrize("target", [300, 1000])
def test_lod_mesh_keeps_every_bone(tmp_path: Path, target: int) -> None:
    rig = mannequin_rig(rings=12, segments=16)
    glb = Glb(write_glb(tmp_path / "lod.glb", rig, lod_triangles=target))
    assert [m["name"] for m in glb.json["meshes"]] == ["body", "body_lod"]
    lod_node = glb.json["nodes"][20]
    assert lod_node["mesh"] == 1 and lod_node["skin"] == 0
    assert glb.json["scenes"][0]["nodes"] == [0, 19, 20]
    tris = len(glb.accessor(glb.primitive(1)["indices"])) // 3
    assert 0.7 * target <= tris <= 1.05 * target
    joints, weights = _check_skin(glb, mesh=1)
    assert set(joints[weights > 0].tolist()) == set(range(19))
    # each simplified vertex carries the weights of the nearest full-resolution vertex
    full = glb.attribute("POSITION").astype(float)
    lod = glb.attribute("POSITION", mesh=1).astype(float)
    nearest = np.argmin(((lod[:, None, :] - full[None]) ** 2).sum(axis=2), axis=1)
    full_w = glb.attribute("WEIGHTS_0")
    same = (weights.astype(np.float32) == full_w[nearest]).all(axis=1)
    assert (~same).sum() <= 19                            # but for the keep-every-bone repair


def test_lod_repair_gives_a_lost_bone_a_vertex() -> None:
    from scanrig.io.lod import keep_every_bone
    full = np.array([[0.0, 0, 0], [0.1, 0, 0], [1.0, 0, 0], [1.1, 0, 0]])
    bones = np.array([[0, 0], [1, 0], [2, 0], [0, 0]])
    weights = np.array([[1.0, 0], [1.0, 0], [1.0, 0], [1.0, 0]])
    lod = np.array([[0.0, 0, 0], [0.04, 0, 0], [1.0, 0, 0]])
    nearest = np.array([0, 0, 2])                         # bone 1 has no simplified vertex
    assert keep_every_bone(lod, full, bones, weights, nearest).tolist() == [0, 1, 2]
    # the closest simplified vertex is the only one of bone 0: the next closest gives way
    lod = np.array([[0.0, 0, 0], [0.6, 0, 0], [1.0, 0, 0]])
    nearest = np.array([0, 2, 2])
    assert keep_every_bone(lod, full, bones, weights, nearest).tolist() == [0, 1, 2]


def test_lod_keeps_small_regions_of_a_hard_labelled_scan() -> None:
    from scanrig.io import mesh as meshio
    from scanrig.io.gltf import limit_influences
    from scanrig.io.lod import simplify_skinned
    scan = SHARED_SCANS / "adult_male.ply"
    skip_without_shared(scan)
    vertices, faces = meshio.load_mesh(scan)
    truth = json.loads((SHARED_SCANS / "adult_male.truth.json").read_text())
    rename = {"torso_upper": "uppertrunk", "torso_lower": "lowertrunk", "pelvis": "hips"}
    bone_of = np.array([JOINT_NAMES.index(rename.get(r, r)) for r in truth["regions"]])
    labels = np.load(SHARED_SCANS / "adult_male.labels.npy")
    kept = labels >= 0
    remap = np.full(len(vertices), -1)
    remap[kept] = np.arange(kept.sum())
    faces = remap[faces[kept[faces].all(axis=1)]]
    bones, weights = limit_influences(bone_of[labels[kept]][:, None], np.ones((kept.sum(), 1)))
    for target in (300, 500):                  # one bone per vertex: clavicles get lost first
        lod = simplify_skinned(vertices[kept] / 1000.0, faces, bones, weights,
                               target_triangles=target)
        assert set(lod.bones[lod.weights > 0].tolist()) == set(range(19))
        assert abs(len(lod.faces) - target) <= 0.05 * target


def test_lod_on_truth_joints_keeps_every_bone(truth_glb: Path) -> None:
    glb = Glb(truth_glb)
    joints, weights = _check_skin(glb, mesh=1)
    assert set(joints[weights > 0].tolist()) == set(range(19))


def test_lod_too_small_is_refused(tmp_path: Path, lifted_rig) -> None:
    with pytest.raises(ExportError, match=r"at least 4 triangles: got lod_triangles=2"):
        write_glb(tmp_path / "tiny.glb", lifted_rig, lod_triangles=2)


# ---- real clients ----------------------------------------------------------------------

def _validate(path: Path) -> dict:
    if shutil.which("node") is None:
        pytest.skip("node is not installed (CI installs it): glTF-Validator not run")
    if not (TOOLS / "node_modules" / "gltf-validator").is_dir():
        pytest.skip("gltf-validator is not installed: run `npm install --prefix tests/tools`")
    run = subprocess.run(["node", str(TOOLS / "validate_gltf.js"), str(path)],
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    return json.loads(run.stdout)


def _assert_valid(report: dict) -> None:
    errors = [m for m in report["issues"]["messages"] if m["severity"] == 0]
    assert report["issues"]["numErrors"] == 0, errors[:10]


def test_khronos_validator_catches_a_broken_file(tmp_path: Path, lifted_rig) -> None:
    path = write_glb(tmp_path / "good.glb", lifted_rig)
    glb = Glb(path)
    acc = glb.json["accessors"][glb.primitive()["attributes"]["WEIGHTS_0"]]
    data = bytearray(path.read_bytes())
    jlen = struct.unpack_from("<I", data, 12)[0]
    at = 28 + jlen + glb.json["bufferViews"][acc["bufferView"]]["byteOffset"]
    struct.pack_into("<f", data, at, 3.0)                 # first vertex's weights sum to > 1
    broken = tmp_path / "broken.glb"
    broken.write_bytes(bytes(data))
    report = _validate(broken)
    assert report["issues"]["numErrors"] > 0
    assert any(m["code"] == "ACCESSOR_WEIGHTS_NON_NORMALIZED" for m in report["issues"]["messages"])


def test_khronos_validator_static(tmp_path: Path, lifted_rig) -> None:
    report = _validate(write_glb(tmp_path / "static.glb", lifted_rig))
    _assert_valid(report)
    assert report["issues"]["numWarnings"] == 0, report["issues"]["messages"][:10]
    assert report["info"]["hasSkins"] and report["info"]["animationCount"] == 0


def test_khronos_validator_animated_with_lod(animated_glb: Path) -> None:
    report = _validate(animated_glb)
    _assert_valid(report)
    assert report["issues"]["numWarnings"] == 0, report["issues"]["messages"][:10]
    assert report["info"]["animationCount"] == 1 and report["info"]["drawCallCount"] == 2


def test_khronos_validator_truth_rig(truth_glb: Path) -> None:
    _assert_valid(_validate(truth_glb))


def _blender(path: Path, tmp_path: Path) -> dict:
    exe = shutil.which("blender")
    if exe is None:
        pytest.skip("blender is not installed (CI: apt-get install blender python3-numpy)")
    out = tmp_path / f"{path.stem}.blender.json"
    # Blender's embedded Python finds its standard library from the first python3 on PATH:
    # with a pyenv or venv python first it loads that one's (and no numpy), so give it the
    # system's PATH and none of the Python environment variables.
    env = {k: v for k, v in os.environ.items()
           if not k.startswith(("PYENV", "PYTHON", "VIRTUAL_ENV", "CONDA"))}
    env["PATH"] = os.pathsep.join([os.path.dirname(exe), "/usr/bin", "/bin"])
    run = subprocess.run([exe, "-b", "--factory-startup", "--python",
                          str(TOOLS / "blender_check.py"), "--", str(path), str(out)],
                         capture_output=True, text=True, timeout=600, env=env)
    assert out.exists(), f"blender_check.py wrote nothing: {run.stdout[-2000:]}"
    report = json.loads(out.read_text())
    assert run.returncode == 0 and "error" not in report, (report.get("error"), run.stderr[-2000:])
    return report


def test_blender_imports_rig_and_motion(animated_glb: Path, lifted_rig, tmp_path: Path) -> None:
    report = _blender(animated_glb, tmp_path)
    assert report["armature_count"] == 1
    assert sorted(report["bone_names"]) == sorted(JOINT_NAMES)
    assert report["mesh_count"] == 2
    body = next(m for m in report["meshes"] if m["name"] == "body")
    assert body["vertex_count"] == int(lifted_rig.kept.sum())
    for mesh in report["meshes"]:
        assert mesh["unweighted_vertices"] == 0 and mesh["armature_modifier"]
        assert set(mesh["vertex_groups"]) <= set(JOINT_NAMES)
    assert report["action_count"] >= 1
    assert report["action"]["frame_end"] > report["action"]["frame_start"]
    moved = report["joint_max_displacement_m"]
    assert moved["hips"] == pytest.approx(0.4, abs=0.01)   # walk_animation: 0.4 m forward
    assert moved["left_foot"] > 0.2 and moved["right_foot"] > 0.2
    assert min(report["mesh_max_displacement_mid_m"].values()) > 0.1
    # Blender poses the mesh as glTF's rules say it should be posed
    glb = Glb(animated_glb)
    mid = report["mid_frame"]
    for m, name in enumerate(("body", "body_lod")):
        sample = mid["meshes"][name]
        expect = gltf_skinned_positions(glb, mid["time_s"], mesh=m)[sample["indices"]]
        got = np.asarray(sample["positions"])
        assert np.abs(got - expect).max() < 1e-3, name
        rest = glb.attribute("POSITION", m)[sample["indices"]]
        assert np.abs(got - rest).max() > 0.1               # and it did move


def test_blender_imports_truth_rig(truth_glb: Path, tmp_path: Path) -> None:
    report = _blender(truth_glb, tmp_path)
    assert report["armature_count"] == 1 and sorted(report["bone_names"]) == sorted(JOINT_NAMES)
    assert all(m["unweighted_vertices"] == 0 for m in report["meshes"])


# ---- real scans through the pipeline ---------------------------------------------------

REAL_SCANS = ["adult_male", "male_floor_outliers_yaw30"]


@pytest.fixture(scope="module", params=REAL_SCANS)
def real_glb(request, tmp_path_factory):
    scan = SHARED_SCANS / f"{request.param}.ply"
    skip_without_shared(scan)
    from scanrig.jobs import rig_scan
    rig = rig_scan(scan)
    path = tmp_path_factory.mktemp("real") / f"{request.param}.glb"
    write_glb(path, rig, animation=walk_animation(rig), lod_triangles=300)
    return rig, path


def test_real_scan_glb(real_glb) -> None:
    rig, path = real_glb
    glb = Glb(path)
    n_kept, n_faces, _ = _expected_body(rig)
    assert len(glb.attribute("POSITION")) == n_kept
    assert len(glb.accessor(glb.primitive()["indices"])) == 3 * n_faces
    assert glb.json["accessors"][glb.primitive()["attributes"]["POSITION"]]["min"][1] == 0.0
    _check_skin(glb)
    joints, weights = _check_skin(glb, mesh=1)
    assert set(joints[weights > 0].tolist()) == set(range(19))


def test_real_scan_validator(real_glb) -> None:
    _assert_valid(_validate(real_glb[1]))


def test_real_scan_blender(real_glb, tmp_path: Path) -> None:
    rig, path = real_glb
    report = _blender(path, tmp_path)
    assert report["armature_count"] == 1 and sorted(report["bone_names"]) == sorted(JOINT_NAMES)
    assert all(m["unweighted_vertices"] == 0 for m in report["meshes"])
    body = next(m for m in report["meshes"] if m["name"] == "body")
    assert body["vertex_count"] == int(rig.kept.sum())
    glb = Glb(path)
    sample = report["mid_frame"]["meshes"]["body"]
    expect = gltf_skinned_positions(glb, report["mid_frame"]["time_s"])[sample["indices"]]
    assert np.abs(np.asarray(sample["positions"]) - expect).max() < 1e-3
