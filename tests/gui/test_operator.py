"""The window as an operator uses it (issue 8): a scan whose automatic rig failed is rescued by
placing its missing landmarks with clicks on the surface; unsaved edits are asked about before
another file opens; Save goes back to the opened rig and never into the bundled sample; Rest
pose leaves the view drawn; camera presets; Reset keeps the selection; Help; QA warnings.

Clicks are real Qt mouse events on the VTK widget (QTest), at the screen point where the
renderer projects each landmark's reference position (``../shared/tools/make_landmarks.py``).
Set SCANRIG_SCREENSHOT_DIR to keep the rescue's screenshots (docs/screenshots has them).
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from gui_helpers import drag, drag_target, grabbable_landmark, landmark_display, open_and_wait
from PySide6.QtCore import QPoint, QRect, Qt
from PySide6.QtGui import QImage
from PySide6.QtWidgets import QApplication, QFileDialog

ROOT = Path(__file__).resolve().parents[2]
SHARED = ROOT.parent / "shared"
FAILING_SCANS = ("female_arms_touching.ply", "female_in_parts_30k.ply")
WALK = SHARED / "motion" / "cmu_131_01_walk.bvh"
MOTIONS = (WALK, ROOT / "tests" / "data" / "motion" / "tiny_poser.bvh")
#: a click counts as on the landmark when the surface under it is this close (metres)
CLICK_TOLERANCE = 0.02
#: joints of the rescued rig vs the scan's ground truth: median, worst (metres)
RESCUE_MEDIAN, RESCUE_WORST = 0.03, 0.08


def reference_landmarks(scan: Path, tmp_path: Path) -> dict[str, np.ndarray]:
    """All 23 landmarks of a shared scan (its own frame and units), from make_landmarks.py."""
    tool = SHARED / "tools" / "make_landmarks.py"
    out = tmp_path / f"{scan.stem}.landmarks.json"
    subprocess.run([sys.executable, str(tool), str(scan), str(out)], check=True,
                   capture_output=True, timeout=300)
    doc = json.loads(out.read_text())
    return {n: np.asarray(v["position"], float) for n, v in doc["landmarks"].items()}


def wait_drawn(qtbot, window) -> None:
    qtbot.waitUntil(lambda: not window.viewport._timer.isActive(), timeout=5000)
    qtbot.wait(30)


def screen_grab(window) -> np.ndarray:
    """(h, w, 3) uint8: what the X server shows of the viewport right now (not a re-render),
    the part of it that is on the screen."""
    widget = window.viewport.plotter.interactor
    top = widget.mapToGlobal(widget.rect().topLeft())
    screen = QApplication.primaryScreen()
    area = QRect(top, widget.size()).intersected(screen.geometry())
    image = screen.grabWindow(0, area.x(), area.y(), area.width(), area.height()).toImage()
    image = image.convertToFormat(QImage.Format_RGB888)
    h, w, bpl = image.height(), image.width(), image.bytesPerLine()
    raw = np.frombuffer(image.constBits(), np.uint8, h * bpl).reshape(h, bpl)
    return raw[:, : 3 * w].reshape(h, w, 3).copy()


def drawn_share(rgb: np.ndarray) -> float:
    """Share of pixels that are not the background: a pixel is drawn where it differs from its
    row's leftmost pixel (which holds for a plain background and for a vertical gradient)."""
    rgb = rgb.astype(int)
    return float((np.abs(rgb - rgb[:, :1]).max(axis=2) > 30).mean())


def keep_screenshot(window, name: str, tmp_path: Path) -> Path:
    folder = Path(os.environ.get("SCANRIG_SCREENSHOT_DIR") or tmp_path)
    folder.mkdir(parents=True, exist_ok=True)
    window.viewport.render()
    path = folder / name
    window.snapshot().save(str(path))
    return path


def click_display(qtbot, window, x: float, y: float) -> None:
    """A real left click (Qt press + release) at VTK display point (x, y)."""
    widget = window.viewport.plotter.interactor
    ratio = widget.devicePixelRatioF() or 1.0
    pos = QPoint(int(round(x / ratio)), int(round(widget.height() - 1 - y / ratio)))
    qtbot.mouseClick(widget, Qt.LeftButton, Qt.NoModifier, pos)


def visible_click(qtbot, window, target: np.ndarray) -> tuple[float, float] | None:
    """A camera preset and a display point whose surface hit is within CLICK_TOLERANCE of
    internal point ``target``; the camera is left at that preset.  None if no view shows it."""
    vp = window.viewport
    vertices, _, kept = (np.asarray(a) for a in window.session.mesh)
    near = np.flatnonzero(kept & (np.linalg.norm(vertices - target, axis=1) < CLICK_TOLERANCE))
    near = near[np.argsort(np.linalg.norm(vertices[near] - target, axis=1))]
    for preset in ("front", "left", "right", "back", "top"):
        vp.set_camera_preset(preset)
        wait_drawn(qtbot, window)
        for point in [target, *vertices[near[:40]]]:
            x, y = np.round(vp.world_to_display(point))      # events carry whole pixels
            hit = vp.surface_at(x, y)
            if hit is not None and np.linalg.norm(hit - target) < CLICK_TOLERANCE:
                return x, y
    return None


#: removed from a scan that rigs automatically, to rescue it as if detection had missed them
#: (what detection misses on an arm lying against the body)
REMOVED = tuple(f"{side}_{part}" for side in ("left", "right")
                for part in ("armpit", "acromion", "elbow", "wrist", "fingertip"))


def open_incomplete(path, *, progress=None):
    """``RigSession.open``, then without the REMOVED landmarks unless detection already
    missed some: a session whose automatic rig failed."""
    from scanrig.session import RigSession

    s = RigSession.open(path, progress=progress)
    if s.missing:
        return s
    kept = {n: lm for n, lm in s.landmark_info.items() if n not in REMOVED}
    return RigSession(s.model, kept, scan_path=s.scan_path)


@pytest.fixture
def failing_scan(tmp_path) -> Path:
    """A private copy of a shared scan whose automatic detection missed landmarks (open it
    with ``incomplete_window``: if detection now finds them, they are removed)."""
    for name in FAILING_SCANS:
        src = SHARED / "scans" / name
        if src.exists():
            shutil.copy(src, tmp_path / name)
            return tmp_path / name
    pytest.skip(f"no failing scan: none of {FAILING_SCANS} in {SHARED / 'scans'}")


@pytest.fixture
def incomplete_window(new_window):
    """A factory of windows that open scans as sessions with landmarks missing."""
    def factory():
        window = new_window()
        window.loader.opener = open_incomplete
        return window
    return factory


def focus(qtbot, window) -> None:
    window.activateWindow()
    qtbot.waitUntil(lambda: QApplication.activeWindow() is window, timeout=5000)


def test_rescue_a_failing_scan_by_clicks_then_save_and_reopen(qtbot, new_window,
                                                              incomplete_window, failing_scan,
                                                              tmp_path):
    window = incomplete_window()
    s = open_and_wait(qtbot, window, failing_scan)
    assert not s.complete and s.rig is None and s.missing and not window.errors
    truth_path = (SHARED / "scans" / failing_scan.name).with_suffix(".truth.json")
    truth = json.loads(truth_path.read_text()) if truth_path.exists() else None
    reference = reference_landmarks(SHARED / "scans" / failing_scan.name, tmp_path)

    # the scan is shown; every missing landmark is listed in red with its reason
    wait_drawn(qtbot, window)
    assert drawn_share(screen_grab(window)) > 0.03, "the scan is drawn"
    panel = window.landmark_panel
    for name, reason in s.missing.items():
        row = panel.rows[name]
        assert panel.table.item(row, 1).text() == "missing"
        assert panel.table.item(row, 3).text() == reason
        assert panel.table.item(row, 0).foreground().color().red() == 200
    assert not window.playback.isEnabled() and "missing" in window.playback.toolTip()
    assert window.qa_panel.warning_texts(), "the QA panel says what is missing"
    assert "Press P" in window.statusBar().currentMessage()
    keep_screenshot(window, "rescue_before.png", tmp_path)

    # place mode (P) aims at the landmark the session proposes; clicks place them one by one
    focus(qtbot, window)
    qtbot.keyClick(window, Qt.Key_P)
    assert window.placing == s.next_missing() and window.place_action.isChecked()
    placed = []
    while window.placing is not None:
        name = window.placing
        target = s.frame.to_internal(reference[name])
        at = visible_click(qtbot, window, target)
        assert at is not None, f"no view shows {name}'s surface"
        click_display(qtbot, window, *at)
        wait_drawn(qtbot, window)
        assert name in s.landmark_info and s.landmark_info[name].source == "manual", \
            (name, window.errors, window.viewport.pick_mode, at)
        got = np.asarray(s.landmark_info[name].position)
        assert np.linalg.norm(got - target) < CLICK_TOLERANCE + 0.005, name
        assert name in window.undo_action.text(), "Undo names the placement"
        if not placed:                         # each placement is one undo step
            window.undo_action.trigger()
            assert name in s.missing and window.placing is not None
            window.redo_action.trigger()
            assert name not in s.missing
            window.placing = s.next_missing()  # redo does not re-aim place mode
            if window.placing is None:
                break
        placed.append(name)
        assert len(placed) <= 23
        if len(placed) == 4:
            window.viewport.set_camera_preset("front")
            keep_screenshot(window, "rescue_placing.png", tmp_path)
    assert s.complete and s.rig is not None and not s.missing
    assert not window.place_action.isChecked() and window.viewport.pick_mode is False
    wait_drawn(qtbot, window)
    skeleton = window.viewport.meshes["skeleton"]
    assert skeleton.n_points > 0 and all(a.visibility for a, _ in window.viewport.actors["skeleton"])
    assert window.playback.isEnabled()
    window.viewport.set_camera_preset("front")
    keep_screenshot(window, "rescue_after.png", tmp_path)
    if truth is not None:
        errors = [np.linalg.norm(np.asarray(s.joints[n]) - np.asarray(p)) * s.frame.scale
                  for n, p in truth["joints"].items() if n in s.joints]
        assert np.median(errors) < RESCUE_MEDIAN and max(errors) < RESCUE_WORST, errors

    # the rig follows a drag, live
    window.viewport.set_camera_preset("front")
    wait_drawn(qtbot, window)
    joints0 = {n: np.array(p) for n, p in s.joints.items()}
    name = grabbable_landmark(window)
    x, y, _ = drag_target(window, name)
    drag(qtbot, window, landmark_display(window, name), (x, y))
    assert any(not np.allclose(s.joints[n], joints0[n]) for n in joints0)

    # save (Ctrl+S) beside the scan, reopen: the same landmarks and joints
    focus(qtbot, window)
    qtbot.keyClick(window, Qt.Key_S, Qt.ControlModifier)
    rig_path = failing_scan.with_name(failing_scan.stem + ".rig.json")
    assert s.rig_path == rig_path and rig_path.exists() and not s.dirty
    other = new_window()
    s2 = open_and_wait(qtbot, other, rig_path)
    assert s2.complete and not s2.missing
    for n, p in s.landmarks.items():
        np.testing.assert_allclose(s2.landmarks[n], p, atol=1e-6)
    for n, p in s.joints.items():
        np.testing.assert_allclose(s2.joints[n], p, atol=1e-6)


def test_an_incomplete_rig_saves_its_landmarks_only(qtbot, incomplete_window, failing_scan,
                                                    tmp_path, monkeypatch):
    window = incomplete_window()
    s = open_and_wait(qtbot, window, failing_scan)
    assert not s.complete
    reference = reference_landmarks(SHARED / "scans" / failing_scan.name, tmp_path)
    window.set_place_mode(True)
    name = window.placing
    assert window.place_at(s.frame.to_internal(reference[name]))
    assert name in s.landmark_info and window.placing not in (None, name)
    assert window.save()
    markups = failing_scan.with_name(failing_scan.stem + ".mrk.json")
    assert markups.exists() and not failing_scan.with_name(failing_scan.stem + ".rig.json").exists()
    message = window.statusBar().currentMessage()
    assert "No rig yet" in message and markups.name in message
    assert not s.dirty, "what was placed is saved: closing loses nothing"

    other = incomplete_window()
    monkeypatch.setattr(type(other), "ask_restore", lambda self, n: False)   # not the autosave
    s2 = open_and_wait(qtbot, other, failing_scan)
    assert name in s2.missing
    assert other.import_landmarks(markups) == len(s.landmarks)
    np.testing.assert_allclose(s2.landmarks[name], s.landmarks[name], atol=1e-3)


def _drag_one(qtbot, window) -> str:
    name = grabbable_landmark(window)
    x, y, _ = drag_target(window, name)
    drag(qtbot, window, landmark_display(window, name), (x, y))
    assert window.session.dirty
    return name


def test_opening_another_file_asks_about_unsaved_edits(qtbot, window, monkeypatch, scan_path):
    s = window.session
    _drag_one(qtbot, window)
    window.write_autosave()
    autosave = window.autosave.path
    asked = []
    monkeypatch.setattr(type(window), "ask_save_changes", lambda self: asked.append(1) or "cancel")
    assert window.open_path(scan_path) is None
    assert asked and window.session is s and s.dirty and autosave.exists()

    monkeypatch.setattr(type(window), "ask_save_changes", lambda self: "save")
    s2 = open_and_wait(qtbot, window, scan_path)
    assert s2 is not s and s.rig_path is not None and s.rig_path.exists() and not s.dirty

    _drag_one(qtbot, window)
    window.write_autosave()
    autosave = window.autosave.path
    assert autosave.exists()
    monkeypatch.setattr(type(window), "ask_save_changes", lambda self: "discard")
    monkeypatch.setattr(type(window), "ask_restore", lambda self, n: pytest.fail("discarded"))
    s3 = open_and_wait(qtbot, window, scan_path)
    assert s3 is not s2 and not s3.dirty and not autosave.exists(), "discard drops the autosave"


def test_save_after_opening_a_rig_writes_over_that_rig(qtbot, window, tmp_path, monkeypatch):
    monkeypatch.setattr(QFileDialog, "getExistingDirectory",
                        lambda *a, **k: pytest.fail("Save asked where"))
    scan = window.session.scan_path
    rigs = tmp_path / "rigs"
    rigs.mkdir()
    assert window.save(rigs)
    rig_path = rigs / (scan.stem + ".rig.json")
    assert rig_path.exists()
    s = open_and_wait(qtbot, window, rig_path)
    assert s.rig_path == rig_path
    before = rig_path.read_text()
    name = _drag_one(qtbot, window)
    focus(qtbot, window)
    qtbot.keyClick(window, Qt.Key_S, Qt.ControlModifier)
    assert not s.dirty and s.rig_path == rig_path
    after = json.loads(rig_path.read_text())
    assert rig_path.read_text() != before and after["landmarks"][name]["source"] == "manual"
    assert not (scan.parent / (scan.stem + ".rig.json")).exists(), "nothing beside the scan"


def test_save_of_the_bundled_sample_asks_where(qtbot, window, monkeypatch, tmp_path):
    from conftest import source_scan

    import scanrig_gui.main_window as main_window

    sample = source_scan()
    assert main_window.is_bundled(sample) == (sample.parent.name == "resources")
    folder = window.session.scan_path.parent
    monkeypatch.setattr(main_window, "RESOURCE_DIRS", (folder,))     # as if installed there
    listing = sorted(p.name for p in folder.iterdir())
    _drag_one(qtbot, window)
    asked = []
    monkeypatch.setattr(QFileDialog, "getExistingDirectory",
                        lambda *a, **k: asked.append(a) or "")
    assert not window.save() and asked, "cancelled: nothing saved"
    chosen = tmp_path.parent / (tmp_path.name + "_chosen")
    chosen.mkdir()
    monkeypatch.setattr(QFileDialog, "getExistingDirectory", lambda *a, **k: str(chosen))
    assert window.save()
    assert window.session.rig_path.parent == chosen and window.session.rig_path.exists()
    assert sorted(p.name for p in folder.iterdir()) == listing, "nothing written into it"
    assert not window.save(folder) and "sample" in window.last_error


@pytest.mark.skipif(not any(p.exists() for p in MOTIONS), reason="no BVH motion file")
def test_rest_pose_leaves_the_viewport_drawn(qtbot, window):
    panel, vp = window.playback, window.viewport
    wait_drawn(qtbot, window)
    rest_share = drawn_share(screen_grab(window))
    assert rest_share > 0.05
    assert panel.load(next(p for p in MOTIONS if p.exists()))
    panel.slider.setValue(panel.motion.n_frames - 1)          # the walk's far end
    wait_drawn(qtbot, window)
    qtbot.mouseClick(panel.stop_button, Qt.LeftButton)
    wait_drawn(qtbot, window)
    assert vp.pose is None
    shown = drawn_share(screen_grab(window))
    assert shown > 0.5 * rest_share, f"the rest body is drawn ({shown:.3f} vs {rest_share:.3f})"

    panel.slider.setValue(panel.motion.n_frames // 2)         # again, then Motion > Rest pose
    wait_drawn(qtbot, window)
    assert vp.pose is not None and window.rest_action.isEnabled()
    window.rest_action.trigger()
    wait_drawn(qtbot, window)
    assert vp.pose is None and drawn_share(screen_grab(window)) > 0.5 * rest_share


def test_camera_presets_by_key(qtbot, window):
    vp = window.viewport
    focus(qtbot, window)
    expected = {Qt.Key_1: (0, 0, 1), Qt.Key_2: (0, 0, -1), Qt.Key_3: (1, 0, 0),
                Qt.Key_4: (-1, 0, 0), Qt.Key_5: (0, 1, 0)}
    for key, direction in expected.items():
        qtbot.keyClick(window, key)
        wait_drawn(qtbot, window)
        cam = vp.plotter.camera
        view = np.subtract(cam.position, cam.focal_point)
        np.testing.assert_allclose(view / np.linalg.norm(view), direction, atol=1e-6)
        assert drawn_share(screen_grab(window)) > 0.02, f"the body is in view ({key})"
    assert window.camera_actions["left"].shortcut().toString() == "3"


def test_scan_opacity_slider(qtbot, window):
    window.opacity_slider.setValue(40)
    assert window.viewport.scan_opacity == pytest.approx(0.4)
    assert window.viewport.scan_actor.prop.opacity == pytest.approx(0.4)
    window.opacity_slider.setValue(100)
    assert window.viewport.scan_actor.prop.opacity == pytest.approx(1.0)


def test_reset_button_keeps_the_selection_and_the_view(qtbot, window):
    panel, vp = window.landmark_panel, window.viewport
    name = _drag_one(qtbot, window)
    row = panel.rows[name]
    qtbot.mouseClick(panel.table.viewport(), Qt.LeftButton, Qt.NoModifier,
                     panel.table.visualItemRect(panel.table.item(row, 0)).center())
    assert panel.selected_names() == [name] and vp.selected == name
    wait_drawn(qtbot, window)
    camera = (vp.plotter.camera.position, vp.plotter.camera.focal_point)
    button = panel.table.cellWidget(row, 4)
    assert button.isEnabled()
    qtbot.mouseClick(button, Qt.LeftButton)
    wait_drawn(qtbot, window)
    assert window.session.landmark_info[name].source == "auto"
    assert panel.selected_names() == [name] and vp.selected == name
    assert (vp.plotter.camera.position, vp.plotter.camera.focal_point) == camera
    assert window.undo_action.text() == f"&Undo {window.session.undo_label}"


def test_selecting_a_row_faces_the_landmark(qtbot, window):
    panel, vp = window.landmark_panel, window.viewport
    vp.set_camera_preset("front")
    name = "left_elbow"
    panel.table.selectRow(panel.rows[name])
    cam = vp.plotter.camera
    p = np.asarray(window.session.landmark_info[name].position)
    np.testing.assert_allclose(cam.focal_point, p, atol=1e-9)
    view = np.subtract(cam.position, cam.focal_point)
    assert abs(view[0]) / np.linalg.norm(view) > 0.3, "turned towards the elbow's side"


def test_help_lists_the_shortcuts(window):
    text = window.shortcut_text()
    for key in ("Ctrl+Z", "Ctrl+Shift+Z", "Ctrl+S", "P", "R", "1", "5", "Esc"):
        assert f"<b>{key}</b>" in text, key
    assert "Place landmark" in text and "Front" in text and "turn the camera" in text
    assert "Rest pose" in text and "Space" in text


def test_a_qa_warning_selects_its_landmarks(qtbot, window, monkeypatch):
    from scanrig.rigging.qa import QAWarning

    warning = QAWarning("knee_height", "left and right knee heights differ by 40 mm",
                        ("left_knee", "right_knee"))
    monkeypatch.setattr(type(window.session), "warnings",
                        property(lambda self: (warning,)))
    window.qa_panel.refresh()
    assert window.qa_panel.warning_texts() == [warning.message]
    window.qa_panel.warnings.setCurrentRow(0)
    assert window.landmark_panel.selected_names() == ["left_knee", "right_knee"]
    assert window.viewport.selected == "left_knee"


def test_nothing_breaks_while_the_rig_is_incomplete(qtbot, incomplete_window, failing_scan,
                                                    tmp_path, monkeypatch):
    window = incomplete_window()
    s = open_and_wait(qtbot, window, failing_scan)
    assert not s.complete
    reference = reference_landmarks(SHARED / "scans" / failing_scan.name, tmp_path)
    for action in window.layer_actions.values():
        action.trigger()
        action.trigger()
    for preset in window.camera_actions.values():
        preset.trigger()
    window.opacity_slider.setValue(30)
    window.show_shortcuts()
    missing = next(iter(s.missing))
    window.landmark_panel.table.selectRow(window.landmark_panel.rows[missing])
    assert window.viewport.selected == missing
    assert not window.play_action.isEnabled() and not window.motion_action.isEnabled()
    window.open_dropped(MOTIONS[-1])
    assert "no rig" in window.last_error and missing in window.last_error
    window.write_autosave()                   # nothing edited yet: nothing to keep
    assert not window.autosave.path.exists()
    wait_drawn(qtbot, window)

    # placed without clicks (the entry point the click calls), then undone and redone
    window.set_place_mode(True)
    assert window.placing == missing, "the selected missing landmark is placed first"
    while window.placing is not None:
        assert window.place_at(s.frame.to_internal(reference[window.placing]))
    assert s.complete and window.has_rig and window.play_action.isEnabled()
    last = s.undo_label.split()[-1]
    window.undo_action.trigger()
    wait_drawn(qtbot, window)
    assert not s.complete and s.rig is None and last in s.missing
    assert window.landmark_panel.table.item(window.landmark_panel.rows[last], 1).text() == "missing"
    assert not window.playback.isEnabled() and window.save_action.text().startswith("&Save landmarks")
    assert window.redo_action.text() == f"&Redo {s.redo_label}" and last in s.redo_label
    window.redo_action.trigger()
    wait_drawn(qtbot, window)
    assert s.complete and window.viewport.meshes["skeleton"].n_points > 0

    # the autosave of an incomplete session is offered back, missing landmarks included
    window.undo_action.trigger()
    window.write_autosave()
    other = incomplete_window()
    s2 = open_and_wait(qtbot, other, failing_scan)
    placed = [n for n in s.landmark_info if s.landmark_info[n].source == "manual"]
    qtbot.waitUntil(lambda: all(n in s2.landmark_info for n in placed), timeout=5000)
    assert not s2.complete and last in s2.missing


def test_hovering_a_landmark_names_it(qtbot, window):
    name = grabbable_landmark(window)
    x, y = np.round(landmark_display(window, name))
    widget = window.viewport.plotter.interactor
    qtbot.mouseMove(widget, QPoint(int(x), int(widget.height() - 1 - y)))
    qtbot.waitUntil(lambda: window.statusBar().currentMessage().startswith(f"{name}: "),
                    timeout=3000)
    assert window.handles.hover_name == name


#: female_arms_touching made 13 % narrower, 7 % shorter and 17 % deeper (make_heldout.py's
#: seed 7 variant 25): both arms lie against the trunk to the hand and detection misses them
ARMS_JOINED_SCALE = np.array([0.868, 0.925, 1.170])


def arms_joined_window(qtbot, new_window, tmp_path, *, propose_unseen_arms=False):
    """A window on a copy of female_arms_touching scaled by ARMS_JOINED_SCALE, its landmarks
    as detection gives them (with ``propose_unseen_arms``, as a rig made with no operator
    has them): (window, session, the operator's 23 landmarks in the session's frame)."""
    from scanrig.io.mesh import load_mesh
    from scanrig.rigging.normalize import normalize_scan
    from scanrig.rigging.pipeline import build_scan_model, landmarks_from_model
    from scanrig.session import RigSession

    src = SHARED / "scans" / "female_arms_touching.ply"
    if not src.exists():
        pytest.skip(f"{src} is not there")
    scan = tmp_path / src.name
    shutil.copy(src, scan)
    ns = normalize_scan(*load_mesh(scan))

    def opener(path, *, progress=None):
        model = build_scan_model(ns.vertices * ARMS_JOINED_SCALE, ns.faces, units="m", up="y")
        return RigSession(model, landmarks_from_model(
            model, propose_unseen_arms=propose_unseen_arms), scan_path=path)

    window = new_window()
    window.loader.opener = opener
    s = open_and_wait(qtbot, window, scan)
    reference = {n: s.frame.to_internal(ns.frame.to_internal(p) * ARMS_JOINED_SCALE)
                 for n, p in reference_landmarks(src, tmp_path).items()}
    return window, s, reference


def test_an_arm_detection_misses_takes_two_clicks(qtbot, new_window, tmp_path):
    """Place mode on a scan whose arms detection cannot find: after each arm's armpit and
    fingertip the window shows detection's proposals for the rest of the arm, so four
    clicks rig the scan; undo takes a click's proposals back."""
    from scanrig.rigging.landmarks import ARM_LANDMARKS

    window, s, reference = arms_joined_window(qtbot, new_window, tmp_path)
    arm = {f"{side}_{a}" for side in ("left", "right") for a in ARM_LANDMARKS}
    assert set(s.missing) == arm
    focus(qtbot, window)
    qtbot.keyClick(window, Qt.Key_P)
    clicked = []
    while window.placing is not None:
        name = window.placing
        at = visible_click(qtbot, window, reference[name])
        assert at is not None, f"no view shows {name}'s surface"
        click_display(qtbot, window, *at)
        wait_drawn(qtbot, window)
        assert s.landmark_info[name].source == "manual", (name, window.errors)
        clicked.append(name)
        assert len(clicked) <= 10
        if name == "left_fingertip":
            proposed = {f"left_{a}" for a in ("acromion", "elbow", "wrist")}
            assert proposed.isdisjoint(s.missing)
            said = window.statusBar().currentMessage()
            assert "detection proposed" in said and all(n in said for n in proposed), said
            assert all(window.landmark_panel.table.item(window.landmark_panel.rows[n], 1)
                       .text() == "auto" for n in proposed)
    assert sorted(clicked) == sorted(f"{side}_{a}" for side in ("left", "right")
                                     for a in ("armpit", "fingertip"))
    assert s.complete and s.rig is not None and window.playback.isEnabled()
    window.undo_action.trigger()
    wait_drawn(qtbot, window)
    last = clicked[-1].split("_")[0]
    assert set(s.missing) == {f"{last}_{a}" for a in ARM_LANDMARKS if a != "armpit"}
    assert not window.errors


def test_a_proposed_arm_follows_its_armpit_and_fingertip_when_their_drags_end(qtbot, new_window,
                                                                               tmp_path):
    """A rig made with no operator proposed both arms of seed 7's variant 25 (warned), and
    is opened as such.  Dragging the left armpit, then the left fingertip, to where they
    are: when the second drag ends the window has the rest of the left arm proposed again
    from them, says so, and one undo takes that back."""
    window, s, reference = arms_joined_window(qtbot, new_window, tmp_path,
                                              propose_unseen_arms=True)
    assert s.complete
    rest = ("left_acromion", "left_elbow", "left_wrist")
    stale = {n: s.landmark_info[n].position.copy() for n in rest}
    for name in ("left_armpit", "left_fingertip"):
        window.handles.begin_drag(name)
        window.handles.drag_to(reference[name])
        window.handles.end_drag()
        wait_drawn(qtbot, window)
        assert s.landmark_info[name].source == "manual", (name, window.errors)
    said = window.statusBar().currentMessage()
    assert "proposed the left arm again" in said, said
    assert s.undo_label == "propose the left arm"
    assert all(s.landmark_info[n].source == "auto" for n in rest)
    assert any(not np.array_equal(s.landmark_info[n].position, stale[n]) for n in rest)
    assert not any(w.code == "arm_proposed" and w.landmarks[0].startswith("left_")
                   for w in s.warnings)
    window.undo_action.trigger()
    wait_drawn(qtbot, window)
    assert all(np.array_equal(s.landmark_info[n].position, stale[n]) for n in rest)
    assert not window.errors


def test_the_missing_arms_are_proposed_on_request_as_a_rig_made_with_no_operator_has_them(
        qtbot, new_window, tmp_path):
    """The same scan opened as the window opens it: both arms missing, and the landmark
    panel offers "Propose arms" (Edit > Propose missing arms).  Clicking it gives the rig
    ``scanrig rig`` makes (the arms proposed, warned), says what was proposed, and hides the
    button; the autosave counts the proposal as edits; one undo takes the proposal back and
    offers it again."""
    from scanrig.rigging.landmarks import ARM_LANDMARKS
    from scanrig_gui.main_window import edit_count

    window, s, _ = arms_joined_window(qtbot, new_window, tmp_path)
    arm = {f"{side}_{a}" for side in ("left", "right") for a in ARM_LANDMARKS}
    button = window.landmark_panel.propose_button
    assert set(s.missing) == arm and not s.complete
    assert window.propose_action.isEnabled() and not button.isHidden()
    qtbot.mouseClick(button, Qt.LeftButton)
    wait_drawn(qtbot, window)
    assert s.complete and s.rig is not None and not s.missing, window.errors
    assert s.undo_label == "propose the left and right arms"
    said = window.statusBar().currentMessage()
    assert said.startswith("Proposed ") and all(n in said for n in arm), said
    assert {w.landmarks[0] for w in s.warnings if w.code == "arm_proposed"} == \
        {"left_armpit", "right_armpit"}
    assert button.isHidden() and not window.propose_action.isEnabled()
    assert all(window.landmark_panel.table.item(window.landmark_panel.rows[n], 1).text()
               == "auto" for n in arm)
    assert edit_count(s.edits()) == 2           # its autosave is offered: two arms proposed
    window.undo_action.trigger()
    wait_drawn(qtbot, window)
    assert set(s.missing) == arm and window.propose_action.isEnabled() and not button.isHidden()
    assert not window.errors
