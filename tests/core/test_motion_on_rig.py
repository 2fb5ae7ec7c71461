"""The four shared motion files played on a scan rigged by the pipeline, skinned in full."""
import numpy as np
import pytest
from helpers import SHARED, needs_shared

from scanrig.io.bvh import read_bvh
from scanrig.motion.retarget import match_joints, retarget
from scanrig.motion.skinning import SkinBinding, animation_transforms

MOTION = SHARED / "motion"
FILES = ["accad_swagger_walk.bvh", "cmu_01_01_jumps.bvh", "cmu_131_01_walk.bvh",
         "cmu_131_03_hop.bvh"]


@pytest.fixture(scope="module")
def binding(sample_rig):
    rig = sample_rig
    kept = rig.kept
    V = rig.vertices[kept]
    from scanrig.geometry import vertex_normals
    N = vertex_normals(rig.vertices, rig.faces)[kept]
    return SkinBinding.build(V, N, rig.skin.bones[kept], rig.skin.weights[kept]), V


@needs_shared
@pytest.mark.parametrize("name", FILES)
def test_motion_plays_on_the_rigged_sample(sample_rig, binding, name):
    bind, rest = binding
    m = read_bvh(MOTION / name)
    anim = retarget(m, sample_rig)
    assert anim.n_frames == m.n_frames
    mats = animation_transforms(anim, sample_rig.joints)
    # the standing frame: the CMU files start standing; the ACCAD walk never stops, so the
    # frame where the mocap's own head is highest
    _, pos, _ = m.forward_kinematics()
    head = match_joints(m).mapping["head"]
    standing = 0 if name.startswith("cmu") else int(np.argmax(pos[:, head, 1]))
    frames = sorted({0, standing, m.n_frames // 3, m.n_frames // 2, m.n_frames - 1})
    rest_h = rest[:, 1].max() - rest[:, 1].min()
    for f in frames:
        v, n = bind.lbs(mats[f])
        assert np.all(np.isfinite(v)) and np.all(np.isfinite(n)), f"NaN at frame {f}"
        if f == standing:
            assert abs(v[:, 1].min()) < 0.06, "feet off the floor in the standing frame"
            h = v[:, 1].max() - v[:, 1].min()
            assert abs(h / rest_h - 1.0) < 0.03, f"height {h:.3f} m vs rest {rest_h:.3f} m"
