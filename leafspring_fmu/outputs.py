"""The outputs of the spring, one vector per state: names, units and where each sits.

Every structure back end (beam or modal) writes its outputs into one float vector of
this layout, and everything that reads outputs (``LeafSpring.step``/``outputs``, the
recorded ``Result``, the FMU facade) reads them through :class:`OutputLayout`, not
through the kernels' own index constants:

==========================  =====  =============================================
position                    unit   output
==========================  =====  =============================================
0 … 11                      SI     the scalars of ``SCALAR_NAMES``, in that order
12 … 12 + n_leaf − 1        Pa     ``stress_leaf``: largest von Mises stress per leaf
12 + n_leaf … + n_gauge     Pa     ``gauge``: bending-fibre stress of each gauge
last 6                      SI     the energy balance and the step's sub-step count,
                                   ``BALANCE_NAMES`` in that order
==========================  =====  =============================================

The energy balance (docs/specification.md §4.8), each term computed on its own, all J
since the free shape: ``energy_input`` (work done on the spring at the seat and the
other prescribed DOFs, the eyes), ``energy_kinetic``, ``energy_strain`` (leaves, link,
contact penalty, stick springs, slider penalty), ``energy_damping`` (structural and
contact damping), ``energy_numerical`` (the generalized-α algorithmic dissipation);
with ``energy_dissipated`` (friction work) they close: input = kinetic + strain +
friction + damping + numerical. ``substeps``: how many sub-steps the last step took
(1: none; transitions and fast vibration are resolved by sub-steps, ``substeps.py``).

``stiffness`` (N/m, the static tangent dFz/dz) is an output too, but not part of the
vector: it costs one assembly and factorisation, so it is computed when asked for (or
within a step that is told it will be read).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

SCALAR_NAMES = ("Fz", "Fx", "My", "front_eye_Fx", "front_eye_Fz", "rear_eye_Fx", "rear_eye_Fz",
                "shackle_travel", "energy_dissipated", "stress_max", "stress_max_leaf",
                "stress_max_position")
N_SCALAR = len(SCALAR_NAMES)
# positions of the scalars (the compiled kernels write them by these)
(FZ, FX, MY, FRONT_FX, FRONT_FZ, REAR_FX, REAR_FZ, TRAVEL, ENERGY, STRESS_MAX, STRESS_MAX_LEAF,
 STRESS_MAX_POSITION) = range(N_SCALAR)
STRESS = STRESS_MAX          # the block of ``stress.summarise`` starts here
ARRAY_NAMES = ("stress_leaf", "gauge")
# the last entries of the vector (after the gauges), in order
BALANCE_NAMES = ("energy_input", "energy_kinetic", "energy_strain", "energy_damping",
                 "energy_numerical", "substeps")
N_BALANCE = len(BALANCE_NAMES)
# their positions counted from the end of the vector (out[size + B_INPUT] …)
B_INPUT, B_KINETIC, B_STRAIN, B_DAMPING, B_NUMERICAL, B_SUBSTEPS = range(-N_BALANCE, 0)
STIFFNESS = "stiffness"      # the output outside the vector
# unit of each output in CSV column names (``Result.to_csv``); the FMU writes "N.m", "N/m"
UNITS = {"Fz": "N", "Fx": "N", "My": "N_m", "front_eye_Fx": "N", "front_eye_Fz": "N",
         "rear_eye_Fx": "N", "rear_eye_Fz": "N", "shackle_travel": "m", "stress_max": "Pa",
         "stress_max_leaf": "1", "stress_max_position": "m", "energy_dissipated": "J",
         "stress_leaf": "Pa", "gauge": "Pa", "stiffness": "N_per_m", "energy_input": "J",
         "energy_kinetic": "J", "energy_strain": "J", "energy_damping": "J",
         "energy_numerical": "J", "substeps": "1"}
SCALAR_OUTPUTS = SCALAR_NAMES + (STIFFNESS,)    # the scalars before the arrays, ``stiffness`` last


@dataclass(frozen=True)
class OutputLayout:
    """The outputs vector of a spring with ``n_leaves`` leaves and ``n_gauges`` gauges."""
    n_leaves: int
    n_gauges: int

    @property
    def size(self) -> int:
        return N_SCALAR + self.n_leaves + self.n_gauges + N_BALANCE

    def slice(self, name: str) -> slice:
        """Where output ``name`` (a scalar or ``stress_leaf``/``gauge``) sits."""
        if name == "stress_leaf":
            return slice(N_SCALAR, N_SCALAR + self.n_leaves)
        if name == "gauge":
            return slice(N_SCALAR + self.n_leaves, self.size - N_BALANCE)
        if name in SCALAR_NAMES:
            i = SCALAR_NAMES.index(name)
            return slice(i, i + 1)
        if name in BALANCE_NAMES:
            i = self.size - N_BALANCE + BALANCE_NAMES.index(name)
            return slice(i, i + 1)
        raise KeyError(f"output {name!r}: not in the outputs vector (outputs: "
                       f"{', '.join(SCALAR_NAMES + ARRAY_NAMES + BALANCE_NAMES)})")

    def position(self, name: str, index: int = 0) -> int:
        """The position of output ``name`` (element ``index`` of an array output)."""
        s = self.slice(name)
        if not 0 <= index < s.stop - s.start:
            raise IndexError(f"output {name!r}[{index}]: it has {s.stop - s.start} elements")
        return s.start + index

    def named(self, vector: np.ndarray) -> dict:
        """The outputs of ``vector`` (size,) by name: floats, and views for the arrays."""
        named = dict(zip(SCALAR_NAMES, vector[:N_SCALAR].tolist()))
        named["stress_leaf"] = vector[N_SCALAR:N_SCALAR + self.n_leaves]
        named["gauge"] = vector[N_SCALAR + self.n_leaves:self.size - N_BALANCE]
        named.update(zip(BALANCE_NAMES, vector[self.size - N_BALANCE:].tolist()))
        return named

    def columns(self, vectors: np.ndarray) -> dict:
        """The outputs of ``vectors`` (n, size) by name: copies, (n,) or (n, n_leaves/gauges)."""
        data = {name: vectors[:, i].copy() for i, name in enumerate(SCALAR_NAMES)}
        data["stress_leaf"] = vectors[:, N_SCALAR:N_SCALAR + self.n_leaves].copy()
        data["gauge"] = vectors[:, N_SCALAR + self.n_leaves:self.size - N_BALANCE].copy()
        data.update({name: vectors[:, self.size - N_BALANCE + i].copy()
                     for i, name in enumerate(BALANCE_NAMES)})
        return data

    def empty(self) -> np.ndarray:
        """The vector before there is a state: zeros, ``stress_max_leaf`` and ``substeps`` 1."""
        out = np.zeros(self.size)
        out[STRESS_MAX_LEAF] = 1.0
        out[B_SUBSTEPS] = 1.0
        return out
