"""End to end through the CLI: rig -> interchange files -> other tools, and back."""
import json
import subprocess
import sys

import numpy as np
import pytest
from helpers import SHARED, needs_shared
from test_gltf import _blender, _validate

from scanrig.io.bvh import read_bvh
from scanrig.skeleton_def import JOINT_NAMES


def run(*args):
    r = subprocess.run([sys.executable, "-m", "scanrig", *map(str, args)], capture_output=True,
                       text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    return r


@pytest.fixture(scope="module")
def rigged_sample(tmp_path_factory):
    from helpers import SAMPLE
    d = tmp_path_factory.mktemp("rigged")
    scan = d / SAMPLE.name
    scan.write_bytes(SAMPLE.read_bytes())
    run("rig", scan, "-o", d)
    return d, scan


def test_markups_read_back_with_landmarks_give_the_same_rig(rigged_sample, tmp_path):
    d, scan = rigged_sample
    first = json.loads((d / "sample_person.rig.json").read_text())
    run("rig", scan, "-o", tmp_path, "--landmarks", d / "sample_person.mrk.json")
    second = json.loads((tmp_path / "sample_person.rig.json").read_text())
    assert all(l["source"] == "manual" for l in second["landmarks"].values())
    for n in JOINT_NAMES:
        np.testing.assert_allclose(second["joints"][n]["position"],
                                   first["joints"][n]["position"], atol=0.5)   # mm
    assert second["regions"] == first["regions"]


def test_rest_bvh_has_the_skeleton_in_the_scans_units(rigged_sample):
    d, _ = rigged_sample
    m = read_bvh(d / "sample_person.bvh")
    assert list(m.names) == list(JOINT_NAMES) and m.n_frames == 1
    doc = json.loads((d / "sample_person.rig.json").read_text())
    # the calf bone's length in the file equals the rig's knee-to-ankle distance (mm)
    calf = np.linalg.norm(m.offsets[m.index("left_foot")])
    j = {n: np.array(v["position"]) for n, v in doc["joints"].items()}
    assert calf == pytest.approx(np.linalg.norm(j["left_foot"] - j["left_calf"]), rel=1e-4)


def test_static_glb_passes_the_khronos_validator(rigged_sample):
    d, _ = rigged_sample
    report = _validate(d / "sample_person.glb")
    assert report["issues"]["numErrors"] == 0
    assert report["info"]["hasSkins"]


@needs_shared
def test_adult_female_walks_in_a_valid_glb_that_blender_opens(tmp_path):
    scan = SHARED / "scans" / "adult_female.ply"
    motion = SHARED / "motion" / "cmu_131_01_walk.bvh"
    run("rig", scan, "-o", tmp_path)
    out = tmp_path / "walk.glb"
    run("animate", tmp_path / "adult_female.rig.json", motion, "-o", out)
    report = _validate(out)
    assert report["issues"]["numErrors"] == 0, report["issues"]["messages"][:5]
    assert report["info"]["animationCount"] == 1
    b = _blender(out, tmp_path)
    assert b["armature_count"] == 1 and sorted(b["bone_names"]) == sorted(JOINT_NAMES)
    assert all(m["unweighted_vertices"] == 0 for m in b["meshes"])
    moved = b["joint_max_displacement_m"]
    assert moved["hips"] > 1.0                      # the walk travels
    assert moved["left_foot"] > 0.5 and moved["right_foot"] > 0.5
    assert min(b["mesh_max_displacement_mid_m"].values()) > 0.1   # and the body moves with it
    # the retargeted motion as BVH on the scan's own skeleton
    run("animate", tmp_path / "adult_female.rig.json", motion, "-o", tmp_path / "walk.bvh")
    m = read_bvh(tmp_path / "walk.bvh")
    assert list(m.names) == list(JOINT_NAMES) and m.n_frames == read_bvh(motion).n_frames
    assert np.all(np.isfinite(m.frames))
