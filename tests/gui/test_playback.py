"""Playing a BVH on the rig: the scan is skinned in place and goes back to rest on stop."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from gui_helpers import drag, drag_target, grabbable_landmark, landmark_display

ROOT = Path(__file__).resolve().parents[2]
#: a real walk when ../shared is there, else the project's own 4-frame test motion
MOTIONS = (ROOT.parent / "shared" / "motion" / "cmu_131_01_walk.bvh",
           ROOT / "tests" / "data" / "motion" / "tiny_poser.bvh")


@pytest.fixture
def motion_path():
    for path in MOTIONS:
        if path.exists():
            return path
    pytest.skip(f"no motion file: none of {', '.join(map(str, MOTIONS))} is there")


def test_play_a_walk_then_rest(qtbot, window, motion_path):
    vp, panel = window.viewport, window.playback
    rest = np.array(vp.meshes["scan"].points)
    rig_vertices = np.array(window.session.rig.vertices)
    name = grabbable_landmark(window)
    # the sample is wound consistently: its back faces are culled at rest
    assert vp.scan_actor.prop.GetBackfaceCulling()
    assert panel.load(motion_path)
    assert panel.motion.n_frames >= 3
    frames = []
    panel.frame_shown.connect(frames.append)
    panel.play()
    qtbot.waitUntil(lambda: len(set(frames)) >= 3, timeout=10000)
    panel.pause()
    qtbot.waitUntil(lambda: not vp._timer.isActive(), timeout=5000)
    skinned = vp.scan_points()                     # the scan's order, whatever the mesh's
    assert np.abs(skinned - rest).max() > 0.02, "the body moved"
    np.testing.assert_array_equal(window.session.rig.vertices, rig_vertices,
                                  err_msg="posing the view leaves the session's rig alone")
    assert vp.pose is not None and not np.allclose(vp.pose[0], window.session.rig.joints)
    drawn = np.array(vp.meshes["skeleton"].points)
    posed = np.concatenate(vp.pose)
    assert np.abs(drawn.min(0) - posed.min(0)).max() < 0.05, "the skeleton drawn is posed"
    assert np.abs(drawn.max(0) - posed.max(0)).max() < 0.05
    assert not any(a.visibility for a, _ in vp.actors["landmarks"])
    assert window.handles.landmark_at(*landmark_display(window, name)) is None, \
        "no landmark drag on a posed body"
    # the sample's legs part below the crotch and its forearms hang free: no web to fold
    assert vp.scan_actor.prop.GetBackfaceCulling()

    panel.method.setCurrentText("DQS")
    dqs = vp.scan_points()
    assert 0 < np.abs(dqs - skinned).max() < 0.05, "DQS differs from LBS, by millimetres"
    panel.method.setCurrentText("CoR")
    cor = vp.scan_points()
    assert 0 < np.abs(cor - skinned).max() < 0.05, "CoR differs from LBS, by millimetres"

    panel.stop()
    qtbot.waitUntil(lambda: not vp._timer.isActive(), timeout=5000)
    np.testing.assert_allclose(np.array(vp.meshes["scan"].points), rest)
    assert vp.scan_actor.prop.GetBackfaceCulling()
    assert all(a.visibility for a, _ in vp.actors["landmarks"])
    assert window.handles.landmark_at(*landmark_display(window, name)) == name


def test_an_edit_stops_playback_and_the_next_play_fits_the_new_rig(qtbot, window, motion_path):
    panel = window.playback
    assert panel.load(motion_path)
    old = panel.motion
    name = grabbable_landmark(window)
    x, y, _ = drag_target(window, name)
    drag(qtbot, window, landmark_display(window, name), (x, y))
    assert panel.motion is None and not panel.playing
    panel.play()
    assert panel.playing and panel.motion is not old
    assert panel.motion.rig is window.session.rig
    panel.stop()


def test_a_bad_motion_file_is_an_error(window, tmp_path):
    bad = tmp_path / "bad.bvh"
    bad.write_text("HIERARCHY\nROOT\n")
    assert not window.playback.load(bad)
    assert "bad.bvh" in window.last_error
    assert window.viewport.pose is None


def test_speed_loop_and_a_dropped_bvh(qtbot, window, motion_path):
    panel = window.playback
    window.open_dropped(str(motion_path))               # what a drop of the file does
    assert panel.motion is not None and panel.motion_path == motion_path
    n = panel.motion.n_frames
    # without loop, playing from near the end stops on the last frame
    panel.loop.setChecked(False)
    panel.speed.setCurrentText("2x")
    assert panel.speed_factor == 2.0
    panel.slider.setValue(max(0, n - 3))
    panel.play()
    qtbot.waitUntil(lambda: not panel.playing, timeout=10000)
    assert panel.frame == n - 1
    # with loop it wraps around and keeps playing
    panel.loop.setChecked(True)
    frames = []
    panel.frame_shown.connect(frames.append)
    panel.slider.setValue(max(0, n - 3))
    panel.play()
    qtbot.waitUntil(lambda: any(f < n - 3 for f in frames), timeout=10000)
    assert panel.playing
    panel.stop()


def test_playback_skins_into_the_scans_own_arrays(qtbot, window, motion_path):
    vp, panel = window.viewport, window.playback
    scan = vp.meshes["scan"]
    ids = (scan.__this__, scan.GetPoints().GetData().__this__,
           scan.GetPointData().GetArray("Normals").__this__)
    points, normals = vp.pose_buffers()
    address = (points.__array_interface__["data"][0], normals.__array_interface__["data"][0])
    rest = points.copy()
    props = (vp.plotter.renderer.GetViewProps().GetNumberOfItems(),
             vp.overlay.GetViewProps().GetNumberOfItems())
    assert panel.load(motion_path)
    writes = []
    plan_apply = type(panel.motion.plan).apply

    def spy(plan, matrices, **kw):
        out = kw.get("out")
        writes.append(None if out is None else tuple(a.__array_interface__["data"][0] for a in out))
        return plan_apply(plan, matrices, **kw)
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(type(panel.motion.plan), "apply", spy)
        for frame in (1, 2, 3):
            panel.slider.setValue(frame)
            qtbot.waitUntil(lambda: not vp._timer.isActive(), timeout=5000)
    assert writes == [address] * 3, "each LBS frame is written straight into the scan's arrays"
    assert vp.meshes["scan"] is scan
    assert (scan.__this__, scan.GetPoints().GetData().__this__,
            scan.GetPointData().GetArray("Normals").__this__) == ids
    points_now, normals_now = vp.pose_buffers()
    assert points_now.__array_interface__["data"][0] == address[0]
    assert np.abs(points_now - rest).max() > 0.01, "the body moved"
    lengths = np.linalg.norm(normals_now, axis=1)
    np.testing.assert_allclose(lengths, 1.0, atol=1e-4)
    assert (vp.plotter.renderer.GetViewProps().GetNumberOfItems(),
            vp.overlay.GetViewProps().GetNumberOfItems()) == props
    panel.stop()
    np.testing.assert_array_equal(vp.pose_buffers()[0], rest)


def test_a_joint_map_lets_the_motion_panel_play_unknown_names(qtbot, window, tmp_path):
    """A BVH whose joint names no scheme knows is refused with the names; given a joint map
    file, the same motion plays."""
    import json
    import re
    src = ROOT / "tests" / "data" / "motion" / "walk_line_yup_facing_-z_suffix_L.bvh"
    text = src.read_text()
    names = re.findall(r"(?:ROOT|JOINT) (\S+)", text)
    renamed = {n: f"bone{i:02d}" for i, n in enumerate(names)}
    out = re.sub(r"((?:ROOT|JOINT) )(\S+)", lambda m: m.group(1) + renamed[m.group(2)], text)
    odd = tmp_path / "odd_names.bvh"
    odd.write_text(out)
    from scanrig.io.bvh import parse_bvh
    from scanrig.motion.retarget import match_joints
    motion = parse_bvh(text)
    auto = match_joints(motion)                   # rig joint -> the original BVH joint
    mapping = {rig: renamed[motion.names[i]] for rig, i in auto.mapping.items()}
    map_file = tmp_path / "map.json"
    map_file.write_text(json.dumps(mapping))
    errors = []
    panel = window.playback
    panel.on_error = errors.append
    assert not panel.load(odd) and errors and "bone00" in errors[-1]
    assert panel.set_joint_map(map_file)
    assert panel.map_button.text() == "Joint map: map.json"
    assert panel.load(odd) and panel.motion.n_frames >= 3
    bad = tmp_path / "bad.json"
    bad.write_text("[1, 2]")
    assert not panel.set_joint_map(bad) and panel.joint_map == map_file


def _triangles(vp) -> np.ndarray:
    """(m, 3, 3) the scan mesh's triangles as drawn: its points through its faces."""
    scan = vp.meshes["scan"]
    return np.asarray(scan.points)[np.asarray(scan.regular_faces)]


def test_lbs_shows_the_skinned_mesh_in_the_plans_order(qtbot, window, motion_path):
    """LBS writes its rows in the skinning plan's order, and the viewport renumbers the faces
    and region colours to it: the triangles drawn, their colours and the points in scan
    order are those of LBS in the scan's order; DQS and the rest pose are in the scan's
    order again, with the faces and colours as they were."""
    from scanrig.motion.skinning import skin_lbs
    vp, panel = window.viewport, window.playback
    scan = vp.meshes["scan"]
    faces = np.array(scan.regular_faces)
    regions = np.array(scan.point_data["region"])
    assert panel.load(motion_path)
    m = panel.motion
    panel.slider.setValue(2)
    qtbot.waitUntil(lambda: not vp._timer.isActive(), timeout=5000)
    assert vp.vertex_order is m.plan.order
    assert not np.array_equal(m.plan.order, np.arange(len(m.plan.order))), "a real reorder"
    rig = window.session.rig
    want_v, want_n = skin_lbs(rig.vertices, vp.rest_normals, rig.skin.bones, rig.skin.weights,
                              m.matrices[2])
    np.testing.assert_allclose(vp.scan_points(), want_v, atol=1e-5)
    np.testing.assert_allclose(_triangles(vp), want_v[faces], atol=1e-5)
    shown_n = np.asarray(scan.point_data["Normals"])
    np.testing.assert_allclose(shown_n[m.plan.inverse], want_n, atol=1e-5)
    np.testing.assert_array_equal(np.asarray(scan.point_data["region"])[m.plan.inverse],
                                  regions)
    panel.method.setCurrentText("DQS")
    assert vp.vertex_order is None
    np.testing.assert_array_equal(scan.regular_faces, faces)
    dqs_v, _ = m.binding.dqs(m.matrices[2])
    np.testing.assert_allclose(_triangles(vp), dqs_v[faces], atol=1e-6)
    panel.method.setCurrentText("LBS")
    assert vp.vertex_order is m.plan.order
    panel.stop()
    assert vp.vertex_order is None
    np.testing.assert_array_equal(scan.regular_faces, faces)
    np.testing.assert_array_equal(scan.point_data["region"], regions)
    np.testing.assert_array_equal(np.asarray(scan.points), vp.rest_vertices)


def test_a_scan_that_fuses_limbs_draws_a_poses_back_faces(qtbot, window, motion_path,
                                                          monkeypatch):
    # touching thighs stretch a web as the legs part, and its triangles turn over: culled,
    # they would be holes (scanrig.rigging.mapping.limbs_joined tells such a scan)
    import scanrig_gui.viewport as viewport
    seen = []

    def joined(*args):
        seen.append(args)
        return True
    monkeypatch.setattr(viewport, "limbs_joined", joined)
    vp, panel = window.viewport, window.playback
    assert vp.scan_actor.prop.GetBackfaceCulling()
    assert panel.load(motion_path)
    panel.slider.setValue(panel.motion.n_frames // 2)
    qtbot.waitUntil(lambda: vp.pose is not None, timeout=5000)
    assert seen and not vp.scan_actor.prop.GetBackfaceCulling()
    panel.stop()
    qtbot.waitUntil(lambda: vp.pose is None, timeout=5000)
    assert vp.scan_actor.prop.GetBackfaceCulling()
