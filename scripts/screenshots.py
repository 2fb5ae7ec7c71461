"""Render the README screenshots of scanrig-gui.

    xvfb-run -a -s "-screen 0 1600x1200x24" python scripts/screenshots.py [SCAN] [--out DIR]

writes DIR/window.png (the bundled sample rigged: regions, landmarks, skeleton, planes),
DIR/after_drag.png (the same after a landmark was dragged through the VTK interactor's mouse
events, as a user would) and, when ../shared/motion is there, DIR/playback.png (the rig
walking the CMU walk).  A scan whose rig is incomplete (landmarks missing) gives
DIR/window.png alone.  DIR defaults to docs/screenshots.  Needs an X server (Xvfb).
"""
from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

os.environ.setdefault("QT_QPA_PLATFORM", "xcb")
os.environ.setdefault("QT_API", "pyside6")
os.environ.setdefault("PYVISTA_MULTI_SAMPLES", "0")

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
WINDOW_SIZE = (1500, 1000)
DRAGGED = ("left_elbow", "left_knee", "right_elbow", "right_knee")


def _wait(app, window, seconds: float = 0.3) -> None:
    import time

    end = time.perf_counter() + seconds
    while time.perf_counter() < end or window.viewport._timer.isActive():
        app.processEvents()
        time.sleep(0.01)


def _send(window, event: str, xy) -> None:
    iren = window.viewport.plotter.iren.interactor
    iren.SetEventInformation(int(round(xy[0])), int(round(xy[1])), 0, 0)
    iren.InvokeEvent(event)


def drag_a_landmark(app, window, lift: float = 0.08) -> str:
    """Drag an elbow or knee sphere ``lift`` metres up its limb, through VTK mouse events."""
    vp, s = window.viewport, window.session
    for name in DRAGGED:
        if name in s.landmark_info:
            start = vp.world_to_display(s.landmark_info[name].position)
            if window.handles.landmark_at(*start) == name:
                break
    else:
        raise SystemExit("no elbow or knee sphere can be grabbed in this view")
    vertices, kept = np.asarray(s.rig.vertices), np.asarray(s.rig.kept)
    want = np.asarray(s.landmark_info[name].position) + (0.0, lift, 0.0)
    for i in np.argsort(np.where(kept, np.linalg.norm(vertices - want, axis=1), np.inf))[:200]:
        end = vp.world_to_display(vertices[i])
        if window.handles.surface_at(*end) is not None:
            break
    else:
        raise SystemExit(f"no visible surface near {name} to drag it to")
    _send(window, "LeftButtonPressEvent", start)
    for t in np.linspace(0.0, 1.0, 13)[1:]:
        _send(window, "MouseMoveEvent", np.add(start, t * np.subtract(end, start)))
        _wait(app, window, 0.02)
    _send(window, "LeftButtonReleaseEvent", end)
    _wait(app, window)
    return name


def render_screenshots(app, window, out_dir: Path) -> dict[str, Path]:
    """Save ``window.png`` and ``after_drag.png`` of ``window`` (a scan already shown);
    ``window.png`` only when its rig is incomplete (landmarks missing: nothing to drag)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    window.resize(*WINDOW_SIZE)
    window.viewport.reset_camera()
    _wait(app, window, 0.5)
    paths = {"window": out_dir / "window.png"}
    window.viewport.render()
    window.snapshot().save(str(paths["window"]))
    if window.session is None or window.session.rig is None:
        return paths
    paths["after_drag"] = out_dir / "after_drag.png"
    name = drag_a_landmark(app, window)
    window.landmark_panel.select(name)               # its row, with its description
    window.viewport.select_landmark(None)            # the sphere in its "manual" colour
    _wait(app, window)
    window.snapshot().save(str(paths["after_drag"]))
    motion = ROOT.parent / "shared" / "motion" / "cmu_131_01_walk.bvh"
    if motion.exists() and window.playback.load(motion):
        # the rig walking: a frame mid-stride, the camera following the hips
        window.playback._show_frame(window.playback.motion.n_frames * 3 // 5)
        _wait(app, window)
        window.viewport.render()
        paths["playback"] = out_dir / "playback.png"
        window.snapshot().save(str(paths["playback"]))
        window.playback.stop()
    return paths


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("scan", nargs="?", help="default: the bundled sample scan")
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "screenshots")
    args = parser.parse_args(argv)
    from PySide6.QtCore import QEventLoop, QTimer
    from PySide6.QtWidgets import QApplication

    from scanrig_gui.app import bundled_sample
    from scanrig_gui.main_window import MainWindow

    scan = Path(args.scan) if args.scan else bundled_sample()
    if scan is None:
        raise SystemExit("no bundled sample scan in resources/; pass a scan path")
    app = QApplication.instance() or QApplication(sys.argv[:1])
    MainWindow.MESSAGES_BLOCK = False
    window = MainWindow()
    window.ask_restore = lambda count: False            # an autosave must not leak in
    window.show()
    loop = QEventLoop()
    window.session_changed.connect(loop.quit)
    window.error_shown.connect(loop.quit)
    QTimer.singleShot(600_000, loop.quit)
    window.open_path(scan)
    loop.exec()
    if window.session is None:
        raise SystemExit(f"could not open {scan}: {window.last_error}")
    paths = render_screenshots(app, window, args.out)
    window.ask_save_changes = lambda: "discard"
    window.close()
    for p in paths.values():
        print(p)
    return 0


if __name__ == "__main__":
    sys.exit(main())
