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
from scipy.linalg import solve_banded

from . import joints
from .assembly import BandedAssembler, build_dof_map
from .errors import ConvergenceError
from .friction import MODEL_CODES
from .geometry import build_mesh
from .outputs import OutputLayout
from .records import LEAF_GAP_DTYPE, BeamLeaves, BeamOutputs, Contacts, Slider
from .step_kernel import CarriedLayout, step_constants
from .stress import StressRecovery
from .structure import NO_LINK, CompiledStructure, controls, make_clamp, make_system
from .u_bolt import preload_compressions, u_bolt_tension



PRELOAD_NEWTON = 40             # full Newton iterations of the preload's equilibrium
PRELOAD_TOLERANCE = 1e-9        # its residual relative to the preload (the steps': 1e-8)
PRELOAD_TENSION_TOLERANCE = 1e-6  # the U-bolts' tension at the end, relative to the preload
FRICTION_COEFFICIENTS = ("interleaf_static", "interleaf_dynamic", "shackle_static", "shackle_dynamic")


class BeamStructure(CompiledStructure):
    """The beam leaves of ``design`` (a Design) with the generalized-α ``integrator``;
    ``seat_x_prescribed``: the seat's fore-aft position is an input instead of free."""
    fidelity = "beam"

    def __init__(self, design, integrator, seat_x_prescribed: bool):
        self.design = d = design
        self.integrator = integrator
        self.seat_x_prescribed = bool(seat_x_prescribed)
        self.mesh = mesh = build_mesh(d)
        self.shackle = d.mounting.rear == "shackle"
        self.has_slider = not self.shackle
        eye = mesh.X0[mesh.rear_eye]
        # frame nodes: the tension shackle's frame pin (it hangs the link below the eye),
        # then a frame node at every eye with a bushing (``bushing_elements``)
        extra = [[eye[0], eye[1] - d.mounting.shackle_length]] if self.shackle else []
        fb, rb = d.mounting.front_bushing, d.mounting.rear_bushing
        self._frame_node = {}
        for side, bushing, node in (("front", fb, mesh.front_eye), ("rear", rb, mesh.rear_eye)):
            if not bushing.rigid:
                self._frame_node[side] = mesh.n_node + len(extra)
                extra.append(mesh.X0[node])
        self._extra_X0 = np.array(extra, dtype=float).reshape(-1, 2)
        n_c = self.n_contacts = len(mesh.contact_slave)
        # each contact keeps its master window (one or two segments, ``geometry``); the
        # kernel picks the segment, so the compiled system never changes in a run
        self.contact_elem0 = mesh.contact_elems[:, 0].copy()
        self.dofs = build_dof_map(mesh, self._extra_X0, seat_x_prescribed=self.seat_x_prescribed,
                                  rear_fixed_z=not self.shackle, contact_nodes=mesh.contact_nodes,
                                  front_frame=(self._frame_node["front"] if fb.radial is not None
                                               else None))
        self.asm = BandedAssembler(self.dofs)
        self.output_layout = OutputLayout(len(d.leaves), len(d.gauges))
        nd = self.dofs.node_dofs
        elem_dofs = nd[mesh.conn].reshape(mesh.n_elem, 6)
        X0a, X0b = mesh.X0[mesh.conn[:, 0]], mesh.X0[mesh.conn[:, 1]]
        n_u = self.dofs.n_unknown
        mass = np.zeros(self.dofs.n_all)
        for j, m in ((0, mesh.mass_node), (1, mesh.mass_node), (2, mesh.inertia_node)):
            np.add.at(mass, self.dofs.scatter_of[nd[:mesh.n_node, j]], m)
        self.u_bolt = d.mounting.clamp == "u_bolt"
        if self.u_bolt:                 # the top plate moves with the stack (its z)
            mass[self.dofs.plate_z] += d.mounting.clamp_plate_mass
        self._preload_compressions = (preload_compressions(mesh, d.contact, d.mounting.u_bolt_preload,
                                                           d.geometry.clamp_length / 2.0)
                                      if self.u_bolt else {})
        self._u_bolt_lift0 = -sum(self._preload_compressions.values())
        self._mass = mass[:n_u]
        self.stress = StressRecovery(d, mesh)
        seat_point0 = mesh.seat_point0
        # outputs: support DOFs, My from the clamp-edge element ends, stresses
        clamp_elems = mesh.clamp_edge_elems
        clamp_nodes = mesh.conn[clamp_elems, 0]
        self._clamp_arm = mesh.X0[np.concatenate([mesh.clamp_nodes, mesh.centre_nodes])] - seat_point0
        self._output_spec = BeamOutputs(self.support_index, clamp_elems, mesh.X0[clamp_nodes],
                                        nd[clamp_nodes], seat_point0, self.stress.stations,
                                        self.stress.gauge_data)
        self._control = controls(self._mass[:, None], integrator)
        if self.u_bolt:                 # the U-bolts' tension cancels in the seat's reaction:
            self._control = {qs: c._replace(force_floor=max(c.force_floor, d.mounting.u_bolt_preload))
                             for qs, c in self._control.items()}   # the force scale it sets
        self._no_factors = (np.zeros((n_u, self.asm.ldab)), np.zeros(n_u, dtype=np.int32))
        self._contact_side = mesh.contact_side.astype(float)
        self._leaves = BeamLeaves(elem_dofs, X0a, X0b, mesh.EA, mesh.kb, self.asm.targets(elem_dofs))
        self._layout = CarriedLayout(self.dofs.n_all, n_u, n_c, self.output_layout.size,
                                     (len(elem_dofs), 3))
        if self.shackle:
            pivot = mesh.n_node
            link_dofs = np.concatenate([nd[pivot], nd[mesh.rear_eye]])[None, :]
            self._link = BeamLeaves(link_dofs, self._extra_X0[:1], mesh.X0[[mesh.rear_eye]],
                                    np.array([joints.shackle_axial_stiffness(d.mounting)]),
                                    np.zeros((1, 2, 2)), self.asm.targets(link_dofs))
            slider = np.zeros(0, dtype=np.int64)
        else:
            self._link = NO_LINK
            slider = np.array(self.dofs.rear_eye, dtype=np.int64)
        self._slider = Slider(slider, self.asm.targets(slider.reshape(-1, 2)),
                              joints.slider_penalty(d.mounting))
        self._bushings = joints.bushing_elements(
            d.mounting, {side: (nd[node], nd[{"front": mesh.front_eye, "rear": mesh.rear_eye}[side]])
                         for side, node in self._frame_node.items()}, self.asm.targets)
        self.set_laws(d)

    # ------------------------------------------------------------------ parameters
    def set_laws(self, design) -> None:
        """The contact and friction laws of ``design`` (its other fields as built)."""
        self.design = design
        self.friction_code = MODEL_CODES[design.friction.model]
        self._systems = {}              # compiled systems by master elements (``_system``)
        self._step_constants = {}       # their StepConstants (``_constants``)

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
        ``state`` (cached; each contact keeps the master window it starts with)."""
        key = state.contact_elem.tobytes()
        system = self._systems.get(key)
        if system is None:
            X0c, offc, dofs_c, arc0, len0 = self._contact_arrays()
            contacts = Contacts(X0c, offc, dofs_c, arc0, len0, self._contact_side,
                                self.asm.targets(dofs_c))
            system = self._systems[key] = make_system(self, self._leaves, self._link, contacts,
                                                      self._slider, self._clamp_arm, self._bushings,
                                                      self._u_bolt_lift0)
        return system

    def _constants(self, state):
        """``step_kernel.StepConstants`` of ``_system(state)`` and the output spec (cached
        with the system)."""
        key = state.contact_elem.tobytes()
        constants = self._step_constants.get(key)
        if constants is None:
            constants = self._step_constants[key] = step_constants(
                self._system(state), self._output_spec, self._control)
        return constants

    def _clamp(self):
        """The ``records.Clamp`` of the systems (``_system``) at the U-bolts' current lift."""
        return make_clamp(self, self._clamp_arm, self._u_bolt_lift0)

    def _contact_arrays(self):
        """X0, offsets (n_c, 4, 2), DOFs (n_c, 12), arc start and length of the two master
        segments (n_c, 2; length 0: one segment) of the contacts (``contact._contact_kernel``)."""
        m = self.mesh
        return (m.contact_X0, m.contact_point_offset0, self.dofs.contact_dofs(m), m.contact_arc0,
                m.contact_len0)

    def leaf_gaps(self, state) -> np.ndarray:
        """The gap at every contact of ``state`` (``model.LEAF_GAP_DTYPE``): leaves numbered
        from 1 (main), x the free position of the lower leaf's node (m), gap (m, + open)."""
        ev = self.evaluate(state.u, state.v, state, 1.0)
        m = self.mesh
        leaf = m.contact_clamp == 0                   # not the clamp bodies' (they come last)
        out = np.zeros(int(leaf.sum()), dtype=LEAF_GAP_DTYPE)
        out["upper"] = m.contact_master_leaf[leaf] + 1
        out["lower"] = m.contact_master_leaf[leaf] + 2
        out["x"] = m.X0[m.contact_slave[leaf], 0]
        out["gap"] = ev["contact"].gap[leaf]
        rows = np.empty_like(out)
        rows[m.contact_row] = out                 # along each half-leaf, clamp to tip
        return rows

    # ------------------------------------------------------------------ results
    def preload_displacements(self, state):
        """The U-bolt clamp's equilibrium under its preload at z = 0 with the friction
        history of ``state`` (``model.LeafSpring.reset``): u (n_all,) by full Newton
        iterations (``PRELOAD_NEWTON``, banded solves: once per reset), frictionless,
        from the plate and every leaf moved down by the compressions of the interfaces below it
        (``u_bolt.preload_compressions``), inside the clamp by all of it, outside it along
        the deflection 1 − 3s² + 2s³ of a beam clamped at the clamp edge (s = 0) and
        pinned at the eye (s = 1), so that every contact inside the clamp is closed.
        None for the rigid clamp (the free shape is in equilibrium)."""
        if not self.u_bolt:
            return None
        m, g, c2 = self.mesh, self._preload_compressions, self.design.geometry.clamp_length / 2.0
        n = self.dofs.n_unknown
        u = np.zeros(self.dofs.n_all)
        u[self.dofs.plate_z] = self._u_bolt_lift0
        side = np.where(m.X0[:, 0] >= 0.0, 1, -1)
        span = np.where(side > 0, *(self.design.leaves[0].length(sd) - c2 for sd in (1, -1)))
        s = np.clip((np.abs(m.X0[:, 0]) - c2) / span, 0.0, 1.0)
        shape, slope = 1.0 - 3.0 * s**2 + 2.0 * s**3, side * (6.0 * s**2 - 6.0 * s) / span
        depth = np.array([sum(v for master, v in g.items() if master >= k) for k in range(m.n_leaf)])
        w = -depth[m.node_leaf]
        nd = self.dofs.node_dofs[:m.n_node]
        for j, value in ((1, w * shape), (2, w * slope)):
            free = nd[:, j] < n
            u[nd[free, j]] = value[free]
        # frictionless (the stack settles as the nuts are tightened: no stick force is
        # left in it), the lift at the preload w_P corrected until the tension is P
        # (secant steps from the estimate of ``preload_compressions``)
        design, P, last = self.design, self.design.mounting.u_bolt_preload, None
        try:
            for _ in range(PRELOAD_NEWTON):
                self.set_laws(design.with_friction(**{key: 0.0 for key in FRICTION_COEFFICIENTS}))
                u = self._equilibrium(u, state)
                T = u_bolt_tension(self._clamp(), u)
                if abs(T - P) <= PRELOAD_TENSION_TOLERANCE * P or design.mounting.u_bolt_stiffness == 0.0:
                    return u
                rate = design.mounting.u_bolt_stiffness if last is None else \
                    (T - last[1]) / (last[0] - self._u_bolt_lift0)
                last = (self._u_bolt_lift0, T)
                self._u_bolt_lift0 += (T - P) / rate
        finally:
            self.set_laws(design)
        raise ConvergenceError(f"U-bolt clamp: tension {T:.6g} N, not the preload {P:g} N, "
                               f"after {PRELOAD_NEWTON} corrections of the lift")

    def _equilibrium(self, u, state):
        """The static equilibrium at u's prescribed DOFs (u (n_all,) the start, changed)
        by full Newton iterations with banded solves (``preload_displacements``)."""
        n, kl = self.dofs.n_unknown, self.dofs.kl
        tolerance = PRELOAD_TOLERANCE * self._control[True].force_floor
        for _ in range(PRELOAD_NEWTON):
            ev = self.evaluate(u, np.zeros_like(u), state, 1.0)
            R = ev["R"][:n]
            if np.max(np.abs(R)) <= tolerance:
                return u
            u[:n] -= solve_banded((kl, kl), ev["band"], R)   # band (2kl + 1, n): A[kl + i − j, j]
        raise ConvergenceError(f"U-bolt clamp: no equilibrium under the preload "
                               f"{self.design.mounting.u_bolt_preload:g} N in {PRELOAD_NEWTON} "
                               f"Newton iterations (residual {np.max(np.abs(R)):.3g} N)")

    def clamp_forces(self, state) -> dict:
        """The U-bolt clamp's forces at ``state`` (N): ``u_bolt`` the U-bolts' tension,
        ``plate`` and ``seat_pad`` the sums of the normal contact forces of the top plate
        on the main leaf and of the seat pad on the lowest leaf. Rigid clamp: ValueError."""
        if not self.u_bolt:
            raise ValueError("clamp_forces: the design's clamp is 'rigid' (no U-bolt clamp)")
        ev = self.evaluate(state.u, state.v, state, 1.0)
        F_n, body = ev["contact"].F_n, self.mesh.contact_clamp
        return {"u_bolt": float(u_bolt_tension(self._clamp(), state.u)),
                "plate": float(F_n[body == 1].sum()), "seat_pad": float(F_n[body == 2].sum())}

    @property
    def mass(self) -> float:
        """Mass of the leaves (kg): outside the clamp (the rigid clamp's region moves with
        the seat), all of them with the U-bolt clamp, but not its top plate."""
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
