"""The energy balance of a step, each term from its own expression (docs/specification.md §4.8).

Over a step from state 0 to state 1 (unknowns i < n, prescribed DOFs k >= n, R the
internal force of all DOFs, M the mass rows of ``records.Control``):

- input work at the prescribed DOFs (seat, eyes, pivot): Σ_k ½(R0_k + R1_k)·Δu_k;
- kinetic energy T = ½ vᵀMv of the unknowns;
- strain energy V: the leaves' elastic energy (beam: ½N²l0/EA + ½MᵀK_b⁻¹M per element;
  modal: ½ d_lᵀK d_l per half-body), the shackle link's, the contact penalty potential
  k·g^(e+1)/(e+1) + ½k_lin·g², the stick springs' f²/(2k_t), the slider penalty ½k_p·u_z²
  and the U-bolt clamp's U-bolts (``u_bolt.u_bolt_energy``);
- friction work: the return mapping's (``friction.commit``, ``energy_dissipated``);
- damping work: the stiffness-proportional damping's ½(σ_d0 + σ_d1)·Δε, σ_d = β_d·K_l·ε̇
  with the strain rates ε̇ of the velocities at both ends of the step (beam: axial and
  chord-relative end rotation rates; modal: the local coordinates' rates), the slider
  penalty's alike, and the contact damping ½(F_d0 + F_d1)·Δg_N with
  F_d = F_n − (k·g_N^e + k_lin·g_N);
- numerical dissipation of generalized-α: D = Δuᵀ M a_m − ½(v1 + v0)ᵀ M (v1 − v0)
  + (½ − α_f)·Δuᵀ (R1 − R0) over the unknowns, a_m = (1 − α_m)a1 + α_m a0: what the
  weighted equilibrium M a_m + (1 − α_f)R1 + α_f R0 = 0 takes out of the trapezoidal
  energy identity. It vanishes for ρ∞ = 1 (α_m = α_f = γ = ½, β = ¼: the trapezoidal
  rule) and in quasi-static steps.

The sum closes to the quadrature error of the trapezoid (second order in h) and the
Newton tolerance: input = ΔT + ΔV + friction + damping + numerical.
"""
from __future__ import annotations

import numpy as np
from numba.extending import overload

from .assembly import RESIDUAL_ONLY
from .beam import corotational
from .jit import callee
from .joints import SLIDER_PENALTY
from .records import BeamLeaves, ModalLeaves
from .solid.corotated import COMPLEX_STEP, _half_force
from .u_bolt import u_bolt_energy

# the cumulative work terms a step carries (``step_kernel.CarriedLayout`` C_WORK)
W_INPUT, W_DAMPING, W_NUMERICAL = range(3)
N_WORK = 3


@callee
def _beam_section_energy(leaves, local0, local1):
    """Σ over elements of ½ σ0ᵀ K_l⁻¹ σ1 for local forces σ = [N, M_a, M_b] (n_e, 3)
    (K_l = diag(EA/l0, k_b)): the strain energy for σ0 = σ1, the damping quadratic form
    of an increment for σ0 = σ1 = Δσ."""
    total = 0.0
    for e in range(local1.shape[0]):
        dx = leaves.X0b[e, 0] - leaves.X0a[e, 0]
        dz = leaves.X0b[e, 1] - leaves.X0a[e, 1]
        l0 = np.sqrt(dx * dx + dz * dz)
        k11, k12, k21, k22 = (leaves.kb[e, 0, 0], leaves.kb[e, 0, 1], leaves.kb[e, 1, 0],
                              leaves.kb[e, 1, 1])
        det = k11 * k22 - k12 * k21
        total += 0.5 * local0[e, 0] * local1[e, 0] * l0 / leaves.EA[e]
        if det != 0.0:                  # (a pinned link has no bending stiffness, no moments)
            a0, b0 = local0[e, 1], local0[e, 2]
            a1, b1 = local1[e, 1], local1[e, 2]
            # rotations of σ1's moments: K_b⁻¹ [a1, b1]
            r1 = (k22 * a1 - k12 * b1) / det
            r2 = (-k21 * a1 + k11 * b1) / det
            total += 0.5 * (a0 * r1 + b0 * r2)
    return total


@callee
def _modal_section_energy(leaves, local0, local1):
    """``_beam_section_energy`` of the modal half-bodies: Σ ½ d0ᵀ K d1 of the linear-
    equivalent local coordinates d (n_h, p)."""
    total = 0.0
    n_h, p = local1.shape
    for h in range(n_h):
        for a in range(p):
            t = 0.0
            for b in range(p):
                t += leaves.K[h, a, b] * local1[h, b]
            total += 0.5 * local0[h, a] * t
    return total


def _beam_energy(leaves, local0, local1):
    return _beam_section_energy(leaves, local0, local1)


def _modal_energy(leaves, local0, local1):
    return _modal_section_energy(leaves, local0, local1)


def section_energy(leaves, local0, local1):
    """½ Σ local0ᵀ K local1 over the leaves' elements or half-bodies (J): the strain
    energy for local0 = local1 = ``records.Evaluation.local``. In compiled code numba
    picks the structure's own by the type of ``leaves``."""
    energy = _beam_energy if isinstance(leaves, BeamLeaves) else _modal_energy
    return energy(leaves, local0, local1)


@overload(section_energy, inline="always")
def _section_energy(leaves, local0, local1):
    kind = getattr(leaves, "instance_class", None)
    return {BeamLeaves: _beam_energy, ModalLeaves: _modal_energy}.get(kind)


@callee
def _beam_rates(leaves, u, v):
    """Strain rates (n_e, 3) of the beam elements at (u, v) (n_all,): the axial rate and
    the end rotation rates relative to the chord, ε̇ of ``beam.corotational``'s damping."""
    m = leaves.dofs.shape[0]
    rates = np.zeros((m, 3))
    for e in range(m):
        d = leaves.dofs[e]
        ex = leaves.X0b[e, 0] - leaves.X0a[e, 0] + u[d[3]] - u[d[0]]
        ez = leaves.X0b[e, 1] - leaves.X0a[e, 1] + u[d[4]] - u[d[1]]
        l = np.sqrt(ex * ex + ez * ez)
        c, s = ex / l, ez / l
        dvx, dvz = v[d[3]] - v[d[0]], v[d[4]] - v[d[1]]
        zr = (c * dvz - s * dvx) / l
        rates[e, 0] = c * dvx + s * dvz
        rates[e, 1] = v[d[2]] - zr
        rates[e, 2] = v[d[5]] - zr
    return rates


@callee
def _beam_rate_work(leaves, rates, local0, local1):
    """½ Σ (ε̇0 + ε̇1)·Δσ over the elements, ``rates`` = ε̇0 + ε̇1 and σ the local forces
    (n_e, 3): the damping work over a step divided by β_d (K_l⁻¹Δσ = Δε)."""
    W = 0.0
    for e in range(rates.shape[0]):
        for j in range(3):
            W += 0.5 * rates[e, j] * (local1[e, j] - local0[e, j])
    return W


@callee
def _modal_rates(leaves, u, v):
    """Rates of the linear-equivalent local coordinates (n_h, p) of the half-bodies at
    (u, v): a complex step of ``solid.corotated._half_force`` along v."""
    n_h, p = leaves.dofs.shape
    rates = np.zeros((n_h, p))
    h = COMPLEX_STEP
    qc = np.zeros(p, dtype=np.complex128)
    fc = np.zeros(p, dtype=np.complex128)
    dc = np.zeros(p, dtype=np.complex128)
    dl = np.zeros(p, dtype=np.complex128)
    sv = np.zeros(p, dtype=np.complex128)
    s0 = np.zeros(p, dtype=np.complex128)
    kr = np.zeros(p, dtype=np.complex128)
    hd = np.zeros((leaves.X0.shape[1], 2, p), dtype=np.complex128)
    for e in range(n_h):
        for j in range(p):
            qc[j] = u[leaves.dofs[e, j]] + 1j * h * v[leaves.dofs[e, j]]
        _half_force(leaves.X0[e], leaves.n_node[e], leaves.n_q[e], qc, leaves.K[e], leaves.H[e],
                    leaves.offset[e], leaves.second_order, kr, fc, dc, dl, sv, s0, hd)
        for j in range(leaves.n_q[e]):
            rates[e, j] = dl[j].imag / h
    return rates


@callee
def _modal_rate_work(leaves, rates, local0, local1):
    """``_beam_rate_work`` of the half-bodies: ½ (ḋ0 + ḋ1)ᵀ K Δd."""
    W = 0.0
    n_h, p = rates.shape
    for e in range(n_h):
        for a in range(p):
            t = 0.0
            for b in range(p):
                t += leaves.K[e, a, b] * (local1[e, b] - local0[e, b])
            W += 0.5 * rates[e, a] * t
    return W


def _beam_rates_of(leaves, u, v):
    return _beam_rates(leaves, u, v)


def _modal_rates_of(leaves, u, v):
    return _modal_rates(leaves, u, v)


def strain_rates(leaves, u, v):
    """The leaves' strain rates at (u, v) (shaped as ``records.Evaluation.local``)."""
    return (_beam_rates_of if isinstance(leaves, BeamLeaves) else _modal_rates_of)(leaves, u, v)


@overload(strain_rates, inline="always")
def _strain_rates(leaves, u, v):
    kind = getattr(leaves, "instance_class", None)
    return {BeamLeaves: _beam_rates_of, ModalLeaves: _modal_rates_of}.get(kind)


def _beam_rate_work_of(leaves, rates, local0, local1):
    return _beam_rate_work(leaves, rates, local0, local1)


def _modal_rate_work_of(leaves, rates, local0, local1):
    return _modal_rate_work(leaves, rates, local0, local1)


def rate_work(leaves, rates, local0, local1):
    """½ (ε̇0 + ε̇1)ᵀ K_l Δε of the leaves (``rates`` = ε̇0 + ε̇1, local0/1 the local
    results at both ends of the step): their damping work over it divided by β_d."""
    work = _beam_rate_work_of if isinstance(leaves, BeamLeaves) else _modal_rate_work_of
    return work(leaves, rates, local0, local1)


@overload(rate_work, inline="always")
def _rate_work(leaves, rates, local0, local1):
    kind = getattr(leaves, "instance_class", None)
    return {BeamLeaves: _beam_rate_work_of, ModalLeaves: _modal_rate_work_of}.get(kind)


@callee
def contact_normal(gap, F_n, law):
    """Penalty potential (J, summed) and damping forces F_d = F_n − F_elastic (n_c,) of
    contacts with gaps ``gap`` (m, − = penetration) and normal forces F_n (N)."""
    V = 0.0
    F_d = np.zeros(gap.shape[0])
    e = law.exponent
    for c in range(gap.shape[0]):
        if gap[c] < 0.0:
            g = -gap[c]
            V += law.stiffness * g ** (e + 1.0) / (e + 1.0) + 0.5 * law.linear_stiffness * g * g
            F_d[c] = F_n[c] - (law.stiffness * g ** e + law.linear_stiffness * g)
    return V, F_d


@callee
def mass_product(mass, x, n):
    """M·x of the unknowns (n,) with the mass rows of ``records.Control``."""
    y = np.zeros(n)
    km = mass.shape[1] // 2
    if km == 0:                                  # lumped (the beam)
        for i in range(n):
            y[i] = mass[i, 0] * x[i]
        return y
    for i in range(n):
        t = 0.0
        for j in range(max(0, km - i), min(2 * km + 1, n + km - i)):
            t += mass[i, j] * x[i + j - km]
        y[i] = t
    return y


@callee
def kinetic_energy(mass, v, n):
    """½ vᵀMv of the unknowns (J)."""
    Mv = mass_product(mass, v, n)
    return 0.5 * np.dot(v[:n], Mv)


@callee
def strain_energy(ev, u, system, contact_f, slider, friction_code):
    """Strain energy (J) of the evaluation ``ev`` at u with the committed stick forces
    contact_f (n_c,) and those of the slider and the shackle pins (``slider``: the
    ``records.History.slider`` vector, forces at [0] and [3:5]): leaves, link, contact
    penalty, stick springs (the elastic-slip law's), slider penalty. Returns (V, the
    contacts' damping forces (n_c,))."""
    V = section_energy(system.leaves, ev.local, ev.local)
    link = system.link
    if link.dofs.shape[0] > 0:
        m = link.dofs.shape[0]
        Ul = np.empty((m, 6))
        for e in range(m):
            for j in range(6):
                Ul[e, j] = u[link.dofs[e, j]]
        still = np.zeros_like(Ul)        # as ``assemble_system``'s link: one signature
        _, _, fl, _ = corotational(link.X0a, link.X0b, Ul[:, :3], Ul[:, 3:], link.EA, link.kb,
                                   still[:, :3], still[:, 3:], 0.0, 0.0, RESIDUAL_ONLY)
        V += _beam_section_energy(link, fl, fl)
    V_c, F_d = contact_normal(ev.gap, ev.F_n, system.law)
    V += V_c
    if friction_code == 0:                       # elastic slip: the stick springs' energy
        k_t = system.law.stick_stiffness
        stick_forces = slider[0] * slider[0] + slider[3] * slider[3] + slider[4] * slider[4]
        V += (np.dot(contact_f, contact_f) + stick_forces) / (2.0 * k_t)
    sdofs = system.slider.dofs
    if sdofs.shape[0] > 0:
        V += 0.5 * SLIDER_PENALTY * u[sdofs[1]] ** 2
    V += u_bolt_energy(system.clamp, u)
    return V, F_d


@callee
def damping_work(system, local0, local1, rates0, rates1, u0, u1, v0, v1, gap0, gap1, F_d0, F_d1):
    """Work of the structural damping (½(σ_d0 + σ_d1)·Δε over the leaves, ``rates0/1``
    their strain rates, and the slider penalty) and of the contact damping
    (½(F_d0 + F_d1)·(g_N1 − g_N0), g_N = −gap) over a step (J)."""
    W = 0.0
    beta_d = system.beta_d
    if beta_d > 0.0:
        rates = np.empty(rates1.shape)
        for e in range(rates.shape[0]):
            for j in range(rates.shape[1]):
                rates[e, j] = rates0[e, j] + rates1[e, j]
        W += beta_d * rate_work(system.leaves, rates, local0, local1)
        sdofs = system.slider.dofs
        if sdofs.shape[0] > 0:
            iz = sdofs[1]
            W += 0.5 * beta_d * SLIDER_PENALTY * (v0[iz] + v1[iz]) * (u1[iz] - u0[iz])
    for c in range(gap1.shape[0]):
        W -= 0.5 * (F_d0[c] + F_d1[c]) * (gap1[c] - gap0[c])
    return W


@callee
def step_work(control, u0, v0, a0, R0, u1, v1, a1, R1, n, quasi_static):
    """(input work at the prescribed DOFs, generalized-α numerical dissipation) of a step
    (J), as the module docstring states them."""
    W_in = 0.0
    for k in range(n, u1.shape[0]):
        W_in += 0.5 * (R0[k] + R1[k]) * (u1[k] - u0[k])
    if quasi_static:
        return W_in, 0.0
    am, af = control.alpha_m, control.alpha_f
    acc = np.empty(n)
    dv = np.empty(n)
    for i in range(n):
        acc[i] = (1.0 - am) * a1[i] + am * a0[i]
        dv[i] = v1[i] - v0[i]
    M_acc = mass_product(control.mass, acc, n)
    M_dv = mass_product(control.mass, dv, n)
    D = 0.0
    for i in range(n):
        du = u1[i] - u0[i]
        D += du * M_acc[i] - 0.5 * (v1[i] + v0[i]) * M_dv[i] + (0.5 - af) * du * (R1[i] - R0[i])
    return W_in, D
