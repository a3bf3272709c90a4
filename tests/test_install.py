"""The runtime install (``make render``) holds every package that ``render``'s code imports.

``make render`` installs ``pyproject.toml``'s ``dependencies`` only, without
what ``tools/runtime-overrides.txt`` drops (the Qt that opticalglass asks
for); ``make test`` adds the extras. A module of ``render/`` importing a
package that only an extra brings would work in the suite's environment and
fail after ``make render``. So: every third-party package imported anywhere
in ``render/`` must be in the runtime's dependency closure (resolved through
the installed packages' own metadata, markers evaluated), or come from an
extra and be imported only inside a function (never at a module's top),
where its caller says how to install it.
"""

from __future__ import annotations

import ast
import importlib.metadata
import re
import sys

import tomllib
from packaging.requirements import Requirement

from tests.helpers import ROOT


def _name(dist: str) -> str:
    return re.sub(r"[-_.]+", "-", dist).lower()


def _dropped() -> set[str]:
    """Distributions the runtime overrides drop (a requirement whose marker is never true)."""
    lines = (ROOT / "tools" / "runtime-overrides.txt").read_text().splitlines()
    reqs = [Requirement(line) for line in lines if line.strip() and not line.startswith("#")]
    return {_name(r.name) for r in reqs if r.marker is not None and not r.marker.evaluate()}


def _installed() -> dict[str, importlib.metadata.Distribution]:
    """The installed distributions by normalised name (one scan of sys.path, not one per look-up)."""
    return {_name(d.metadata["Name"]): d for d in importlib.metadata.distributions()}


def _closure(requirements: list[str], dropped: set[str], installed: dict) -> set[str]:
    """The runtime's distributions: the requirements and theirs, from installed metadata, without extras."""
    seen, todo = set(), [Requirement(r) for r in requirements]
    while todo:
        req = todo.pop()
        name = _name(req.name)
        if name in seen or name in dropped or (req.marker is not None and not req.marker.evaluate({"extra": ""})):
            continue
        seen.add(name)
        todo.extend(Requirement(r) for r in installed[name].requires or [])
    return seen


def _providers(installed: dict) -> dict[str, set[str]]:
    """Top-level module name -> distributions whose files provide it (packages and lone extension modules)."""
    out: dict[str, set[str]] = {}
    for name, dist in installed.items():
        for f in dist.files or []:
            first = f.parts[0]
            if first.endswith((".dist-info", ".data")) or first == "..":
                continue
            if len(f.parts) > 1 or first.endswith((".py", ".so")):
                out.setdefault(first.split(".")[0], set()).add(name)
    return out


def _imports() -> dict[str, list[tuple[str, bool]]]:
    """Third-party top-level modules imported in render/: [(file, at module top level)]."""
    found: dict[str, list[tuple[str, bool]]] = {}
    for path in sorted((ROOT / "render").rglob("*.py")):
        tree = ast.parse(path.read_text(), str(path))
        top = {id(n) for n in tree.body}
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            else:
                continue
            for module in {n.split(".")[0] for n in names} - set(sys.stdlib_module_names) - {"render"}:
                found.setdefault(module, []).append((path.relative_to(ROOT).as_posix(), id(node) in top))
    return found


def test_render_imports_only_what_the_runtime_install_holds():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    installed = _installed()
    runtime = _closure(project["dependencies"], _dropped(), installed)
    # the extras `make test` installs (not `assets`, which only tools/make_assets.py needs)
    suite = re.search(r"-e '\.\[([a-z,]+)\]'", (ROOT / "Makefile").read_text()).group(1).split(",")
    extras = _closure([r for name in suite for r in project["optional-dependencies"][name]], set(), installed) - runtime
    providers = _providers(installed)
    problems = []
    for module, sites in _imports().items():
        dists = providers.get(module, set())
        assert dists, f"{module}: imported by {sites[0][0]} but no installed distribution provides it"
        if dists & runtime:
            continue
        if not dists & extras:
            problems.append(f"{module} ({', '.join(sorted(dists))}): neither a runtime dependency nor an extra ({sites[0][0]})")
        problems += [f"{module}: an extra's package imported at the top of {file}" for file, at_top in sites if at_top]
    assert not problems, problems
    assert "pyside6" in _dropped() and "pyside6" not in runtime  # what the overrides are for
