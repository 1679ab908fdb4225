"""The spring package stands on its own: nothing in ``leafspring_fmu`` imports the
vehicle demo, so the FMU and the rig run where only the spring package is installed."""
import ast
import re
from pathlib import Path

import leafspring_fmu

PACKAGE = Path(leafspring_fmu.__file__).parent


def _imported_modules(path: Path) -> set[str]:
    names = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module)
    return names


def test_the_spring_package_imports_nothing_of_the_vehicle_demo():
    offenders = {str(p.relative_to(PACKAGE)): sorted(m for m in _imported_modules(p)
                                                   if m.split(".")[0] == "vehicle_demo")
                 for p in PACKAGE.rglob("*.py")}
    assert {k: v for k, v in offenders.items() if v} == {}
    assert len(offenders) > 40          # the walk saw the whole package


ROOT = PACKAGE.parent
CITED_DOCUMENT = re.compile(r"(?:docs/|\]\()([A-Za-z0-9_./-]+\.md)")


def _sources():
    for folder in ("leafspring_fmu", "vehicle_demo", "tests", "benchmarks", "docs"):
        for path in (ROOT / folder).rglob("*"):
            if path.suffix in (".py", ".md", ".toml", ".c") and "__pycache__" not in path.parts:
                yield path
    yield ROOT / "README.md"


def test_every_document_cited_is_in_the_repository():
    """Code and docs cite documents as ``docs/<name>.md`` or link them as ``](<name>.md)``;
    each one exists (links resolve from the citing file's folder, ``docs/`` from the
    root), and nothing cites the planning documents that live outside the repository."""
    missing, outside = [], []
    for path in _sources():
        text = path.read_text(encoding="utf-8")
        if re.search(r"\b(DESIGN|STYLE)\.md\b", text):
            outside.append(str(path.relative_to(ROOT)))
        for m in CITED_DOCUMENT.finditer(text):
            name = m.group(1)
            if m.group(0).startswith("docs/"):
                target = ROOT / "docs" / name
            else:
                target = path.parent / name
            if not target.is_file():
                missing.append(f"{path.relative_to(ROOT)} cites {m.group(0)}")
    assert outside == []
    assert missing == []
