"""The window around the viewport: files, errors, panels, undo keys, autosave, closing."""
from __future__ import annotations

import json

import numpy as np
from gui_helpers import (
    drag,
    drag_target,
    grabbable_landmark,
    landmark_display,
    landmarks_array,
    open_and_wait,
)
from PySide6.QtCore import QMimeData, QPoint, Qt, QTimer, QUrl
from PySide6.QtGui import QDropEvent
from PySide6.QtWidgets import QApplication


def _drag_one(qtbot, window):
    name = grabbable_landmark(window)
    x, y, _ = drag_target(window, name)
    drag(qtbot, window, landmark_display(window, name), (x, y))
    assert window.session.landmark_info[name].source == "manual"
    return name


def test_save_then_reopen_restores_landmarks_and_joints(qtbot, window, new_window):
    name = _drag_one(qtbot, window)
    assert window.session.dirty and window.windowTitle().startswith(window.session.scan_path.name + " *")
    assert window.save()
    assert not window.session.dirty and "*" not in window.windowTitle()
    rig_path = window.session.rig_path
    assert rig_path is not None and rig_path.name.endswith(".rig.json") and rig_path.exists()
    lms, joints = window.session.landmarks, window.session.joints

    other = new_window()
    s2 = open_and_wait(qtbot, other, rig_path)
    assert s2.landmark_info[name].source == "manual"
    assert sorted(s2.landmarks) == sorted(lms)
    for n in lms:
        np.testing.assert_allclose(s2.landmarks[n], lms[n], atol=1e-6)
    for n in joints:
        np.testing.assert_allclose(s2.joints[n], joints[n], atol=1e-6)
    assert str(rig_path.resolve()) in other.recent_files()


def test_bad_file_shows_an_error_and_keeps_the_rig(qtbot, window, tmp_path):
    s = window.session
    lms = landmarks_array(s)
    bad = tmp_path / "empty.ply"
    bad.write_bytes(b"")
    with qtbot.waitSignal(window.error_shown, timeout=60000) as blocker:
        window.open_path(bad)
    message = blocker.args[0]
    assert "empty.ply" in message and "\n" not in message
    assert window.last_error == message
    assert window.session is s and window.isVisible()
    assert window.viewport.session is s and "scan" in window.viewport.actors
    np.testing.assert_array_equal(landmarks_array(s), lms)
    _drag_one(qtbot, window)            # the window still works


def test_missing_file_shows_an_error(qtbot, window, tmp_path):
    with qtbot.waitSignal(window.error_shown, timeout=60000):
        window.open_path(tmp_path / "nowhere.ply")
    assert window.session is not None


def test_failing_session_call_is_shown_not_raised(qtbot, window, monkeypatch):
    from scanrig.errors import LandmarkError

    def boom(*a, **k):
        raise LandmarkError("left_elbow: cannot snap joint: no medial axis near it")
    monkeypatch.setattr(window.session, "move_landmark", boom)
    name = grabbable_landmark(window)
    x, y, _ = drag_target(window, name)
    drag(qtbot, window, landmark_display(window, name), (x, y))
    assert window.last_error.endswith("no medial axis near it")
    assert len(window.errors) == 1, "one message per failed drag"
    assert window.handles.dragging is None


def test_table_row_selects_and_centres_and_resets(qtbot, window):
    panel, s = window.landmark_panel, window.session
    assert panel.table.rowCount() == len(s.landmark_info)
    name = _drag_one(qtbot, window)
    row = panel.rows[name]
    assert panel.table.item(row, 1).text() == "manual"
    assert panel.table.item(row, 0).toolTip()
    window.landmark_panel.table.clearSelection()
    other = next(n for n in panel.rows if n != name)
    panel.table.selectRow(panel.rows[other])
    assert window.viewport.selected == other
    np.testing.assert_allclose(window.viewport.plotter.camera.focal_point,
                               s.landmark_info[other].position, atol=1e-9)
    assert other in panel.description.text()

    button = panel.table.cellWidget(row, 4)
    assert button.isEnabled()
    qtbot.mouseClick(button, Qt.LeftButton)
    assert s.landmark_info[name].source == "auto"
    assert panel.table.item(row, 1).text() == "auto"
    assert window.qa_panel.last_edit.text().endswith("ms")


def test_qa_panel_shows_region_counts(window):
    counts = window.session.region_counts
    table = window.qa_panel.counts
    assert table.rowCount() == len(counts)
    shown = {table.item(r, 0).text(): int(table.item(r, 1).text()) for r in range(table.rowCount())}
    assert shown == {k: int(v) for k, v in counts.items()}


def test_undo_redo_keys(qtbot, window):
    s = window.session
    lms = landmarks_array(s)
    _drag_one(qtbot, window)
    moved = landmarks_array(s)
    window.activateWindow()
    qtbot.waitUntil(lambda: QApplication.activeWindow() is window, timeout=5000)
    qtbot.keyClick(window.viewport.plotter.interactor, Qt.Key_Z, Qt.ControlModifier)
    np.testing.assert_array_equal(landmarks_array(s), lms)
    qtbot.keyClick(window.viewport.plotter.interactor, Qt.Key_Z,
                   Qt.ControlModifier | Qt.ShiftModifier)
    np.testing.assert_array_equal(landmarks_array(s), moved)


def test_autosave_is_offered_at_the_next_open(qtbot, window, new_window, scan_path):
    name = _drag_one(qtbot, window)
    pos = np.asarray(window.session.landmark_info[name].position)
    autosave = window.autosave.path
    qtbot.waitUntil(autosave.exists, timeout=5000)     # written on its own after the edit
    assert json.loads(autosave.read_text())["edits"]

    other = new_window()          # as if the first window had been killed
    s2 = open_and_wait(qtbot, other, scan_path)
    qtbot.waitUntil(lambda: s2.landmark_info[name].source == "manual", timeout=5000)
    np.testing.assert_allclose(s2.landmark_info[name].position, pos, atol=1e-6)
    assert s2.can_undo, "restoring is an undoable step"
    assert other.save() and not autosave.exists(), "saving deletes the autosave"


def test_close_with_unsaved_edits_asks(qtbot, window, monkeypatch):
    _drag_one(qtbot, window)
    window.write_autosave()
    asked = []
    monkeypatch.setattr(type(window), "ask_save_changes", lambda self: asked.append(1) or "cancel")
    window.close()
    assert asked and window.isVisible(), "cancel keeps the window open"
    monkeypatch.setattr(type(window), "ask_save_changes", lambda self: "discard")
    autosave = window.autosave.path
    window.close()
    assert not window.isVisible() and not autosave.exists()


def test_drop_a_file_opens_it(qtbot, window, tmp_path):
    bad = tmp_path / "dropped.ply"
    bad.write_bytes(b"ply\n")
    mime = QMimeData()
    mime.setUrls([QUrl.fromLocalFile(str(bad))])
    event = QDropEvent(QPoint(10, 10), Qt.CopyAction, mime, Qt.LeftButton, Qt.NoModifier)
    with qtbot.waitSignal(window.error_shown, timeout=60000):
        window.dropEvent(event)
    assert "dropped.ply" in window.last_error


def test_import_landmark_json(qtbot, window, tmp_path):
    s = window.session
    name = "left_elbow" if "left_elbow" in s.landmarks else sorted(s.landmarks)[0]
    target = np.asarray(s.landmarks[name]) + np.array([0.0, 0.0, 1.0]) * (30 if s.units == "mm" else 0.03)
    f = tmp_path / "lm.json"
    other = "right_knee" if name != "right_knee" else "left_knee"
    f.write_text(json.dumps({"landmarks": {name: {"position": target.tolist()},
                                           other: s.landmarks[other].tolist()}}))
    assert window.import_landmarks(f) == 2
    assert s.landmark_info[name].source == "manual" == s.landmark_info[other].source
    window.undo()
    assert s.landmark_info[name].source == "auto" and not s.can_undo, "one undo step"
    (tmp_path / "junk.json").write_text("[1, 2]")
    assert window.import_landmarks(tmp_path / "junk.json") == 0
    assert "junk.json" in window.last_error
    f.write_text(json.dumps({"landmarks": {"not_a_landmark": [0, 0, 0]}}))
    assert window.import_landmarks(f) == 0 and "not_a_landmark" in window.last_error


def test_layer_toggles(window):
    for layer, action in window.layer_actions.items():
        action.trigger()
        assert all(not a.visibility for a, _ in window.viewport.actors[layer])
        action.trigger()
        assert all(a.visibility for a, _ in window.viewport.actors[layer])


def test_import_slicer_markups(qtbot, window, tmp_path):
    from scanrig.io.markups import write_markups

    s = window.session
    name = sorted(s.landmarks)[0]
    step = 20 if s.units == "mm" else 0.02
    target = np.asarray(s.landmarks[name]) + step
    f = tmp_path / "fix.mrk.json"
    write_markups(f, {name: target}, units=s.units)
    assert window.import_landmarks(f) == 1
    assert s.landmark_info[name].source == "manual"
    other = "cm" if s.units != "cm" else "mm"
    write_markups(f, {name: target}, units=other)
    assert window.import_landmarks(f) == 0 and other in window.last_error


def test_vtk_single_keys_do_nothing_and_r_resets_the_view(qtbot, window):
    vp = window.viewport
    target = vp.plotter.interactor
    camera0 = vp.plotter.camera.position
    vp.plotter.camera.azimuth = 40
    window.activateWindow()
    qtbot.waitUntil(lambda: QApplication.activeWindow() is window, timeout=5000)
    for key in (Qt.Key_Q, Qt.Key_W, Qt.Key_E, Qt.Key_3):
        qtbot.keyClick(target, key)
    assert window.isVisible() and vp.plotter.render_window is not None
    assert all(a.prop.GetRepresentation() == 2 for a, _ in vp.actors["scan"]), "no wireframe"
    qtbot.keyClick(target, Qt.Key_R)
    np.testing.assert_allclose(vp.plotter.camera.position, camera0, atol=1e-9)


def test_the_window_stays_responsive_while_opening(qtbot, window, scan_path):
    ticks = []
    timer = QTimer()
    timer.timeout.connect(lambda: ticks.append(1))
    timer.start(20)
    with qtbot.waitSignal(window.session_changed, timeout=120000):
        window.open_path(scan_path)
    timer.stop()
    assert len(ticks) >= 5, "the event loop ran while the scan was rigged"


def test_a_newer_open_wins_over_an_older_one(qtbot, window, scan_path, tmp_path):
    shown = window.session
    bad = tmp_path / "empty.ply"
    bad.write_bytes(b"")
    with qtbot.waitSignal(window.loader.dropped, timeout=120000):
        window.open_path(scan_path)               # slow: rigs the scan
        window.open_path(bad)                     # fast: fails at once
    assert "empty.ply" in window.last_error
    assert window.session is shown, "the older request's result was dropped"


def test_qa_panel_shows_the_sessions_warnings(qtbot, window, monkeypatch):
    warning = "left and right arm lengths differ by 12% (0.61 m vs 0.54 m)"
    monkeypatch.setattr(type(window.session), "warnings", property(lambda self: [warning]))
    _drag_one(qtbot, window)
    # refreshed once the edits pause (not on every drag step)
    qtbot.waitUntil(lambda: warning in window.qa_panel.warning_texts(), timeout=5000)


def test_ctrl_s_saves_beside_the_scan_and_save_as_into_a_folder(qtbot, window, tmp_path,
                                                                  monkeypatch):
    from PySide6.QtWidgets import QFileDialog

    _drag_one(qtbot, window)
    window.activateWindow()
    qtbot.waitUntil(lambda: QApplication.activeWindow() is window, timeout=5000)
    qtbot.keyClick(window.viewport.plotter.interactor, Qt.Key_S, Qt.ControlModifier)
    scan = window.session.scan_path
    assert window.session.rig_path.parent == scan.parent and window.session.rig_path.exists()
    assert not window.session.dirty
    folder = tmp_path / "elsewhere"
    folder.mkdir()
    monkeypatch.setattr(QFileDialog, "getExistingDirectory", lambda *a, **k: str(folder))
    window.save_as_action.trigger()
    assert window.session.rig_path.parent == folder and window.session.rig_path.exists()
    landmarks = window.session.landmarks
    s2 = open_and_wait(qtbot, window, window.session.rig_path)   # a rig away from its scan
    for n in landmarks:
        np.testing.assert_allclose(s2.landmarks[n], landmarks[n], atol=1e-6)
