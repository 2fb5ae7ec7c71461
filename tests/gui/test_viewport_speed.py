"""The viewport redraws in place: what makes it fast, asserted as behaviour (no timings).

No actor, mesh or array is made per frame; the dragged sphere is where the cursor is before
the session's edit returns; a burst of events costs one render; and the operator's view
features (camera presets, facing a landmark, scan opacity, hover names, surface picking, a
session that has no rig yet).
"""
from __future__ import annotations

import numpy as np
import pytest
from PySide6.QtWidgets import QToolTip

from scanrig.geometry import locality_order
from scanrig_gui.viewport import CAMERA_PRESETS, scan_arrays, skeleton_points

from gui_helpers import drag_target, grabbable_landmark, landmark_display, mouse


def _actor_counts(vp) -> tuple[int, int]:
    return (vp.plotter.renderer.GetViewProps().GetNumberOfItems(),
            vp.overlay.GetViewProps().GetNumberOfItems())


def _vtk_ids(vp) -> dict[str, tuple[str, str]]:
    """Each mesh's own VTK object and its points' data array (addresses)."""
    return {name: (mesh.__this__, mesh.GetPoints().GetData().__this__)
            for name, mesh in vp.meshes.items() if mesh.GetPoints() is not None}


def _settle(qtbot, window) -> None:
    qtbot.waitUntil(lambda: not window.viewport._timer.isActive()
                    and not window.handles._timer.isActive(), timeout=5000)


def _loop_targets(window, name, n):
    """n display points on the scan around landmark ``name``, with the surface point under
    each: [(x, y, hit)]."""
    out = []
    for angle in np.linspace(0, 2 * np.pi, n, endpoint=False):
        offset = 0.05 * np.array([np.cos(angle), np.sin(angle), 0.0])
        out.append(drag_target(window, name, offset=offset))
    return out


def test_fifty_drag_steps_make_no_actor_and_update_points_in_place(qtbot, window):
    vp, s = window.viewport, window.session
    name = grabbable_landmark(window)
    targets = _loop_targets(window, name, 10) * 5                # 50 steps
    counts, ids = _actor_counts(vp), _vtk_ids(vp)
    meshes = dict(vp.meshes)
    sphere_at_edit = []
    original = s.move_landmark

    def spy(landmark, xyz, **kwargs):
        sphere_at_edit.append((vp.sphere_centre(landmark), np.asarray(xyz, float)))
        return original(landmark, xyz, **kwargs)
    s.move_landmark = spy

    mouse(window, "LeftButtonPressEvent", *landmark_display(window, name))
    _settle(qtbot, window)
    for x, y, hit in targets:
        renders = vp.renders
        mouse(window, "MouseMoveEvent", x, y)
        _settle(qtbot, window)
        assert vp.renders - renders <= 1, "one render per step"
        drawn = vp.sphere_centre(name)
        assert np.linalg.norm(drawn - s.landmark_info[name].position) < 1e-3
        assert np.linalg.norm(drawn - hit) < 0.01, "the sphere follows the cursor"
    mouse(window, "LeftButtonReleaseEvent", *targets[-1][:2])
    _settle(qtbot, window)

    assert len(sphere_at_edit) >= 45
    for centre, sent in sphere_at_edit:
        assert np.linalg.norm(centre - sent) < 1e-4, "the sphere moved before the edit returned"
    assert _actor_counts(vp) == counts, "no actor added"
    assert all(vp.meshes[n] is meshes[n] for n in meshes), "the same meshes"
    assert _vtk_ids(vp) == ids, "the same VTK meshes and point arrays, written in place"
    np.testing.assert_allclose(vp.meshes["skeleton"].points,
                               skeleton_points(s.rig.joints, s.rig.tails, vp.body_scale),
                               atol=1e-6, err_msg="the skeleton drawn is the rig's")
    assert s.can_undo
    window.undo_action.trigger()
    assert not s.can_undo, "fifty steps are one undo step"


def test_a_burst_of_events_in_one_turn_is_one_render(qtbot, window):
    vp = window.viewport
    name = grabbable_landmark(window)
    x, y, _ = drag_target(window, name)
    start = landmark_display(window, name)
    mouse(window, "LeftButtonPressEvent", *start)
    _settle(qtbot, window)
    renders = vp.renders
    for t in np.linspace(0.2, 1.0, 25):
        mouse(window, "MouseMoveEvent", start[0] + t * (x - start[0]), start[1] + t * (y - start[1]))
    vp.select_landmark(name, centre=False)
    vp.set_layer_visible("planes", True)
    assert vp.renders == renders, "nothing rendered inside the burst"
    _settle(qtbot, window)
    assert vp.renders - renders == 1
    mouse(window, "LeftButtonReleaseEvent", x, y)
    _settle(qtbot, window)


def test_the_scan_is_drawn_in_an_order_that_keeps_neighbours_together(window):
    vp = window.viewport
    vertices, faces, _ = scan_arrays(window.session)
    drawn = np.asarray(vp.meshes["scan"].regular_faces)
    # every one of the scan's triangles, each once and wound as in the scan
    np.testing.assert_array_equal(np.sort(_rows(drawn), axis=None),
                                  np.sort(_rows(faces), axis=None))
    np.testing.assert_array_equal(np.asarray(vp.meshes["scan"].points), vertices.astype(np.float32))
    # in locality_order's order: consecutive triangles lie close together (the sample's own
    # order hops a mean 3.4 median edges from one triangle's centre to the next's)
    np.testing.assert_array_equal(drawn, faces[locality_order(vertices, faces)])
    centres = vertices[drawn].mean(axis=1)
    step = np.linalg.norm(np.diff(centres, axis=0), axis=1)
    edge = np.median(np.linalg.norm(vertices[faces[:, 0]] - vertices[faces[:, 1]], axis=1))
    assert step.mean() < 2.0 * edge


def _rows(faces: np.ndarray) -> np.ndarray:
    """Each triangle as one number, rotated to start at its lowest vertex (winding kept)."""
    f = np.asarray(faces, np.int64)
    k = f.argmin(axis=1)
    rot = np.stack([f[np.arange(len(f)), (k + i) % 3] for i in range(3)], axis=1)
    n = int(f.max()) + 1
    return (rot[:, 0] * n + rot[:, 1]) * n + rot[:, 2]


def _projected_inside(vp, points) -> float:
    w, h = vp.plotter.window_size
    xy = np.array([vp.world_to_display(p) for p in points])
    return float(np.mean((xy[:, 0] >= 0) & (xy[:, 0] <= w) & (xy[:, 1] >= 0) & (xy[:, 1] <= h)))


def test_camera_presets_frame_the_body_from_each_side(qtbot, window):
    vp, s = window.viewport, window.session
    vertices, _, kept = scan_arrays(s)
    sample = vertices[kept][:: max(1, int(kept.sum()) // 400)]
    centre = (vertices[kept].min(0) + vertices[kept].max(0)) / 2
    for name, (direction, up) in CAMERA_PRESETS.items():
        vp.set_camera_preset(name)
        cam = vp.plotter.camera
        view = np.subtract(cam.position, cam.focal_point)
        assert np.dot(view / np.linalg.norm(view), direction) > 0.999, name
        assert np.dot(cam.up, up) > 0.999, name
        np.testing.assert_allclose(cam.focal_point, centre, atol=1e-6)
        vp.render()
        assert _projected_inside(vp, sample) == 1.0, f"the whole body is in the {name} view"
    # the subject's left is on +X: from the left, the left elbow is nearer than the right
    vp.set_camera_preset("left")
    cam = np.asarray(vp.plotter.camera.position)
    left, right = (np.asarray(s.landmark_info[n].position) for n in ("left_elbow", "right_elbow"))
    assert np.linalg.norm(cam - left) < np.linalg.norm(cam - right)
    with pytest.raises(ValueError, match="camera preset"):
        vp.set_camera_preset("below")


def test_face_landmark_turns_the_camera_to_its_outward_side(qtbot, window):
    vp, s = window.viewport, window.session
    vp.set_camera_preset("front")
    for name in ("left_elbow", "right_knee", "crotch", "head_top"):
        if name not in s.landmark_info:
            continue
        p = np.asarray(s.landmark_info[name].position)
        distance0 = np.linalg.norm(np.subtract(vp.plotter.camera.position,
                                               vp.plotter.camera.focal_point))
        vp.face_landmark(name)
        cam = vp.plotter.camera
        np.testing.assert_allclose(cam.focal_point, p, atol=1e-9)
        view = np.subtract(cam.position, cam.focal_point)
        assert np.isclose(np.linalg.norm(view), distance0)
        normal = vp.landmark_normal(name)
        assert np.dot(view / np.linalg.norm(view), normal) > 0.999
        vp.render()
        hit = vp.surface_at(*vp.world_to_display(p))
        assert hit is not None and np.linalg.norm(hit - p) < 0.02, f"{name} is in sight"
    # selecting a landmark faces it too
    vp.set_camera_preset("front")
    vp.select_landmark("left_elbow")
    view = np.subtract(vp.plotter.camera.position, vp.plotter.camera.focal_point)
    assert np.dot(view / np.linalg.norm(view), vp.landmark_normal("left_elbow")) > 0.999


def test_a_translucent_scan_lets_a_hidden_landmark_be_grabbed(qtbot, window):
    vp, s = window.viewport, window.session
    vp.set_camera_preset("back")
    vp.render()
    hidden = [n for n in s.landmark_info
              if window.handles.landmark_at(*landmark_display(window, n)) is None]
    assert hidden, "from behind, some landmarks are hidden by the body"
    vp.set_scan_opacity(0.35)
    assert vp.scan_actor.prop.opacity == pytest.approx(0.35)
    vp.render()
    reached = [n for n in hidden if window.handles.landmark_at(*landmark_display(window, n)) == n]
    assert reached, "through the translucent scan they can be picked"
    vp.set_scan_opacity(1.0)
    assert vp.scan_actor.prop.opacity == 1.0
    assert window.handles.landmark_at(*landmark_display(window, reached[0])) is None


def test_hovering_a_sphere_shows_its_name(qtbot, window):
    name = grabbable_landmark(window)
    names = []
    window.handles.hovered.connect(names.append)
    mouse(window, "MouseMoveEvent", *landmark_display(window, name))
    qtbot.waitUntil(lambda: window.handles.hover_name == name, timeout=3000)
    assert names[-1] == name and QToolTip.text() == name
    w, h = window.viewport.plotter.window_size
    mouse(window, "MouseMoveEvent", w * 0.03, h * 0.5)              # the background
    qtbot.waitUntil(lambda: window.handles.hover_name is None, timeout=3000)
    assert names[-1] == ""


def test_pick_mode_emits_the_surface_point_clicked(qtbot, window):
    vp, s = window.viewport, window.session
    picked = []
    vp.surface_picked.connect(picked.append)
    name = grabbable_landmark(window)
    x, y, _ = drag_target(window, name)
    x, y = round(x), round(y)
    hit = vp.surface_at(x, y)
    lms0 = {n: np.array(l.position) for n, l in s.landmark_info.items()}
    vp.set_pick_mode(True)
    mouse(window, "LeftButtonPressEvent", x, y)
    mouse(window, "LeftButtonReleaseEvent", x, y)
    assert len(picked) == 1 and picked[0].shape == (3,)
    assert np.linalg.norm(picked[0] - hit) < 1e-6
    # a click on a sphere places too (no drag), a drag turns the camera and picks nothing
    sx, sy = landmark_display(window, name)
    mouse(window, "LeftButtonPressEvent", sx, sy)
    mouse(window, "MouseMoveEvent", sx + 60, sy + 20)
    mouse(window, "LeftButtonReleaseEvent", sx + 60, sy + 20)
    assert len(picked) == 1 and window.handles.dragging is None
    assert all(np.array_equal(l.position, lms0[n]) for n, l in s.landmark_info.items())
    vp.set_pick_mode(False)
    vp.reset_camera()
    vp.render()
    mouse(window, "LeftButtonPressEvent", x, y)
    mouse(window, "LeftButtonReleaseEvent", x, y)
    assert len(picked) == 1, "no pick outside pick mode"


class NoRigYet:
    """A session whose landmarks are not all placed: the real session's scan, some of its
    landmarks, and no rig (``rig`` None, regions -1) until ``finish()``."""

    def __init__(self, session, missing) -> None:
        self._s = session
        self.missing = {n: "not found" for n in missing}
        self._listeners = []
        self.rig = None

    def __getattr__(self, name):
        return getattr(self._s, name)

    @property
    def mesh(self):
        rig = self._s.rig
        return rig.vertices, rig.faces, rig.kept

    @property
    def landmark_info(self):
        return {n: l for n, l in self._s.landmark_info.items() if n not in self.missing}

    @property
    def vertex_regions(self):
        if self.rig is None:
            return np.full(len(self._s.rig.vertices), -1, np.int16)
        return self._s.vertex_regions

    @property
    def planes(self):
        return () if self.rig is None else self._s.planes

    @property
    def complete(self):
        return self.rig is not None

    @property
    def joints(self):
        return {} if self.rig is None else self._s.joints

    def subscribe(self, fn):
        self._listeners.append(fn)

    def unsubscribe(self, fn):
        self._listeners.remove(fn)

    def finish(self):
        """Every landmark placed: the rig appears (one change notice)."""
        from scanrig.session import Change
        self.rig = self._s.rig
        names = frozenset(self.missing)
        self.missing = {}
        change = Change(frozenset({"joints", "regions"}), names, frozenset(self._s.joints),
                        True, 0.0)
        for fn in list(self._listeners):
            fn(change)


def test_a_session_without_a_rig_shows_the_scan_and_the_placed_landmarks(qtbot, window):
    vp = window.viewport
    real = window.session
    partial = NoRigYet(real, ("crotch", "left_armpit"))
    vp.set_session(partial)
    vp.render()
    assert vp.scan_actor.visibility
    assert (np.asarray(vp.meshes["scan"].point_data["region"]) == -1).all()
    shown = {layer: any(a.visibility for a, _ in vp.actors[layer]) for layer in vp.actors}
    assert not shown["skeleton"] and not shown["planes"] and shown["landmarks"]
    for n in ("crotch", "left_armpit"):
        i = vp.landmark_names.index(n)
        p = len(vp.meshes["landmarks"].points) // len(vp.landmark_names)
        block = np.asarray(vp.meshes["landmarks"].points)[i * p:(i + 1) * p]
        assert np.ptp(block, axis=0).max() == 0.0, f"missing {n} is not drawn"
    assert window.handles.landmark_at(*vp.world_to_display(
        real.landmark_info["crotch"].position)) != "crotch"
    counts = _actor_counts(vp)

    partial.finish()                                    # the rig appears
    _settle(qtbot, window)
    shown = {layer: any(a.visibility for a, _ in vp.actors[layer]) for layer in vp.actors}
    assert shown["skeleton"] and shown["planes"]
    assert _actor_counts(vp) == counts
    np.testing.assert_array_equal(vp.meshes["scan"].point_data["region"], real.vertex_regions)
    assert vp.meshes["planes"].n_cells > 0 and vp.meshes["skeleton"].n_points > 0
    np.testing.assert_allclose(vp.meshes["skeleton"].points,
                               skeleton_points(real.rig.joints, real.rig.tails, vp.body_scale),
                               atol=1e-6, err_msg="the rig's own joints and tails")
    assert np.linalg.norm(vp.sphere_centre("crotch") - real.landmark_info["crotch"].position) < 1e-3
    vp.set_session(real)


def test_a_drag_step_leaves_the_weights_for_later(qtbot, window, monkeypatch):
    """During a drag the window draws joints, planes and regions but never asks for the
    rig's weights and QA (the session builds them when first asked): they wait until the
    edits pause (the QA panel) or the rig is needed (save, playback)."""
    import scanrig.session as session_module
    from gui_helpers import drag, drag_target, grabbable_landmark, landmark_display
    calls = []
    real = session_module.refresh_weights

    def counting(model, state):
        calls.append(len(state.stale))
        return real(model, state)
    monkeypatch.setattr(session_module, "refresh_weights", counting)
    monkeypatch.setattr(type(window.qa_panel), "REFRESH_DELAY_MS", 60_000)
    window.qa_panel._refresh_timer.setInterval(60_000)
    name = grabbable_landmark(window)
    start = landmark_display(window, name)
    x, y, _ = drag_target(window, name)
    drag(qtbot, window, start, (x, y), steps=6)
    assert window.session.pending_weights, "the drag's edits left weights for later"
    assert not any(calls), "no drag step built the weights"
    window.session.rig
    assert any(calls) and not window.session.pending_weights
