"""The main window: menus, the viewport, the side panels; every action a session command.

The window holds the one ``RigSession`` it shows.  It turns menu actions, panel clicks and
drags into session calls, and any error from them (or from opening a file) goes through
``show_error`` with its one-line message while the last good state stays on screen.

A scan whose automatic detection could not place every landmark opens all the same: the
missing ones are listed in red with their reasons, and **place mode** (Edit > Place landmark,
P) puts the selected landmark, or the one the session proposes next, where the surface is
clicked (one undo step each).  The rig appears once the set is complete.  Until then there is
no rig to save or to play a motion on: Save writes the landmarks placed so far as
``NAME.mrk.json`` (File > Import landmarks, or ``scanrig rig SCAN --landmarks NAME.mrk.json``,
takes them back) and says so in the status bar, and the Motion panel is disabled with the
reason.

Save writes back over the rig that was opened (or last saved); for a scan it writes beside
the scan, except beside the bundled sample (or into any folder that cannot be written), where
it asks for a folder instead.
"""
from __future__ import annotations

import html
import importlib.resources
import os
from dataclasses import replace
from pathlib import Path
from typing import Callable

import numpy as np
from PySide6.QtCore import QPoint, QSettings, Qt, QTimer, Signal
from PySide6.QtGui import QAction, QKeySequence, QPainter, QPixmap
from PySide6.QtWidgets import (
    QDockWidget,
    QFileDialog,
    QLabel,
    QMainWindow,
    QMessageBox,
    QProgressDialog,
    QSlider,
    QToolBar,
    QWidget,
)

from scanrig.io.rigfile import read_landmark_file, scan_stem
from scanrig.skeleton_def import LANDMARK_DESCRIPTIONS, LANDMARK_NAMES

from . import one_line
from .app import RESOURCE_DIRS
from .autosave import Autosave
from .landmark_handles import LandmarkHandles
from .panels import LandmarkPanel, QAPanel, session_missing
from .playback import PlaybackPanel
from .viewport import LAYER_TITLES, LAYERS, Viewport
from .worker import SessionLoader

SCAN_FILTER = "Scans and rigs (*.ply *.obj *.stl *.off *.rig.json);;All files (*)"
LANDMARK_FILTER = "Landmarks (*.mrk.json *.json);;All files (*)"
MAX_RECENT = 8
#: View > Camera: (preset name, menu text, key)
CAMERA_PRESETS = (("front", "&Front", "1"), ("back", "&Back", "2"),
                  ("left", "&Left side (subject's left)", "3"),
                  ("right", "R&ight side (subject's right)", "4"), ("top", "&Top", "5"))
#: what the mouse does, for Help > Shortcuts (the keys come from the menus themselves)
MOUSE_HELP = (("Left drag on a landmark sphere", "move the landmark (one undo step)"),
              ("Click on a landmark sphere", "select it"),
              ("Left drag elsewhere", "turn the camera"),
              ("Shift + left drag, or middle drag", "pan"),
              ("Wheel, or right drag", "zoom"),
              ("Place mode (P): click the surface", "put the landmark shown in the status "
               "bar there"),
              ("Hover over a landmark", "its name"))


def settings() -> QSettings:
    return QSettings(QSettings.IniFormat, QSettings.UserScope, "scanrig", "scanrig-gui")


def read_landmarks(path, *, units: str | None = None) -> dict[str, np.ndarray]:
    """Landmarks from a file, name -> (3,) in the scan's frame and units: what
    ``scanrig rig --landmarks`` reads, a file in other ``units`` refused."""
    return read_landmark_file(Path(path), expect_units=units)


def bundled_folders() -> list[Path]:
    """The folders the bundled sample is installed in (Save never writes there): those
    ``scanrig-gui`` looks for it in, and the packages' own ``resources``."""
    folders = [Path(p) for p in RESOURCE_DIRS]
    for package in ("scanrig", "scanrig_gui"):
        try:
            folders.append(Path(str(importlib.resources.files(package) / "resources")))
        except (ModuleNotFoundError, TypeError):
            continue
    return [p.resolve() for p in folders if p.is_dir()]


def is_bundled(path) -> bool:
    """Whether ``path`` (a file or folder) lies in a folder of the bundled sample."""
    path = Path(path).resolve()
    return any(path == d or d in path.parents for d in bundled_folders())


def edit_count(edits: dict) -> int:
    """How many landmarks an autosave (``RigSession.edits()``) holds, and arms it proposed."""
    landmarks = edits.get("landmarks", edits) if isinstance(edits, dict) else ()
    arms = edits.get("proposed_arms", ()) if isinstance(edits, dict) else ()
    return (len(landmarks) if isinstance(landmarks, dict) else 0) + \
        (len(arms) if isinstance(arms, list) else 0)


def merged_change(changes: list) -> object:
    """One session ``Change`` standing for ``changes`` (in order): the products, landmarks
    and joints any of them touched, regions changed if any did, and the last one's time."""
    last = changes[-1]
    return replace(last, recomputed=frozenset().union(*(c.recomputed for c in changes)),
                   landmarks=frozenset().union(*(c.landmarks for c in changes)),
                   joints=frozenset().union(*(c.joints for c in changes)),
                   regions_changed=any(c.regions_changed for c in changes))


class MainWindow(QMainWindow):
    """scanrig's landmark-correction window."""

    session_changed = Signal(object)     # the session now shown (after an open)
    error_shown = Signal(str)

    #: tests set this False: message boxes then do not block (the text is still recorded)
    MESSAGES_BLOCK = True
    AUTOSAVE_MS = 400
    #: while a landmark is dragged the landmark table follows its edits at most this often
    #: (ms), and the QA panel only once the drag ends: its refresh (250 ms after an edit)
    #: asks for the rig, i.e. the weights and the QA, which landed inside drag steps whenever
    #: they came slower than that (a loaded machine).  Panels off during a drag: 25 ms less
    #: CPU in a 135 ms drag step (scanrig_gui.bench_gui under llvmpipe, load 6)
    PANEL_DRAG_MS = 500

    def __init__(self, *, opener: Callable | None = None, parent: QWidget | None = None) -> None:
        super().__init__(parent)
        self.setWindowTitle("scanrig")
        self.resize(1400, 950)
        self.setAcceptDrops(True)
        self.session = None
        self.autosave: Autosave | None = None
        self.errors: list[str] = []
        self._closed = False
        self._discard_autosave: Autosave | None = None
        self.viewport = Viewport(self)
        self.setCentralWidget(self.viewport)
        self.handles = LandmarkHandles(self.viewport, self.show_error)
        self.handles.drag_started.connect(lambda n: self.statusBar().showMessage(f"Dragging {n}"))
        self.handles.drag_finished.connect(self._on_drag_finished)
        self.landmark_panel = LandmarkPanel(self)
        self.landmark_panel.landmark_selected.connect(self._on_landmark_selected)
        self.landmark_panel.reset_requested.connect(self.reset_landmark)
        self.landmark_panel.place_requested.connect(self.set_place_mode)
        self.landmark_panel.propose_requested.connect(self.propose_unseen_arms)
        self.handles.drag_started.connect(self.landmark_panel.select)
        self.qa_panel = QAPanel(self)
        self.qa_panel.landmarks_selected.connect(self.select_landmarks)
        # the QA's doubts (red landmarks) follow its warnings each time they are refreshed
        self.qa_panel.refreshed.connect(self.landmark_panel.show_doubts)
        self.qa_panel.refreshed.connect(lambda: self.viewport.mark_dirty("landmarks"))
        self.playback = PlaybackPanel(self.viewport, self.show_error, self)
        #: the landmark the next surface click places (None: not in place mode)
        self.placing: str | None = None
        if hasattr(self.viewport, "surface_picked"):
            self.viewport.surface_picked.connect(self.place_at)
        if hasattr(self.handles, "hovered"):
            self.handles.hovered.connect(self._on_hovered)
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
        # the landmark table follows a drag's edits at most every PANEL_DRAG_MS, the QA
        # panel (whose refresh builds the weights and the QA) at the drag's end
        self._table_changes: list = []
        self._qa_changes: list = []
        self._panel_timer = QTimer(self)
        self._panel_timer.setSingleShot(True)
        self._panel_timer.setInterval(self.PANEL_DRAG_MS)
        self._panel_timer.timeout.connect(self._show_table_changes)
        self.handles.drag_finished.connect(lambda _name: self._show_pending_changes())
        self._build_menus()
        self._build_toolbar()
        self._update_actions()

    # -- menus ---------------------------------------------------------------------------------
    def _action(self, menu, text, slot, shortcut=None, checkable=False) -> QAction:
        action = QAction(text, self)
        action.setProperty("help", text.replace("&", ""))    # the Undo/Redo texts change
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
        file_menu.addSeparator()
        self._action(file_menu, "&Quit", self.close, QKeySequence.Quit)
        edit_menu = bar.addMenu("&Edit")
        self.undo_action = self._action(edit_menu, "&Undo", self.undo, QKeySequence("Ctrl+Z"))
        self.redo_action = self._action(edit_menu, "&Redo", self.redo,
                                        QKeySequence("Ctrl+Shift+Z"))
        edit_menu.addSeparator()
        self.place_action = self._action(edit_menu, "&Place landmark (click the surface)",
                                         self.set_place_mode, QKeySequence("P"),
                                         checkable=True)
        self._action(edit_menu, "Stop placing", lambda: self.set_place_mode(False),
                     QKeySequence("Esc"))
        self.propose_action = self._action(edit_menu, "Propose missing &arms",
                                           self.propose_unseen_arms)
        self.propose_action.setToolTip(
            "Propose the arms detection could not separate from the trunk, as `scanrig rig` "
            "does (armpit at the trunk's share, low confidence, warned), to check and mend")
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
        camera_menu = view_menu.addMenu("&Camera")
        self.camera_actions = {}
        for preset, text, key in CAMERA_PRESETS:
            self.camera_actions[preset] = self._action(
                camera_menu, text, lambda _=False, p=preset: self.set_camera_preset(p),
                QKeySequence(key))
        motion_menu = bar.addMenu("&Motion")
        self.motion_action = self._action(motion_menu, "Load &motion (BVH)...",
                                          lambda: self.playback.load_dialog())
        self.play_action = self._action(motion_menu, "&Play / pause",
                                        lambda: self.playback.toggle(), QKeySequence("Space"))
        self.rest_action = self._action(motion_menu, "&Rest pose", lambda: self.playback.stop(),
                                        QKeySequence("Home"))
        help_menu = bar.addMenu("&Help")
        self._action(help_menu, "&Keyboard and mouse...", self.show_shortcuts,
                     QKeySequence.HelpContents)

    def _build_toolbar(self) -> None:
        """Camera presets, place mode and the scan's opacity, one click away."""
        bar = QToolBar("View", self)
        bar.setObjectName("View")
        for preset, action in self.camera_actions.items():
            button = QAction(preset.capitalize(), self)
            button.setToolTip(f"{action.text().replace('&', '')} view "
                              f"({action.shortcut().toString()})")
            button.triggered.connect(action.trigger)
            bar.addAction(button)
        bar.addSeparator()
        bar.addAction(self.place_action)
        bar.addSeparator()
        bar.addWidget(QLabel(" Scan opacity ", bar))
        self.opacity_slider = QSlider(Qt.Horizontal, bar)
        self.opacity_slider.setRange(10, 100)
        self.opacity_slider.setValue(100)
        self.opacity_slider.setMaximumWidth(160)
        self.opacity_slider.setToolTip("See through the scan to reach landmarks behind it")
        self.opacity_slider.valueChanged.connect(self.set_scan_opacity)
        bar.addWidget(self.opacity_slider)
        self.addToolBar(Qt.TopToolBarArea, bar)
        self.toolbar = bar

    def shortcuts(self) -> list[tuple[str, str]]:
        """(keys, what they do) for every menu entry with a shortcut, then the mouse."""
        rows = []
        for action in self.findChildren(QAction):
            key = action.shortcut().toString(QKeySequence.NativeText)
            if key and action.property("help"):
                rows.append((key, action.property("help")))
        return rows + list(MOUSE_HELP)

    def shortcut_text(self) -> str:
        """Help > Keyboard and mouse, as rich text (a table)."""
        cells = "".join(f"<tr><td><b>{html.escape(k)}</b></td><td>{html.escape(v)}</td></tr>"
                        for k, v in self.shortcuts())
        return f"<table cellspacing='4'>{cells}</table>"

    def show_shortcuts(self) -> None:
        box = QMessageBox(QMessageBox.Information, "scanrig: keyboard and mouse", "",
                          QMessageBox.Ok, self)
        box.setTextFormat(Qt.RichText)
        box.setText(self.shortcut_text())
        box.setAttribute(Qt.WA_DeleteOnClose)
        self.help_box = box
        if self.MESSAGES_BLOCK:
            box.exec()
        else:
            box.setModal(False)
            box.show()

    # -- view ----------------------------------------------------------------------------------
    def set_camera_preset(self, name: str) -> None:
        """Frame the body from the front, back, left, right or top."""
        if self.session is not None and hasattr(self.viewport, "set_camera_preset"):
            self.viewport.set_camera_preset(name)

    def set_scan_opacity(self, percent: int) -> None:
        if hasattr(self.viewport, "set_scan_opacity"):
            self.viewport.set_scan_opacity(percent / 100.0)
        self.statusBar().showMessage(f"Scan opacity {percent}%", 2000)

    def _on_landmark_selected(self, name: str) -> None:
        """A row of the landmark table was selected: face that landmark (and aim place mode
        at it)."""
        self.viewport.select_landmark(name)
        if self.placing is not None:
            self._aim(name)

    def select_landmarks(self, names) -> None:
        """Select ``names`` (a QA warning's landmarks): their rows, the first one in view."""
        names = [n for n in names if n in self.landmark_panel.rows]
        if not names:
            return
        self.landmark_panel.select_many(names)
        self.viewport.select_landmark(names[0])
        self.statusBar().showMessage("Check " + ", ".join(names), 8000)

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
        for action in (self.save_action, self.save_as_action, self.import_action,
                       self.place_action, *self.camera_actions.values()):
            action.setEnabled(s is not None)
        self.undo_action.setEnabled(bool(s is not None and s.can_undo))
        self.redo_action.setEnabled(bool(s is not None and s.can_redo))
        for action, text, label in (
                (self.undo_action, "&Undo", getattr(s, "undo_label", None)),
                (self.redo_action, "&Redo", getattr(s, "redo_label", None))):
            action.setText(f"{text} {label}" if label else text)
        proposable = bool(getattr(s, "unproposed_arms", ()))
        self.propose_action.setEnabled(proposable)
        self.landmark_panel.propose_button.setVisible(proposable)
        rigged = s is not None and self.has_rig
        self.playback.setEnabled(rigged)
        for action in (self.motion_action, self.play_action, self.rest_action):
            action.setEnabled(rigged)
        reason = ("" if rigged or s is None else
                  "No rig yet: place the missing landmarks first (Edit > Place landmark, P)")
        self.playback.setToolTip(reason)
        self.motion_action.setToolTip(reason)
        self.docks[2].setWindowTitle("Motion" if rigged or s is None else
                                     "Motion (no rig yet: place the missing landmarks)")
        self.save_action.setText("&Save" if s is None or self.has_rig else
                                 "&Save landmarks (no rig yet)")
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
    def has_rig(self) -> bool:
        """Whether the session shown has a rig (every landmark is placed)."""
        s = self.session
        if s is None:
            return False
        complete = getattr(s, "complete", None)   # never asks for s.rig: that builds the
        return bool(complete) if complete is not None else s.rig is not None   # weights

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

    def confirm_drop_edits(self) -> bool:
        """Before the session shown is replaced: ask about its unsaved edits (Save / Discard /
        Cancel); True when it may go."""
        self.handles.end_drag()
        s = self.session
        if s is None or not s.dirty:
            return True
        choice = self.ask_save_changes()
        if choice == "cancel" or (choice == "save" and not self.save()):
            return False
        if choice == "discard" and self.autosave is not None:
            self._discard_autosave = self.autosave      # once the new session replaces it
        return True

    def open_path(self, path):
        """Open a scan or NAME.rig.json in the worker (after asking about unsaved edits);
        returns the request, or None when the user cancelled."""
        if not self.confirm_drop_edits():
            self.statusBar().showMessage("Open cancelled: the edits are still here", 5000)
            return None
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
        self.statusBar().showMessage(f"Opened {request.path}", 5000)
        self.set_session(session)                  # which may say what is missing instead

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
        discarded, self._discard_autosave = self._discard_autosave, None
        if discarded is not None:
            self._call(discarded.discard)              # the user said Discard
        self.set_place_mode(False)
        self.session = session
        session.subscribe(self._on_change)
        self.landmark_panel.set_session(session)
        self.qa_panel.set_session(session)
        self.playback.rig_changed()
        self.autosave = self._call(Autosave, session)
        self._update_actions()
        self.session_changed.emit(session)
        self._offer_restore()
        missing = session_missing(self.session)
        if missing:
            first = self._proposed()
            offer = (" Or Edit > Propose missing arms." if getattr(session, "unproposed_arms",
                                                                   ()) else "")
            self.statusBar().showMessage(
                f"The automatic rig is incomplete: {len(missing)} landmark(s) missing. "
                f"Press P and click the surface to place {first} (the "
                f"{LANDMARK_DESCRIPTIONS.get(first, first)}).{offer}", 20000)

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
        self._autosave_timer.start()
        if self.handles.dragging is not None:
            # a drag step: the view shows the edit now; the table follows on the timer, the
            # QA panel at the drag's end (see PANEL_DRAG_MS)
            self._table_changes.append(change)
            self._qa_changes.append(change)
            if not self._panel_timer.isActive():
                self._panel_timer.start()
            return
        self._show_pending_changes()
        self.landmark_panel.update_from(change)
        self.qa_panel.update_from(change)
        self._update_actions()

    def _show_table_changes(self) -> None:
        """The landmark table (and the actions) up to date with the drag's edits so far."""
        self._panel_timer.stop()
        pending, self._table_changes = self._table_changes, []
        if pending:
            self.landmark_panel.update_from(merged_change(pending))
            self._update_actions()

    def _show_pending_changes(self) -> None:
        """Bring the panels up to date with the drag's edits not yet shown there, each as
        one change (what they touched together; the last one's time)."""
        self._show_table_changes()
        pending, self._qa_changes = self._qa_changes, []
        if pending:
            self.qa_panel.update_from(merged_change(pending))

    # -- place mode ----------------------------------------------------------------------------
    def _proposed(self) -> str | None:
        """The landmark place mode aims at: the selected one if it is missing, else the one
        the session proposes next, else the selected (placed) one, to re-place it."""
        s = self.session
        if s is None:
            return None
        missing = session_missing(s)
        selected = self.viewport.selected
        if selected in missing:
            return selected
        nxt = s.next_missing() if hasattr(s, "next_missing") else None
        nxt = nxt or next(iter(self.landmark_panel.missing_names), None)
        return nxt or (selected if selected in self.landmark_panel.rows else None)

    def set_place_mode(self, on: bool = True) -> None:
        """Place mode on (aimed at :meth:`_proposed`) or off."""
        target = self._proposed() if on else None
        if on and target is None:
            self.statusBar().showMessage("Nothing to place: every landmark is placed; select "
                                         "one to place it again", 5000)
        self.placing = target
        if hasattr(self.viewport, "set_pick_mode"):
            self.viewport.set_pick_mode(target is not None)
        for widget in (self.place_action, self.landmark_panel.place_button):
            widget.blockSignals(True)
            widget.setChecked(target is not None)
            widget.blockSignals(False)
        if target is not None:
            self._aim(target)
        elif not on and self.session is not None:
            self.statusBar().clearMessage()

    def _aim(self, name: str) -> None:
        """Aim place mode at ``name``: select its row, say what to click."""
        self.placing = name
        self.landmark_panel.select(name)
        self.viewport.select_landmark(name, centre=False)
        self.statusBar().showMessage(
            f"Place {name}: click the surface at the {LANDMARK_DESCRIPTIONS.get(name, name)} "
            "(Esc stops)")

    def place_at(self, point) -> bool:
        """Place mode's click: put the landmark aimed at on the surface at internal-frame
        ``point`` (3,) (one undo step); then aim at the next missing one, if any."""
        s, name = self.session, self.placing
        if s is None or name is None:
            return False
        was_complete = self.has_rig
        before = set(session_missing(s))
        if self._call(s.move_landmark, name, np.asarray(point, float), internal=True) is None:
            return False
        self._propose_arms_after(name)
        missing = session_missing(s)
        # what detection proposed from this placement (an arm from its armpit and fingertip)
        found = sorted(before - set(missing) - {name})
        placed = f"Placed {name}" + (f"; detection proposed {', '.join(found)} from it"
                                     if found else "")
        if missing:
            self._aim(self._proposed())
            self.statusBar().showMessage(
                f"{placed}; {len(missing)} to go. {self.statusBar().currentMessage()}")
        else:
            self.set_place_mode(False)
            done = (": every landmark is placed and the rig is built"
                    if self.has_rig and not was_complete else "")
            self.landmark_panel.select(name)
            self.statusBar().showMessage(f"{placed}{done}", 10000)
        return True

    def _on_hovered(self, name: str) -> None:
        """The pointer rests on landmark ``name`` ("" when it left): say what it marks
        (place mode keeps its own instruction in the status bar)."""
        if name and self.placing is None:
            self.statusBar().showMessage(f"{name}: {LANDMARK_DESCRIPTIONS.get(name, '')}", 4000)

    def _on_drag_finished(self, name: str) -> None:
        if self.session is None or name not in self.session.landmark_info:
            return
        label = self._propose_arms_after(name)
        self.statusBar().showMessage(
            f"Moved {name}" + (f", and {label} again from the armpit and fingertip placed"
                               if label else ""), 5000)

    def _propose_arms_after(self, name: str) -> str | None:
        """After ``name`` was placed or dragged: an arm detection missed follows its armpit
        and fingertip (session.propose_arms, one undo step of its own; a drag's steps detect
        nothing).  What was done ("proposed the left arm"), or None."""
        propose = getattr(self.session, "propose_arms", None)
        if propose is None or not name.endswith(("_armpit", "_fingertip")):
            return None
        if self._call(propose) is None:
            return None
        return (self.session.undo_label or "propose the arm").replace("propose", "proposed", 1)

    def propose_unseen_arms(self) -> bool:
        """Edit > Propose missing arms: the arms detection missed, proposed as a rig made
        with no operator has them (session.propose_unseen_arms, one undo step); the status
        bar says what was proposed, or that there is no proposal (then two clicks, armpit
        and fingertip, find the arm).  True when something was proposed."""
        s = self.session
        sides = tuple(getattr(s, "unproposed_arms", ())) if s is not None else ()
        if not sides:
            self.statusBar().showMessage("No arm to propose: no arm is missing whole", 5000)
            return False
        before = set(session_missing(s))
        if self._call(s.propose_unseen_arms) is None:
            self.statusBar().showMessage(
                f"Detection has no proposal for the {' and '.join(sides)} arm"
                f"{'s' if len(sides) > 1 else ''}: place the armpit and fingertip, and it "
                "finds the rest of the arm from them", 10000)
            return False
        found = sorted(before - set(session_missing(s)))
        self.set_place_mode(False)
        self.statusBar().showMessage(
            f"Proposed {', '.join(found)} (low confidence, warned): check them, and drag the "
            "armpit and fingertip where they are to find the arm again from them", 15000)
        return True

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
        known = [n for n in found if n in self.session.landmark_info or n in LANDMARK_NAMES]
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
    def save_folder(self) -> Path | None:
        """Where Save writes: the folder of the rig that was opened (or last saved), else the
        scan's folder; None when that is the bundled sample's folder (never written into)
        or cannot be written, and Save must ask."""
        s = self.session
        folder = Path(s.rig_path).parent if s.rig_path is not None else Path(s.scan_path).parent
        if is_bundled(folder) or not os.access(folder, os.W_OK):
            return None
        return folder

    def ask_save_folder(self, why: str) -> Path | None:
        """A folder chosen by the user (``why`` in the dialog's title), or None."""
        start = str(Path.home())
        folder = QFileDialog.getExistingDirectory(self, f"Save rig into folder ({why})", start)
        return Path(folder) if folder else None

    def save(self, out_dir=None) -> bool:
        """Save over the opened rig, beside the scan, or into ``out_dir``; True on success.

        With landmarks still missing there is no rig: the landmarks placed so far go to
        ``NAME.mrk.json`` instead, and the status bar says so."""
        s = self.session
        if s is None:
            return False
        self.handles.end_drag()
        folder = Path(out_dir) if out_dir is not None else self.save_folder()
        if folder is None:
            folder = self.ask_save_folder("the bundled sample's folder is not written"
                                          if is_bundled(s.scan_path) else
                                          "its own folder cannot be written")
            if folder is None:
                self.statusBar().showMessage("Not saved", 5000)
                return False
        if is_bundled(folder):
            self.show_error(f"not saving into the installed sample's folder {folder}: "
                            "choose another one (File > Save as)")
            return False
        if not self.has_rig:
            return self._save_landmarks(folder)
        if self._call(self._save_rig, folder) is None:
            return False
        rig_path = s.rig_path
        if rig_path is not None:
            self._remember(rig_path)
        if self.autosave is not None:
            self.autosave.discard()
        self._update_actions()
        self.statusBar().showMessage(f"Saved {rig_path or folder}", 5000)
        return True

    def _save_rig(self, folder: Path):
        """session.save into ``folder``, over the opened rig's own name when it has one."""
        s = self.session
        name = None
        if s.rig_path is not None and Path(s.rig_path).parent.resolve() == folder.resolve():
            name = scan_stem(s.rig_path)
        return s.save(folder, name=name)

    def _save_landmarks(self, folder: Path) -> bool:
        """No rig yet: write the placed landmarks as NAME.mrk.json in ``folder``."""
        s = self.session
        name = scan_stem(s.rig_path if s.rig_path is not None else s.scan_path)
        path = self._call(s.save_landmarks, folder, name=name)
        if path is None:
            return False
        missing = session_missing(s)
        self.statusBar().showMessage(
            f"No rig yet ({len(missing)} landmark(s) missing: {', '.join(missing)}): saved the "
            f"{len(s.landmarks)} placed landmarks to {path}; place the rest to save the rig "
            "(File > Import landmarks reads them back)", 20000)
        self.write_autosave()
        return True

    def save_as(self) -> bool:
        if self.session is None:
            return False
        start = str(self.save_folder() or Path.home())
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
            elif not self.has_rig:
                self.show_error("no rig to play a motion on yet: place the missing landmarks "
                                f"{', '.join(session_missing(self.session))} first")
            else:
                self.playback.load(path)
        else:
            self.open_path(path)

    # -- closing -------------------------------------------------------------------------------
    def snapshot(self) -> QPixmap:
        """The window as it shows now: its widgets, with the 3D view rendered into its place
        (``QWidget.grab`` leaves the view's native GL window out)."""
        pixmap = self.grab()
        container = self.viewport.plotter.container
        if container.isVisible():
            frame = self.viewport.plotter.interactor.grab_frame()
            frame.setDevicePixelRatio(pixmap.devicePixelRatio())
            painter = QPainter(pixmap)
            painter.drawImage(container.mapTo(self, QPoint(0, 0)), frame)
            painter.end()
        return pixmap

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
