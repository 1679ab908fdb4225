"""The energy balance (docs/specification.md §4.8): the work done at the seat and the eyes
equals kinetic + strain energy + friction work + damping work + the integrator's numerical
dissipation, each term computed on its own (``energy.py``); the numerical dissipation is
the generalized-α algorithmic term, zero for ρ∞ = 1 (the trapezoidal rule) and falling
with the step as the scheme's order says. Both fidelities."""
from __future__ import annotations

import numpy as np
import pytest

from leafspring_fmu import LeafSpring, rig
from leafspring_fmu.substeps import StepControl

PRELOAD = 50.03e-3
TERMS = ("energy_kinetic", "energy_strain", "energy_dissipated", "energy_damping",
         "energy_numerical")


def dynamic_run(frequency=3.0, amplitude=9e-3, cycles=2, steps_per_cycle=200, **options):
    """taper-4leaf preloaded to 50.03 mm, then ±amplitude at frequency (the stress runs' sine)."""
    spring = LeafSpring("taper-4leaf", **options)
    spring.quasi_static([0.0, PRELOAD], increment=2e-3)
    t, z = rig.sine_excitation(PRELOAD, amplitude, frequency, cycles, steps_per_cycle)
    return spring, spring.dynamic(t, z)


def changes(result) -> tuple:
    """(input work, the terms' changes) over the dynamic run (J)."""
    d = {name: float(getattr(result, name)[-1] - getattr(result, name)[0]) for name in TERMS}
    return float(result.energy_input[-1] - result.energy_input[0]), d


def test_quasi_static_loading_balances_the_seat_work_with_strain_energy_and_friction():
    # From the free shape to 50.03 mm: no kinetic energy, no damping, no numerical
    # dissipation in static steps; the seat work goes into strain energy and friction.
    spring = LeafSpring("taper-4leaf")
    r = spring.quasi_static([0.0, PRELOAD], increment=1e-3)
    W = r.energy_input[-1]
    # the seat work against the recorded force (trapezoid of Fz dz over the samples): an
    # independent sum (a step cut in halves adds a point the samples do not have)
    assert W == pytest.approx(np.trapezoid(r.Fz, r.z), rel=1e-5)
    assert (r.energy_kinetic[-1], r.energy_damping[-1], r.energy_numerical[-1]) == (0.0, 0.0, 0.0)
    assert r.energy_strain[-1] + r.energy_dissipated[-1] == pytest.approx(W, rel=1e-3)
    assert r.energy_dissipated[-1] > 0.02 * W          # friction takes a real share


def test_dynamic_run_with_friction_closes_within_one_percent_of_the_input_work():
    # ±9 mm at 3 Hz with the paper's friction, the default sub-stepping: every term counts
    _, r = dynamic_run()
    W, d = changes(r)
    assert d["energy_dissipated"] > 0.1 * W and d["energy_damping"] > 0.0
    assert abs(W - sum(d.values())) < 0.01 * W
    # the balance holds at every sample, not only at the end
    closure = r.energy_input - sum(getattr(r, name) for name in TERMS)
    assert np.max(np.abs(closure - closure[0])) < 0.01 * W


def test_numerical_dissipation_vanishes_for_rho_one_and_falls_with_the_step():
    # ρ∞ = 1: α_m = α_f = γ = ½, β = ¼, the trapezoidal rule: no algorithmic dissipation
    _, r = dynamic_run(rho_inf=1.0, step_control=StepControl.off())
    W, d = changes(r)
    assert abs(d["energy_numerical"]) < 1e-9 * W
    assert abs(W - sum(d.values())) < 1e-3 * W
    # ρ∞ = 0.8: the algorithmic dissipation falls as the step is refined (uniform steps so
    # that the step is what changes). It damps the leaf ringing that every stick–slip
    # transition excites, so with friction it falls about as h (measured 0.020, 0.0082,
    # 0.0049 J at 100, 200, 400 steps per cycle), not as h² as it would on smooth motion,
    # where it is below the Newton tolerance's share of the balance.
    numerical = [changes(dynamic_run(steps_per_cycle=spc, step_control=StepControl.off())[1])[1]
                 ["energy_numerical"] for spc in (100, 200, 400)]
    assert numerical[0] > numerical[1] > numerical[2] > 0.0, numerical
    assert numerical[0] / numerical[2] > 2.0, numerical
    assert numerical[0] < 1e-3 * W          # and it is a small share of the balance


def test_modal_fidelity_closes_the_balance_too(tmp_path):
    spring = LeafSpring("taper-4leaf", fidelity="modal", cache_dir=tmp_path)
    spring.quasi_static([0.0, PRELOAD], increment=2e-3)
    t, z = rig.sine_excitation(PRELOAD, 9e-3, 3.0, 1, 200)
    r = spring.dynamic(t, z)
    W, d = changes(r)
    assert d["energy_dissipated"] > 0.1 * W
    assert abs(W - sum(d.values())) < 0.01 * W


def test_shackle_link_strain_energy_takes_the_seat_work_without_friction():
    # the swinging shackle (a pinned axial link, no bending stiffness), friction off:
    # every joule done at the seat is strain energy (leaves, link, contacts)
    from dataclasses import replace
    base = LeafSpring("taper-4leaf").design
    design = replace(base, mounting=replace(base.mounting, rear="shackle", shackle_length=0.12))
    spring = LeafSpring(design)
    rig.frictionless(spring)
    r = spring.quasi_static([0.08], increment=2e-3)
    assert r.energy_dissipated[-1] == 0.0
    assert r.energy_strain[-1] == pytest.approx(r.energy_input[-1], rel=1e-3)


def test_shackle_pin_friction_stick_springs_count_as_strain_energy():
    # the shackle link with pin friction (20 mm pins), loaded, unloaded and loaded again:
    # the seat work = strain energy + friction work. The pins' stick springs hold
    # f²/(2k_t) of the strain energy (0.147 J here, 1.4e-4 of the input work); left out,
    # the balance missed by exactly that.
    from dataclasses import replace
    base = LeafSpring("taper-4leaf").design
    design = replace(base, mounting=replace(base.mounting, rear="shackle", shackle_length=0.12,
                                            pin_radius=0.02))
    spring = LeafSpring(design)
    r = spring.quasi_static([0.05, 0.04, 0.06], increment=1e-3)
    pins = spring.state.pins
    pin_stick_energy = (pins[0] ** 2 + pins[1] ** 2) / (2.0 * design.friction.stick_stiffness)
    W = r.energy_input[-1]
    assert pin_stick_energy > 5e-5 * W            # the pins stick and their springs are loaded
    assert r.energy_strain[-1] + r.energy_dissipated[-1] == pytest.approx(W, rel=2e-5)
