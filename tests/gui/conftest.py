"""pytest-qt fixtures for the window.  These tests render with VTK, so they need an X server:
run them under Xvfb (``xvfb-run -a -s "-screen 0 1280x1024x24" python -m pytest tests/gui``,
or let pytest-xvfb start one).  ``QT_QPA_PLATFORM=offscreen`` cannot render VTK.
"""
from __future__ import annotations

import os
import shutil
from pathlib import Path

os.environ.setdefault("QT_QPA_PLATFORM", "xcb")
os.environ.setdefault("QT_API", "pyside6")
os.environ.setdefault("PYVISTA_MULTI_SAMPLES", "0")

import pytest  # noqa: E402
from gui_helpers import open_and_wait  # noqa: E402
from PySide6.QtCore import QSettings, QStandardPaths  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
SHARED_SCAN = ROOT.parent / "shared" / "scans" / "adult_male.ply"


def source_scan() -> Path:
    """The scan the tests open: the bundled sample, else the shared adult_male."""
    samples = sorted((ROOT / "resources").glob("*.ply"))
    if samples:
        return samples[0]
    if not SHARED_SCAN.exists():
        pytest.skip(f"no scan to open: neither resources/*.ply nor {SHARED_SCAN} is there")
    return SHARED_SCAN


@pytest.fixture(autouse=True)
def _isolated_settings(tmp_path_factory, monkeypatch):
    """Recent files and autosaves go to a temporary folder, never the user's."""
    QStandardPaths.setTestModeEnabled(True)
    conf = tmp_path_factory.mktemp("settings")
    QSettings.setPath(QSettings.IniFormat, QSettings.UserScope, str(conf))
    import scanrig_gui.autosave as autosave
    monkeypatch.setattr(autosave, "autosave_dir", lambda: conf / "autosave")


@pytest.fixture
def scan_path(tmp_path) -> Path:
    """A private copy of the scan: saving writes beside it."""
    src = source_scan()
    shutil.copy(src, tmp_path / src.name)
    return tmp_path / src.name


def make_window(qtbot, monkeypatch):
    from scanrig_gui.main_window import MainWindow

    monkeypatch.setattr(MainWindow, "MESSAGES_BLOCK", False)
    monkeypatch.setattr(MainWindow, "ask_restore", lambda self, n: True)
    monkeypatch.setattr(MainWindow, "ask_save_changes", lambda self: "discard")
    window = MainWindow()
    window.resize(1100, 800)
    qtbot.addWidget(window)
    window.show()
    qtbot.waitExposed(window)
    return window


@pytest.fixture
def window(qtbot, monkeypatch, scan_path):
    """A shown window with the scan opened (its rig on screen)."""
    w = make_window(qtbot, monkeypatch)
    open_and_wait(qtbot, w, scan_path)
    yield w
    w.close()


@pytest.fixture
def new_window(qtbot, monkeypatch):
    """A factory of further shown, empty windows."""
    made = []

    def factory():
        w = make_window(qtbot, monkeypatch)
        made.append(w)
        return w
    yield factory
    for w in made:
        w.close()
