"""Side panels: the landmark table and the QA read-outs.

Both observe the session through the window (``update_from(change)``) and send nothing to it
themselves: the landmark table emits ``landmark_selected`` / ``reset_requested`` /
``place_requested`` and the QA panel ``landmarks_selected``; the window turns them into
session commands and view changes.

A session whose detection could not place every landmark (``session.missing``) still shows all
of them: a missing one is listed in red with the reason detection gave.
"""
from __future__ import annotations

import html

import numpy as np
from PySide6.QtCore import Qt, QTimer, Signal
from PySide6.QtGui import QBrush, QColor
from PySide6.QtWidgets import (
    QAbstractItemView,
    QHBoxLayout,
    QHeaderView,
    QLabel,
    QListWidget,
    QListWidgetItem,
    QPushButton,
    QTableWidget,
    QTableWidgetItem,
    QVBoxLayout,
    QWidget,
)

from scanrig.skeleton_def import LANDMARK_DESCRIPTIONS, LANDMARK_NAMES


COLUMNS = ("Landmark", "Source", "Confidence", "Position", "")
RED = QColor(200, 0, 0)
MISSING = "missing"


def session_missing(session) -> dict[str, str]:
    """name -> reason for the landmarks ``session`` has not placed ({} for a session that
    predates ``missing``, or for none)."""
    return dict(getattr(session, "missing", None) or {}) if session is not None else {}


def warning_parts(warning) -> tuple[str, tuple[str, ...]]:
    """(message, landmarks) of one of ``session.warnings``: a ``scanrig.rigging.qa.QAWarning`` or a
    plain string (which names no landmarks)."""
    message = getattr(warning, "message", None)
    landmarks = tuple(getattr(warning, "landmarks", ()) or ())
    return (str(warning) if message is None else str(message)), landmarks


class LandmarkPanel(QWidget):
    """Every landmark: name, auto/manual/missing, confidence, position (scan units) or the
    reason it is missing, and a reset button; a "Place" button starts place mode."""

    landmark_selected = Signal(str)
    reset_requested = Signal(str)
    place_requested = Signal(bool)       # the Place button toggled
    propose_requested = Signal()         # the Propose arms button clicked

    def __init__(self, parent: QWidget | None = None) -> None:
        super().__init__(parent)
        self.summary = QLabel(self)
        self.summary.setWordWrap(True)
        self.summary.setTextFormat(Qt.RichText)
        self.place_button = QPushButton("Place...", self)
        self.place_button.setCheckable(True)
        self.place_button.setToolTip("Place mode (P): click the surface to put the selected "
                                     "landmark there (or the next missing one)")
        self.place_button.toggled.connect(self.place_requested)
        self.propose_button = QPushButton("Propose arms", self)
        self.propose_button.setToolTip(
            "Propose the missing arms as `scanrig rig` does (Edit > Propose missing arms): "
            "low confidence and warned, to check and mend")
        self.propose_button.clicked.connect(self.propose_requested)
        self.propose_button.setVisible(False)
        self.table = QTableWidget(0, len(COLUMNS), self)
        self.table.setHorizontalHeaderLabels(COLUMNS)
        self.table.setSelectionBehavior(QAbstractItemView.SelectRows)
        # one row at a time by hand; a QA warning selects all the landmarks it names
        self.table.setSelectionMode(QAbstractItemView.ExtendedSelection)
        self.table.setEditTriggers(QAbstractItemView.NoEditTriggers)
        self.table.verticalHeader().setVisible(False)
        header = self.table.horizontalHeader()
        header.setSectionResizeMode(QHeaderView.ResizeToContents)
        header.setStretchLastSection(False)
        self.table.itemSelectionChanged.connect(self._on_selection)
        self.description = QLabel(self)
        self.description.setWordWrap(True)
        top = QHBoxLayout()
        top.addWidget(self.summary, 1)
        top.addWidget(self.propose_button)
        top.addWidget(self.place_button)
        layout = QVBoxLayout(self)
        layout.setContentsMargins(2, 2, 2, 2)
        layout.addLayout(top)
        layout.addWidget(self.table)
        layout.addWidget(self.description)
        self.session = None
        self.rows: dict[str, int] = {}
        self._missing: dict[str, str] = {}

    def set_session(self, session) -> None:
        self.session = session
        self.table.blockSignals(True)
        self.table.setRowCount(0)
        self.rows = {}
        if session is not None:
            placed = list(session.landmark_info)
            names = [n for n in LANDMARK_NAMES if n in placed or n in session_missing(session)]
            names += [n for n in placed if n not in names]
            self.table.setRowCount(len(names))
            for row, name in enumerate(names):
                self.rows[name] = row
                self.table.setItem(row, 0, QTableWidgetItem(name))
                for col in (1, 2, 3):
                    self.table.setItem(row, col, QTableWidgetItem(""))
                button = QPushButton("Reset", self.table)
                button.setToolTip(f"Put {name} back at its automatic position")
                # a focused button that gets disabled (the reset makes it so) hands the focus
                # to the next row's button, and the table then selects that row: no focus
                button.setFocusPolicy(Qt.NoFocus)
                button.clicked.connect(lambda _=False, n=name: self.reset_requested.emit(n))
                self.table.setCellWidget(row, 4, button)
            self._refresh(names)
        self._update_summary()
        self.table.blockSignals(False)

    def show_doubts(self) -> None:
        """Redraw every row's colour: the QA's doubts (red) follow its last run."""
        if self.session is not None:
            self._refresh(list(self.rows))

    def update_from(self, change) -> None:
        if self.session is None:
            return
        missing = session_missing(self.session)
        if missing != self._missing:            # a landmark was placed (or un-placed)
            self._refresh(list(self.rows))
        else:
            self._refresh(sorted(change.landmarks & set(self.rows)))
        self._update_summary()

    def _refresh(self, names) -> None:
        info, positions = self.session.landmark_info, self.session.landmarks
        self._missing = missing = session_missing(self.session)
        units = getattr(self.session, "units", "")
        for name in names:
            row = self.rows[name]
            tip = LANDMARK_DESCRIPTIONS.get(name, name)
            if name in info:
                lm = info[name]
                xyz = np.asarray(positions[name], float)
                texts = (name, lm.source, f"{lm.confidence:.2f}",
                         " ".join(f"{c:.1f}" if units == "mm" else f"{c:.3f}" for c in xyz)
                         + f" {units}")
                red = name in getattr(self.session, "doubted_landmarks", ())
                resettable = lm.source == "manual"
            else:
                reason = missing.get(name, "not placed")
                texts = (name, MISSING, "", reason)
                tip = f"{tip}\nnot placed: {reason}\nplace it: select it, press P, click the surface"
                red, resettable = True, False
            for col, text in enumerate(texts):
                item = self.table.item(row, col)
                item.setText(text)
                item.setToolTip(tip)
                item.setForeground(QBrush(RED) if red else QBrush())
            button = self.table.cellWidget(row, 4)
            if button is not None:
                button.setEnabled(resettable)

    def _update_summary(self) -> None:
        missing = self._missing if self.session is not None else {}
        if self.session is None:
            self.summary.setText("")
        elif missing:
            self.summary.setText(
                f"<span style='color:#c00'><b>{len(missing)} landmark(s) missing</b></span>: "
                "no rig until they are placed. Select one (or let the window pick), press "
                "<b>Place</b> (P) and click the surface.")
        else:
            self.summary.setText("Every landmark is placed.")

    @property
    def missing_names(self) -> list[str]:
        """The missing landmarks, in table order."""
        return [n for n in self.rows if n in self._missing]

    def selected_names(self) -> list[str]:
        rows = sorted(r.row() for r in self.table.selectionModel().selectedRows())
        return [self.table.item(r, 0).text() for r in rows]

    def _on_selection(self) -> None:
        names = self.selected_names()
        if not names:
            return
        current = self.table.currentRow()
        name = self.table.item(current, 0).text() if current >= 0 else ""
        name = name if name in names else names[0]
        self._describe(name)
        self.landmark_selected.emit(name)

    def _describe(self, name: str) -> None:
        text = f"<b>{name}</b>: {html.escape(LANDMARK_DESCRIPTIONS.get(name, ''))}"
        if name in self._missing:
            text += (f"<br><span style='color:#c00'>missing: "
                     f"{html.escape(self._missing[name])}</span>")
        self.description.setText(text)

    def select(self, name: str) -> None:
        """Select ``name``'s row (only) without emitting ``landmark_selected``."""
        self.select_many([name])

    def select_many(self, names) -> None:
        """Select the rows of ``names`` (the first one current) without emitting."""
        names = [n for n in names if n in self.rows]
        if not names:
            return
        self.table.blockSignals(True)
        self.table.clearSelection()
        model, selection = self.table.selectionModel(), self.table.selectionModel().selection()
        for n in names:
            index = model.model().index(self.rows[n], 0)
            selection.select(index, index)
        model.select(selection, model.SelectionFlag.Select | model.SelectionFlag.Rows)
        model.setCurrentIndex(model.model().index(self.rows[names[0]], 0),
                              model.SelectionFlag.NoUpdate)
        self.table.scrollToItem(self.table.item(self.rows[names[0]], 0))
        self.table.blockSignals(False)
        self._describe(names[0])


class QAPanel(QWidget):
    """The session's warnings (selecting one selects the landmarks it names), vertex count
    per region and how long the last edit took."""

    landmarks_selected = Signal(tuple)   # the landmarks named by the warning selected
    refreshed = Signal()                 # the warnings shown are the rig's QA, just run

    def __init__(self, parent: QWidget | None = None) -> None:
        super().__init__(parent)
        self.last_edit = QLabel("Last edit: -", self)
        self.warnings = QListWidget(self)
        self.warnings.setWordWrap(True)
        self.warnings.setSelectionMode(QAbstractItemView.SingleSelection)
        self.warnings.itemSelectionChanged.connect(self._on_selection)
        self.counts = QTableWidget(0, 2, self)
        self.counts.setHorizontalHeaderLabels(("Region", "Vertices"))
        self.counts.verticalHeader().setVisible(False)
        self.counts.setEditTriggers(QAbstractItemView.NoEditTriggers)
        self.counts.horizontalHeader().setSectionResizeMode(QHeaderView.ResizeToContents)
        layout = QVBoxLayout(self)
        layout.setContentsMargins(2, 2, 2, 2)
        layout.addWidget(self.last_edit)
        layout.addWidget(self.warnings, 1)
        layout.addWidget(self.counts, 2)
        self.session = None
        self._refresh_timer = QTimer(self)
        self._refresh_timer.setSingleShot(True)
        self._refresh_timer.setInterval(self.REFRESH_DELAY_MS)
        self._refresh_timer.timeout.connect(self.refresh)

    def set_session(self, session) -> None:
        self.session = session
        self.last_edit.setText("Last edit: -")
        self.refresh()

    #: the warnings (the rig's QA, 15-20 ms) are refreshed once the edits pause this long,
    #: not on every step of a drag
    REFRESH_DELAY_MS = 250

    def update_from(self, change) -> None:
        self.last_edit.setText(f"Last edit: {1000 * change.seconds:.0f} ms")
        self._refresh_timer.start()   # warnings may follow landmarks alone (a low-confidence one)

    def warning_texts(self) -> list[str]:
        """The messages shown, in order ('No warnings' is not one)."""
        return [self.warnings.item(i).text().removeprefix("\u26a0 ")
                for i in range(self.warnings.count())
                if self.warnings.item(i).data(Qt.UserRole) is not None]

    def refresh(self) -> None:
        self.warnings.blockSignals(True)
        self.warnings.clear()
        if self.session is None:
            self.counts.setRowCount(0)
            self.warnings.blockSignals(False)
            return
        rigged = getattr(self.session, "complete", True)
        counts = dict(getattr(self.session, "region_counts", None) or {}) if rigged else {}
        self.counts.setRowCount(len(counts))
        for row, (name, n) in enumerate(counts.items()):
            for col, text in enumerate((name, str(n))):
                item = self.counts.item(row, col)
                if item is None:
                    item = QTableWidgetItem()
                    self.counts.setItem(row, col, item)
                item.setText(text)
                item.setForeground(QBrush(RED) if n == 0 else QBrush())
        for warning in self.session.warnings:
            message, landmarks = warning_parts(warning)
            item = QListWidgetItem(f"\u26a0 {message}")
            item.setForeground(QBrush(RED))
            item.setData(Qt.UserRole, landmarks)
            item.setToolTip("select: selects " + ", ".join(landmarks) if landmarks
                            else message)
            self.warnings.addItem(item)
        if self.warnings.count() == 0:
            self.warnings.addItem(QListWidgetItem("No warnings"))
        self.warnings.blockSignals(False)
        self.refreshed.emit()

    def _on_selection(self) -> None:
        items = self.warnings.selectedItems()
        landmarks = items[0].data(Qt.UserRole) if items else None
        if landmarks:
            self.landmarks_selected.emit(tuple(landmarks))
