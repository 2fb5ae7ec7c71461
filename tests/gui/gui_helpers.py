"""Helpers for the GUI tests: drive the VTK interactor, wait for the window, read the session."""
from __future__ import annotations

import numpy as np


def open_and_wait(qtbot, window, path, timeout=120_000):
    with qtbot.waitSignal(window.session_changed, timeout=timeout):
        window.open_path(path)
    qtbot.waitUntil(lambda: not window.viewport._timer.isActive(), timeout=5000)
    return window.session

def mouse(window, event: str, x: float, y: float) -> None:
    """Send one VTK mouse event at display point (x, y) through the window's interactor."""
    iren = window.viewport.plotter.iren.interactor
    iren.SetEventInformation(int(round(x)), int(round(y)), 0, 0)
    iren.InvokeEvent(event)


def landmark_display(window, name):
    return window.viewport.world_to_display(window.session.landmark_info[name].position)


def joints_array(session) -> np.ndarray:
    return np.array([session.joints[n] for n in sorted(session.joints)])


def landmarks_array(session) -> np.ndarray:
    return np.array([session.landmarks[n] for n in sorted(session.landmarks)])


DRAG_CANDIDATES = ("left_elbow", "left_knee", "right_elbow", "right_knee", "left_wrist",
                   "right_wrist", "left_ankle", "right_ankle")


def grabbable_landmark(window) -> str:
    """A landmark whose sphere is under the cursor at its own projected centre."""
    for name in DRAG_CANDIDATES + tuple(window.session.landmark_info):
        if window.handles.landmark_at(*landmark_display(window, name)) == name:
            return name
    raise AssertionError("no landmark sphere can be picked at its projected centre")


def drag_target(window, name, offset=(0.0, 0.07, 0.0)):
    """A display point on the scan about ``offset`` metres from landmark ``name``.

    Returns (x, y, hit) with hit the (3,) internal point of the scan under (x, y).
    """
    v = np.asarray(window.session.rig.vertices)
    kept = np.asarray(window.session.rig.kept)
    want = np.asarray(window.session.landmark_info[name].position) + np.asarray(offset)
    order = np.argsort(np.where(kept, np.linalg.norm(v - want, axis=1), np.inf))
    for i in order[:200]:
        x, y = window.viewport.world_to_display(v[i])
        hit = window.handles.surface_at(x, y)
        if hit is not None and np.linalg.norm(hit - v[i]) < 0.01:
            return x, y, hit
    raise AssertionError(f"no visible scan point near {name} + {offset}")


def drag(qtbot, window, start, end, steps=8):
    """Press at ``start``, move in ``steps`` to ``end`` and release, all through VTK events."""
    mouse(window, "LeftButtonPressEvent", *start)
    for t in np.linspace(0, 1, steps + 1)[1:]:
        mouse(window, "MouseMoveEvent", *(np.asarray(start) + t * (np.subtract(end, start))))
        qtbot.wait(5)
    mouse(window, "LeftButtonReleaseEvent", *end)
    qtbot.waitUntil(lambda: not window.viewport._timer.isActive(), timeout=5000)
