"""RigSession: what an edit recomputes, undo/redo, drag merging, save and reopen."""
import json

import numpy as np
import pytest
from helpers import SAMPLE, open_session_copy, undo_all_after

from scanrig.errors import LandmarkError, ScanRigError
from scanrig.session import RigSession
from scanrig.skeleton_def import JOINT_NAMES

LEG_REGIONS = [JOINT_NAMES.index(n) for n in JOINT_NAMES if n.endswith(("thigh", "calf", "foot"))]


@pytest.fixture(scope="module")
def opened(tmp_path_factory):
    return open_session_copy(tmp_path_factory, SAMPLE)


@pytest.fixture
def session(opened):
    """The module's session, with every edit undone afterwards."""
    yield from undo_all_after(opened)


def test_moving_the_left_elbow_recomputes_only_what_depends_on_it(session):
    r0 = session.vertex_regions.copy()
    w0 = session.rig.skin.weights.copy()
    j0 = session.joints
    elbow = session.landmark_info["left_elbow"].position
    ch = session.move_landmark("left_elbow", elbow + [0, 0.04, 0.01], internal=True)
    assert not (ch.recomputed & RigSession.SCAN_PRODUCTS)
    assert {"joints", "regions"} <= ch.recomputed
    # the weights of the regions it touched wait until the rig is asked for (a drag's heavy
    # work waits for its end), and are then those of a full recompute (test_edit_scope.py)
    assert "weights" not in ch.recomputed
    assert ch.landmarks == {"left_elbow"}
    assert "left_lowerarm" in ch.joints
    assert not ({"right_lowerarm", "left_calf", "hips", "neck"} & ch.joints)
    legs = np.isin(r0, LEG_REGIONS)
    assert np.array_equal(session.vertex_regions[legs], r0[legs])
    np.testing.assert_array_equal(session.rig.skin.weights[legs], w0[legs])
    # the elbow's plane moved 4 cm, so the arm's regions changed where it passed
    assert ch.regions_changed and not np.array_equal(session.vertex_regions, r0)
    j1 = session.joints
    assert not np.allclose(j1["left_lowerarm"], j0["left_lowerarm"])
    np.testing.assert_array_equal(j1["right_lowerarm"], j0["right_lowerarm"])
    # the landmark is on the surface, marked manual
    info = session.landmark_info["left_elbow"]
    assert info.source == "manual"
    assert np.linalg.norm(session.closest_surface_point(info.position) - info.position) < 1e-9


def test_incremental_result_equals_a_full_recompute(session):
    from scanrig.rigging.pipeline import solve_rig
    elbow = session.landmark_info["left_knee"].position
    session.move_landmark("left_knee", elbow + [0.0, 0.05, 0.0], internal=True)
    full, _, _ = solve_rig(session.model, session.landmark_info)
    np.testing.assert_allclose(full.joints, session.rig.joints)
    assert np.array_equal(full.skin.region, session.rig.skin.region)
    np.testing.assert_allclose(full.skin.weights, session.rig.skin.weights, atol=1e-6)


def test_25_moves_then_25_undos_restore_exactly(session):
    rng = np.random.default_rng(3)
    j0 = session.rig.joints.copy()
    r0 = session.vertex_regions.copy()
    w0 = session.rig.skin.weights.copy()
    base = session.landmark_info["left_elbow"].position
    for _ in range(25):
        session.move_landmark("left_elbow", base + rng.normal(0, 0.03, 3), internal=True)
    moved = full_state(session)
    for _ in range(25):
        assert session.undo() is not None
    assert session.undo() is None
    np.testing.assert_array_equal(session.rig.joints, j0)
    np.testing.assert_array_equal(session.vertex_regions, r0)
    np.testing.assert_array_equal(session.rig.skin.weights, w0)
    # redo after undo is the identity: every product is back as it was after the 25 moves
    for _ in range(25):
        assert session.redo() is not None
    assert not session.can_redo and session.redo() is None
    assert_same_state(full_state(session), moved)


def full_state(session) -> dict:
    """Copies of everything an edit can change: landmarks (position, source), joints,
    regions, skin (bones, weights) and the separating planes."""
    rig = session.rig
    return {"landmarks": {n: (lm.position.copy(), lm.source)
                          for n, lm in session.landmark_info.items()},
            "joints": rig.joints.copy(), "regions": session.vertex_regions.copy(),
            "bones": rig.skin.bones.copy(), "weights": rig.skin.weights.copy(),
            "planes": [(pl.joint, pl.kind, np.array(pl.origin), np.array(pl.normal))
                       for pl in rig.planes]}


def assert_same_state(got: dict, want: dict) -> None:
    assert got["landmarks"].keys() == want["landmarks"].keys()
    for n, (pos, source) in want["landmarks"].items():
        np.testing.assert_array_equal(got["landmarks"][n][0], pos, err_msg=n)
        assert got["landmarks"][n][1] == source, n
    for key in ("joints", "regions", "bones", "weights"):
        np.testing.assert_array_equal(got[key], want[key], err_msg=key)
    assert [p[:2] for p in got["planes"]] == [p[:2] for p in want["planes"]]
    for a, b in zip(got["planes"], want["planes"]):
        np.testing.assert_array_equal(a[2], b[2])
        np.testing.assert_array_equal(a[3], b[3])


def test_one_drag_is_one_undo_step(session):
    base = session.landmark_info["right_wrist"].position
    j0 = session.rig.joints.copy()
    drag = session.new_drag_id()
    for k in range(10):
        session.move_landmark("right_wrist", base + [0, 0.003 * k, 0], internal=True, drag_id=drag)
    session.undo()
    np.testing.assert_array_equal(session.rig.joints, j0)
    assert not session.can_undo


def test_reset_and_observers(session):
    seen = []
    session.subscribe(seen.append)
    try:
        auto = session.landmark_info["left_knee"].position.copy()
        moved = session.move_landmark("left_knee", auto + [0, 0.03, 0], internal=True)
        reset = session.reset_landmark("left_knee")
        assert session.landmark_info["left_knee"].source == "auto"
        np.testing.assert_array_equal(session.landmark_info["left_knee"].position, auto)
        # each observer got each edit's own Change, in order
        assert seen == [moved, reset]
        assert all(c.landmarks == {"left_knee"} and "left_calf" in c.joints for c in seen)
    finally:
        session.unsubscribe(seen.append)


def test_bad_edits_leave_the_session_as_it_was(session):
    j0 = session.rig.joints.copy()
    with pytest.raises(LandmarkError, match="unknown landmark"):
        session.move_landmark("left_elbo", [0, 0, 0])
    with pytest.raises(LandmarkError, match="finite"):
        session.move_landmark("left_elbow", [np.nan, 0, 0])
    np.testing.assert_array_equal(session.rig.joints, j0)
    assert not session.can_undo


def test_save_then_reopen_restores_landmarks_and_joints(session, tmp_path):
    base = session.landmark_info["left_elbow"].position
    session.move_landmark("left_elbow", base + [0, 0.02, 0], internal=True)
    assert session.dirty
    paths = session.save(tmp_path)
    assert not session.dirty
    session.move_landmark("left_elbow", base + [0, 0.03, 0], internal=True)
    assert session.dirty
    session.undo()                      # back to the saved state: clean again
    assert not session.dirty
    # the rig.json names its scan: copy the scan beside it, as a user would
    (tmp_path / session.scan_path.name).write_bytes(session.scan_path.read_bytes())
    again = RigSession.open(paths["rig"])
    for n, p in session.landmarks.items():
        np.testing.assert_allclose(again.landmarks[n], p, atol=1e-6)
    for n, p in session.joints.items():
        np.testing.assert_allclose(again.joints[n], p, atol=1e-6)
    assert again.landmark_info["left_elbow"].source == "manual"


def test_autosave_edits_round_trip(session):
    base = session.landmark_info["left_ankle"].position
    session.move_landmark("left_ankle", base + [0, 0.02, 0], internal=True)
    edits = json.loads(json.dumps(session.edits()))
    target = session.rig.joints.copy()
    session.undo()
    session.apply_edits(edits)
    np.testing.assert_allclose(session.rig.joints, target, atol=1e-9)


def test_warnings_flag_asymmetric_limbs(session):
    assert not any(w.code == "asymmetric_bones" for w in session.warnings)
    wrist = session.landmark_info["left_wrist"].position
    fingertip = session.landmark_info["left_fingertip"].position
    # drag the left wrist down to the fingertip: the left arm gets much longer
    session.move_landmark("left_wrist", fingertip + 0.3 * (wrist - fingertip), internal=True)
    flagged = [w for w in session.warnings if w.code == "asymmetric_bones"]
    assert flagged and any("left_wrist" in w.landmarks for w in flagged)


def test_a_failing_recompute_keeps_the_last_good_rig(session, monkeypatch):
    import scanrig.session as sess
    j0 = session.rig.joints.copy()
    base = session.landmark_info["left_elbow"].position

    def broken(*a, **k):
        raise FloatingPointError("simulated")
    monkeypatch.setattr(sess, "solve_rig", broken)
    with pytest.raises(ScanRigError, match="last good rig is kept"):
        session.move_landmark("left_elbow", base + [0, 0.02, 0], internal=True)
    np.testing.assert_array_equal(session.rig.joints, j0)
    assert not session.can_undo
    monkeypatch.undo()
    session.move_landmark("left_elbow", base + [0, 0.02, 0], internal=True)
    monkeypatch.setattr(sess, "solve_rig", broken)
    j1 = session.rig.joints.copy()
    with pytest.raises(ScanRigError):
        session.undo()
    np.testing.assert_array_equal(session.rig.joints, j1)
    assert session.can_undo                       # the edit is still there to undo later


def test_every_landmark_edit_equals_a_full_recompute(session):
    """Moving any one landmark re-snaps exactly the joints a full recompute would change."""
    from scanrig.rigging.pipeline import solve_rig
    from scanrig.skeleton_def import LANDMARK_NAMES
    for name in LANDMARK_NAMES:
        p = session.landmark_info[name].position
        session.move_landmark(name, p + [0.004, 0.03, 0.004], internal=True)
        full, _, _ = solve_rig(session.model, session.landmark_info)
        np.testing.assert_allclose(full.joints, session.rig.joints, atol=1e-12, err_msg=name)
        session.undo()


def test_doubted_landmarks_follow_the_qa_without_building_the_rig(session, monkeypatch):
    from scanrig.rigging import qa
    monkeypatch.setattr(qa, "ERROR_PROBABILITY", -1.0)      # every detected landmark doubted
    elbow = session.landmark_info["left_elbow"].position
    session.move_landmark("left_elbow", elbow + [0, 0.01, 0], internal=True)
    doubts = session.doubted_landmarks
    assert session.pending_weights, "asking for the doubts does not build the rig"
    assert "left_elbow" not in doubts                         # moved: manual, not doubted
    rig = session.rig
    auto = {n for n, lm in session.landmark_info.items()
            if lm.source == "auto" and n in qa.LANDMARK_JOINT}
    assert session.doubted_landmarks == qa.doubted_landmarks(rig.warnings) == auto
