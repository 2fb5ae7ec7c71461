"""animate_command: rig + BVH -> retargeted .bvh on the scan's skeleton, or .glb."""
from __future__ import annotations

import dataclasses
import json
import struct
import sys
from pathlib import Path

import numpy as np
import pytest

import scanrig.animation as animation
from scanrig.animation import animate_command, animation_to_bvh
from scanrig.bvh import read_bvh
from scanrig.errors import ExportError, MotionError
from scanrig.frame import Frame
from scanrig.retarget import RestSkeleton, pose_joints, retarget
from scanrig.skeleton_def import JOINT_NAMES, JOINT_PARENT_INDEX
from scanrig.skinning import SkinBinding, animation_transforms, limb_volume_change

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from rigs_for_tests import mannequin_rig  # noqa: E402

TINY = Path(__file__).resolve().parents[1] / "data" / "motion" / "tiny_poser.bvh"


@pytest.fixture
def mm_rig():
    """The mannequin, its frame saying the scan was in millimetres."""
    return dataclasses.replace(mannequin_rig(floor=False), frame=Frame(scale=1e-3, units="mm"))


@pytest.fixture
def loaded(monkeypatch, mm_rig):
    """animate_command's rig loading answered with ``mm_rig`` (scanrig.rigfile is the lead's)."""
    seen = []

    def fake_load(path: Path):
        seen.append(path)
        return mm_rig
    monkeypatch.setattr(animation, "_load_rig", fake_load)
    return seen


def test_bvh_output_is_the_motion_on_the_scans_skeleton_in_its_units(loaded, mm_rig, tmp_path):
    out = animate_command(tmp_path / "rig.json", TINY, tmp_path / "out.bvh")
    assert out == tmp_path / "out.bvh" and loaded == [tmp_path / "rig.json"]
    m = read_bvh(out)
    assert m.names == JOINT_NAMES
    assert m.parents.tolist() == list(JOINT_PARENT_INDEX)
    for k, p in enumerate(JOINT_PARENT_INDEX):
        if p >= 0:   # offsets in millimetres
            np.testing.assert_allclose(m.offsets[k], 1000 * (mm_rig.joints[k] - mm_rig.joints[p]),
                                       atol=1e-5)
    src = read_bvh(TINY)
    assert m.n_frames == src.n_frames and m.frame_time == pytest.approx(src.frame_time)
    # the written file poses the skeleton exactly as the retargeted animation does
    anim = retarget(src, RestSkeleton.from_rig(mm_rig))
    _, pos, _ = m.forward_kinematics()
    np.testing.assert_allclose(pos / 1000.0, pose_joints(anim, mm_rig), atol=2e-5)


def test_animation_to_bvh_round_trips_rotations(mm_rig):
    anim = retarget(read_bvh(TINY), mm_rig)
    for order in ("ZXY", "XYZ"):
        m = animation_to_bvh(anim, mm_rig, rotation_order=order)
        dots = np.abs(np.sum(m.local_rotations() * anim.rotations, axis=-1))
        np.testing.assert_allclose(dots, 1.0, atol=1e-12)
        np.testing.assert_allclose(m.root_positions(), anim.root_translation)
    with pytest.raises(ExportError, match="permutation of XYZ"):
        animation_to_bvh(anim, mm_rig, rotation_order="XXY")


def test_fps_resamples(loaded, tmp_path):
    out = animate_command(tmp_path / "rig.json", TINY, tmp_path / "slow.bvh", fps=20.0)
    m = read_bvh(out)
    assert m.n_frames == 7 and m.frame_time == pytest.approx(0.05)   # 0.3 s at 20 fps


def test_progress_is_reported_in_order(loaded, tmp_path):
    calls = []
    animate_command(tmp_path / "rig.json", TINY, tmp_path / "p.bvh",
                    progress=lambda f, text: calls.append((f, text)))
    fractions = [f for f, _ in calls]
    assert fractions == sorted(fractions) and fractions[0] == 0.0 and fractions[-1] == 1.0
    assert all(isinstance(t, str) and t for _, t in calls)


def test_joint_map_file_is_used(loaded, tmp_path):
    text = TINY.read_text().replace("lShin", "joint07")
    renamed = tmp_path / "renamed.bvh"
    renamed.write_text(text)
    with pytest.raises(MotionError, match="left_calf"):
        animate_command(tmp_path / "rig.json", renamed, tmp_path / "x.bvh")
    mapping = tmp_path / "map.json"
    mapping.write_text(json.dumps({"left_calf": "joint07"}))
    out = animate_command(tmp_path / "rig.json", renamed, tmp_path / "x.bvh", joint_map=mapping)
    assert read_bvh(out).n_frames == 4


@pytest.mark.parametrize("name, skinning, pattern", [
    ("out.fbx", "lbs", r"expected an output ending in \.bvh or \.glb, got '\.fbx'"),
    ("out", "lbs", "got 'no extension'"),
    ("out.bvh", "linear", "skinning must be one of lbs, dqs"),
    ("out.glb", "dqs", "skinned linearly")])
def test_bad_outputs_raise_export_error_and_write_nothing(loaded, tmp_path, name, skinning,
                                                          pattern):
    with pytest.raises(ExportError, match=pattern):
        animate_command(tmp_path / "rig.json", TINY, tmp_path / name, skinning=skinning)
    assert not (tmp_path / name).exists() and loaded == []


def test_glb_output_goes_through_gltf_write_glb(loaded, mm_rig, tmp_path, monkeypatch):
    pytest.importorskip("scanrig.gltf")
    out = animate_command(tmp_path / "rig.json", TINY, tmp_path / "out.glb")
    data = out.read_bytes()
    assert data[:4] == b"glTF"
    length = struct.unpack_from("<I", data, 12)[0]
    doc = json.loads(data[20:20 + length])
    assert len(doc["animations"]) == 1
    assert [n["name"] for n in doc["nodes"][:19]] == list(JOINT_NAMES)


def test_limb_volumes_over_a_retargeted_motion(mm_rig):
    """The tube mannequin moved by the tiny motion: LBS loses some volume at the bent
    joints, DQS keeps every tube within a few percent."""
    anim = retarget(read_bvh(TINY), mm_rig)
    kept = mm_rig.kept
    verts = mm_rig.vertices[kept]
    normals = np.tile([0.0, 1.0, 0.0], (len(verts), 1))
    binding = SkinBinding.build(verts, normals, mm_rig.skin.bones[kept], mm_rig.skin.weights[kept])
    mats = animation_transforms(anim, mm_rig.joints)
    region = mm_rig.skin.region[kept]
    lbs = [binding.lbs(m)[0] for m in mats]
    dqs = [binding.dqs(m)[0] for m in mats]
    ch_lbs = limb_volume_change(verts, lbs, mm_rig.faces, region)
    ch_dqs = limb_volume_change(verts, dqs, mm_rig.faces, region)
    assert set(ch_lbs) == set(JOINT_NAMES)
    for name in JOINT_NAMES:
        assert np.all(np.abs(ch_dqs[name]) < 0.05), name
    worst_lbs = max(np.abs(v).max() for v in ch_lbs.values())
    worst_dqs = max(np.abs(v).max() for v in ch_dqs.values())
    assert worst_lbs > worst_dqs
