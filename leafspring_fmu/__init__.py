"""Flexible multi-body taper leaf spring: FE leaves, interleaf contact with stick/slip
friction, eye and slider joints; packaged as an FMI 2.0 co-simulation FMU.

Public API (docs/specification.md §5)::

    from leafspring_fmu import load_design, LeafSpring, DesignError, ConvergenceError
"""
from .design import Design, builtin_designs, load_design
from .errors import ConvergenceError, DesignError

__version__ = "0.1.0"
__all__ = ["load_design", "builtin_designs", "Design", "LeafSpring", "DesignError",
           "ConvergenceError", "build_fmu", "__version__"]


def __getattr__(name):
    # Lazy: importing the package for a design check must not pull in the solver or pythonfmu.
    if name == "LeafSpring":
        from .model import LeafSpring
        return LeafSpring
    if name == "build_fmu":
        from .fmu.build import build_fmu
        return build_fmu
    raise AttributeError(name)
