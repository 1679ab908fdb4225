"""A bare pythonfmu FMU (a slave class of the test's own) with the project's FMI layer."""
from __future__ import annotations

import sys
import uuid
from pathlib import Path

from leafspring_fmu.fmu.native_binary import with_native_binary


def build_bare_fmu(source: str, folder: Path, stem: str) -> Path:
    """Package the slave in ``source`` with pythonfmu's builder into ``folder/<stem>.fmu``
    and give it the project's FMI layer (pythonfmu's own binary corrupts the heap at
    exit, docs/fmu.md)."""
    from pythonfmu import FmuBuilder
    script = folder / f"{stem}_{uuid.uuid4().hex[:8]}.py"
    script.write_text(source)
    try:
        path = FmuBuilder.build_FMU(script, dest=folder / f"{stem}.fmu")
    finally:       # pythonfmu leaves the script's folder on sys.path and its module loaded
        while str(folder) in sys.path:
            sys.path.remove(str(folder))
        sys.modules.pop(script.stem, None)
    with_native_binary(path)
    return Path(path)
