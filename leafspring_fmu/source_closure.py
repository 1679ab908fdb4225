"""Which files of a package a set of its modules can import: the closure of their
imports, followed by parsing (nothing is imported or executed).

Used for what an FMU carries (``fmu/bundle.py``) and for what a compiled kernel's cache
entry depends on (``kernel_cache.py``).
"""
from __future__ import annotations

import ast
from functools import lru_cache
from pathlib import Path


def _imports(tree: ast.Module, init: bool):
    """(level, module, names) of the imports of a module; of an ``__init__`` only those
    at module level (its lazy ``__getattr__`` attributes are not followed)."""
    nodes = tree.body if init else ast.walk(tree)
    for node in nodes:
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield 0, alias.name, ()
        elif isinstance(node, ast.ImportFrom):
            yield node.level, node.module or "", tuple(a.name for a in node.names)


def _module_file(package_dir: Path, dotted: str):
    """The file of package module ``dotted`` (relative to the package), or None."""
    base = package_dir.joinpath(*dotted.split(".")) if dotted else package_dir
    for candidate in (base.with_suffix(".py"), base / "__init__.py"):
        if candidate.is_file():
            return candidate
    return None


@lru_cache(maxsize=None)
def _parsed_imports(path: Path) -> tuple:
    return tuple(_imports(ast.parse(path.read_bytes()), path.name == "__init__.py"))


def import_closure(package_dir: Path, roots, package_name: str | None = None
                   ) -> tuple[list[Path], set[str]]:
    """Package files (paths relative to ``package_dir``) that the modules ``roots``
    (paths relative to ``package_dir``) can import, the ``__init__`` files of their
    packages included, and the top-level names of the other modules they import.

    Absolute imports of ``package_name`` (default: the folder's name) count as
    imports of the package."""
    package_dir = Path(package_dir)
    package_name = package_name or package_dir.name
    todo = [package_dir / r for r in roots]
    todo += [d / "__init__.py" for r in roots for d in (package_dir / r).parents
             if d == package_dir or package_dir in d.parents]
    seen, external = set(), set()
    while todo:
        path = todo.pop()
        if path in seen:
            continue
        seen.add(path)
        here = path.parent.relative_to(package_dir).parts
        for level, module, names in _parsed_imports(path):
            if level == 0:
                top = module.split(".")[0]
                if top != package_name:
                    external.add(top)
                    continue
                parts = module.split(".")[1:]
            else:
                parts = list(here[:len(here) - (level - 1)] if level > 1 else here)
                parts += module.split(".") if module else []
            dotted = ".".join(parts)
            for target in [dotted] + [f"{dotted}.{n}" if dotted else n for n in names]:
                found = _module_file(package_dir, target)
                if found is not None:
                    todo.append(found)
                    todo += [d / "__init__.py" for d in found.parents
                             if d != package_dir and package_dir in d.parents]
    return sorted(p.relative_to(package_dir) for p in seen), external


def imports_by_name(path: Path, package_name: str) -> bool:
    """Whether the module file imports package ``package_name`` by its absolute name."""
    return any(level == 0 and module.split(".")[0] == package_name
               for level, module, _ in _parsed_imports(Path(path)))
