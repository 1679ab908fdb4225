"""The beam fidelity's structure back end: co-rotational beam leaves, node-to-segment
contacts, the eye and shackle joints, all in the compiled kernels of ``step_kernel``.

``BeamStructure`` builds the compiled system of a design (mesh, DOF map, band assembler,
the arrays ``assembly.assemble_system`` takes) and steps it in one compiled call per step
(``step_kernel.advance``) or per stretch of a rig path (``step_kernel.run``). It supplies
the interface of ``structure.py`` to the driver (``model.LeafSpring``).
"""
from __future__ import annotations

from functools import cached_property

import numpy as np

from . import joints
from .assembly import BandedAssembler, assemble_system, build_dof_map
from .contact import ContactResult, NormalLaw
from .friction import MODEL_CODES
from .geometry import build_mesh
from .outputs import OutputLayout
from .solver import CONVERGED, NON_FINITE, NOT_CONVERGED, SINGULAR
from . import step_kernel
from .step_kernel import CarriedLayout, beam_outputs, run, static_stiffness, step_constants
from .stress import StressRecovery
from .structure import (CONTRACTION, FORCE_FLOOR, MAX_NEWTON, MIN_STEP_LENGTH, RTOL_DYNAMIC,
                        RTOL_STATIC, SECANT_MIN_DZ, SECANT_MIN_DZ_DYNAMIC, FrictionHistory,
                        NotConverged, State, history_arrays, range_problems)

CONTACT_CANDIDATES = 0          # master elements either side a contact may move onto: 0 keeps each
                                # on the element the mesh centres on it (slips are a few mm on
                                # 60–80 mm segments; beyond its ends the segment is extended)
NEWTON_FAILURES = {NOT_CONVERGED: f"no convergence in {MAX_NEWTON} iterations",
                   SINGULAR: "singular Jacobian", NON_FINITE: "non-finite residual"}


class BeamStructure:
    """The beam leaves of ``design`` (a Design) with the generalized-α ``integrator``;
    ``seat_x_prescribed``: the seat's fore-aft position is an input instead of free."""
    fidelity = "beam"
    jacobian_key_prefix = ()        # jacobian_key = prefix + (quasi_static, h)

    def __init__(self, design, integrator, seat_x_prescribed: bool):
        self.design = d = design
        self.integrator = integrator
        self.seat_x_prescribed = bool(seat_x_prescribed)
        self.mesh = mesh = build_mesh(d)
        self.shackle = d.mounting.rear == "shackle"
        eye = mesh.X0[mesh.rear_eye]
        # tension shackle: the frame pin hangs the link below the eye
        self._extra_X0 = (np.array([[eye[0], eye[1] - d.mounting.shackle_length]])
                          if self.shackle else np.zeros((0, 2)))
        n_c = self.n_contacts = len(mesh.contact_slave)
        self.contact_elem0 = mesh.contact_elem0
        half_of_elem = np.zeros(mesh.n_elem, dtype=int)
        for h, elems in enumerate(mesh.half_elems):
            half_of_elem[elems] = h
        elem_first = np.array([mesh.half_elems[half_of_elem[e]][0] for e in range(mesh.n_elem)])
        elem_last = np.array([mesh.half_elems[half_of_elem[e]][-1] for e in range(mesh.n_elem)])
        cand = np.array([np.clip(np.arange(e - CONTACT_CANDIDATES, e + CONTACT_CANDIDATES + 1),
                                 elem_first[e], elem_last[e]) for e in mesh.contact_elem0],
                        dtype=int).reshape(n_c, 2 * CONTACT_CANDIDATES + 1)
        self.cand_lo, self.cand_hi = cand.min(axis=1), cand.max(axis=1)
        self.dofs = build_dof_map(mesh, self._extra_X0, seat_x_prescribed=self.seat_x_prescribed,
                                  rear_fixed_z=not self.shackle, contact_elems=cand)
        self.asm = BandedAssembler(self.dofs)
        self.output_layout = OutputLayout(len(d.leaves), len(d.gauges))
        nd = self.dofs.node_dofs
        elem_dofs = nd[mesh.conn].reshape(mesh.n_elem, 6)
        X0a, X0b = mesh.X0[mesh.conn[:, 0]], mesh.X0[mesh.conn[:, 1]]
        n_u = self.dofs.n_unknown
        mass = np.zeros(self.dofs.n_all)
        for j, m in ((0, mesh.mass_node), (1, mesh.mass_node), (2, mesh.inertia_node)):
            np.add.at(mass, nd[:mesh.n_node, j], m)
        self._mass = mass[:n_u]
        self.stress = StressRecovery(d, mesh)
        lowest = len(d.leaves) - 1
        seat_point0 = np.array([0.0, mesh.X0[mesh.clamp_nodes[2 * lowest], 1]
                                - 0.5 * d.leaves[lowest].thickness_centre])
        # outputs: support DOFs, My from the clamp-edge element ends, stresses
        clamp_elems = np.array([elems[0] for elems in mesh.half_elems])
        clamp_nodes = mesh.conn[clamp_elems, 0]
        self._output_spec = (self.support_index, (clamp_elems, mesh.X0[clamp_nodes],
                                                  nd[clamp_nodes], seat_point0),
                             self.stress.stations, self.stress.gauge_data)
        ga = integrator
        self._control = {qs: (self._mass, ga.alpha_m, ga.alpha_f, ga.beta, ga.gamma,
                              RTOL_STATIC if qs else RTOL_DYNAMIC, FORCE_FLOOR, MAX_NEWTON,
                              CONTRACTION, MIN_STEP_LENGTH,
                              SECANT_MIN_DZ if qs else SECANT_MIN_DZ_DYNAMIC) for qs in (False, True)}
        self._no_factors = (np.zeros((n_u, self.asm.ldab)), np.zeros(n_u, dtype=np.int32))
        self._contact_side = mesh.contact_side.astype(float)
        self._beam_sys = (elem_dofs, X0a, X0b, mesh.EA, mesh.kb, self.asm.targets(elem_dofs))
        self._layout = CarriedLayout(self.dofs.n_all, n_u, n_c, self.output_layout.size,
                                     len(elem_dofs))
        if self.shackle:
            pivot = mesh.n_node
            link_dofs = np.concatenate([nd[pivot], nd[mesh.rear_eye]])[None, :]
            self._link_sys = (link_dofs, self._extra_X0, mesh.X0[[mesh.rear_eye]],
                              np.array([joints.SHACKLE_AXIAL_STIFFNESS]), np.zeros((1, 2, 2)),
                              self.asm.targets(link_dofs))
            slider = np.zeros(0, dtype=np.int64)
        else:
            self._link_sys = (np.zeros((0, 6), dtype=np.int64), np.zeros((0, 2)), np.zeros((0, 2)),
                              np.zeros(0), np.zeros((0, 2, 2)), np.zeros((0, 6, 6), dtype=np.int64))
            slider = np.array(self.dofs.rear_eye, dtype=np.int64)
        self._slider_sys = (slider, self.asm.targets(slider.reshape(-1, 2)))
        self.set_laws(d)

    # ------------------------------------------------------------------ parameters
    def set_laws(self, design) -> None:
        """The contact and friction laws of ``design`` (its other fields as built)."""
        self.design = d = design
        self._systems = {}              # compiled systems by master elements (``_system``)
        self._step_constants = {}       # their StepConstants (``_constants``)
        c, fr = d.contact, d.friction
        self._law = NormalLaw(c.stiffness, c.exponent, c.linear_stiffness, c.damping, c.damping_ramp)
        self._mu_s = np.full(self.n_contacts, fr.interleaf_static)
        self._mu_d = np.full(self.n_contacts, fr.interleaf_dynamic)
        self.friction_code = MODEL_CODES[fr.model]
        self._beta_d = d.material.stiffness_damping
        self._cparams = np.array([c.stiffness, c.exponent, c.linear_stiffness, c.damping,
                                  c.damping_ramp, fr.stick_stiffness, fr.stiction_velocity,
                                  fr.transition_velocity])
        self._smu = (fr.shackle_static, fr.shackle_dynamic)

    # ------------------------------------------------------------------ the compiled system
    @cached_property
    def support_index(self) -> np.ndarray:
        """The support DOFs of ``step_kernel.support_outputs``."""
        d = self.dofs
        pivot = d.node_dofs[self.mesh.n_node] if self.shackle else (-1, -1)
        return np.array([d.seat_z, d.seat_x, self.seat_x_prescribed, *d.front_eye, *d.rear_eye,
                         *pivot[:2]], dtype=np.int64)

    def _system(self, state) -> tuple:
        """The compiled system (``step_kernel.advance``) for the master elements of
        ``state`` (cached: they change only when a contact moves to another segment)."""
        key = state.contact_elem.tobytes()
        system = self._systems.get(key)
        if system is None:
            X0c, offc, dofs_c, arc0, len0 = self._contact_arrays(state.contact_elem)
            system = self._systems[key] = (
                self._beta_d, self._beam_sys, self._link_sys,
                (X0c, offc, dofs_c, arc0, len0, self._contact_side, self.asm.targets(dofs_c)),
                self._cparams,
                (self._mu_s, self._mu_d), self.friction_code, self._slider_sys, self._smu,
                self.dofs.n_unknown, self.asm.kl, self.asm.ku, self.asm.n_known,
                self.cand_lo, self.cand_hi, self.dofs.reach)
        return system

    def _constants(self, state):
        """``step_kernel.StepConstants`` of ``_system(state)`` and the output spec (cached
        with the system)."""
        key = state.contact_elem.tobytes()
        constants = self._step_constants.get(key)
        if constants is None:
            constants = self._step_constants[key] = step_constants(self._system(state),
                                                                   self._output_spec)
        return constants

    def _contact_arrays(self, elem):
        m = self.mesh
        a, b = m.conn[elem, 0], m.conn[elem, 1]
        s = m.contact_slave
        nodes = np.stack([s, a, b], axis=1)                                  # (n_c, 3)
        X0 = m.X0[nodes]                                                      # (n_c, 3, 2)
        off = np.stack([m.contact_offset0, m.fibre_offset0[a], m.fibre_offset0[b]], axis=1)
        dofs = self.dofs.node_dofs[nodes].reshape(len(s), 9)
        return X0, off, dofs, m.fibre_arc0[elem], m.fibre_len0[elem]

    # ------------------------------------------------------------------ evaluation
    def evaluate(self, u, v, state, dt, damping_factor=0.0) -> dict:
        """Internal forces and tangents at u, v with the friction history of ``state``
        (the dict of ``structure.py``; the compiled evaluation tuple under "raw")."""
        (beta_d, beam, link, contact, cparams, cmu, model, slider, smu, n, kl, ku, nk,
         *_) = self._system(state)
        history = history_arrays(state)
        ev = assemble_system(u, v, dt, damping_factor, beta_d, beam, link, contact, history[:3],
                             cparams, cmu, model, slider, history[4], smu, n, kl, ku, nk, True)
        (R, band, K_uk, K_ku, K_kk, local, length, f_e, gap, Fn, S, ft, stick, xi,
         s_ft, s_S, s_stick, s_N) = ev
        contact = ContactResult(f=None, K=None, C=None, gap=gap, F_n=Fn, S=S, f_t=ft,
                                stick=stick, xi=xi)
        slider = None if self.shackle else (s_ft, s_S, s_stick, s_N)
        return dict(R=R, band=band.T, K_uk=K_uk, K_ku=K_ku, K_kk=K_kk, local=local,
                    length=length, contact=contact, slider=slider, f_e=f_e, raw=ev)

    def outputs(self, state, ev) -> np.ndarray:
        """The outputs vector of the evaluation ``ev`` at ``state``."""
        out = np.zeros(self.output_layout.size)
        beam_outputs(ev["raw"], state.u, state.energy, self._output_spec, out)
        return out

    def static_stiffness(self, u, before, h) -> float:
        """dFz/dz at u after a step of size h from the friction history ``before``."""
        return float(static_stiffness(u, h, self._system(before), history_arrays(before),
                                      self.dofs.seat_z))

    # ------------------------------------------------------------------ stepping
    def step(self, state, h, z_end, x_end, quasi_static, with_stiffness=False) -> State:
        """One step in the compiled kernel (with the static stiffness in the same call if
        ``with_stiffness``); the new State. Raises NotConverged."""
        key = (True, 0.0) if quasi_static else (False, h)
        have_lu = state.jacobian is not None and state.jacobian_key == key
        lu, piv = state.jacobian if have_lu else self._no_factors   # read only: a renewal
        before = history_arrays(state)                               # allocates new factors
        (status, _, norm, scale, carried, lu, piv, have_lu, stick, elem, slider,
         stiffness) = step_kernel.advance(
            state.u, state.v, state.a, state.f0, state.dudz, state.energy, z_end, x_end, h,
            quasi_static, self._control[quasi_static], lu, piv, have_lu, self._constants(state),
            before, self._layout.offsets, with_stiffness)
        if status != CONVERGED:
            rtol = RTOL_STATIC if quasi_static else RTOL_DYNAMIC
            raise NotConverged(f"{NEWTON_FAILURES[status]} (residual {norm:.3g} N, "
                               f"tolerance {rtol * scale:.3g} N)")
        return self._state_of(carried, state.t + h, (stick, elem, slider), (lu, piv, have_lu),
                              before, h, quasi_static, stiffness if with_stiffness else None)

    def run(self, state, k, h, z, x, quasi_static, record) -> tuple:
        """Steps k, k + 1, … of a path in the compiled loop (``step_kernel.run``) into the
        recorder's arrays; returns (next k, whether step ``next k`` failed, the State)."""
        key = (True, 0.0) if quasi_static else (False, float(h[k]))
        have_lu = state.jacobian is not None and state.jacobian_key == key
        lu, piv = state.jacobian if have_lu else self._no_factors
        k_next, failed, (carried, t, history), jacobian, before, h_last = run(
            k, h, z, x, quasi_static, (self._carried(state), state.t, history_arrays(state)),
            (lu, piv, have_lu, key[1]), self._control[quasi_static], self._constants(state),
            self._layout.offsets, record.arrays)
        if k_next > k:
            state = self._state_of(carried, t, history[2:], jacobian[:3], before, h_last,
                                   quasi_static, record.stiffness[k_next - 1])
        return k_next, failed, state

    def _carried(self, state) -> np.ndarray:
        """The carried vector (``step_kernel.CarriedLayout``) of ``state``."""
        local, length = state.field_forces
        return self._layout.pack([state.u, state.v, state.a, state.f0, state.dudz,
                                  state.contact_f, state.contact_S, state.outputs, local,
                                  length, state.energy])

    def _state_of(self, carried, t, history, jacobian, before, h, quasi_static,
                  stiffness) -> State:
        """The State after a compiled step (``step_kernel.advance``, ``run``): its carried
        vector, time, the friction history's (stick, element, slider [f, S, stick]),
        jacobian = (lu, piv, have_lu), ``before`` the history the last step (of size h)
        started from; stiffness None if not computed."""
        u, v, a, f0, dudz, f, S, outputs, local, length, energy = self._layout.views(carried)
        stick, elem, slider = history
        lu, piv, have_lu = jacobian
        f_b, S_b, stick_b, elem_b, slider_b = before
        slider_f, slider_S, slider_stick = slider.tolist()
        slider_f_b, slider_S_b, slider_stick_b = slider_b.tolist()
        return State(u=u, v=v, a=a, f0=f0, t=t, contact_f=f, contact_S=S, contact_stick=stick,
                     contact_elem=elem, slider_f=slider_f, slider_S=slider_S,
                     slider_stick=slider_stick > 0.5, energy=energy, dudz=dudz,
                     stiffness=None if stiffness is None else float(stiffness),
                     tangent=(FrictionHistory(f_b, S_b, stick_b, elem_b, slider_f_b, slider_S_b,
                                              slider_stick_b > 0.5), h),
                     jacobian=(lu, piv) if have_lu else None,
                     jacobian_key=(True, 0.0) if quasi_static else (False, h),
                     outputs=outputs, field_forces=(local, length))

    # ------------------------------------------------------------------ the kept Jacobian
    def jacobian_arrays(self, jacobian) -> tuple:
        """The kept Jacobian's factors (None: zeros) as (lu (n, 2kl+ku+1), piv (n,) int32):
        LAPACK's pivoted band LU (``solver.lapack_band``, 1-based pivots), or the LU
        without pivoting (n, kl+ku+1) in its last columns with piv all 0."""
        n, kl, ku = self.dofs.n_unknown, self.asm.kl, self.asm.ku
        lu, piv = np.zeros((n, 2 * kl + ku + 1)), np.zeros(n, dtype=np.int32)
        if jacobian is not None:
            factors, pivots = jacobian
            lu[:, lu.shape[1] - factors.shape[1]:] = factors
            piv[:] = pivots
        return lu, piv

    def jacobian_of(self, lu, piv):
        """The kept Jacobian of the arrays of ``jacobian_arrays``."""
        return (lu, piv) if piv.any() else (np.ascontiguousarray(lu[:, self.asm.kl:]), piv)

    def pivot_problems(self, piv) -> list:
        """Problems of the pivots (n,) of ``jacobian_arrays``: all 0, or LAPACK's (row
        j + 1 swapped with row piv[j] in [j + 1, min(n, j + 1 + kl)], 1-based)."""
        if not piv.any():
            return []
        first = np.arange(1, len(piv) + 1)
        return range_problems("jacobian.piv", piv, first, np.minimum(len(piv), first + self.asm.kl),
                              "LAPACK's 1-based band pivots, or all 0")

    # ------------------------------------------------------------------ results
    @property
    def mass(self) -> float:
        """Mass of the leaves outside the clamp (kg); the clamp region moves with the seat."""
        return float(self.mesh.mass_node.sum())

    def mass_matrix(self, keep) -> np.ndarray:
        """Mass matrix of the kept unknowns (lumped) for ``modes``."""
        return np.diag(self._mass[keep])

    def nodal_displacements(self, u) -> np.ndarray:
        """(n_node, 3) nodal (ux, uz, θ) from the DOF vector (fixed DOFs are zero)."""
        return u[self.dofs.node_dofs[:self.mesh.n_node]]

    def stress_field(self, state):
        """The von Mises field of ``state`` (stress.StressField)."""
        local, length = state.field_forces
        return self.stress.field(local, length, self.nodal_displacements(state.u))
