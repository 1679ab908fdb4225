"""Compile, or load from the kernel cache (``kernel_cache``), every numba kernel the FMU
of a design runs, before its first step — and say which were loaded and which compiled.

The FMU does this once per process under the cache's compile lock, so that of several
processes starting at once one compiles and the others load; ``leafspring build`` and
``leafspring warmup`` do it ahead of time.
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

from .kernel_cache import carried_loads, compile_lock, package_cache_dir, problems

PACKAGE_DIR = Path(__file__).resolve().parent
WARMUP_DEFLECTION = 1e-3       # m, the installed deflection of the warm-up spring
WARMUP_STEP = 1e-3             # s


@dataclass(frozen=True)
class WarmupReport:
    """What a warm-up did: kernel signatures loaded from the cache and compiled in this
    process (all so far, counted by numba), seconds, the cache folder and its problems."""
    loaded: int
    compiled: int
    seconds: float
    cache_dir: str
    problems: tuple
    carried: int = 0          # of ``loaded``: the FMU's portable kernels (``kernel_cache``)

    def message(self) -> str:
        text = (f"numba kernels: {self.loaded} loaded from the cache, {self.compiled} compiled, "
                f"{self.seconds:.1f} s (cache {self.cache_dir}"
                + (f"; {self.carried} of them the FMU's portable kernels" if self.carried else "")
                + ")")
        return text + "".join(f"; {p}" for p in self.problems)


def warm_kernels(design, fidelity: str = "beam", reduced_body=None) -> WarmupReport:
    """Run the FMU's path once on ``design`` (a Design, built-in name or .toml path):
    a spring of each seat mounting option, preloaded to 1 mm as the FMU's initialization
    does (``LeafSpring.preload``: the step kernel, not the rig loop), dynamic and
    quasi-static steps with and without the static stiffness in the step, the stiffness
    on request. ``reduced_body``: the modal fidelity's ``.npz``. A kernel the cache has
    no entry of comes from the FMU's portable ones if its package is an FMU's copy that
    carries them, or is compiled."""
    from .design import load_design
    from .model import LeafSpring
    design = load_design(design)
    extra = {} if reduced_body is None else {"reduced_body": reduced_body}
    start = time.perf_counter()
    with compile_lock(PACKAGE_DIR):
        for seat_x_prescribed in (False, True):
            spring = LeafSpring(design, fidelity=fidelity, seat_x_prescribed=seat_x_prescribed, **extra)
            spring.preload(WARMUP_DEFLECTION)
            x = spring.x if seat_x_prescribed else None
            for quasi_static in (False, True):
                spring.advance(WARMUP_STEP, WARMUP_DEFLECTION, x, quasi_static=quasi_static,
                               stiffness=True)
                spring.advance(WARMUP_STEP, WARMUP_DEFLECTION, x, quasi_static=quasi_static)
                spring.stiffness()
    loaded, compiled = kernel_counts()
    return WarmupReport(loaded, compiled, time.perf_counter() - start,
                        str(package_cache_dir(PACKAGE_DIR)), tuple(problems), len(carried_loads))


def kernel_counts() -> tuple[int, int]:
    """(signatures loaded from the cache, signatures compiled) by the kernels of this
    package so far in this process."""
    import sys
    from numba.core.dispatcher import Dispatcher
    loaded = compiled = 0
    prefix = __package__ + "."
    for name, module in list(sys.modules.items()):
        if module is None or not name.startswith(prefix):
            continue
        for value in vars(module).values():
            if isinstance(value, Dispatcher) and value.__module__ == name:
                loaded += sum(value.stats.cache_hits.values())
                compiled += sum(value.stats.cache_misses.values())
    return loaded, compiled
