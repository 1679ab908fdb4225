"""The package's modules import each other without a cycle, and each imports alone.

The graph is read from the source (every ``import`` statement of every module, those
inside functions included: a lazy import still ties the two modules together), so a
cycle is found whether or not the code path that would import it runs."""
from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

import leafspring_fmu

PACKAGE = Path(leafspring_fmu.__file__).parent
NAME = "leafspring_fmu"


def module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def modules() -> dict:
    """Module name → source path of every module of the package."""
    return {module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def imported(name: str, path: Path, known: set) -> set:
    """The package's modules that module ``name`` (at ``path``) imports."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[:len(base) - node.level + 1]
                stem = ".".join(base + ([node.module] if node.module else []))
            else:
                stem = node.module or ""
            # ``from . import x`` imports module x if there is one, else a name of the package
            targets = [f"{stem}.{alias.name}" if f"{stem}.{alias.name}" in known else stem
                       for alias in node.names]
        else:
            continue
        for target in targets:
            while target and target not in known:        # a name inside a module
                target = target.rpartition(".")[0]
            if target and target != name and target.startswith(NAME):
                found.add(target)
    return found


def find_cycle(graph: dict):
    """A cycle of ``graph`` (a list of its modules, the first repeated at the end) or None."""
    state = {}

    def visit(node, stack):
        state[node] = "open"
        stack.append(node)
        for nxt in sorted(graph[node]):
            if state.get(nxt) == "open":
                return stack[stack.index(nxt):] + [nxt]
            if nxt not in state:
                cycle = visit(nxt, stack)
                if cycle:
                    return cycle
        stack.pop()
        state[node] = "done"
        return None

    for node in sorted(graph):
        if node not in state:
            cycle = visit(node, [])
            if cycle:
                return cycle
    return None


def ancestors(name: str) -> set:
    parts = name.split(".")
    return {".".join(parts[:i]) for i in range(1, len(parts))}


def import_graph() -> dict:
    """Module → the package's modules it imports. An import of one of its own parent
    packages (``from .. import __version__``) is left out: Python has run a package's
    ``__init__`` before any of its modules, so it cannot close a cycle."""
    mods = modules()
    known = set(mods)
    return {name: imported(name, path, known) - {name} - ancestors(name)
            for name, path in mods.items()}


def test_the_cycle_finder_finds_a_cycle():
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": set()}) is None


def test_the_graph_sees_the_imports_of_the_driver():
    graph = import_graph()
    assert {"leafspring_fmu.beam_structure", "leafspring_fmu.solid.modal_spring",
            "leafspring_fmu.structure"} <= graph["leafspring_fmu.model"]
    assert "leafspring_fmu.model" not in graph["leafspring_fmu.solid.modal_spring"]


def test_no_import_cycle_in_the_package():
    graph = import_graph()
    assert find_cycle(graph) is None, f"import cycle: {' -> '.join(find_cycle(graph))}"


@pytest.mark.slow
def test_every_module_imports_in_a_fresh_interpreter():
    names = sorted(n for n in modules() if not n.endswith("__main__"))
    code = ("import importlib, sys\n"
            f"for name in {names!r}:\n"
            "    importlib.import_module(name)\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          cwd=PACKAGE.parent, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
