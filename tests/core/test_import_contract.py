"""core/ is GUI-free: importing every scanrig module pulls in no Qt, pyvista or VTK."""
import subprocess
import sys
from pathlib import Path

CORE = Path(__file__).resolve().parents[2] / "core"


def test_core_imports_no_gui_toolkit():
    mods = sorted(p.stem for p in CORE.glob("*.py") if p.stem not in ("__init__", "__main__"))
    code = ("import sys, importlib\n"
            f"for m in {mods!r}: importlib.import_module('scanrig.' + m)\n"
            "bad = sorted(m for m in sys.modules if m.split('.')[0] in "
            "('PySide6', 'PyQt5', 'PyQt6', 'pyvista', 'pyvistaqt', 'vtk', 'vtkmodules', 'qtpy'))\n"
            "print(','.join(bad))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "", f"core pulled in GUI modules: {out.stdout.strip()}"
    assert len(mods) >= 15


def test_package_maps_core_to_scanrig():
    import scanrig
    assert Path(scanrig.__file__).resolve().parent == CORE
