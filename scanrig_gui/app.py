"""``scanrig-gui [SCAN | NAME.rig.json]``: the landmark-correction window.

With no argument it opens the bundled sample scan (``sample_person.ply``, else the first
``*.ply``, in the repository's ``resources/`` folder, in the installed
``share/scanrig/resources``, or in the installed package's ``resources``).
"""
from __future__ import annotations

import argparse
import importlib.resources
import sys
from pathlib import Path

#: where the sample can be: the repository (editable install or source tree), the data
#: files a wheel installs (``share/scanrig/resources``), the current folder's resources/
RESOURCE_DIRS = (Path(__file__).resolve().parents[1] / "resources",
                 Path(sys.prefix) / "share" / "scanrig" / "resources",
                 Path.cwd() / "resources")
#: the bundled sample's file name (a body of its own, not one of the reference scans)
SAMPLE_NAME = "sample_person.ply"


def bundled_sample() -> Path | None:
    """The bundled sample scan, or None when there is none."""
    candidates = list(RESOURCE_DIRS)
    for package in ("scanrig", "scanrig_gui"):
        try:
            root = importlib.resources.files(package) / "resources"
        except (ModuleNotFoundError, TypeError):
            continue
        candidates.append(Path(str(root)))
    for folder in candidates:
        if (folder / SAMPLE_NAME).is_file():
            return folder / SAMPLE_NAME
        if folder.is_dir():
            scans = sorted(folder.glob("*.ply"))
            if scans:
                return scans[0]
    return None


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        prog="scanrig-gui", description="Fix the landmarks of a rigged 3D body scan.")
    parser.add_argument("path", nargs="?", help="a scan (.ply, .obj, ...) or a NAME.rig.json; "
                        "default: the bundled sample scan")
    return parser.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(sys.argv[1:] if argv is None else argv)
    from PySide6.QtWidgets import QApplication

    from .main_window import MainWindow

    app = QApplication.instance() or QApplication([sys.argv[0]])
    app.setOrganizationName("scanrig")
    app.setApplicationName("scanrig-gui")
    window = MainWindow()
    window.show()
    path = args.path or bundled_sample()
    if path is None:
        window.show_error("no bundled sample scan found (resources/*.ply); open a scan with "
                          "File > Open or pass one: scanrig-gui SCAN")
    else:
        window.open_path(path)
    return app.exec()


if __name__ == "__main__":
    sys.exit(main())
