"""The package's shape: layers, no import circle, only the engine touches Mitsuba.

The import graph is read from the source with ``ast`` (every ``import``, at
module level or inside a function: a lazy import is still a dependency).
Layers, bottom up (DESIGN.md, issue 8): a module may import its own layer
and the layers below, never one above.
"""

from __future__ import annotations

import ast
import importlib
import pkgutil
from pathlib import Path

import pytest

import render
from tests.helpers import ROOT

PACKAGE = ROOT / "render"

#: layer of each top-level module or sub-package, bottom up
LAYERS = [
    {"errors", "validation", "seeds", "io", "version"},
    {"camera"},
    {"sensor", "events"},
    {"isp"},
    {"scene"},
    {"labels", "placement"},
    {"engine"},
    {"config", "frame", "auto_spp", "rig", "prefetch"},
    {"dof", "dataset", "demo", "sequence"},
    {"api", "cli", "__init__"},
]
LAYER = {name: i for i, names in enumerate(LAYERS) for name in names}


def modules() -> dict[str, Path]:
    """Dotted module name -> file, for every module of the package."""
    out = {}
    for path in PACKAGE.rglob("*.py"):
        parts = path.relative_to(ROOT).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        out[name] = path
    return out


MODULES = modules()


def _resolve(module: str, is_package: bool, node: ast.ImportFrom) -> str:
    base = module.split(".") if is_package else module.split(".")[:-1]
    if node.level:
        base = base[: len(base) - (node.level - 1)]
        return ".".join(base + ([node.module] if node.module else []))
    return node.module


def imports(module: str) -> set[str]:
    """Modules of the package, and outside top-level names, that ``module`` imports."""
    path = MODULES[module]
    tree = ast.parse(path.read_text(), str(path))
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            target = _resolve(module, path.name == "__init__.py", node)
            for alias in node.names:  # `from .camera import thin_lens` imports a module
                sub = f"{target}.{alias.name}"
                out.add(sub if sub in MODULES else target)
    return out


def internal_graph() -> dict[str, set[str]]:
    return {m: {i for i in imports(m) if i in MODULES and i != m} for m in MODULES}


def layer_of(module: str) -> int:
    parts = module.split(".")
    return LAYER["__init__" if len(parts) == 1 else parts[1]]


def test_every_module_has_a_layer():
    missing = sorted(m for m in MODULES if m != "render" and m.split(".")[1] not in LAYER)
    assert not missing, f"add them to LAYERS: {missing}"


def test_no_module_imports_a_higher_layer():
    bad = [(m, i) for m, deps in internal_graph().items() for i in deps if layer_of(i) > layer_of(m)]
    assert not bad, bad


def test_no_import_circle():
    graph = internal_graph()
    state, stack, cycles = {}, [], []

    def visit(m):
        state[m] = "open"
        stack.append(m)
        for n in sorted(graph[m]):
            if state.get(n) == "open":
                cycles.append(stack[stack.index(n):] + [n])
            elif n not in state:
                visit(n)
        stack.pop()
        state[m] = "done"

    for m in sorted(graph):
        if m not in state:
            visit(m)
    assert not cycles, cycles


def test_the_checker_sees_circles_and_layers():
    """Negative control: the graph reader finds real edges of both kinds."""
    graph = internal_graph()
    assert "render.camera.distortion" in graph["render.camera.projection"]
    assert "render.engine.kernel" in graph["render.frame"]  # an edge into a lower layer
    assert "render.dof.plan" in graph["render.api"]  # a lazy import inside a function counts


def test_only_the_engine_imports_mitsuba_and_drjit():
    bad = sorted(m for m in MODULES if not m.startswith("render.engine")
                 and {i.split(".")[0] for i in imports(m)} & {"mitsuba", "drjit"})
    assert not bad, bad
    assert {"mitsuba", "drjit"} <= {i.split(".")[0] for m in MODULES if m.startswith("render.engine") for i in imports(m)}


@pytest.mark.parametrize("name", sorted(MODULES))
def test_every_module_imports(name):
    if name in ("render.engine.camera", "render.engine.sobol", "render.engine.padded_sobol"):  # mi.Sensor / mi.Sampler subclasses: Mitsuba needs its variant first
        from render.engine.setup import start

        start()
    importlib.import_module(name)


def test_public_api():
    """``import render`` is enough: the documented names are there and the CLI uses them."""
    for name in render.__all__:
        assert getattr(render, name) is not None
    cli_imports = imports("render.cli")
    assert "render.api" in cli_imports


def test_package_ships_py_typed():
    assert (PACKAGE / "py.typed").is_file()
    names = {m.name for m in pkgutil.iter_modules([str(PACKAGE)])}
    assert {"api", "cli", "config", "frame", "validation"} <= names


def _test_imports() -> set[str]:
    """Package modules that some test file (other than this one) imports by name."""
    used = set()
    for path in (ROOT / "tests").rglob("*.py"):
        if path.name == Path(__file__).name:
            continue
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                used.update(alias.name for alias in node.names)
            elif isinstance(node, ast.ImportFrom) and node.module and node.module.split(".")[0] == "render":
                used.add(node.module)
                used.update(f"{node.module}.{alias.name}" for alias in node.names)
    return used


def test_every_module_is_imported_by_a_unit_test():
    """Each module under render/ has a test that imports it by name (not only through another module)."""
    used = _test_imports()
    missing = sorted(m for m in MODULES if m != "render" and not m.endswith("__init__") and m not in used
                     and not (MODULES[m].name == "__init__.py"))
    assert not missing, missing
