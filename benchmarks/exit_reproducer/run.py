"""Exit reproducer: a bare pythonfmu FMU, without and with ``import numpy``, run N times
by the C host ``host.c`` (the one of docs/fmu.md); prints the exit statuses as JSON.

    python benchmarks/exit_reproducer/run.py [--runs N] [--binary pythonfmu|leafspring]

``--binary pythonfmu`` runs pythonfmu's own ``libpythonfmu-export.so`` with the
environment it needs (LD_PRELOAD, PYTHONHOME, PYTHONPATH); ``--binary leafspring``
puts the project's FMI layer into the same FMUs instead and runs with no Python
variables in the environment.
"""
from __future__ import annotations

import argparse
import collections
import json
import os
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import zipfile
from pathlib import Path

HERE = Path(__file__).resolve().parent


def build_bare_fmu(folder: Path, name: str, with_numpy: bool) -> Path:
    """Build the bare slave as ``name``.fmu (pythonfmu's builder) and unpack it."""
    from pythonfmu import FmuBuilder
    script = folder / f"{name}.py"
    source = (HERE / "bare_slave.py").read_text()
    script.write_text(("import numpy  # noqa: F401\n" if with_numpy else "") + source)
    fmu = FmuBuilder.build_FMU(script, dest=folder)
    unpacked = folder / name
    with zipfile.ZipFile(fmu) as z:
        z.extractall(unpacked)
    return unpacked


def use_project_binary(unpacked: Path, identifier: str) -> None:
    """Replace pythonfmu's binary by the project's FMI layer (and its python.json)."""
    from leafspring_fmu.fmu.native_binary import install_native_binary
    install_native_binary(unpacked, identifier)


def host_environment(binary: str) -> dict:
    env = {"PATH": "/usr/bin:/bin"}
    if binary == "pythonfmu":     # what docs/fmu.md asked of a non-Python host before
        env["LD_PRELOAD"] = os.path.join(sysconfig.get_config_var("LIBDIR"),
                                         sysconfig.get_config_var("INSTSONAME"))
        env["PYTHONHOME"] = sys.base_prefix
        env["PYTHONPATH"] = sysconfig.get_paths()["purelib"]
    return env


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=10)
    parser.add_argument("--binary", choices=("pythonfmu", "leafspring"), default="pythonfmu")
    args = parser.parse_args(argv)
    report = {"binary": args.binary, "runs": args.runs, "cases": {}}
    with tempfile.TemporaryDirectory(prefix="exit_") as tmp:
        folder = Path(tmp)
        host = folder / "host"
        subprocess.run(["gcc", "-o", str(host), str(HERE / "host.c"), "-ldl"], check=True)
        for name, with_numpy in (("bare_plain", False), ("bare_numpy", True)):
            unpacked = build_bare_fmu(folder, name, with_numpy)
            guid, identifier = _guid_and_identifier(unpacked / "modelDescription.xml")
            if args.binary == "leafspring":
                use_project_binary(unpacked, identifier)
            # whether the corrupted heap is noticed depends on its layout, which depends on
            # the lengths of the paths: the runs cycle through copies in folders whose
            # names have 0 to 15 more characters
            copies = [unpacked.with_name(unpacked.name + "_" + "x" * k) for k in range(16)]
            for copy in copies:
                shutil.copytree(unpacked, copy)
            statuses = collections.Counter()
            last_line = ""
            for i in range(args.runs):
                where = copies[i % len(copies)]
                command = ["./host", str(Path(where.name, "binaries", "linux64", f"{identifier}.so")),
                           (where / "resources").as_uri(), guid, "0", "1", "0.5", "3"]
                # one pipe for both streams, as in a terminal: with separate pipes the
                # heap is laid out differently and the corruption often goes unnoticed
                run = subprocess.run(command, env=host_environment(args.binary), text=True,
                                     stdout=subprocess.PIPE, stderr=subprocess.STDOUT, timeout=120,
                                     cwd=folder)
                statuses[run.returncode] += 1
                if run.returncode != 0:
                    last_line = run.stdout.strip().splitlines()[-1:]
            report["cases"][name] = {"exit_statuses": dict(statuses),
                                     "non_zero": args.runs - statuses[0],
                                     "last_output_line": last_line}
    print(json.dumps(report, indent=1))
    return 0


def _guid_and_identifier(model_description: Path) -> tuple[str, str]:
    import xml.etree.ElementTree as ET
    root = ET.parse(model_description).getroot()
    return root.attrib["guid"], root.find("CoSimulation").attrib["modelIdentifier"]


if __name__ == "__main__":
    sys.exit(main())
