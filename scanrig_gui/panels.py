"""Side panels: the landmark table and the QA read-outs.

Both observe the session through the window (``update_from(change)``) and send nothing to it
themselves: the landmark table emits ``landmark_selected`` / ``reset_requested`` and the window
turns them into session commands.
"""
from __future__ import annotations

import html

import numpy as np
from PySide6.QtCore import Qt, Signal
from PySide6.QtGui import QBrush, QColor
from PySide6.QtWidgets import (QAbstractItemView, QHeaderView, QLabel, QPushButton,
                               QTableWidget, QTableWidgetItem, QVBoxLayout, QWidget)

from scanrig.skeleton_def import LANDMARK_DESCRIPTIONS

from .viewport import LOW_CONFIDENCE

COLUMNS = ("Landmark", "Source", "Confidence", "Position", "")


class LandmarkPanel(QWidget):
    """Every landmark: name, auto/manual, confidence, position (scan units), reset button."""

    landmark_selected = Signal(str)
    reset_requested = Signal(str)

    def __init__(self, parent: QWidget | None = None) -> None:
        super().__init__(parent)
        self.table = QTableWidget(0, len(COLUMNS), self)
        self.table.setHorizontalHeaderLabels(COLUMNS)
        self.table.setSelectionBehavior(QAbstractItemView.SelectRows)
        self.table.setSelectionMode(QAbstractItemView.SingleSelection)
        self.table.setEditTriggers(QAbstractItemView.NoEditTriggers)
        self.table.verticalHeader().setVisible(False)
        header = self.table.horizontalHeader()
        header.setSectionResizeMode(QHeaderView.ResizeToContents)
        header.setStretchLastSection(False)
        self.table.itemSelectionChanged.connect(self._on_selection)
        self.description = QLabel(self)
        self.description.setWordWrap(True)
        layout = QVBoxLayout(self)
        layout.setContentsMargins(2, 2, 2, 2)
        layout.addWidget(self.table)
        layout.addWidget(self.description)
        self.session = None
        self.rows: dict[str, int] = {}

    def set_session(self, session) -> None:
        self.session = session
        self.table.blockSignals(True)
        self.table.setRowCount(0)
        self.rows = {}
        if session is not None:
            names = list(session.landmark_info)
            self.table.setRowCount(len(names))
            for row, name in enumerate(names):
                self.rows[name] = row
                self.table.setItem(row, 0, QTableWidgetItem(name))
                for col in (1, 2, 3):
                    self.table.setItem(row, col, QTableWidgetItem(""))
                button = QPushButton("Reset", self.table)
                button.setToolTip(f"Put {name} back at its automatic position")
                button.clicked.connect(lambda _=False, n=name: self.reset_requested.emit(n))
                self.table.setCellWidget(row, 4, button)
            self._refresh(names)
        self.table.blockSignals(False)

    def update_from(self, change) -> None:
        if self.session is not None:
            self._refresh(sorted(change.landmarks & set(self.rows)))

    def _refresh(self, names) -> None:
        info, positions = self.session.landmark_info, self.session.landmarks
        units = getattr(self.session, "units", "")
        for name in names:
            row, lm = self.rows[name], info[name]
            tip = LANDMARK_DESCRIPTIONS.get(name, name)
            xyz = np.asarray(positions[name], float)
            texts = (name, lm.source, f"{lm.confidence:.2f}",
                     " ".join(f"{c:.1f}" if units == "mm" else f"{c:.3f}" for c in xyz)
                     + f" {units}")
            low = lm.source != "manual" and lm.confidence < LOW_CONFIDENCE
            for col, text in enumerate(texts):
                item = self.table.item(row, col)
                item.setText(text)
                item.setToolTip(tip)
                item.setForeground(QBrush(QColor(200, 0, 0)) if low else QBrush())
            button = self.table.cellWidget(row, 4)
            if button is not None:
                button.setEnabled(lm.source == "manual")

    def _on_selection(self) -> None:
        rows = self.table.selectionModel().selectedRows()
        if not rows:
            return
        name = self.table.item(rows[0].row(), 0).text()
        self.description.setText(f"<b>{name}</b>: {LANDMARK_DESCRIPTIONS.get(name, '')}")
        self.landmark_selected.emit(name)

    def select(self, name: str) -> None:
        """Select ``name``'s row without emitting ``landmark_selected``."""
        if name in self.rows:
            self.table.blockSignals(True)
            self.table.selectRow(self.rows[name])
            self.table.blockSignals(False)
            self.description.setText(f"<b>{name}</b>: {LANDMARK_DESCRIPTIONS.get(name, '')}")


class QAPanel(QWidget):
    """Vertex count per region, the session's warnings and how long the last edit took."""

    def __init__(self, parent: QWidget | None = None) -> None:
        super().__init__(parent)
        self.last_edit = QLabel("Last edit: -", self)
        self.warnings = QLabel(self)
        self.warnings.setWordWrap(True)
        self.warnings.setTextFormat(Qt.RichText)
        self.counts = QTableWidget(0, 2, self)
        self.counts.setHorizontalHeaderLabels(("Region", "Vertices"))
        self.counts.verticalHeader().setVisible(False)
        self.counts.setEditTriggers(QAbstractItemView.NoEditTriggers)
        self.counts.horizontalHeader().setSectionResizeMode(QHeaderView.ResizeToContents)
        layout = QVBoxLayout(self)
        layout.setContentsMargins(2, 2, 2, 2)
        layout.addWidget(self.last_edit)
        layout.addWidget(self.warnings)
        layout.addWidget(self.counts)
        self.session = None

    def set_session(self, session) -> None:
        self.session = session
        self.last_edit.setText("Last edit: -")
        self.refresh()

    def update_from(self, change) -> None:
        self.last_edit.setText(f"Last edit: {1000 * change.seconds:.0f} ms")
        self.refresh()          # warnings may follow landmarks alone (a low-confidence one)

    def refresh(self) -> None:
        if self.session is None:
            self.counts.setRowCount(0)
            self.warnings.setText("")
            return
        counts = self.session.region_counts
        self.counts.setRowCount(len(counts))
        for row, (name, n) in enumerate(counts.items()):
            for col, text in enumerate((name, str(n))):
                item = self.counts.item(row, col)
                if item is None:
                    item = QTableWidgetItem()
                    self.counts.setItem(row, col, item)
                item.setText(text)
                item.setForeground(QBrush(QColor(200, 0, 0)) if n == 0 else QBrush())
        warnings = list(self.session.warnings)
        self.warnings.setText("<br>".join(f"<span style='color:#c00'>&#9888; {html.escape(w)}</span>"
                                          for w in warnings) if warnings else "No warnings")
