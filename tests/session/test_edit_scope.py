"""What an edit recomputes: docs/CONTRACTS.md's table is the code's, and edits keep to it."""
import re

import numpy as np
import pytest
from helpers import ROOT

from scanrig.errors import LandmarkError
from scanrig.rigging.skeleton import joints_using
from scanrig.session import RigSession
from scanrig.skeleton_def import LANDMARK_NAMES


def test_the_contracts_table_is_the_dependency_table():
    text = (ROOT / "docs" / "CONTRACTS.md").read_text()
    rows = dict(re.findall(r"^\| `(\w+)` \| ([^|]*) \|$", text, flags=re.M))
    assert set(rows) == set(LANDMARK_NAMES)
    for name, joints in rows.items():
        listed = set() if joints.strip() == "-" else {j.strip() for j in joints.split(",")}
        assert listed == set(joints_using(name)), name


def test_every_edit_moves_only_the_joints_its_landmark_drives(sample_copy):
    s = RigSession.open(sample_copy)
    for name in LANDMARK_NAMES:
        p = s.landmark_info[name].position
        ch = s.move_landmark(name, p + np.array([0.004, 0.02, 0.004]), internal=True)
        assert ch.joints <= joints_using(name), (name, ch.joints - joints_using(name))
        assert not (ch.recomputed & RigSession.SCAN_PRODUCTS)
        s.undo()


def test_incremental_regions_and_weights_equal_a_full_recompute(sample_copy):
    """Every landmark's edit in turn (each on top of the ones before): the regions, the
    influences and the weights the session keeps are a full solve's.  All 23, so that an
    edit that changes only what a stage derives (the legs' or the arms' contact, a region
    boundary far from the landmark) is covered too."""
    from scanrig.rigging.pipeline import solve_rig
    s = RigSession.open(sample_copy)
    for name in LANDMARK_NAMES:
        p = s.landmark_info[name].position
        s.move_landmark(name, p + np.array([0.006, 0.025, 0.004]), internal=True)
        full, _, _ = solve_rig(s.model, s.landmark_info)
        assert np.array_equal(full.skin.region, s.rig.skin.region), name
        assert np.array_equal(full.skin.bones, s.rig.skin.bones), name
        np.testing.assert_allclose(full.skin.weights, s.rig.skin.weights, atol=1e-6,
                                   err_msg=name)


def test_saving_under_another_name_and_saving_landmarks_only(sample_copy, tmp_path):
    s = RigSession.open(sample_copy)
    p = s.landmark_info["left_knee"].position
    s.move_landmark("left_knee", p + np.array([0.0, 0.02, 0.0]), internal=True)
    paths = s.save(tmp_path, name="take2")
    assert paths["rig"].name == "take2.rig.json" and s.rig_path == paths["rig"]
    assert not s.dirty
    s.apply_landmarks({"crotch": None})          # an incomplete set: no rig to save
    with pytest.raises(LandmarkError, match="place the missing landmarks crotch"):
        s.save(tmp_path)
    s.move_landmark("left_knee", p, internal=True)
    assert s.dirty
    mrk = s.save_landmarks(tmp_path)
    assert mrk.name == f"{sample_copy.stem}.mrk.json" and not s.dirty
    from scanrig.io.rigfile import read_landmark_file
    back = read_landmark_file(mrk, expect_units=s.units)
    assert set(back) == set(s.landmarks) and "crotch" not in back


def test_weights_left_by_a_drag_are_those_of_a_full_recompute(sample_copy):
    """Edits in a row leave their regions' weights for later; the rig, when asked for, has
    exactly the weights a full solve of the final landmarks gives."""
    from scanrig.rigging.pipeline import solve_rig
    s = RigSession.open(sample_copy)
    drag = s.new_drag_id()
    base = s.landmark_info["left_elbow"].position
    for k in range(4):
        ch = s.move_landmark("left_elbow", base + np.array([0.0, 0.006 * k, 0.0]),
                             internal=True, drag_id=drag)
    for name in ("right_armpit", "crotch", "left_knee"):
        p = s.landmark_info[name].position
        ch = s.move_landmark(name, p + np.array([0.004, 0.02, 0.003]), internal=True)
        assert "weights" not in ch.recomputed
    assert s.pending_weights, "the weights were left for later"
    full, _, _ = solve_rig(s.model, s.landmark_info)
    assert np.array_equal(full.skin.region, s.vertex_regions)
    np.testing.assert_allclose(full.skin.weights, s.rig.skin.weights, atol=1e-6)
    np.testing.assert_allclose(full.skin.u, s.rig.skin.u, atol=1e-6)
    assert not s.pending_weights


def test_the_shoulder_is_cut_again_only_when_its_acromion_moves(sample_copy, monkeypatch):
    """The hanging arm's cap search reads the shoulder's contour points near the acromion:
    an armpit or elbow edit, which places the shoulder joint again, reuses them, and each
    acromion edit cuts them once (it places the joint as placed and at the cap's own
    elevation), giving the joint a fresh session gives."""
    from scanrig.rigging import sections
    s = RigSession.open(sample_copy)
    cuts = []
    plain = sections.HorizontalSections.points_near

    def counted(self, point, radius):
        cuts.append(np.array(point, float))
        return plain(self, point, radius)
    monkeypatch.setattr(sections.HorizontalSections, "points_near", counted)
    for name in ("left_armpit", "left_elbow", "left_armpit"):
        p = s.landmark_info[name].position
        s.move_landmark(name, p + np.array([0.004, -0.006, 0.003]), internal=True)
    assert cuts == []
    p = s.landmark_info["left_acromion"].position
    s.move_landmark("left_acromion", p + np.array([0.003, -0.004, 0.002]), internal=True)
    assert len(cuts) == 1
    # a surface that remembers nothing places the same joints
    from scanrig.rigging.skeleton import place_joints
    body = s.model.body
    body._latest.clear()
    body._memo.clear()
    state = s._state
    L = {n: lm.position for n, lm in state.landmarks.items()}
    np.testing.assert_array_equal(place_joints(L, body), state.joints)
