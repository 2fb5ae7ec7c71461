"""animate_command: rig + BVH -> retargeted .bvh on the scan's skeleton, or .glb."""
from __future__ import annotations

import dataclasses
import json
import struct
import sys
from pathlib import Path

import numpy as np
import pytest

import scanrig.motion.animation as animation
from scanrig.cli import main as cli_main
from scanrig.errors import ExportError, MotionError
from scanrig.frame import Frame
from scanrig.io.bvh import read_bvh
from scanrig.motion.animation import animate_command, animation_to_bvh
from scanrig.motion.retarget import RestSkeleton, pose_joints, retarget
from scanrig.motion.skinning import SkinBinding, animation_transforms, limb_volume_change
from scanrig.skeleton_def import JOINT_NAMES, JOINT_PARENT_INDEX

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from rigs_for_tests import mannequin_rig  # noqa: E402

TINY = Path(__file__).resolve().parents[1] / "data" / "motion" / "tiny_poser.bvh"


@pytest.fixture
def mm_rig():
    """The mannequin, its frame saying the scan was in millimetres."""
    return dataclasses.replace(mannequin_rig(floor=False), frame=Frame(scale=1e-3, units="mm"))


@pytest.fixture
def loaded(monkeypatch, mm_rig):
    """animate_command's rig loading answered with ``mm_rig``."""
    seen = []

    def fake_load(path: Path):
        seen.append(path)
        return mm_rig
    monkeypatch.setattr(animation, "load_rig", fake_load)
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


def test_joint_map_as_a_dict_from_the_python_api(loaded, tmp_path):
    """The window's Motion panel passes its map as a dict, not a file."""
    renamed = tmp_path / "renamed.bvh"
    renamed.write_text(TINY.read_text().replace("lShin", "joint07"))
    out = animate_command(tmp_path / "rig.json", renamed, tmp_path / "x.bvh",
                          joint_map={"left_calf": "joint07"})
    plain = animate_command(tmp_path / "rig.json", TINY, tmp_path / "y.bvh")
    np.testing.assert_allclose(read_bvh(out).frames, read_bvh(plain).frames)


@pytest.mark.parametrize("name, pattern", [
    ("out.fbx", r"expected an output ending in \.bvh or \.glb, got '\.fbx'"),
    ("out", "got 'no extension'")])
def test_bad_outputs_raise_export_error_and_write_nothing(loaded, tmp_path, name, pattern):
    with pytest.raises(ExportError, match=pattern):
        animate_command(tmp_path / "rig.json", TINY, tmp_path / name)
    assert not (tmp_path / name).exists() and loaded == []


def test_there_is_no_skinning_option_that_would_change_nothing(loaded, tmp_path, capsys):
    """A .glb is skinned linearly by every viewer and a .bvh has no mesh: no --skinning."""
    with pytest.raises(TypeError):
        animate_command(tmp_path / "rig.json", TINY, tmp_path / "x.glb", skinning="dqs")
    with pytest.raises(SystemExit) as exit_:
        cli_main(["animate", str(tmp_path / "rig.json"), str(TINY), "-o",
                  str(tmp_path / "x.glb"), "--skinning", "dqs"])
    assert exit_.value.code == 2 and "--skinning" in capsys.readouterr().err


def test_glb_output_goes_through_gltf_write_glb(loaded, mm_rig, tmp_path, monkeypatch):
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


# ------------------------------------------------------- motion written by other tools
FOREIGN = {"line_zup": TINY.with_name("walk_line_zup_facing_-y_suffix_L.bvh"),
           "line_yup": TINY.with_name("walk_line_yup_facing_-z_suffix_L.bvh")}


@pytest.fixture(scope="module")
def foreign_glbs(tmp_path_factory):
    """``scanrig animate`` (the CLI's own parser and handler, in this process so that the
    rig loading can be answered with the mannequin) on the committed foreign walks."""
    out_dir = tmp_path_factory.mktemp("foreign")
    rig = dataclasses.replace(mannequin_rig(floor=False), frame=Frame(scale=1e-3, units="mm"))
    original = animation.load_rig
    animation.load_rig = lambda path: rig
    try:
        outs = {}
        for key, path in FOREIGN.items():
            outs[key] = out_dir / f"{key}.glb"
            assert cli_main(["animate", str(out_dir / "rig.json"), str(path), "-o",
                             str(outs[key])]) == 0
    finally:
        animation.load_rig = original
    return rig, outs


def test_cli_joint_map_option(loaded, tmp_path, capsys):
    renamed = tmp_path / "renamed.bvh"
    renamed.write_text(FOREIGN["line_zup"].read_text().replace("LowerLeg_L", "joint07"))
    assert cli_main(["animate", str(tmp_path / "rig.json"), str(renamed), "-o",
                     str(tmp_path / "x.bvh")]) == 2
    err = capsys.readouterr().err
    assert "cannot map rig joints left_calf" in err and "joint07" in err and "--joint-map" in err
    mapping = tmp_path / "map.json"
    mapping.write_text(json.dumps({"left_calf": "joint07"}))
    assert cli_main(["animate", str(tmp_path / "rig.json"), str(renamed), "-o",
                     str(tmp_path / "x.bvh"), "--joint-map", str(mapping)]) == 0
    assert read_bvh(tmp_path / "x.bvh").n_frames == read_bvh(renamed).n_frames


@pytest.mark.parametrize("key", sorted(FOREIGN))
def test_foreign_walk_glb_is_validator_clean(foreign_glbs, key):
    from test_gltf import _assert_valid, _validate
    report = _validate(foreign_glbs[1][key])
    _assert_valid(report)
    assert report["info"]["animationCount"] == 1


@pytest.mark.parametrize("key", sorted(FOREIGN))
def test_blender_imports_the_foreign_walk_standing(foreign_glbs, key, tmp_path):
    from test_gltf import _blender
    rig, outs = foreign_glbs
    report = _blender(outs[key], tmp_path)
    rest_height = rig.vertices[rig.kept, 1].max() - rig.vertices[rig.kept, 1].min()
    assert rest_height > 1.6
    for when in ("first_frame", "mid_frame"):
        points = np.concatenate([np.asarray(m["positions"])
                                 for m in report[when]["meshes"].values()])
        height = points[:, 1].max() - points[:, 1].min()      # glTF axes: +Y up
        assert height >= 1.2 and height >= 0.85 * rest_height, (when, height)
    assert report["joint_max_displacement_m"]["hips"] > 1.5    # it walks (2.6 m)
