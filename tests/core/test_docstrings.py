"""The public API is visible to tools (issue 13).

- Every scanrig module that has an ``__all__``: each function or class it names and defines
  has a docstring.
- The modules in ``CHECKED`` (done so far; extend the list as more are brought up to it):
  - they have an ``__all__``, and every name in it exists in the module;
  - every public function, and every public method of a public class, has a numpydoc
    docstring: a one-line summary, a ``Parameters`` section naming each of its parameters
    (for a class, its constructor's, in the class docstring or ``__init__``'s), and a
    ``Returns`` (or ``Yields``) section when it returns something;
  - no public signature or dataclass field is annotated with a bare ``np.ndarray``
    (``numpy.typing.NDArray[...]`` says the dtype).

Everything is read with ``ast`` from the source, so the test needs nothing but the core.
"""
from __future__ import annotations

import ast
import importlib
import importlib.util
import re
from pathlib import Path

import pytest
from test_import_contract import CORE, module_names

#: modules (dotted, relative to scanrig) held to the whole standard; the others only to the
#: first check until they are brought up to it
CHECKED = (
    "errors", "arrays", "frame", "geometry", "machine", "quaternion", "rig", "skeleton_def",
    "jobs", "workers", "session", "commands", "survey", "cli",
    "io", "io.atomic", "io.mesh", "io.rigfile", "io.markups", "io.gltf", "io.lod", "io.bvh",
    "io.outputs",
    "motion.retarget", "motion.animation", "motion.cor", "motion.skinning",
    "rigging.mapping", "rigging.parts", "rigging.skeleton", "rigging.medial_axis",
    "rigging.slicing", "rigging.sections", "rigging.normalize", "bench",
    "rigging.segmentation", "rigging.landmarks", "rigging.qa", "rigging.pipeline",
    "rigging.boundary",
)


def module_path(module: str) -> Path:
    p = CORE.joinpath(*module.split(".")) if module else CORE
    return p / "__init__.py" if p.is_dir() else p.with_suffix(".py")


def parse(module: str) -> ast.Module:
    return ast.parse(module_path(module).read_text())


def dunder_all(tree: ast.Module) -> list[str] | None:
    """The names in the module's ``__all__`` (a literal list or tuple), or None without one."""
    for node in tree.body:
        targets = (node.targets if isinstance(node, ast.Assign)
                   else [node.target] if isinstance(node, ast.AnnAssign) else [])
        if any(isinstance(t, ast.Name) and t.id == "__all__" for t in targets):
            value = ast.literal_eval(node.value)
            assert isinstance(value, (list, tuple)), "__all__ must be a literal list or tuple"
            return list(value)
    return None


def definitions(tree: ast.Module) -> dict[str, ast.AST]:
    """Top-level functions and classes by name."""
    return {n.name: n for n in tree.body
            if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef))}


SECTION = re.compile(r"^(?P<indent>[ \t]*)(?P<title>[A-Z][A-Za-z ]+)\n(?P=indent)-{3,}[ \t]*$",
                     re.MULTILINE)


def sections(doc: str) -> dict[str, str]:
    """numpydoc section title -> its body."""
    found = list(SECTION.finditer(doc))
    return {m["title"].strip(): doc[m.end():found[i + 1].start() if i + 1 < len(found)
                                     else len(doc)]
            for i, m in enumerate(found)}


def documented_names(body: str) -> set[str]:
    """Parameter names a numpydoc Parameters/Attributes section lists (``a, b : type`` and
    ``*args`` forms included)."""
    lines = [ln for ln in body.splitlines() if ln.strip()]
    if not lines:
        return set()
    base = min(len(ln) - len(ln.lstrip()) for ln in lines)
    names: set[str] = set()
    for ln in lines:
        if len(ln) - len(ln.lstrip()) != base:
            continue
        head = ln.strip().split(" : ")[0].split(":")[0]
        names.update(n.strip().lstrip("*") for n in head.split(","))
    return names


def parameters(fn: ast.FunctionDef | ast.AsyncFunctionDef, *, method: bool) -> list[str]:
    a = fn.args
    names = [x.arg for x in a.posonlyargs + a.args + a.kwonlyargs]
    if a.vararg:
        names.append(a.vararg.arg)
    if a.kwarg:
        names.append(a.kwarg.arg)
    if method and names and names[0] in ("self", "cls") and not is_static(fn):
        names = names[1:]
    return names


def decorators(fn: ast.AST) -> set[str]:
    return {ast.unparse(d).split("(")[0].split(".")[-1] for d in getattr(fn, "decorator_list", [])}


def is_static(fn: ast.AST) -> bool:
    return "staticmethod" in decorators(fn)


def is_property(fn: ast.AST) -> bool:
    return bool(decorators(fn) & {"property", "cached_property", "setter"})


def returns_something(fn: ast.FunctionDef | ast.AsyncFunctionDef) -> bool:
    if fn.returns is not None:
        return ast.unparse(fn.returns) not in ("None", "'None'", '"None"')
    return any(isinstance(n, ast.Return) and n.value is not None for n in ast.walk(fn))


def dataclass_fields(cls: ast.ClassDef) -> list[str] | None:
    """The init fields of a dataclass (None if the class is not one)."""
    if "dataclass" not in decorators(cls):
        return None
    out = []
    for n in cls.body:
        if isinstance(n, ast.AnnAssign) and isinstance(n.target, ast.Name):
            ann = ast.unparse(n.annotation)
            if "ClassVar" in ann:
                continue
            if (isinstance(n.value, ast.Call) and ast.unparse(n.value.func).endswith("field")
                    and any(k.arg == "init" and ast.unparse(k.value) == "False"
                            for k in n.value.keywords)):
                continue
            out.append(n.target.id)
    return out


def opening_problems(qual: str, node: ast.AST) -> tuple[str | None, list[str]]:
    """(docstring, problems): none at all, or one that does not open with a one-line summary."""
    doc = ast.get_docstring(node)
    if doc is None:
        return None, [f"{qual}: no docstring"]
    first, _, rest = doc.partition("\n")
    if not first.strip() or (rest and rest.splitlines()[0].strip()):
        return doc, [f"{qual}: the docstring does not open with a one-line summary"]
    return doc, []


def unnamed(qual: str, want: list[str], have: set[str], what: str = "Parameters") -> list[str]:
    missing = [p for p in want if p not in have]
    return [f"{qual}: {what} does not name {', '.join(missing)}"] if missing else []


def problems_of_function(qual: str, fn, *, method: bool) -> list[str]:
    doc, out = opening_problems(qual, fn)
    if doc is None or is_property(fn):
        return out
    secs = sections(doc)
    want = parameters(fn, method=method)
    if want and "Parameters" not in secs:
        out.append(f"{qual}: no Parameters section")
    elif want:
        out += unnamed(qual, want, documented_names(secs["Parameters"]))
    if returns_something(fn) and not {"Returns", "Yields"} & set(secs):
        out.append(f"{qual}: no Returns section")
    return out


def problems_of_class(qual: str, cls: ast.ClassDef) -> list[str]:
    doc, out = opening_problems(qual, cls)
    if doc is None:
        return out
    secs = sections(doc)
    named = (documented_names(secs.get("Parameters", ""))
             | documented_names(secs.get("Attributes", "")))
    out += unnamed(qual, dataclass_fields(cls) or [], named, "Parameters/Attributes")
    for n in cls.body:
        if not isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef)):
            continue
        if n.name == "__init__":                 # documented in the class or in __init__
            init_doc = ast.get_docstring(n) or ""
            init_named = documented_names(sections(init_doc).get("Parameters", ""))
            out += unnamed(f"{qual}.__init__", parameters(n, method=True), named | init_named)
        elif not n.name.startswith("_"):
            out += problems_of_function(f"{qual}.{n.name}", n, method=True)
    return out


def bare_ndarray(module: str, tree: ast.Module, public: set[str]) -> list[str]:
    """Public signatures and dataclass fields annotated with a bare np.ndarray."""
    out = []

    def check(qual: str, ann: ast.AST | None) -> None:
        if ann is not None and re.search(r"\b(np|numpy)\.ndarray\b", ast.unparse(ann)):
            out.append(f"{qual}: {ast.unparse(ann)}")

    def check_fn(qual: str, fn) -> None:
        a = fn.args
        for x in a.posonlyargs + a.args + a.kwonlyargs + [a.vararg, a.kwarg]:
            if x is not None:
                check(f"{qual}({x.arg})", x.annotation)
        check(f"{qual} ->", fn.returns)

    for name, node in definitions(tree).items():
        if name not in public:
            continue
        if isinstance(node, ast.ClassDef):
            for n in node.body:
                if isinstance(n, ast.AnnAssign) and isinstance(n.target, ast.Name):
                    check(f"{module}.{name}.{n.target.id}", n.annotation)
                elif (isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef))
                      and (not n.name.startswith("_") or n.name == "__init__")):
                    check_fn(f"{module}.{name}.{n.name}", n)
        else:
            check_fn(f"{module}.{name}", node)
    return out


# --------------------------------------------------------------------------- every module
def test_every_exported_function_and_class_has_a_docstring():
    bad = []
    for m in module_names():
        tree = parse(m)
        names = dunder_all(tree)
        if names is None:
            continue
        defs = definitions(tree)
        bad += [f"scanrig.{m}.{n}" for n in names
                if n in defs and ast.get_docstring(defs[n]) is None]
    assert not bad, "no docstring: " + ", ".join(bad)


# --------------------------------------------------------------------------- CHECKED modules
def test_the_checked_modules_exist():
    known = set(module_names())
    assert not [m for m in CHECKED if m not in known]


@pytest.mark.parametrize("module", CHECKED)
def test_all_lists_names_that_exist(module):
    names = dunder_all(parse(module))
    assert names is not None, f"scanrig.{module} has no __all__"
    assert len(names) == len(set(names)), f"scanrig.{module}.__all__ repeats a name"
    mod = importlib.import_module(f"scanrig.{module}" if module else "scanrig")
    absent = [n for n in names if not hasattr(mod, n)
              and not (module_path(module).name == "__init__.py"     # a package's submodule
                       and importlib.util.find_spec(f"{mod.__name__}.{n}") is not None)]
    assert not absent, f"scanrig.{module}.__all__ names what it does not have: {absent}"
    private = [n for n in names if n.startswith("_") and not n.startswith("__")]
    assert not private, f"scanrig.{module}.__all__ exports private names: {private}"


@pytest.mark.parametrize("module", CHECKED)
def test_public_functions_have_numpydoc_docstrings(module):
    tree = parse(module)
    public = set(dunder_all(tree) or ())
    bad = []
    for name, node in definitions(tree).items():
        if name not in public:
            continue
        qual = f"scanrig.{module}.{name}"
        if isinstance(node, ast.ClassDef):
            bad += problems_of_class(qual, node)
        else:
            bad += problems_of_function(qual, node, method=False)
    assert not bad, "\n".join(bad)


@pytest.mark.parametrize("module", CHECKED)
def test_public_array_annotations_say_the_dtype(module):
    tree = parse(module)
    bad = bare_ndarray(module, tree, set(dunder_all(tree) or ()))
    assert not bad, "bare np.ndarray (use numpy.typing.NDArray[...]):\n" + "\n".join(bad)


# --------------------------------------------------------------------------- the checks can fail
BAD_MODULE = '''
"""A module that breaks every rule."""
import numpy as np

__all__ = ["loud", "Thing"]


def loud(vertices: np.ndarray, faces, *, scale=1.0) -> np.ndarray:
    """Scale the vertices.

    Parameters
    ----------
    vertices : (n, 3) float64
        The points.
    """
    return vertices * scale


class Thing:
    def method(self, x):
        return x
'''


def test_the_checks_find_what_is_wrong():
    tree = ast.parse(BAD_MODULE)
    defs = definitions(tree)
    fn = problems_of_function("bad.loud", defs["loud"], method=False)
    assert "bad.loud: Parameters does not name faces, scale" in fn
    assert "bad.loud: no Returns section" in fn
    assert problems_of_class("bad.Thing", defs["Thing"]) == ["bad.Thing: no docstring"]
    assert len(bare_ndarray("bad", tree, {"loud"})) == 2


def test_sections_read_numpydoc():
    doc = ("Do it.\n\nParameters\n----------\na, b : (n,) float64\n    Two.\n*args\n"
           "    More.\nc : int\n\nReturns\n-------\nint\n    The answer.\n")
    secs = sections(doc)
    assert set(secs) == {"Parameters", "Returns"}
    assert documented_names(secs["Parameters"]) == {"a", "b", "args", "c"}
