"""How many sub-steps a dynamic step needs (docs/time_step.md).

A dynamic step of size h is taken whole first. It is taken again as m equal sub-steps
(the seat ramping linearly across them, as across the step), in the same compiled call
(``step_kernel.advance``), when

- a transition happened in it: a contact or the rear slider changed between stick and
  slip, or a contact opened or closed. The friction force jumps there by (μs − μd)·F_n
  and rings the leaves; m = EVENT_SUBSTEPS locates the transition within h/m;
- or the generalized-α local error estimate of the step exceeds ERROR_TOLERANCE:
  e = h²·|β − 1/6|·max_i |a1_i − a0_i| (the displacement error of the Newmark update
  against a cubic, Zienkiewicz & Xie 1991), which is large while the leaves ring after
  a stick–slip transition; m = ⌈(e / tol)^(1/3)⌉ brings the sub-steps' error (∝ h³) to
  the tolerance.

m is capped at MAX_SUBSTEPS. Quasi-static steps are never sub-stepped. The constants
come from the convergence study in docs/time_step.md.

A step longer than ``StepControl.longest_trial`` is taken in the fewest equal parts no
longer than it, each part a trial of its own, sub-stepped as it wants: a trial of 1 ms
damps and dephases the leaves' ringing (~200 Hz, ωh ≈ 1.3 rad) enough to hide from its
own estimate what the sub-steps would resolve. The API leaves the trial to the caller's
step (unbounded); the FMU, whose master's communication step is not chosen for the
leaves, takes parts of at most FMU_LONGEST_TRIAL.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .jit import callee

ERROR_TOLERANCE = 3e-8     # m: local displacement error of a step
EVENT_SUBSTEPS = 4         # sub-steps of a step with a stick-slip or open-close transition
MAX_SUBSTEPS = 64
FMU_LONGEST_TRIAL = 5e-4   # s: the FMU's longest dynamic step tried whole (docs/time_step.md)


@dataclass(frozen=True)
class StepControl:
    """The sub-stepping of dynamic steps: local error tolerance (m), sub-steps of a step
    with a transition, most sub-steps of a step (1: no sub-stepping), the longest step
    tried whole (s; a longer one is taken in equal parts, each tried and sub-stepped on
    its own, as many parts as max_substeps allows)."""
    tolerance: float = ERROR_TOLERANCE
    event_substeps: int = EVENT_SUBSTEPS
    max_substeps: int = MAX_SUBSTEPS
    longest_trial: float = float("inf")

    @classmethod
    def fmu(cls) -> "StepControl":
        """The FMU's default (its parameters' start values): steps taken in parts of at
        most FMU_LONGEST_TRIAL, the rest as the API's default."""
        return cls(longest_trial=FMU_LONGEST_TRIAL)

    @classmethod
    def off(cls) -> "StepControl":
        """Every step taken whole (a uniform step: the reference of a convergence study)."""
        return cls(tolerance=float("inf"), event_substeps=1, max_substeps=1)

    def __post_init__(self):
        if not self.tolerance > 0.0:
            raise ValueError(f"step control tolerance = {self.tolerance!r} m: must be > 0")
        for name in ("event_substeps", "max_substeps"):
            value = getattr(self, name)
            if int(value) != value or value < 1:
                raise ValueError(f"step control {name} = {value!r}: must be an integer >= 1")
        if not self.longest_trial > 0.0:
            raise ValueError(f"step control longest_trial = {self.longest_trial!r} s: must be > 0")


@callee
def transitions(stick0, stick1, gap0, gap1, slider_stick0, slider_stick1) -> bool:
    """Whether any contact changed between stick and slip or between open and closed
    (gap < 0: closed), or the slider between stick and slip, over a step (arrays (n_c,))."""
    if (slider_stick0 > 0.5) != (slider_stick1 > 0.5):
        return True
    for c in range(stick1.shape[0]):
        if stick0[c] != stick1[c] or (gap0[c] < 0.0) != (gap1[c] < 0.0):
            return True
    return False


@callee
def trial_parts(h, longest_trial, most) -> int:
    """The fewest equal parts of a step of h (s) no longer than longest_trial (s), at
    most ``most``."""
    if not h > longest_trial:
        return 1
    # (1 - 1e-12): a step of 2·longest_trial in round-off is two parts, not three
    return min(most, int(np.ceil(h / longest_trial * (1.0 - 1e-12))))


@callee
def local_error(a0, a1, h, beta, n) -> float:
    """h²·|β − 1/6|·max |a1 − a0| over the unknowns (m)."""
    da = 0.0
    for i in range(n):
        da = max(da, abs(a1[i] - a0[i]))
    return h * h * abs(beta - 1.0 / 6.0) * da


@callee
def substeps_wanted(event, error, tolerance, event_substeps, max_substeps) -> int:
    """The sub-steps of a step with a transition (``event``) and local error ``error``."""
    m = event_substeps if event else 1
    if error > tolerance:
        m = max(m, int(np.ceil((error / tolerance) ** (1.0 / 3.0))))
    return min(m, max_substeps)
