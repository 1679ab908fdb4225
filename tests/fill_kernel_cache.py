"""Fill the kernel cache with what the test suite runs, before its workers start (conftest).

    python tests/fill_kernel_cache.py package FOLDER   # the installed package's kernels
    python tests/fill_kernel_cache.py fmu FOLDER       # the FMUs' copy of the package

``package``: the FMU path (``warmup.warm_kernels``) and the rig loops (``quasi_static``,
``dynamic``) of taper-4leaf, beam and modal fidelity (the reduced body is made in FOLDER).
``fmu``: builds the beam and the modal FMU of taper-4leaf into FOLDER (each build warms
the kernels of its copy of the package in a fresh Python). The two run at once, one core
each; a test that runs a kernel afterwards loads it, in any process of the run.
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

DESIGN = "taper-4leaf"
PRELOAD = 0.02                 # m
STEPS = np.arange(4) * 1e-3    # s, a few dynamic steps


def fill_package(folder: Path) -> None:
    from leafspring_fmu import LeafSpring
    from leafspring_fmu.warmup import warm_kernels
    warm_kernels(DESIGN)
    for options in ({}, {"fidelity": "modal", "cache_dir": folder}):
        spring = LeafSpring(DESIGN, **options)
        spring.quasi_static([PRELOAD])
        spring.dynamic(STEPS, PRELOAD + 1e-4 * STEPS / STEPS[-1])
        if options:
            warm_kernels(DESIGN, "modal", spring.structure.reduced_body_path)


def fill_fmu(folder: Path) -> None:
    from leafspring_fmu import build_fmu
    build_fmu(DESIGN, folder / "beam.fmu")
    build_fmu(DESIGN, folder / "modal.fmu", fidelity="modal", cache_dir=folder)


if __name__ == "__main__":
    what, folder = sys.argv[1], Path(sys.argv[2])
    {"package": fill_package, "fmu": fill_fmu}[what](folder)
