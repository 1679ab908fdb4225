"""The spring package stands on its own: nothing in ``leafspring_fmu`` imports the
vehicle demo, so the FMU and the rig run where only the spring package is installed."""
import ast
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
