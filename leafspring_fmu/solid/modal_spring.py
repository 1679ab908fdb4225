"""``LeafSpring(design, fidelity="modal")``: the Craig–Bampton leaves in the spring model.

The paper's structure (docs/specification.md §4.7, docs/solid.md): every leaf a reduced 3D body read
from the reduced-body file (``body.py``), with the beam fidelity's contacts, friction,
joints, solver settings and outputs. ``ModalStructure`` is the structure back end the
driver :class:`~leafspring_fmu.model.LeafSpring` holds (the interface of
``structure.py``): nodes and DOFs, internal force and tangent of the leaves, mass, the
step (on ``evaluate``), stress outputs and field, My, the mass matrix of the modes.

Large stroke: a co-rotated frame per half-leaf
---------------------------------------------
The reduced bodies are linear about the free shape, but over the 132 mm stroke the leaf
halves turn by up to ~0.3 rad. Each leaf is split at its rigid clamp into two half-bodies
(the clamp is rigid and tied to the seat, so the constraint modes of the front and the rear
interfaces do not couple; the fixed-interface modes are first rotated into front and rear
ones, since a symmetric leaf gives degenerate pairs that mix both halves). Each half-body
has a frame following the chord from its clamp node C to its tip node T (the eye of the main
leaf, the tip pad of the others), EICR style: with α the chord's rotation from the free shape,

    ū_i = R(α)ᵀ (x_i − x_C) − (X_i − X_C),   θ̄_i = θ_i − α,   η̄ = η (modal amplitudes),

(the body turned back by α, in the free axes), strain energy ½ dᵀ K_h d with K_h the half's
Craig–Bampton stiffness, internal force f = (∂d/∂q)ᵀ K_h d (analytic) and the tangent ∂f/∂q
(analytic in d, the frame's part by complex steps: exact to round-off), one numba kernel
over all halves (``corotated.py``).

Second-order path terms: the frame removes the chord's rotation, not the flattening of the
camber inside it (local rotations of 0.15–0.3 rad). A body linear in the frame lengthens
its chord linearly with that flattening, where the arc − chord of a shallow arc is
quadratic in its sagitta: the shackle travel comes out 42 % long at 132 mm and the force
4 % high. The linear body therefore sees the linear-equivalent coordinates
dl = d + ½ (dᵀH_i d) + ½ θ̄_i² o_i at every interface node i (H_i = ∫₀^{s_i} φφᵀ t₀ ds from the
sections' rotations φ_j(s) per unit coordinate, o_i the node's offset from the centroid
line): the −½φ² t₀ ds shortening of the path from C to i. Energy ½ dlᵀ K_h dl, consistent
tangent (it carries the half's own geometric stiffness). ``second_order=False`` leaves
them out (for the error study, docs/solid.md "Modal fidelity in the spring model").

Contacts are the paper's dummy-part contacts: the pad node of leaf k (slave, no offset)
against a rigid flat patch of leaf k − 1's contact dummy part (a master "segment" whose two
ends are the same node with two offsets along the leaf's free tangent), through the beam
fidelity's ``node_to_segment`` kernel; with a station spacing also every contact station
(``station_faces``): the lower leaf's rigid section, offset to its top face, against the
flat patch of the upper leaf's section through its bottom face on the same normal. Mass:
each leaf's Craig–Bampton mass in the free frame, constant and full (gyroscopic and
frame-rotation terms left out); structural damping stiffness-proportional as the beam's.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Optional

import numpy as np

from ..assembly import (EXTRA, NODE, SEAT_X, BandedAssembler, DofMap, clamp_scatter, envelope,
                        number_dofs)
from ..errors import DesignError
from ..friction import MODEL_CODES
from ..outputs import OutputLayout
from ..records import LEAF_GAP_DTYPE, Contacts, ModalLeaves, ModalOutputs, Slider
from ..step_kernel import CarriedLayout, step_constants
from ..stress import StressField
from .. import joints
from ..records import BeamLeaves
from ..structure import NO_LINK, CompiledStructure, controls, make_system
from .assembly import von_mises
from .body import cached_reduced_spring, design_hash, load as load_body
from .reduction import DEFAULT_CUTOFF_HZ, ReducedSpring
from .dummy import design_stations
from .mesh import mesh_design, neutral_line
from .spring import tip_contacts

PATCH_HALF_LENGTH = 0.1   # m: half length of the rigid flat master patch (slip is mm)
SIDES = ((1, "front"), (-1, "rear"))


# --------------------------------------------------------------------------- reduced bodies
def separate_halves(frequencies, shapes, front):
    """Rotate fixed-interface modes so that each lies on one leaf half.

    frequencies (n_m,) Hz; shapes (n_m, n_nodes, 3) displacement per unit amplitude;
    front (n_nodes,) bool. With the clamp fixed the halves are uncoupled, but a symmetric
    leaf has degenerate front/rear pairs that the eigensolver mixes. Returns Q (n_m, n_m)
    orthogonal (new amplitudes η' = Qᵀη keep the modal mass the identity), the half of each
    new mode (+1 front, −1 rear) and the largest front–rear stiffness coupling left out,
    relative to the smaller diagonal term."""
    n_m = len(frequencies)
    if n_m == 0:
        return np.zeros((0, 0)), np.zeros(0, int), 0.0
    w2 = (2 * np.pi * np.asarray(frequencies)) ** 2
    D = shapes.reshape(n_m, len(front), 3)
    g_f = np.einsum("ink,jnk->ij", D[:, front], D[:, front])
    g_r = np.einsum("ink,jnk->ij", D[:, ~front], D[:, ~front])
    from scipy.linalg import eigh
    lam, V = eigh(g_f, g_f + g_r)                       # λ = 1 front, 0 rear
    blocks, halves = [], []
    for sel, half in ((lam > 0.5, 1), (lam <= 0.5, -1)):
        if not sel.any():
            continue
        B, _ = np.linalg.qr(V[:, sel])                 # orthonormal in the modal mass (= I)
        mu, W = np.linalg.eigh(B.T @ (w2[:, None] * B))
        blocks.append(B @ W)
        halves.append(np.full(sel.sum(), half))
    Q = np.hstack(blocks)
    Kq = Q.T @ (w2[:, None] * Q)
    half = np.concatenate(halves)
    cross = np.abs(Kq[np.ix_(half > 0, half < 0)])
    diag = np.sqrt(np.outer(np.diag(Kq)[half > 0], np.diag(Kq)[half < 0]))
    leak = float((cross / diag).max()) if cross.size else 0.0
    return Q, half, leak


@dataclass(frozen=True, eq=False)
class HalfBodies:
    """The half-leaf bodies, padded to ``p`` coordinates (beam sign: θ from x towards z).

    Coordinate layout of body h: (x, z, θ) of node 0 = clamp C, node 1 = chord tip T,
    further interface nodes, then its modal amplitudes."""
    leaf: np.ndarray          # (n_h,)
    side: np.ndarray          # (n_h,) +1 front, −1 rear
    names: tuple              # per body: interface names of its nodes
    X0: np.ndarray            # (n_h, n_node_max, 2) free positions of its interface nodes
    n_node: np.ndarray        # (n_h,)
    n_q: np.ndarray           # (n_h,)
    K: np.ndarray             # (n_h, p, p) Craig–Bampton stiffness of the half
    M: np.ndarray             # (n_h, p, p) its share of the leaf mass (clamp rows: whole leaf)
    nodes: tuple              # per body: indices into the leaf's mesh nodes (its half)
    stress: tuple             # per body: (n_q, n_nodes_h, 6) stress shapes (Pa per unit d)
    displacement: tuple       # per body: (n_q, n_nodes_h, 3)
    leak: float               # largest front–rear modal stiffness coupling dropped
    H: np.ndarray             # (n_h, n_node_max, 2, p, p) second-order path terms (_half_force)
    offset: np.ndarray        # (n_h, n_node_max, 2) node offset from the neutral line, chord frame


def _second_order_terms(coords, grid, U_h, X_nodes, sections):
    """Foreshortening terms of one half-body in its free chord frame (see ``_half_force``).

    coords (n, 3) mesh nodes; grid (n_sec, a, b) leaf-local node indices; U_h (n_q, n_leaf, 3)
    displacement shapes of the half's coordinates (beam sign); X_nodes (n_node, 2) its
    interface nodes (C first, T second); sections: the half's section indices from the
    centre outwards. Returns H (n_node, 2, n_q, n_q) = ∫₀^{s_i} φφᵀ t₀ ds (x and z of the
    free tangent t₀), with φ_j(s) the rotation of the section centroid line per unit
    coordinate j, and the node offsets from the centroid line (n_node, 2), in the free axes
    (the axes of the local coordinates d)."""
    cells = grid[sections].reshape(len(sections), -1)                        # (n_s, a b)
    P = coords[:, [0, 2]][cells].mean(axis=1)                                # (n_s, 2)
    Uc = U_h[:, :, [0, 2]][:, cells].mean(axis=2)                            # (n_q, n_s, 2)
    dP = np.diff(P, axis=0)                                                  # (n_s-1, 2)
    ds = np.linalg.norm(dP, axis=1)
    t0 = dP / ds[:, None]
    ns = np.stack([-t0[:, 1], t0[:, 0]], axis=1)
    phi = np.einsum("qsk,sk->qs", np.diff(Uc, axis=1), ns) / ds[None, :]    # (n_q, n_s-1)
    cos, sin = t0[:, 0], t0[:, 1]
    seg = np.einsum("qs,rs->sqr", phi, phi) * ds[:, None, None]              # (n_s-1, n_q, n_q)
    zero = np.zeros((1,) + seg.shape[1:])
    cum_c = np.concatenate([zero, np.cumsum(seg * cos[:, None, None], axis=0)])
    cum_s = np.concatenate([zero, np.cumsum(seg * sin[:, None, None], axis=0)])
    n_node = len(X_nodes)
    H = np.zeros((n_node, 2) + seg.shape[1:])
    off = np.zeros((n_node, 2))
    for i in range(1, n_node):
        k = int(np.argmin(np.linalg.norm(P - X_nodes[i], axis=1)))
        H[i, 0], H[i, 1] = cum_c[k], cum_s[k]
        o = X_nodes[i] - P[k]
        off[i] = o
    return H, off


def half_bodies(spring: ReducedSpring) -> HalfBodies:
    """Split every reduced leaf at its clamp into two half-bodies (see the module doc)."""
    out = {k: [] for k in ("leaf", "side", "names", "X0", "n_node", "n_q", "K", "M", "nodes",
                           "stress", "displacement", "H", "offset")}
    res = spring.resolution
    leak = 0.0
    for lf in spring.leaves:
        names = list(lf.interface_names)
        ni = len(names)
        nb = 3 * ni
        X = spring.coordinates[lf.nodes]
        front_nodes = X[:, 0] >= 0.0
        Q, mode_half, lk = separate_halves(lf.frequencies, lf.displacement[nb:], front_nodes)
        leak = max(leak, lk)
        n_q = len(lf.stiffness)
        T = np.eye(n_q)
        T[nb:, nb:] = Q                                   # q_old = T q_new
        sign = np.ones(n_q)
        sign[2:nb:3] = -1.0                               # θ_beam = −θ_y
        T = T * sign[None, :]
        K = T.T @ lf.stiffness @ T
        M = T.T @ lf.mass @ T
        S = np.tensordot(T.T, lf.stress, axes=1)          # (n_q, n_nodes, 6)
        U = np.tensordot(T.T, lf.displacement, axes=1)
        c = names.index("clamp")
        P = lf.interface_positions
        grid = np.arange(len(lf.nodes)).reshape(-1, res.n_thickness + 1, res.n_width + 1)
        x_sec = X[grid[:, 0, 0], 0]
        centre = int(np.argmin(np.abs(x_sec)))
        for side, tag in SIDES:
            own = [i for i, n in enumerate(names) if n.endswith("_" + tag)]
            tip = [i for i in own if names[i] in (f"eye_{tag}", f"pad_{tag}")]
            if not tip:
                raise DesignError(f"modal fidelity: leaf {lf.leaf + 1} has no eye or pad at its "
                                  f"{tag} end to carry the half-leaf's co-rotated frame")
            order = [c, tip[0]] + [i for i in own if i != tip[0]]
            modes = nb + np.flatnonzero(mode_half == side)
            idx = np.concatenate([np.arange(3 * i, 3 * i + 3) for i in order] + [modes])
            Kh = K[np.ix_(idx, idx)].copy()
            # clamp block of this half from rigid-body invariance: K_CC = −K_C,rest Φ
            dx = P[order[1:], 0] - P[c, 0]
            dz = P[order[1:], 1] - P[c, 1]
            phi = np.zeros((len(idx) - 3, 3))
            for j in range(len(order) - 1):
                phi[3 * j:3 * j + 3] = [[1.0, 0.0, -dz[j]], [0.0, 1.0, dx[j]], [0.0, 0.0, 1.0]]
            Kh[:3, :3] = -Kh[:3, 3:] @ phi
            Kh[:3, :3] = 0.5 * (Kh[:3, :3] + Kh[:3, :3].T)
            Mh = M[np.ix_(idx, idx)].copy()
            if side == -1:
                Mh[:3, :3] = 0.0                         # the clamp's mass counted once (front)
            sel = np.flatnonzero(front_nodes if side == 1 else ~front_nodes)
            out["leaf"].append(lf.leaf)
            out["side"].append(side)
            out["names"].append(tuple(names[i] for i in order))
            out["X0"].append(P[order])
            out["n_node"].append(len(order))
            out["n_q"].append(len(idx))
            out["K"].append(Kh)
            out["M"].append(Mh)
            out["nodes"].append(sel)
            out["stress"].append(S[idx][:, sel])
            out["displacement"].append(U[idx][:, sel])
            sections = np.arange(centre, len(x_sec)) if side == 1 else np.arange(centre, -1, -1)
            H, off = _second_order_terms(spring.coordinates, grid, U[idx], P[order], sections)
            out["H"].append(H)
            out["offset"].append(off)
    p = max(out["n_q"])
    n_nd = max(out["n_node"])
    n_h = len(out["leaf"])
    X0 = np.zeros((n_h, n_nd, 2))
    K = np.zeros((n_h, p, p))
    M = np.zeros((n_h, p, p))
    H = np.zeros((n_h, n_nd, 2, p, p))
    off = np.zeros((n_h, n_nd, 2))
    for h in range(n_h):
        nn = out["n_node"][h]
        X0[h, :nn] = out["X0"][h]
        q = out["n_q"][h]
        K[h, :q, :q] = out["K"][h]
        M[h, :q, :q] = out["M"][h]
        H[h, :nn, :, :q, :q] = out["H"][h]
        off[h, :nn] = out["offset"][h]
    return HalfBodies(np.array(out["leaf"]), np.array(out["side"]), tuple(out["names"]), X0,
                      np.array(out["n_node"]), np.array(out["n_q"]), K, M, tuple(out["nodes"]),
                      tuple(out["stress"]), tuple(out["displacement"]), leak, H, off)


def station_faces(design, mesh, station) -> tuple:
    """Free-shape points (x, z) (m) of a contact station: the lower leaf's top face at its
    section, the upper leaf's bottom face on the same normal of the stack (the point the
    top face reaches when the gap between them closes), and that unit normal (the main
    leaf's, upward)."""
    lm = mesh.leaves[station.lower]
    i = station.lower_section
    normal = lm.normal[i]
    top = np.array([lm.x[i], lm.z[i]]) + 0.5 * lm.thickness[i] * normal
    x, z, n_u = neutral_line(design, station.lower - 1, lm.s[i])
    bottom = (np.array([x, z]) - 0.5 * design.leaves[station.lower - 1].thickness(abs(float(x)))
              * np.asarray(n_u))
    return top, bottom, normal


def shackle_link(structure, pivot_X0, eye_X0, pivot_dofs, eye_dofs) -> tuple:
    """(the shackle link, the slider's DOFs) of a structure: with a shackle (pivot_dofs
    given) a pinned axial link from the frame pin to the eye (``records.BeamLeaves``, no
    bending) and no slider; else no link and the slider on the eye's x and z."""
    if pivot_dofs is None:
        return NO_LINK, np.array(eye_dofs[:2], dtype=np.int64)
    dofs = np.concatenate([pivot_dofs, eye_dofs])[None, :].astype(np.int64)
    link = BeamLeaves(dofs, np.asarray(pivot_X0, float).reshape(1, 2),
                      np.asarray(eye_X0, float).reshape(1, 2),
                      np.array([joints.shackle_axial_stiffness(structure.design.mounting)]),
                      np.zeros((1, 2, 2)), structure.asm.targets(dofs))
    return link, np.zeros(0, dtype=np.int64)


# --------------------------------------------------------------------------- stress field
@dataclass(frozen=True)
class ModalStressField(StressField):
    """The 3D stress of the reduced leaves (modal stress recovery) and a section view.

    Nodal arrays (n_nodes,): ``leaf``, ``coordinates0`` / ``coordinates`` (n, 3) free and
    current positions (m), ``stress`` (n, 6) Voigt (Pa, in each half-leaf's co-rotated
    frame), ``von_mises_nodal``. Section arrays (n_station,) as ``stress.StressField``:
    one station per mesh section of every leaf: ``x0, x, z, thickness, sigma_top,
    sigma_bottom`` (stress along the leaf, mean over the width of the top / bottom face)
    and ``von_mises`` (largest over the section)."""
    leaf_nodal: np.ndarray = None
    coordinates0: np.ndarray = None
    coordinates: np.ndarray = None
    stress: np.ndarray = None
    von_mises_nodal: np.ndarray = None


# --------------------------------------------------------------------------- the back end
class ModalStructure(CompiledStructure):
    """The Craig–Bampton leaves of ``design`` as a structure back end of ``model.LeafSpring``
    (``LeafSpring(design, fidelity="modal", ...)``; the interface of ``structure.py``).

    Rear mounting: the slider, or the shackle link (``shackle_link``) with its pins'
    friction. Options: ``resolution`` (coarse | medium | fine) and ``cutoff_hz`` of the reduction,
    ``reduced_body`` (a reduced-body ``.npz`` to use instead of the cache, e.g. one shipped
    in an FMU's resources) and ``cache_dir``; ``second_order=False`` drops the second-order
    path terms (the plain linear body in each chord frame, for the error study);
    ``station_spacing`` (m; None: the tip pads only; with ``reduced_body``, the file's)
    adds contact stations along every overlap (``dummy.contact_stations``: rigid sections,
    top face against bottom face, after the pad contacts), at 5–6 times the cost of a
    step (docs/solid.md)."""

    fidelity = "modal"

    def __init__(self, design, integrator, seat_x_prescribed: bool, *,
                 resolution: str = "coarse", cutoff_hz: float = DEFAULT_CUTOFF_HZ,
                 reduced_body: Optional[str | Path] = None, cache_dir: Optional[str | Path] = None,
                 second_order: bool = True, station_spacing: Optional[float] = None):
        self.design = d = design
        self.second_order = bool(second_order)
        problems = []
        if not d.leaves[0].eyes:
            problems.append("leaf[1].eyes = false: the modal fidelity needs the main leaf's eyes")
        for side in ("front", "rear"):
            if not getattr(d.mounting, f"{side}_bushing").rigid:
                problems.append(f"mounting.{side}_bushing: the modal fidelity has rigid eye pins "
                                "only (the beam fidelity has the bushings)")
        if d.mounting.clamp != "rigid":
            problems.append(f"mounting.clamp = {d.mounting.clamp!r}: the modal fidelity has the "
                            "rigid clamp only (allowed: 'rigid'; the beam fidelity has 'u_bolt')")
        if problems:
            raise DesignError(problems)
        self.seat_x_prescribed = bool(seat_x_prescribed)
        self.integrator = integrator
        self.n_leaves = len(d.leaves)
        self.output_layout = OutputLayout(len(d.leaves), len(d.gauges))
        if reduced_body is not None:
            self.reduced = load_body(reduced_body)
            self.reduced_body_path, self.reduced_body_reused = Path(reduced_body), True
            if station_spacing is not None and station_spacing != self.reduced.station_spacing:
                raise DesignError(f"station_spacing = {station_spacing!r} m: the reduced body "
                                  f"{str(reduced_body)!r} has stations "
                                  f"{self.reduced.station_spacing!r} m apart (None: none)")
            station_spacing = self.reduced.station_spacing       # the file's stations
            expected = design_hash(d, self.reduced.resolution, self.reduced.cutoff_hz,
                                   station_spacing)
            if self.reduced.design_hash != expected:
                raise DesignError(f"reduced_body = {str(reduced_body)!r}: reduced from another design "
                                  f"or station spacing (hash {self.reduced.design_hash[:16]}, this "
                                  f"design's {expected[:16]}); reduce it again")
        else:
            self.reduced, self.reduced_body_path, self.reduced_body_reused = cached_reduced_spring(
                d, resolution, cutoff_hz, cache_dir, station_spacing=station_spacing)
        self._mesh = mesh_design(d, self.reduced.resolution)
        self.stations = design_stations(d, self._mesh, station_spacing)
        self.halves = half_bodies(self.reduced)
        self._number_dofs()
        self.asm = BandedAssembler(self.dofs)
        self._build_contacts()
        self._build_mass()
        self._build_stress()
        lowest = self.n_leaves - 1
        self._seat_point0 = np.array([0.0, self._node_X0[self._clamp_ids[lowest], 1]
                                      - 0.5 * d.leaves[lowest].thickness_centre])
        self._contact_side = np.array([side for _, side, _ in tip_contacts(d)]
                                      + [st.side for st in self.stations], dtype=float)
        # every contact stays on its one flat master patch (element 0 of its dummy part)
        self.n_contacts = len(self._c_X0)
        self.contact_elem0 = np.zeros(self.n_contacts, dtype=np.int64)
        d_ = self.dofs
        pivot = d_.node_dofs[self._pivot][:2] if self.shackle else (-1, -1)
        support = np.array([d_.seat_z, d_.seat_x, self.seat_x_prescribed, *d_.front_eye,
                            *d_.rear_eye, *pivot], dtype=np.int64)
        hb = self.halves
        self._leaves = ModalLeaves(self._body_dofs, hb.X0, hb.n_node, hb.n_q, hb.K, hb.H,
                                   hb.offset, self.second_order, self.asm.targets(self._body_dofs))
        self._contacts = Contacts(self._c_X0, self._c_off, self._contact_dofs, self._c_arc0,
                                  self._c_len0, self._contact_side,
                                  self.asm.targets(self._contact_dofs))
        self._link, slider = shackle_link(self, self._pivot_X0, self._node_X0[self._rear_id],
                                          self.dofs.node_dofs[self._pivot] if self.shackle else None,
                                          self.dofs.node_dofs[self._rear_id])
        self._slider = Slider(slider, self.asm.targets(slider.reshape(-1, 2)),
                              joints.slider_penalty(d.mounting))
        self._output_spec = ModalOutputs(support, self._seat_point0, hb.X0[:, 0, :].copy(),
                                         self._S, self._node_valid, self._node_x0,
                                         hb.leaf.astype(np.int64), self._g_half.astype(np.int64),
                                         self._g_vec, self._body_dofs[:, :2].copy())
        n_u = self.dofs.n_unknown
        self._control = controls(self._mass_rows, integrator)
        self._no_factors = (np.zeros((n_u, self.asm.ldab)), np.zeros(n_u, dtype=np.int32))
        self._layout = CarriedLayout(self.dofs.n_all, n_u, self.n_contacts, self.output_layout.size,
                                     (len(hb.leaf), hb.K.shape[1]))
        self.set_laws(d)

    def set_laws(self, design) -> None:
        """The contact and friction laws of ``design`` (its other fields as built)."""
        self.design = design
        self.friction_code = MODEL_CODES[design.friction.model]
        self._system_ = make_system(self, self._leaves, self._link, self._contacts, self._slider,
                                    self._node_X0[self._clamp_ids] - self._seat_point0)
        self._constants_ = step_constants(self._system_, self._output_spec, self._control)

    def _system(self, state):
        """The ``records.System`` (the same for every state: each contact keeps its patch)."""
        return self._system_

    def _constants(self, state):
        return self._constants_

    # ------------------------------------------------------------------ DOFs
    def _number_dofs(self):
        """Unknowns sorted along x (interface nodes at their x, a half's modes at its chord
        middle, seat x at 0); clamp nodes take the seat's rotation and x, z slots of their own
        that follow the seat (``assembly.fill_clamp``)."""
        hb = self.halves
        key = {}                  # (leaf, name) -> node id
        X = []
        for h in range(len(hb.leaf)):
            for j, name in enumerate(hb.names[h]):
                if (hb.leaf[h], name) not in key:
                    key[(hb.leaf[h], name)] = len(X)
                    X.append(hb.X0[h, j])
        self.node_key = key
        X = np.array(X)
        n_node = len(X)
        clamp = np.array([key[(k, "clamp")] for k in range(self.n_leaves)])
        fe, re = key[(0, "eye_front")], key[(0, "eye_rear")]
        self._rear_id = re
        # a tension shackle: its frame pin, a frame node hanging the link below the eye
        self.shackle = self.design.mounting.rear == "shackle"
        self.has_slider = not self.shackle
        self._pivot_X0 = X[re] - np.array([0.0, self.design.mounting.shackle_length])
        self._pivot = n_node
        if self.shackle:
            X = np.vstack([X, self._pivot_X0])
            n_node += 1
        items = []
        for i in range(n_node):
            if i in clamp or (self.shackle and i == self._pivot):      # the frame pin: known
                continue
            for j in range(3):
                if i == fe and j < 2:
                    continue
                items.append(((X[i, 0], 0, i, j), (NODE, i, j)))
        n_modes = hb.n_q - 3 * hb.n_node
        for h in range(len(hb.leaf)):
            xm = 0.5 * (hb.X0[h, 0, 0] + hb.X0[h, 1, 0])
            items += [((xm, 1, h, m), (EXTRA, h, m)) for m in range(n_modes[h])]
        if not self.seat_x_prescribed:
            items.append(((0.0, 2, -1, 0), (SEAT_X,)))
        node_dofs, modes, n_unknown, nxt, seat_x, seat_z, seat_theta, slots = number_dofs(
            n_node, items, clamp, self.seat_x_prescribed)
        scatter_of = clamp_scatter(nxt, slots, seat_x, seat_z)
        mode_dofs = [np.array([modes[(h, m)] for m in range(n_modes[h])], dtype=int)
                     for h in range(len(hb.leaf))]
        p = hb.K.shape[1]
        body_dofs = np.zeros((len(hb.leaf), p), dtype=int)
        for h in range(len(hb.leaf)):
            nodes = [key[(hb.leaf[h], name)] for name in hb.names[h]]
            idx = np.concatenate([node_dofs[nodes].ravel(), mode_dofs[h]])
            body_dofs[h, :len(idx)] = idx
            body_dofs[h, len(idx):] = idx[0]               # padding: zero force and tangent
        self._body_dofs = body_dofs
        self._node_X0 = X
        self._clamp_ids = clamp
        # contact dofs (for the band)
        cont = []
        for k, side, _ in tip_contacts(self.design):
            tag = "front" if side > 0 else "rear"
            s, m = node_dofs[key[(k, "pad_" + tag)]], node_dofs[key[(k - 1, "contact_" + tag)]]
            cont.append(np.concatenate([s, m, m, m]))
        for st in self.stations:
            s, m = (node_dofs[key[part]] for part in st.parts)
            cont.append(np.concatenate([s, m, m, m]))
        self._contact_dofs = np.array(cont, dtype=int).reshape(-1, 12)
        kl, reach = envelope([scatter_of[body_dofs], scatter_of[self._contact_dofs]], n_unknown)
        self.dofs = DofMap(node_dofs=node_dofs, n_unknown=n_unknown, n_all=nxt, seat_x=seat_x,
                           seat_z=seat_z, front_eye=tuple(node_dofs[fe, :2]),
                           rear_eye=tuple(node_dofs[re, :2]), kl=kl, reach=reach,
                           seat_theta=seat_theta, clamp_slots=slots, scatter_of=scatter_of)

    def _build_contacts(self):
        """Pad node (slave) against the rigid flat patch of the contact dummy part above."""
        X0, off = [], []
        for k, side, normal in tip_contacts(self.design):
            tag = "front" if side > 0 else "rear"
            ps = self._node_X0[self.node_key[(k, "pad_" + tag)]]
            pm = self._node_X0[self.node_key[(k - 1, "contact_" + tag)]]
            tau = side * np.array([normal[1], -normal[0]])          # outward tangent
            X0.append([ps, pm, pm, pm])
            off.append([[0.0, 0.0], -PATCH_HALF_LENGTH * tau, PATCH_HALF_LENGTH * tau,
                        PATCH_HALF_LENGTH * tau])
        for st in self.stations:
            ps, pm = (self._node_X0[self.node_key[part]] for part in st.parts)
            top, bottom, normal = station_faces(self.design, self._mesh, st)
            tau = st.side * np.array([normal[1], -normal[0]])
            X0.append([ps, pm, pm, pm])
            off.append([top - ps, bottom - pm - PATCH_HALF_LENGTH * tau,
                        bottom - pm + PATCH_HALF_LENGTH * tau, bottom - pm + PATCH_HALF_LENGTH * tau])
        n_c = len(X0)
        self._c_X0 = np.array(X0, dtype=float).reshape(n_c, 4, 2)
        self._c_off = np.array(off, dtype=float).reshape(n_c, 4, 2)
        self._c_arc0 = np.zeros((n_c, 2))          # one segment: the patch (no second one)
        self._c_len0 = np.column_stack([np.full(n_c, 2 * PATCH_HALF_LENGTH), np.zeros(n_c)])

    def _build_mass(self):
        """Constant Craig–Bampton mass of the unknowns: dense (small, for ``modes``) and
        as the mass rows of ``records.Control`` (within the band)."""
        n = self.dofs.n_unknown
        Mfull = np.zeros((self.dofs.n_all, self.dofs.n_all))
        for h in range(len(self.halves.leaf)):
            q = self.halves.n_q[h]
            idx = self.dofs.scatter_of[self._body_dofs[h, :q]]
            Mfull[np.ix_(idx, idx)] += self.halves.M[h, :q, :q]
        self._M = M = Mfull[:n, :n].copy()
        kl = self.asm.kl
        i, j = np.nonzero(M)
        if len(i) and np.max(np.abs(i - j)) > kl:
            raise RuntimeError("modal fidelity: mass coupling outside the band")
        rows = np.zeros((n, 2 * kl + 1))               # M[i, i + j - kl] at [i, j]
        rows[i, kl + j - i] = M[i, j]
        self._mass_rows = rows

    def _build_stress(self):
        """Stacked stress shapes of the half-bodies for the outputs, gauges and sections."""
        hb, rs = self.halves, self.reduced
        p = hb.K.shape[1]
        n_max = max(len(n) for n in hb.nodes)
        n_h = len(hb.leaf)
        self._S = np.zeros((n_h, p, n_max, 6))
        self._node_valid = np.zeros((n_h, n_max), bool)
        self._node_x0 = np.zeros((n_h, n_max))
        self._glob = np.zeros((n_h, n_max), dtype=int)
        for h in range(n_h):
            nn = len(hb.nodes[h])
            self._S[h, :hb.n_q[h], :nn] = hb.stress[h]
            self._node_valid[h, :nn] = True
            lf = rs.leaves[hb.leaf[h]]
            g = lf.nodes[hb.nodes[h]]
            self._glob[h, :nn] = g
            self._node_x0[h, :nn] = rs.coordinates[g, 0]
        self._S2 = self._S.reshape(n_h, p, -1)
        # sections of each leaf's structured mesh
        n_t, n_w = rs.resolution.n_thickness, rs.resolution.n_width
        self._sections = []
        for lf in rs.leaves:
            grid = lf.nodes.reshape(-1, n_t + 1, n_w + 1)
            self._sections.append(grid)
        # gauges: mean tangential stress over the width of the gauge's face at the section
        # nearest to its x
        gvec, ghalf = [], []
        for gauge in self.design.gauges:
            k, side = gauge.leaf - 1, 1 if gauge.x >= 0 else -1
            h = int(np.flatnonzero((hb.leaf == k) & (hb.side == side))[0])
            grid = self._sections[k]
            xs = rs.coordinates[grid[:, 0, 0], 0]
            i = int(np.argmin(np.abs(xs - gauge.x)))
            face = grid[i, 0 if gauge.fibre == "bottom" else -1]
            t = self._tangent(grid, i)
            w = np.array([t[0] ** 2, 0.0, t[1] ** 2, 0.0, 2 * t[0] * t[1], 0.0])
            pos = np.searchsorted(self._glob[h, :len(hb.nodes[h])], face)
            vec = np.einsum("pnc,c->p", self._S[h][:, pos], w) / len(face)
            gvec.append(vec)
            ghalf.append(h)
        self._g_vec = np.array(gvec).reshape(-1, p)
        self._g_half = np.array(ghalf, dtype=int)

    def _tangent(self, grid, i):
        c = self.reduced.coordinates
        a, b = max(i - 1, 0), min(i + 1, len(grid) - 1)
        t = c[grid[b, 0, 0], [0, 2]] - c[grid[a, 0, 0], [0, 2]]
        return t / np.linalg.norm(t)

    # ------------------------------------------------------------------ physics
    @property
    def mass(self) -> float:
        """Mass of the leaves outside the clamp (kg), from the reduced bodies' rigid
        translation, less the clamped length."""
        d = self.design
        total = 0.0
        for lf in self.reduced.leaves:
            r = np.zeros(len(lf.mass))
            r[0:3 * lf.n_interface:3] = 1.0
            total += r @ lf.mass @ r
        clamp = sum(d.material.density * d.geometry.width * lf.thickness_centre * d.geometry.clamp_length
                    for lf in d.leaves)
        return float(total - clamp)

    def leaf_gaps(self, state) -> np.ndarray:
        """The gaps between neighbouring leaves at ``state`` (``records.LEAF_GAP_DTYPE``):
        at every section of a lower leaf outside the clamp, the top face's mid-width node
        against the polyline of the upper leaf's bottom face (positions recovered from the
        modal coordinates, ``stress_field``), signed along the polyline's upward normal;
        at the tip, the pad contact's gap. x: the section's free position (m)."""
        pos = self.stress_field(state).coordinates[:, [0, 2]]
        pos0 = self.reduced.coordinates[:, [0, 2]]
        pad_gap = self.evaluate(state.u, state.v, state, 1.0)["contact"].gap
        c2 = self.design.geometry.clamp_length / 2.0
        rows = []
        for i, (k, side, _) in enumerate(tip_contacts(self.design)):
            lower, upper = self._sections[k], self._sections[k - 1]
            mid = lower.shape[2] // 2
            top, bottom = lower[:, -1, mid], upper[:, 0, mid]
            d_top, d_bottom = side * pos0[top, 0], side * pos0[bottom, 0]
            top = top[(d_top > c2 + 1e-9) & (d_top < d_top.max() - 1e-9)]
            bottom = bottom[d_bottom >= c2 - 1e-9]
            bottom = bottom[np.argsort(side * pos0[bottom, 0])]
            B, P = pos[bottom], pos[top]
            j = np.clip(np.searchsorted(side * B[:, 0], side * P[:, 0]) - 1, 0, len(B) - 2)
            tau = B[j + 1] - B[j]
            tau /= np.linalg.norm(tau, axis=1)[:, None]
            nu = side * np.column_stack([-tau[:, 1], tau[:, 0]])
            gap = np.einsum("ij,ij->i", B[j] - P, nu)
            pad_x = side * self.design.leaves[k].length(side)
            for x, g in zip(np.append(pos0[top, 0], pad_x), np.append(gap, pad_gap[i])):
                rows.append((k, k + 1, x, g))
        return np.array(rows, dtype=LEAF_GAP_DTYPE)

    def nodal_displacements(self, u) -> np.ndarray:
        """(n_interface_node, 3) (ux, uz, θ) of the dummy-part nodes."""
        return u[self.dofs.node_dofs]

    def _stress_nodal(self, local):
        """(n_h, n_max, 6) nodal stress of every half from its local coordinates."""
        s = np.einsum("hp,hpn->hn", local, self._S2)
        return s.reshape(self._S.shape[0], -1, 6)

    def stress_field(self, state) -> ModalStressField:
        """The 3D von Mises field of the current state (modal stress recovery) with the
        section view of ``stress.StressField``."""
        local, alpha = state.field_forces
        u = state.u
        rs, hb = self.reduced, self.halves
        n = len(rs.coordinates)
        stress = np.zeros((n, 6))
        pos = rs.coordinates.copy()
        leaf = np.zeros(n, dtype=int)
        sn = self._stress_nodal(local)
        for h in range(len(hb.leaf)):                       # per half-body (8), vectorised inside
            nn = len(hb.nodes[h])
            g = self._glob[h, :nn]
            stress[g] = sn[h, :nn]
            leaf[g] = hb.leaf[h]
            q = hb.n_q[h]
            disp = np.tensordot(local[h, :q], hb.displacement[h], axes=1)      # (nn, 3) local
            C0 = hb.X0[h, 0]
            uc = u[self._body_dofs[h, :2]]
            rel = np.column_stack([rs.coordinates[g, 0] - C0[0] + disp[:, 0],
                                   rs.coordinates[g, 2] - C0[1] + disp[:, 2]])
            c, s = np.cos(alpha[h]), np.sin(alpha[h])
            pos[g, 0] = C0[0] + uc[0] + c * rel[:, 0] - s * rel[:, 1]
            pos[g, 2] = C0[1] + uc[1] + s * rel[:, 0] + c * rel[:, 1]
            pos[g, 1] = rs.coordinates[g, 1] + disp[:, 1]
        vm = von_mises(stress)
        # section view
        L, X0s, Xs, Zs, T, top, bot, vms = [], [], [], [], [], [], [], []
        for k, grid in enumerate(self._sections):
            mid = grid[:, grid.shape[1] // 2, grid.shape[2] // 2]
            L.append(np.full(len(grid), k))
            X0s.append(rs.coordinates[mid, 0])
            Xs.append(pos[mid, 0])
            Zs.append(pos[mid, 2])
            T.append(rs.coordinates[grid[:, -1, 0], 2] - rs.coordinates[grid[:, 0, 0], 2])
            tang = np.array([self._tangent(grid, i) for i in range(len(grid))])       # (n_s, 2)
            w = np.stack([tang[:, 0] ** 2, 0 * tang[:, 0], tang[:, 1] ** 2, 0 * tang[:, 0],
                          2 * tang[:, 0] * tang[:, 1], 0 * tang[:, 0]], axis=1)      # (n_s, 6)
            top.append(np.einsum("swc,sc->s", stress[grid[:, -1]], w) / grid.shape[2])
            bot.append(np.einsum("swc,sc->s", stress[grid[:, 0]], w) / grid.shape[2])
            vms.append(vm[grid.reshape(len(grid), -1)].max(axis=1))
        cat = np.concatenate
        return ModalStressField(
            leaf=cat(L), x0=cat(X0s), x=cat(Xs), z=cat(Zs), thickness=np.abs(cat(T)),
            sigma_top=cat(top), sigma_bottom=cat(bot), von_mises=cat(vms), leaf_nodal=leaf,
            coordinates0=rs.coordinates.copy(), coordinates=pos, stress=stress, von_mises_nodal=vm)

    def mass_matrix(self, keep):
        """The consistent Craig–Bampton mass of the kept unknowns (for ``modes``)."""
        return self._M[np.ix_(keep, keep)]


class _ModalFidelity(type):
    def __instancecheck__(cls, obj):
        return isinstance(getattr(obj, "structure", None), ModalStructure)


class ModalLeafSpring(metaclass=_ModalFidelity):
    """The type of a ``LeafSpring`` of fidelity "modal" (``isinstance(spring,
    ModalLeafSpring)``: it holds a ``ModalStructure``); make one with
    ``LeafSpring(design, fidelity="modal", ...)``. A marker only, so that this module
    need not import the driver (which imports it)."""

    def __new__(cls, *args, **kwargs):
        raise TypeError('ModalLeafSpring is a type to test against; make the spring with '
                        'LeafSpring(design, fidelity="modal", ...)')
