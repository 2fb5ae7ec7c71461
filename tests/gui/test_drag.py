"""Dragging landmark spheres through the VTK interactor's mouse events."""
from __future__ import annotations

import numpy as np

from scanrig_gui.viewport import region_colours

from gui_helpers import (drag, drag_target, grabbable_landmark, joints_array, landmark_display,
                         landmarks_array, mouse)


def test_drag_moves_the_landmark_under_the_cursor_in_one_undo_step(qtbot, window):
    s = window.session
    name = grabbable_landmark(window)
    start = landmark_display(window, name)
    x, y, hit = drag_target(window, name)
    joints0, lms0 = joints_array(s), landmarks_array(s)
    regions0 = np.array(s.vertex_regions, copy=True)
    camera0 = window.viewport.plotter.camera.position
    redraws = []
    window.viewport.redrawn.connect(redraws.append)

    drag(qtbot, window, start, (x, y))

    moved = np.asarray(s.landmark_info[name].position)
    assert s.landmark_info[name].source == "manual"
    assert np.linalg.norm(moved - hit) < 0.01, "the landmark lands under the cursor"
    assert np.linalg.norm(moved - s.closest_surface_point(moved)) < 1e-6, "on the surface"
    assert not np.allclose(joints_array(s), joints0), "joints follow the landmark"
    assert not np.array_equal(np.asarray(s.vertex_regions), regions0), "regions follow"
    others = [n for n in sorted(s.landmarks) if n != name]
    assert np.allclose([s.landmarks[n] for n in others],
                       [lms0[sorted(s.landmarks).index(n)] for n in others])
    assert window.viewport.plotter.camera.position == camera0, "the camera did not turn"
    assert any("landmarks" in r for r in redraws) and any("scan" in r for r in redraws)
    scan = window.viewport.meshes["scan"]
    np.testing.assert_array_equal(scan.point_data["region"], s.vertex_regions)
    lut = window.viewport.scan_actor.mapper.GetLookupTable()
    regions = np.unique(np.asarray(s.vertex_regions))
    shown = []
    for r in regions:
        rgb = [0.0, 0.0, 0.0]
        lut.GetColor(float(r), rgb)
        shown.append(rgb)
    shown = 255 * np.array(shown)
    np.testing.assert_allclose(shown, region_colours(regions), atol=0.5)
    shown = window.viewport.meshes["landmarks"]
    idx = window.viewport.landmark_names.index(name)
    sphere = np.asarray(shown.points).reshape(len(window.viewport.landmark_names), -1, 3)[idx]
    assert np.linalg.norm(sphere.mean(0) - moved) < 2e-3, "the sphere was redrawn there"

    # one drag is one undo step, bound to Ctrl+Z
    assert s.can_undo
    window.undo_action.trigger()
    assert np.allclose(landmarks_array(s), lms0) and np.allclose(joints_array(s), joints0)
    assert np.array_equal(np.asarray(s.vertex_regions), regions0)
    assert not s.can_undo
    window.redo_action.trigger()
    assert np.linalg.norm(np.asarray(s.landmark_info[name].position) - moved) < 1e-9


def test_camera_drag_moves_no_landmark(qtbot, window):
    s = window.session
    lms0, joints0 = landmarks_array(s), joints_array(s)
    camera0 = window.viewport.plotter.camera.position
    w, h = window.viewport.plotter.window_size
    # on the background, then on the body away from every sphere
    name = grabbable_landmark(window)
    x, y, _ = drag_target(window, name, offset=(0.0, 0.0, 0.0))
    body = None
    for dy in range(-40, 41, 8):
        if (window.handles.surface_at(x, y + dy) is not None
                and window.handles.landmark_at(x, y + dy) is None):
            body = (x, y + dy)
            break
    assert body is not None
    for start in ((w * 0.05, h * 0.5), body):
        drag(qtbot, window, start, (start[0] + 120, start[1] + 40))
    assert window.viewport.plotter.camera.position != camera0, "the camera turned"
    assert np.array_equal(landmarks_array(s), lms0)
    assert np.array_equal(joints_array(s), joints0)
    assert not s.can_undo and window.handles.moves_sent == 0


def test_a_burst_of_drag_events_makes_one_edit(qtbot, window):
    s = window.session
    name = grabbable_landmark(window)
    start = landmark_display(window, name)
    x, y, _ = drag_target(window, name)
    calls = []
    s.subscribe(calls.append)
    mouse(window, "LeftButtonPressEvent", *start)
    for t in np.linspace(0, 1, 40):
        mouse(window, "MouseMoveEvent", start[0] + t * (x - start[0]), start[1] + t * (y - start[1]))
    assert calls == [], "nothing recomputed inside the burst"
    qtbot.waitUntil(lambda: len(calls) >= 1, timeout=5000)
    qtbot.wait(50)
    assert len(calls) == 1
    mouse(window, "LeftButtonReleaseEvent", x, y)
    assert window.handles.dragging is None


def test_hidden_landmarks_cannot_be_grabbed(qtbot, window):
    name = grabbable_landmark(window)
    window.layer_actions["landmarks"].trigger()
    assert not window.viewport.visible["landmarks"]
    assert window.handles.landmark_at(*landmark_display(window, name)) is None
    window.layer_actions["landmarks"].trigger()
    assert window.handles.landmark_at(*landmark_display(window, name)) == name


def test_a_click_on_a_sphere_selects_without_moving(qtbot, window):
    s = window.session
    name = grabbable_landmark(window)
    lms0 = landmarks_array(s)
    x, y = landmark_display(window, name)
    mouse(window, "LeftButtonPressEvent", x, y)
    mouse(window, "MouseMoveEvent", x + 1, y + 1)          # a hand's tremor, under threshold
    mouse(window, "LeftButtonReleaseEvent", x + 1, y + 1)
    qtbot.wait(50)
    assert np.array_equal(landmarks_array(s), lms0) and not s.can_undo
    assert s.landmark_info[name].source == "auto"
    assert window.viewport.selected == name
    rows = window.landmark_panel.table.selectionModel().selectedRows()
    assert [r.row() for r in rows] == [window.landmark_panel.rows[name]]


def test_manual_and_doubted_landmarks_look_different(qtbot, window):
    from scanrig.rig import Landmark
    from scanrig_gui.viewport import LANDMARK_COLOURS, landmark_style

    auto, manual = landmark_style(Landmark(np.zeros(3), "auto", 0.9), False), \
        landmark_style(Landmark(np.zeros(3), "manual", 1.0), False)
    low = landmark_style(Landmark(np.zeros(3), "auto", 0.9), False, True)
    assert len({auto[0], manual[0], low[0]}) == 3 and low[1] > auto[1]
    # red is the QA's doubt, not detection's raw score
    assert landmark_style(Landmark(np.zeros(3), "auto", 0.05), False) == auto

    name = grabbable_landmark(window)
    x, y, _ = drag_target(window, name)
    drag(qtbot, window, landmark_display(window, name), (x, y))
    window.viewport.select_landmark(None)
    window.viewport.redraw()
    mesh = window.viewport.meshes["landmarks"]
    index = np.asarray(mesh.cell_data["index"])
    colours = np.asarray(mesh.cell_data["rgb"])
    me = window.viewport.landmark_names.index(name)
    assert (colours[index == me] == LANDMARK_COLOURS["manual"]).all()
    others = {tuple(c) for c in colours[index != me]}
    assert tuple(LANDMARK_COLOURS["manual"]) not in others


def test_the_panels_follow_a_drag_on_a_timer_and_at_its_end(qtbot, window):
    from scanrig_gui.main_window import merged_change

    s, panel = window.session, window.landmark_panel
    name = grabbable_landmark(window)
    shown, qa_shown = [], []
    original, qa_original = panel.update_from, window.qa_panel.update_from
    panel.update_from = lambda change: (shown.append(change), original(change))[1]
    window.qa_panel.update_from = lambda change: (qa_shown.append(change),
                                                  qa_original(change))[1]
    x, y, _ = drag_target(window, name)
    start = np.asarray(landmark_display(window, name))
    mouse(window, "LeftButtonPressEvent", *start)
    edits = []
    s.subscribe(edits.append)
    for t in np.linspace(0, 1, 7)[1:]:            # six steps, faster than the panels' timer
        mouse(window, "MouseMoveEvent", *(start + t * (np.array([x, y]) - start)))
        window.handles.flush()
    assert len(edits) == 6 and not shown and not qa_shown, "the steps reach the view only"
    window._show_table_changes()                  # what the table's timer does mid-drag
    assert len(shown) == 1 and not qa_shown, "the QA (weights and checks) waits for the end"
    shown.clear()
    mouse(window, "LeftButtonReleaseEvent", x, y)
    qtbot.waitUntil(lambda: not window.viewport._timer.isActive(), timeout=5000)
    assert len(shown) == 1, "the drag's end brings the table up to date, once"
    assert len(qa_shown) == 1 and name in qa_shown[0].landmarks, "and the QA panel, once"
    assert qa_shown[0].seconds == edits[-1].seconds
    row = panel.rows[name]
    assert panel.table.item(row, 1).text() == "manual"
    units = getattr(s, "units", "")
    want = " ".join(f"{c:.1f}" if units == "mm" else f"{c:.3f}"
                    for c in np.asarray(s.landmarks[name], float))
    assert panel.table.item(row, 3).text().startswith(want)
    assert window.undo_action.isEnabled()

    merged = merged_change(edits)
    assert merged.landmarks == frozenset().union(*(e.landmarks for e in edits))
    assert merged.joints == frozenset().union(*(e.joints for e in edits))
    assert merged.regions_changed == any(e.regions_changed for e in edits)
    assert merged.seconds == edits[-1].seconds


def test_the_landmarks_drawn_red_are_those_the_qa_warns_about(qtbot, window, monkeypatch):
    from scanrig.rigging import qa
    from scanrig_gui.panels import RED
    from scanrig_gui.viewport import LANDMARK_COLOURS

    monkeypatch.setattr(qa, "ERROR_PROBABILITY", -1.0)      # every detected landmark doubted
    name = grabbable_landmark(window)
    x, y, _ = drag_target(window, name)
    with qtbot.waitSignal(window.qa_panel.refreshed, timeout=5000):   # the QA, after the drag
        drag(qtbot, window, landmark_display(window, name), (x, y))
    window.viewport.select_landmark(None)
    doubted = window.session.doubted_landmarks
    auto = {n for n, lm in window.session.landmark_info.items()
            if lm.source == "auto" and n in qa.LANDMARK_JOINT}
    assert doubted == qa.doubted_landmarks(window.session.warnings) == auto
    assert name not in doubted
    window.viewport.redraw()
    mesh = window.viewport.meshes["landmarks"]
    index, colours = np.asarray(mesh.cell_data["index"]), np.asarray(mesh.cell_data["rgb"])
    red = {n for i, n in enumerate(window.viewport.landmark_names)
           if (index == i).any() and (colours[index == i] == LANDMARK_COLOURS["low"]).all()}
    assert red == doubted
    table = window.landmark_panel.table
    red_rows = {n for n, row in window.landmark_panel.rows.items()
                if table.item(row, 0).foreground().color() == RED}
    assert red_rows == doubted
