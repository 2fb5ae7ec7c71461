"""The main window: menus, the viewport, the side panels; every action a session command.

The window holds the one ``RigSession`` it shows.  It turns menu actions, panel clicks and
drags into session calls, and any error from them (or from opening a file) goes through
``show_error`` with its one-line message while the last good state stays on screen.
"""
from __future__ import annotations

from pathlib import Path
from typing import Callable

import numpy as np
from PySide6.QtCore import QSettings, Qt, QTimer, Signal
from PySide6.QtGui import QAction, QKeySequence
from PySide6.QtWidgets import (QDockWidget, QFileDialog, QMainWindow, QMessageBox,
                               QProgressDialog, QWidget)

from scanrig.rigfile import read_landmark_file

from . import one_line
from .autosave import Autosave
from .landmark_handles import LandmarkHandles
from .panels import LandmarkPanel, QAPanel
from .playback import PlaybackPanel
from .viewport import LAYER_TITLES, LAYERS, Viewport
from .worker import SessionLoader

SCAN_FILTER = "Scans and rigs (*.ply *.obj *.stl *.off *.rig.json);;All files (*)"
LANDMARK_FILTER = "Landmarks (*.mrk.json *.json);;All files (*)"
MAX_RECENT = 8


def settings() -> QSettings:
    return QSettings(QSettings.IniFormat, QSettings.UserScope, "scanrig", "scanrig-gui")


def read_landmarks(path, *, units: str | None = None) -> dict[str, np.ndarray]:
    """Landmarks from a file, name -> (3,) in the scan's frame and units: what
    ``scanrig rig --landmarks`` reads, a file in other ``units`` refused."""
    return read_landmark_file(Path(path), expect_units=units)


def edit_count(edits: dict) -> int:
    """How many landmarks an autosave (``RigSession.edits()``) holds."""
    landmarks = edits.get("landmarks", edits) if isinstance(edits, dict) else ()
    return len(landmarks) if isinstance(landmarks, dict) else 0


class MainWindow(QMainWindow):
    """scanrig's landmark-correction window."""

    session_changed = Signal(object)     # the session now shown (after an open)
    error_shown = Signal(str)

    #: tests set this False: message boxes then do not block (the text is still recorded)
    MESSAGES_BLOCK = True
    AUTOSAVE_MS = 400

    def __init__(self, *, opener: Callable | None = None, parent: QWidget | None = None) -> None:
        super().__init__(parent)
        self.setWindowTitle("scanrig")
        self.resize(1400, 950)
        self.setAcceptDrops(True)
        self.session = None
        self.autosave: Autosave | None = None
        self.errors: list[str] = []
        self._closed = False
        self.viewport = Viewport(self)
        self.setCentralWidget(self.viewport)
        self.handles = LandmarkHandles(self.viewport, self.show_error)
        self.handles.drag_started.connect(lambda n: self.statusBar().showMessage(f"Dragging {n}"))
        self.handles.drag_finished.connect(self._on_drag_finished)
        self.landmark_panel = LandmarkPanel(self)
        self.landmark_panel.landmark_selected.connect(self.viewport.select_landmark)
        self.landmark_panel.reset_requested.connect(self.reset_landmark)
        self.handles.drag_started.connect(self.landmark_panel.select)
        self.qa_panel = QAPanel(self)
        self.playback = PlaybackPanel(self.viewport, self.show_error, self)
        self.docks = []
        for title, panel in (("Landmarks", self.landmark_panel), ("QA", self.qa_panel),
                             ("Motion", self.playback)):
            dock = QDockWidget(title, self)
            dock.setObjectName(title)
            dock.setWidget(panel)
            self.addDockWidget(Qt.RightDockWidgetArea, dock)
            self.docks.append(dock)
        self.resizeDocks(self.docks, [500, 500, 500], Qt.Horizontal)
        self.resizeDocks(self.docks, [560, 300, 80], Qt.Vertical)
        self.loader = SessionLoader(opener, self)
        self.loader.loaded.connect(self._on_loaded)
        self.loader.failed.connect(self._on_open_failed)
        self.loader.progress.connect(self._on_progress)
        self.progress: QProgressDialog | None = None
        self._autosave_timer = QTimer(self)
        self._autosave_timer.setSingleShot(True)
        self._autosave_timer.setInterval(self.AUTOSAVE_MS)
        self._autosave_timer.timeout.connect(self.write_autosave)
        self._build_menus()
        self._update_actions()

    # -- menus ---------------------------------------------------------------------------------
    def _action(self, menu, text, slot, shortcut=None, checkable=False) -> QAction:
        action = QAction(text, self)
        if shortcut is not None:
            action.setShortcut(QKeySequence(shortcut))
        action.setCheckable(checkable)
        action.triggered.connect(slot)
        menu.addAction(action)
        return action

    def _build_menus(self) -> None:
        bar = self.menuBar()
        file_menu = bar.addMenu("&File")
        self._action(file_menu, "&Open...", self.open_dialog, QKeySequence.Open)
        self.recent_menu = file_menu.addMenu("Open &recent")
        self.recent_menu.aboutToShow.connect(self._fill_recent)
        file_menu.addSeparator()
        self.save_action = self._action(file_menu, "&Save", lambda: self.save(),
                                        QKeySequence.Save)
        self.save_as_action = self._action(file_menu, "Save &as...", self.save_as,
                                           QKeySequence("Ctrl+Shift+S"))
        self.import_action = self._action(file_menu, "&Import landmarks...",
                                          self.import_dialog)
        self._action(file_menu, "Load &motion (BVH)...", lambda: self.playback.load_dialog())
        file_menu.addSeparator()
        self._action(file_menu, "&Quit", self.close, QKeySequence.Quit)
        edit_menu = bar.addMenu("&Edit")
        self.undo_action = self._action(edit_menu, "&Undo", self.undo, QKeySequence("Ctrl+Z"))
        self.redo_action = self._action(edit_menu, "&Redo", self.redo,
                                        QKeySequence("Ctrl+Shift+Z"))
        view_menu = bar.addMenu("&View")
        self.layer_actions = {}
        for layer in LAYERS:
            action = self._action(view_menu, LAYER_TITLES[layer],
                                  lambda on, n=layer: self.viewport.set_layer_visible(n, on),
                                  checkable=True)
            action.setChecked(True)
            self.layer_actions[layer] = action
        view_menu.addSeparator()
        self._action(view_menu, "Reset &view", self.viewport.reset_camera, QKeySequence("R"))

    def _fill_recent(self) -> None:
        self.recent_menu.clear()
        for path in self.recent_files():
            self._action(self.recent_menu, path, lambda _=False, p=path: self.open_path(p))
        if self.recent_menu.isEmpty():
            self.recent_menu.addAction("(none)").setEnabled(False)

    def recent_files(self) -> list[str]:
        value = settings().value("recent_files", [])
        if isinstance(value, str):
            value = [value]
        return [str(v) for v in (value or [])]

    def _remember(self, path) -> None:
        path = str(Path(path).resolve())
        recent = [path] + [p for p in self.recent_files() if p != path]
        settings().setValue("recent_files", recent[:MAX_RECENT])

    def _update_actions(self) -> None:
        s = self.session
        for action in (self.save_action, self.save_as_action, self.import_action):
            action.setEnabled(s is not None)
        self.undo_action.setEnabled(bool(s is not None and s.can_undo))
        self.redo_action.setEnabled(bool(s is not None and s.can_redo))
        name = Path(s.scan_path).name if s is not None else ""
        dirty = " *" if s is not None and s.dirty else ""
        self.setWindowTitle(f"{name}{dirty} - scanrig" if name else "scanrig")

    # -- errors and questions (tests monkeypatch the questions) --------------------------------
    def show_error(self, message: str) -> None:
        """Show a one-line error; the window keeps its last good state."""
        self.errors.append(message)
        self.statusBar().showMessage(message, 10000)
        self.error_shown.emit(message)
        if self.MESSAGES_BLOCK:
            QMessageBox.critical(self, "scanrig", message)
        else:
            box = QMessageBox(QMessageBox.Critical, "scanrig", message, QMessageBox.Ok, self)
            box.setAttribute(Qt.WA_DeleteOnClose)
            box.setModal(False)
            box.show()

    @property
    def last_error(self) -> str | None:
        return self.errors[-1] if self.errors else None

    def ask_save_changes(self) -> str:
        """'save', 'discard' or 'cancel'."""
        answer = QMessageBox.question(
            self, "scanrig", "The rig has unsaved landmark edits. Save them?",
            QMessageBox.Save | QMessageBox.Discard | QMessageBox.Cancel, QMessageBox.Save)
        return {QMessageBox.Save: "save", QMessageBox.Discard: "discard"}.get(answer, "cancel")

    def ask_restore(self, count: int) -> bool:
        answer = QMessageBox.question(
            self, "scanrig", f"Unsaved edits of this scan were autosaved ({count} "
            "landmark(s)). Restore them?", QMessageBox.Yes | QMessageBox.No, QMessageBox.Yes)
        return answer == QMessageBox.Yes

    def _call(self, fn, *args, **kwargs):
        """A session call whose failure is shown, not raised; returns its result or None."""
        try:
            return fn(*args, **kwargs)
        except Exception as exc:  # noqa: BLE001 - the window shows it and lives on
            self.show_error(one_line(exc))
            return None

    # -- opening -------------------------------------------------------------------------------
    def open_dialog(self) -> None:
        start = str(Path(self.session.scan_path).parent) if self.session else ""
        path, _ = QFileDialog.getOpenFileName(self, "Open scan or rig", start, SCAN_FILTER)
        if path:
            self.open_path(path)

    def open_path(self, path):
        """Open a scan or NAME.rig.json in the worker; returns the request."""
        self.handles.end_drag()
        request = self.loader.request(path)
        if self.progress is None:
            self.progress = QProgressDialog(self)
            self.progress.setWindowTitle("scanrig")
            self.progress.setRange(0, 1000)
            self.progress.setMinimumDuration(300)
            self.progress.setAutoClose(False)
            self.progress.setAutoReset(False)
            self.progress.setWindowModality(Qt.NonModal)
            self.progress.canceled.connect(self._cancel_open)
        self.progress.setLabelText(f"Opening {Path(path).name}...")
        self.progress.setValue(0)
        self.statusBar().showMessage(f"Opening {path}...")
        return request

    def _cancel_open(self) -> None:
        self.loader.cancel()
        self._close_progress()
        self.statusBar().showMessage("Opening cancelled", 5000)

    def _close_progress(self) -> None:
        if self.progress is not None:
            self.progress.reset()
            self.progress.hide()

    def _on_progress(self, request, fraction, text) -> None:
        if self.progress is not None:
            self.progress.setValue(int(1000 * min(max(fraction, 0.0), 1.0)))
            if text:
                self.progress.setLabelText(f"{request.path.name}: {text}")

    def _on_open_failed(self, request, message) -> None:
        self._close_progress()
        self.show_error(f"cannot open {request.path.name}: {message}")

    def _on_loaded(self, request, session) -> None:
        self._close_progress()
        self._remember(request.path)
        self.set_session(session)
        self.statusBar().showMessage(f"Opened {request.path}", 5000)

    def set_session(self, session) -> None:
        """Show ``session`` (replacing the current one, which is dropped unsaved)."""
        old = self.session
        if old is not None:
            old.unsubscribe(self._on_change)
        self._autosave_timer.stop()
        try:
            self.viewport.set_session(session)
        except Exception as exc:  # noqa: BLE001 - keep the previous rig on screen
            self.show_error(f"cannot show {Path(session.scan_path).name}: {one_line(exc)}")
            if old is not None:
                old.subscribe(self._on_change)
                self.viewport.set_session(old)
            return
        self.session = session
        session.subscribe(self._on_change)
        self.landmark_panel.set_session(session)
        self.qa_panel.set_session(session)
        self.playback.rig_changed()
        self.autosave = self._call(Autosave, session)
        self._update_actions()
        self.session_changed.emit(session)
        self._offer_restore()

    def _offer_restore(self) -> None:
        if self.autosave is None:
            return
        edits = self.autosave.read()
        if not edits:
            return
        count = edit_count(edits)
        if count == 0:
            self.autosave.discard()
        elif self.ask_restore(count):
            self._call(self.session.apply_edits, edits)
        else:
            self.autosave.discard()

    # -- edits ---------------------------------------------------------------------------------
    def _on_change(self, change) -> None:
        self.playback.rig_changed()
        self.landmark_panel.update_from(change)
        self.qa_panel.update_from(change)
        self._update_actions()
        self._autosave_timer.start()

    def _on_drag_finished(self, name: str) -> None:
        if self.session is not None and name in self.session.landmark_info:
            self.statusBar().showMessage(f"Moved {name}", 5000)

    def write_autosave(self) -> None:
        self._autosave_timer.stop()
        if self.session is None or self.autosave is None:
            return
        try:
            if self.session.dirty:
                self.autosave.write(self.session.edits())
            else:
                self.autosave.discard()
        except Exception as exc:  # noqa: BLE001 - an autosave failure must not stop editing
            self.statusBar().showMessage(f"autosave failed: {one_line(exc)}", 10000)

    def undo(self) -> None:
        if self.session is not None and self._call(self.session.undo) is None:
            self.statusBar().showMessage("Nothing to undo", 3000)

    def redo(self) -> None:
        if self.session is not None and self._call(self.session.redo) is None:
            self.statusBar().showMessage("Nothing to redo", 3000)

    def reset_landmark(self, name: str) -> None:
        if self.session is not None:
            self._call(self.session.reset_landmark, name)

    def import_dialog(self) -> None:
        path, _ = QFileDialog.getOpenFileName(self, "Import landmarks", "", LANDMARK_FILTER)
        if path:
            self.import_landmarks(path)

    def import_landmarks(self, path) -> int:
        """Move the session's landmarks to those in ``path``; returns how many moved."""
        if self.session is None:
            return 0
        found = self._call(read_landmarks, path, units=self.session.units)
        if not found:
            return 0
        known = [n for n in found if n in self.session.landmark_info]
        if not known:
            self.show_error(f"no known landmark names in {Path(path).name}: got "
                            f"{', '.join(sorted(found)[:5])}")
            return 0
        positions = {n: found[n] for n in known}
        set_many = getattr(self.session, "set_landmarks", None)     # one undo step
        if set_many is not None:
            moved = len(known) if self._call(set_many, positions) is not None else 0
        else:
            moved = 0
            for name, xyz in positions.items():
                if self._call(self.session.move_landmark, name, xyz) is None:
                    break
                moved += 1
        self.statusBar().showMessage(f"Imported {moved} landmark(s) from {Path(path).name}", 5000)
        return moved

    # -- saving --------------------------------------------------------------------------------
    def save(self, out_dir=None) -> bool:
        """Save beside the scan (or into ``out_dir``); True on success."""
        if self.session is None:
            return False
        if self._call(self.session.save, out_dir) is None:
            return False
        rig_path = self.session.rig_path
        if rig_path is not None:
            self._remember(rig_path)
        if self.autosave is not None:
            self.autosave.discard()
        self._update_actions()
        self.statusBar().showMessage(f"Saved {rig_path or out_dir}", 5000)
        return True

    def save_as(self) -> bool:
        if self.session is None:
            return False
        start = str(Path(self.session.scan_path).parent)
        folder = QFileDialog.getExistingDirectory(self, "Save rig into folder", start)
        return self.save(folder) if folder else False

    # -- drag and drop of files ----------------------------------------------------------------
    def dragEnterEvent(self, event) -> None:
        urls = event.mimeData().urls() if event.mimeData().hasUrls() else []
        if urls and urls[0].isLocalFile():
            event.acceptProposedAction()
        else:
            event.ignore()

    def dropEvent(self, event) -> None:
        urls = event.mimeData().urls()
        if urls and urls[0].isLocalFile():
            event.acceptProposedAction()
            self.open_dropped(urls[0].toLocalFile())

    def open_dropped(self, path) -> None:
        """A dropped file: a BVH plays on the rig shown, anything else is opened."""
        if str(path).lower().endswith(".bvh"):
            if self.session is None:
                self.show_error("open a scan before playing a motion on it")
            else:
                self.playback.load(path)
        else:
            self.open_path(path)

    # -- closing -------------------------------------------------------------------------------
    def closeEvent(self, event) -> None:
        if self._closed:
            event.accept()
            return
        self.handles.end_drag()
        if self.session is not None and self.session.dirty:
            choice = self.ask_save_changes()
            if choice == "cancel" or (choice == "save" and not self.save()):
                event.ignore()
                return
        if self.autosave is not None:
            self.autosave.discard()               # a clean close leaves no autosave
        self._autosave_timer.stop()
        self.loader.cancel()
        self.loader.wait(60000)
        if self.session is not None:
            self.session.unsubscribe(self._on_change)
        self.playback.pause()
        self.handles.detach()
        self.viewport.close_view()
        self._close_progress()
        self._closed = True
        event.accept()
