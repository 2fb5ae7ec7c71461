"""The package's import contract.

- core/ is GUI-free: importing every scanrig module pulls in no Qt, pyvista or VTK.
- The import graph (module level and function level, not ``if TYPE_CHECKING:`` blocks) has no
  cycle, and a lower layer never imports a higher one: base < rigging < io < motion < top
  (docs/CONTRACTS.md, "Layout").
- No module imports another module's private (underscored) names.
"""
from __future__ import annotations

import ast
import os
import subprocess
import sys
from pathlib import Path

CORE = Path(__file__).resolve().parents[2] / "core"

#: layer of each top-level module of scanrig; sub-packages are a layer each
BASE = {"errors", "arrays", "frame", "geometry", "machine", "quaternion", "rig", "skeleton_def"}
TOP = {"", "__main__", "session", "commands", "jobs", "workers", "survey", "cli", "bench"}
LAYERS = {"base": 0, "rigging": 1, "io": 2, "motion": 3, "top": 4}


def module_names() -> list[str]:
    """Every module of scanrig as a dotted name relative to the package ('' is the package)."""
    out = []
    for p in sorted(CORE.rglob("*.py")):
        parts = list(p.relative_to(CORE).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out.append(".".join(parts))
    return out


def layer_of(module: str) -> str:
    head = module.split(".")[0]
    if head in ("rigging", "io", "motion"):
        return head
    if module in BASE:
        return "base"
    assert module in TOP, f"scanrig.{module} is in no layer: add it to BASE or TOP"
    return "top"


def _path_of(module: str) -> Path:
    p = CORE.joinpath(*module.split(".")) if module else CORE
    return p / "__init__.py" if p.is_dir() else p.with_suffix(".py")


def _type_checking_block(node: ast.AST) -> bool:
    return isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test)


def imports_of(module: str, known: set[str]) -> list[tuple[str, list[str], int]]:
    """(imported scanrig module, names taken from it, line) for every import in a module."""
    tree = ast.parse(_path_of(module).read_text())
    skip = {id(n) for b in ast.walk(tree) if _type_checking_block(b) for n in ast.walk(b)}
    out = []
    for node in ast.walk(tree):
        if id(node) in skip:
            continue
        if isinstance(node, ast.Import):
            for a in node.names:
                if a.name.split(".")[0] == "scanrig":
                    out.append((a.name[len("scanrig."):], [], node.lineno))
        elif isinstance(node, ast.ImportFrom) and node.module:
            assert node.level == 0, f"scanrig.{module}:{node.lineno} uses a relative import"
            if node.module.split(".")[0] != "scanrig":
                continue
            target = node.module[len("scanrig."):] if node.module != "scanrig" else ""
            names = []
            for a in node.names:
                sub = f"{target}.{a.name}".strip(".")
                if sub in known:                  # `from scanrig.io import mesh`: a module
                    out.append((sub, [], node.lineno))
                else:
                    names.append(a.name)
            if names:
                out.append((target, names, node.lineno))
    return out


def import_graph() -> dict[str, set[str]]:
    known = set(module_names())
    return {m: {t for t, _, _ in imports_of(m, known) if t != m} for m in known}


def python_lines(code: str, **env: str) -> list[str]:
    """The stdout lines of ``code`` run by a fresh interpreter (``env`` added to this one's
    environment); a failure raises."""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, env=dict(os.environ, **env))
    return out.stdout.split("\n")


#: a three-vertex skin's plan, as playback makes it, and one frame of it posed
TINY_PLAN = ("import numpy as np\n"
             "from scanrig.motion.skinning import SkinningPlan\n"
             "plan = SkinningPlan.from_skin(np.zeros((3, 1), int), np.ones((3, 1)),\n"
             "                              np.zeros((3, 3)), np.ones((3, 3)))\n")
POSE_ONCE = "v, n = plan.apply(np.tile(np.eye(4), (19, 1, 1)))\n"


def test_core_imports_no_gui_toolkit():
    mods = [m for m in module_names() if m not in ("", "__main__")]
    code = ("import sys, importlib\n"
            f"for m in {mods!r}: importlib.import_module('scanrig.' + m)\n"
            "bad = sorted(m for m in sys.modules if m.split('.')[0] in "
            "('PySide6', 'PyQt5', 'PyQt6', 'pyvista', 'pyvistaqt', 'vtk', 'vtkmodules', 'qtpy'))\n"
            "print(','.join(bad))\n")
    bad = "\n".join(python_lines(code)).strip()
    assert bad == "", f"core pulled in GUI modules: {bad}"
    assert len(mods) >= 30


def test_package_maps_core_to_scanrig():
    import scanrig
    assert Path(scanrig.__file__).resolve().parent == CORE


def test_the_public_api_is_plain_attributes():
    import scanrig
    for name in scanrig.__all__:
        assert name in vars(scanrig), f"scanrig.{name} is not a plain module attribute"
    assert not hasattr(scanrig, "__getattr__")


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import cycle of the graph as a path [a, b, ..., a], or None."""
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(m: str) -> list[str] | None:
        state[m] = 1
        stack.append(m)
        for t in sorted(graph[m]):
            if state.get(t) == 1:
                return stack[stack.index(t):] + [t]
            if t not in state and (found := visit(t)):
                return found
        stack.pop()
        state[m] = 2
        return None

    for m in sorted(graph):
        if m not in state and (found := visit(m)):
            return found
    return None


def test_import_graph_has_no_cycle():
    cycle = find_cycle(import_graph())
    assert cycle is None, "import cycle: " + " -> ".join(f"scanrig.{c}" for c in cycle)


def test_the_cycle_check_finds_a_cycle():
    """The check above can fail: the real graph with one back edge added has a cycle."""
    graph = import_graph()
    assert "rigging.pipeline" in graph["jobs"]
    graph["rigging.pipeline"] = graph["rigging.pipeline"] | {"jobs"}
    cycle = find_cycle(graph)
    assert cycle is not None and "jobs" in cycle and "rigging.pipeline" in cycle


def test_lower_layers_never_import_higher_ones():
    known = set(module_names())
    bad = []
    for m in sorted(known):
        for target, _, line in imports_of(m, known):
            if LAYERS[layer_of(target)] > LAYERS[layer_of(m)]:
                bad.append(f"scanrig.{m}:{line} ({layer_of(m)}) imports scanrig.{target} "
                           f"({layer_of(target)})")
    assert not bad, "\n".join(bad)


def test_no_module_imports_private_names():
    known = set(module_names())
    bad = [f"scanrig.{m}:{line} imports {n} from scanrig.{t}"
           for m in sorted(known) for t, names, line in imports_of(m, known)
           for n in names if n.startswith("_") and n != "__version__"]
    assert not bad, "\n".join(bad)


def test_import_leaves_numpys_unused_submodules_unloaded():
    # scipy's array-API layer touches every name in dir(numpy); numpy.f2py and numpy.testing
    # (0.1 s of CPU) are loaded on first use instead, and then work as always
    code = ("import sys, scanrig, scipy.spatial\n"
            "print(sorted(m for m in ('charset_normalizer', 'unittest', 'numpy.f2py.f2py2e',\n"
            "                         'numpy.testing._private.utils') if m in sys.modules))\n"
            "from numpy.testing import assert_array_equal\n"
            "import numpy.f2py\n"
            "print(callable(assert_array_equal), hasattr(numpy.f2py, 'crackfortran'),\n"
            "      'unittest' in sys.modules)\n")
    assert python_lines(code)[:2] == ["[]", "True True True"]


def test_numba_is_loaded_by_the_first_skinning_frame_not_before():
    # the compiled LBS kernel costs numba's import (~0.4 s): rigging and planning never pay it
    code = ("import sys, scanrig.cli, scanrig.jobs, scanrig.bench\n" + TINY_PLAN
            + "print('numba' in sys.modules)\n" + POSE_ONCE
            + "print('numba' in sys.modules, np.allclose(n, 3 ** -0.5))\n")
    assert python_lines(code)[:2] == ["False", "True True"]


def test_skinning_works_where_numba_finds_no_place_for_its_cache():
    # a read-only install and home: numba refuses cache=True, and the kernel compiles instead
    code = (TINY_PLAN + POSE_ONCE + "from scanrig.motion import lbs_kernel\n"
            "print(np.allclose(n, 3 ** -0.5), type(lbs_kernel.lbs_frame._cache).__name__)\n")
    lines = python_lines(code, NUMBA_CACHE_LOCATOR_CLASSES="_IPythonCacheLocator")
    assert lines[0] == "True NullCache"
