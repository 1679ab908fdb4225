"""DOF map and banded assembly.

Every nodal DOF points into one vector ``u`` of length ``n_all``: first the unknowns
(``n_unknown``, numbered along x across all leaves so that the Jacobian is banded),
then the known DOFs (prescribed seat motion and the supports, one slot each, so their
reactions can be read off the assembled internal force). The rigid clamp is tied to
the seat: the clamp nodes of all half-leaves take the seat's rotation slot, and
their x and z are known slots of their own that ``fill_clamp`` sets from the seat's
x, z and rotation (a rigid rotation about the seat point) before every evaluation; what
an element puts into such a slot belongs to the seat (``DofMap.scatter_of``: the
tangent goes straight to the seat's DOFs, ``fold_clamp`` moves the residual).

The U-bolt clamp (``mounting.clamp = "u_bolt"``) ties only the x of every leaf's centre
node to the seat (the centre bolt: a known slot of its own, filled and folded the same
way); the clamp's two rigid bodies are the seat itself (its x, z, rotation: the seat
pad) and the top plate, which moves with the seat's x and rotation and has its own z,
an unknown (``DofMap.plate_z``) held by the U-bolts (``u_bolt``).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import uint64
from numba.extending import overload

from .beam import corotational
from .contact import _contact_kernel
from .jit import callee, kernel
from .joints import shackle_pins
from .joints import slider as joints_slider
from .records import BeamLeaves, Evaluation, ModalLeaves
from .u_bolt import u_bolt_forces
from .solid.corotated import corotated_halves

from .geometry import Mesh

# ``assemble_system``'s with_tangent from compiled code: numpy booleans, which numba types
# as bool; a True/False constant is typed as its literal value and compiles the kernel,
# and everything it calls, once more for each value
TANGENT, RESIDUAL_ONLY = np.True_, np.False_


@dataclass(frozen=True)
class DofMap:
    node_dofs: np.ndarray      # (n_node_all, 3) index into u
    n_unknown: int
    n_all: int
    seat_x: int
    seat_z: int
    front_eye: tuple           # (x, z) DOF indices
    rear_eye: tuple            # (x, z) DOF indices
    kl: int                    # band half-widths (symmetric pattern)
    reach: np.ndarray = None   # (n_unknown,) last row (= column) column (= row) k of the LU
                               # factors without pivoting reaches, fill included
    seat_theta: int = -1       # the seat's rotation slot (known; counter-clockwise in x–z)
    clamp_slots: np.ndarray = None  # (n_clamp, 2) the clamp nodes' own x, z slots (known)
    scatter_of: np.ndarray = None   # (n_all,) where a DOF's force and tangent belong: itself,
                                    # or the seat's x / z for a clamp slot
    plate_z: int = -1          # the U-bolt clamp's top plate z (an unknown; -1: rigid clamp)

    def contact_dofs(self, mesh: Mesh) -> np.ndarray:
        """(n_c, 12) the DOFs of the contacts' four points (``contact._contact_kernel``)."""
        return contact_dofs(mesh, self.node_dofs, self.seat_x, self.seat_z, self.seat_theta,
                            self.plate_z)

    @property
    def known(self) -> slice:
        return slice(self.n_unknown, self.n_all)


def build_dof_map(mesh: Mesh, extra_nodes_X0: np.ndarray, *, seat_x_prescribed: bool,
                  rear_fixed_z: bool, contact_nodes: np.ndarray,
                  front_frame: int | None = None) -> DofMap:
    """Number the DOFs. ``extra_nodes_X0`` are frame nodes (fully fixed, e.g. a shackle
    pivot or an eye bushing's frame side); ``contact_nodes`` (n_c, 4) are the slave and
    master nodes of every contact, so that the band covers them. ``front_frame``: the
    frame node of a front eye on a radial bushing (the eye's x and z are then unknowns
    and the frame loads ``front_eye`` are read at that node), None: the eye is pinned."""
    n_node = mesh.n_node + len(extra_nodes_X0)
    status = np.zeros((n_node, 3), dtype=int)          # 0 unknown, 1 known
    clamp, bolted = mesh.clamp_nodes, mesh.centre_nodes
    status[clamp] = 1
    status[bolted, 0] = 1
    if front_frame is None:
        status[mesh.front_eye, :2] = 1
    status[mesh.n_node:] = 1
    if rear_fixed_z:
        pass    # rear z is held by a penalty spring (it stays an unknown)
    X_all = np.vstack([mesh.X0, extra_nodes_X0]) if len(extra_nodes_X0) else mesh.X0
    # unknowns sorted along x; the seat x DOF sits at x = 0
    items = [((X_all[i, 0], i, j), (NODE, i, j)) for i in range(n_node) for j in range(3)
             if status[i, j] == 0]
    if not seat_x_prescribed:
        items.append(((0.0, -1, 0), (SEAT_X,)))
    if len(bolted):
        items.append(((0.0, -1, 1), (EXTRA, PLATE_Z)))
    node_dofs, extra, n_unknown, nxt, seat_x, seat_z, seat_theta, slots = number_dofs(
        n_node, items, clamp, seat_x_prescribed, bolted)
    scatter_of = clamp_scatter(nxt, slots, seat_x, seat_z)
    plate_z = extra.get((PLATE_Z,), -1)
    # bandwidth over elements, contacts and the U-bolts (plate z to seat z)
    blocks = [node_dofs[mesh.conn].reshape(mesh.n_elem, 6),
              contact_dofs(mesh, node_dofs, seat_x, seat_z, seat_theta, plate_z),
              np.array([[plate_z, seat_z]]) if plate_z >= 0 else np.zeros((0, 2), dtype=int)]
    kl, reach = envelope([scatter_of[b] for b in blocks], n_unknown)
    return DofMap(node_dofs=node_dofs, n_unknown=n_unknown, n_all=nxt, seat_x=seat_x,
                  seat_z=seat_z,
                  front_eye=tuple(node_dofs[mesh.front_eye if front_frame is None else front_frame, :2]),
                  rear_eye=tuple(node_dofs[mesh.rear_eye, :2]), kl=kl, reach=reach,
                  seat_theta=seat_theta, clamp_slots=slots, scatter_of=scatter_of, plate_z=plate_z)


def contact_dofs(mesh: Mesh, node_dofs: np.ndarray, seat_x: int, seat_z: int, seat_theta: int,
                 plate_z: int) -> np.ndarray:
    """(n_c, 12) DOFs of the contacts' points: their nodes' (``node_dofs``), or a clamp
    body's (``Mesh.contact_nodes`` -1, ``Mesh.contact_clamp``): the top plate's (seat x,
    plate z, seat rotation), the seat pad's (the seat's x, z, rotation)."""
    nodes = mesh.contact_nodes
    dofs = node_dofs[np.where(nodes >= 0, nodes, 0)]                      # (n_c, 4, 3)
    bodies = np.array([[seat_x, plate_z, seat_theta], [seat_x, seat_z, seat_theta]])
    body = np.where(mesh.contact_clamp == 1, 0, 1)
    dofs = np.where((nodes < 0)[:, :, None], bodies[body][:, None, :], dofs)
    return dofs.reshape(len(nodes), 12)


NODE, EXTRA, SEAT_X = "node", "extra", "seat x"      # what an unknown of ``number_dofs`` is
PLATE_Z = "plate z"                                   # the U-bolt clamp's top plate (EXTRA)


def number_dofs(n_node: int, unknowns, clamp, seat_x_prescribed: bool, bolted=()) -> tuple:
    """Number the DOFs of a structure (both fidelities): the unknowns first, in the order
    of their sort keys (along x, so that the Jacobian is banded), then the seat's z (and
    x if prescribed) and rotation, then one known slot for every other nodal DOF; the
    clamp nodes' rotation is the seat's, their x and z known slots of their own
    (``fill_clamp``: the rigid clamp turns with the seat); the ``bolted`` nodes' (the
    U-bolt clamp's centre bolt) x a known slot of its own (their z slot: -1).

    unknowns: (sort key, what) with what = (NODE, node, dof) | (EXTRA, *key) for a DOF
    that is not a node's (a modal amplitude, the top plate) | (SEAT_X,) (free fore-aft seat).
    Returns (node_dofs (n_node, 3), {key: index} of the EXTRA unknowns, n_unknown, n_all,
    seat_x, seat_z, seat_theta, the clamp and bolted nodes' x and z slots (n_clamp + n_bolted, 2))."""
    node_dofs = np.full((n_node, 3), -1, dtype=int)
    extra, seat_x = {}, -1
    ordered = sorted(unknowns, key=lambda item: item[0])
    for k, (_, what) in enumerate(ordered):
        if what[0] == NODE:
            node_dofs[what[1], what[2]] = k
        elif what[0] == EXTRA:
            extra[what[1:]] = k
        else:
            seat_x = k
    n_unknown = len(ordered)
    nxt = n_unknown
    seat_z = nxt
    nxt += 1
    if seat_x_prescribed:
        seat_x = nxt
        nxt += 1
    seat_theta = nxt
    nxt += 1
    clamp = np.asarray(clamp, dtype=int)
    bolted = np.asarray(bolted, dtype=int)
    node_dofs[clamp, 2] = seat_theta
    tied = np.zeros((n_node, 3), dtype=bool)
    tied[clamp, :2] = True
    tied[bolted, 0] = True
    for i in range(n_node):
        for j in range(3):
            if node_dofs[i, j] < 0 and not tied[i, j]:
                node_dofs[i, j] = nxt
                nxt += 1
    # the clamp nodes' own x, z slots last: no tangent reaches them (it goes to the seat's
    # DOFs), so the couplings to the known DOFs end before them (``BandedAssembler``)
    slots = np.arange(nxt, nxt + 2 * len(clamp), dtype=np.int64).reshape(-1, 2)
    node_dofs[clamp, :2] = slots
    nxt += 2 * len(clamp)
    bolt_slots = np.column_stack([np.arange(nxt, nxt + len(bolted)), np.full(len(bolted), -1)])
    node_dofs[bolted, 0] = bolt_slots[:, 0]
    nxt += len(bolted)
    slots = np.concatenate([slots, bolt_slots.astype(np.int64)])
    return node_dofs, extra, n_unknown, nxt, seat_x, seat_z, seat_theta, slots


def clamp_scatter(n_all: int, slots: np.ndarray, seat_x: int, seat_z: int) -> np.ndarray:
    """``DofMap.scatter_of``: every DOF its own, but the clamp nodes' x and z slots
    ``slots`` (n_clamp, 2; z -1: none), whose forces and tangents are the seat's x and z."""
    scatter_of = np.arange(n_all)
    scatter_of[slots[:, 0]] = seat_x
    scatter_of[slots[slots[:, 1] >= 0, 1]] = seat_z
    return scatter_of


def envelope(blocks, n_unknown: int) -> tuple:
    """The band half-width kl (at least 1) and the LU envelope ``reach`` (n_unknown,) of
    a matrix that couples the DOFs of each row of every block (m, p) of ``blocks``
    (known DOFs, >= n_unknown, ignored): ``DofMap.kl`` and ``DofMap.reach``."""
    first = np.arange(n_unknown)               # leftmost unknown each unknown couples to
    for b in blocks:
        b = np.where(b < n_unknown, b, -1)
        for row in b:
            row = row[row >= 0]
            if len(row):
                first[row] = np.minimum(first[row], row.min())
    reach = np.arange(n_unknown)
    for i in range(n_unknown):
        reach[first[i]:i] = np.maximum(reach[first[i]:i], i)
    return max(int(np.max(np.arange(n_unknown) - first)), 1), reach


class BandedAssembler:
    """Scatter element blocks into the residual (all DOFs), the unknown–unknown band and
    the dense unknown–known coupling. The band is LAPACK's general band storage
    (ldab = kl + ku + 1 rows, A[i, j] in row ku + i − j of column j, column-major) held
    as an (n, ldab) C array: ``band.T`` is the usual (ldab, n) view. LAPACK's pivoted LU
    needs kl more rows on top (``solver.lapack_band``)."""

    def __init__(self, dofs: DofMap):
        self.dofs = dofs
        self.n = dofs.n_unknown
        self.kl = self.ku = dofs.kl
        self.ldab = self.kl + self.ku + 1
        # the known DOFs a tangent couples to: all but the clamp slots, numbered last
        # (``number_dofs``), whose entries go to the seat's DOFs (``DofMap.scatter_of``)
        n_slots = 0 if dofs.clamp_slots is None else int(np.sum(dofs.clamp_slots >= 0))
        self.n_known = dofs.n_all - dofs.n_unknown - n_slots
        self._targets = {}

    def targets(self, dofs: np.ndarray) -> np.ndarray:
        """``scatter_targets`` of blocks on ``dofs`` (m, p), cached by their DOFs; a clamp
        slot's entries go to the seat's DOF (``DofMap.scatter_of``)."""
        key = (dofs.shape, dofs.tobytes())
        found = self._targets.get(key)
        if found is None:
            found = self._targets[key] = scatter_targets(self.dofs.scatter_of[dofs], self.n,
                                                         self.kl, self.ku, self.n_known)
        return found

    def assemble(self, blocks):
        """blocks: list of (dofs (m, p) int, f (m, p), K (m, p, p)).
        Returns R (n_all,), band (ldab, n) (a view of the column-major storage),
        K_uk (n, n_known), K_ku (n_known, n), K_kk."""
        n, nk, ldab = self.n, self.n_known, self.ldab
        R = np.zeros(self.dofs.n_all)
        buf = np.zeros(n * ldab + 2 * n * nk + nk * nk)
        for dofs, f, K in blocks:
            _scatter_mapped(dofs, f, K, self.targets(dofs), R, buf, True)
        band = buf[:n * ldab].reshape(n, ldab)
        K_uk = buf[n * ldab:n * (ldab + nk)].reshape(n, nk)
        K_ku = buf[n * (ldab + nk):n * (ldab + 2 * nk)].reshape(nk, n)
        K_kk = buf[n * (ldab + 2 * nk):].reshape(nk, nk)
        return R, band.T, K_uk, K_ku, K_kk


def scatter_targets(dofs: np.ndarray, n: int, kl: int, ku: int, nk: int) -> np.ndarray:
    """Where each entry of element blocks on ``dofs`` (m, p) goes in the flat matrix
    buffer of ``assemble_system`` = [band (n, kl+ku+1) | K_uk (n, nk) | K_ku (nk, n) |
    K_kk (nk, nk)], all C order: (m, p, p) indices."""
    i, j = dofs[:, :, None], dofs[:, None, :]
    ldab = kl + ku + 1
    band = n * ldab
    return np.where(i < n, np.where(j < n, j * ldab + ku + i - j, band + i * nk + j - n),
                    np.where(j < n, band + n * nk + (i - n) * n + j,
                             band + 2 * n * nk + (i - n) * nk + j - n)).astype(np.int64)


@kernel
def _scatter_mapped(dofs, f, K, targets, R, buf, with_tangent):
    """Add element blocks f (m, p) into R and K (m, p, p) into the flat matrix buffer at
    their ``scatter_targets`` (the tangent only if ``with_tangent``)."""
    m, p = dofs.shape
    for e in range(m):
        for a in range(p):
            R[dofs[e, a]] += f[e, a]
    if with_tangent:
        for e in range(m):
            for a in range(p):
                for b in range(p):
                    buf[uint64(targets[e, a, b])] += K[e, a, b]


@callee
def _scatter_active(dofs, f, K, active, targets, R, buf):
    """Add the forces f (m, p) of all contacts into R and the tangents K (n_a, p, p) of
    the closed ones (``active`` (n_a,), none without a tangent) into the matrix buffer."""
    m, p = dofs.shape
    for e in range(m):
        for a in range(p):
            R[dofs[e, a]] += f[e, a]
    for k in range(K.shape[0]):
        e = active[k]
        for a in range(p):
            for b in range(p):
                buf[uint64(targets[e, a, b])] += K[k, a, b]


@callee
def _gather(u, dofs):
    """u[dofs] for a (m, p) index array."""
    m, p = dofs.shape
    out = np.empty((m, p))
    for e in range(m):
        for a in range(p):
            out[e, a] = u[dofs[e, a]]
    return out


def _beam_leaf_forces(leaves, u, v, beta_d, c_factor, with_tangent):
    U = _gather(u, leaves.dofs)
    V = _gather(v, leaves.dofs)
    return corotational(leaves.X0a, leaves.X0b, U[:, :3], U[:, 3:], leaves.EA, leaves.kb,
                        V[:, :3], V[:, 3:], beta_d, c_factor, with_tangent)


def _modal_leaf_forces(leaves, u, v, beta_d, c_factor, with_tangent):
    return corotated_halves(leaves.X0, leaves.n_node, leaves.n_q, _gather(u, leaves.dofs),
                            leaves.K, leaves.H, leaves.offset, leaves.second_order,
                            _gather(v, leaves.dofs), beta_d, c_factor)


def leaf_forces(leaves, u, v, beta_d, c_factor, with_tangent):
    """Element forces (m, p), tangents (m, p, p) and the local results (``local``,
    ``length`` of ``records.Evaluation``) of the leaves at (u, v) (n_all,): the beam
    elements (``records.BeamLeaves``, ``beam.corotational``) or the Craig–Bampton
    half-bodies (``records.ModalLeaves``, ``solid.corotated.corotated_halves``). In
    compiled code numba picks the structure's own by the type of ``leaves``."""
    forces = _beam_leaf_forces if isinstance(leaves, BeamLeaves) else _modal_leaf_forces
    return forces(leaves, u, v, beta_d, c_factor, with_tangent)


@overload(leaf_forces, inline="always")
def _leaf_forces(leaves, u, v, beta_d, c_factor, with_tangent):
    kind = getattr(leaves, "instance_class", None)
    return {BeamLeaves: _beam_leaf_forces, ModalLeaves: _modal_leaf_forces}.get(kind)


@callee
def fill_clamp(u, v, clamp):
    """Set the clamp nodes' x and z slots of u and v (n_all,) in place from the seat's x,
    z and rotation θ (counter-clockwise): the rigid clamp turned by θ about the seat point,
    Δ = (R(θ) − I)·arm, and its rate θ̇·R'(θ)·arm."""
    ix, iz, it = clamp.seat[0], clamp.seat[1], clamp.seat[2]
    c, s = np.cos(u[it]), np.sin(u[it])
    w = v[it]
    for k in range(clamp.slots.shape[0]):
        rx, rz = clamp.arm[k, 0], clamp.arm[k, 1]
        sx, sz = clamp.slots[k, 0], clamp.slots[k, 1]
        u[sx] = u[ix] + (c - 1.0) * rx - s * rz
        v[sx] = v[ix] - w * (s * rx + c * rz)
        if sz >= 0:                      # not a centre bolt's (x only)
            u[sz] = u[iz] + s * rx + (c - 1.0) * rz
            v[sz] = v[iz] + w * (c * rx - s * rz)


@callee
def fold_clamp(R, clamp):
    """Move the forces in the clamp nodes' x and z slots of R (n_all,) to the seat's x
    and z (in place): the clamp is rigid, its slots are the seat's."""
    ix, iz = clamp.seat[0], clamp.seat[1]
    for k in range(clamp.slots.shape[0]):
        sx, sz = clamp.slots[k, 0], clamp.slots[k, 1]
        R[ix] += R[sx]
        R[sx] = 0.0
        if sz >= 0:
            R[iz] += R[sz]
            R[sz] = 0.0


@callee
def bushing_forces(bushings, u, v, c_factor):
    """Forces (m, 6) and tangents (m, 6, 6) of the eye bushings (``records.Bushings``) at
    u, v (n_all,): per DOF pair (frame, eye) a spring rate·(u_eye − u_frame) plus
    damping·(v_eye − v_frame); c_factor = ∂u̇/∂u."""
    m = bushings.dofs.shape[0]
    f = np.zeros((m, 6))
    K = np.zeros((m, 6, 6))
    for e in range(m):
        for j in range(3):
            a, b = bushings.dofs[e, j], bushings.dofs[e, 3 + j]
            force = bushings.rate[e, j] * (u[b] - u[a]) + bushings.damping[e, j] * (v[b] - v[a])
            f[e, j] = -force
            f[e, 3 + j] = force
            k = bushings.rate[e, j] + c_factor * bushings.damping[e, j]
            K[e, j, j] = k
            K[e, 3 + j, 3 + j] = k
            K[e, j, 3 + j] = -k
            K[e, 3 + j, j] = -k
    return f, K


@kernel
def assemble_system(u, v, dt, c_factor, system, history, with_tangent):
    """The whole spring at (u, v): residual and banded tangent of all DOFs in one pass.

    system: ``records.System`` (the leaves, the shackle link (no elements without one),
    the contacts, their laws, the slider); history: ``records.History``, the committed
    friction history. c_factor = ∂u̇/∂u of the integrator (0 quasi-statically). Without
    ``with_tangent`` only the residual is assembled (band and couplings stay zero, and
    cost nothing). The clamp slots of u and v are set from the seat first
    (``fill_clamp``, in place). Returns a ``records.Evaluation``.
    """
    fill_clamp(u, v, system.clamp)
    n, kl, ku, nk = system.n, system.kl, system.ku, system.n_known
    beta_d, law = system.beta_d, system.law
    n_all = u.shape[0]
    R = np.zeros(n_all)
    m = n if with_tangent else 0
    ldab = kl + ku + 1
    buf = np.zeros(m * ldab + 2 * m * nk + (nk * nk if with_tangent else 0))
    band = buf[:m * ldab].reshape((m, ldab))
    K_uk = buf[m * ldab:m * (ldab + nk)].reshape((m, nk))
    K_ku = buf[m * (ldab + nk):m * (ldab + 2 * nk)].reshape((nk if with_tangent else 0, m))
    K_kk = buf[m * (ldab + 2 * nk):].reshape((nk, nk) if with_tangent else (0, 0))
    leaves = system.leaves
    f_e, K_e, local, length = leaf_forces(leaves, u, v, beta_d, c_factor, with_tangent)
    _scatter_mapped(leaves.dofs, f_e, K_e, leaves.targets, R, buf, with_tangent)
    link = system.link
    pin_ft, pin_S, pin_stick, pin_N = np.zeros(2), np.zeros(2), np.ones(2, dtype=np.bool_), np.zeros(2)
    if link.dofs.shape[0] > 0:
        Ul = _gather(u, link.dofs)
        still = np.zeros_like(Ul)           # the link is undamped (the leaves' signature)
        f_l, K_l, _, _ = corotational(link.X0a, link.X0b, Ul[:, :3], Ul[:, 3:], link.EA, link.kb,
                                      still[:, :3], still[:, 3:], 0.0, 0.0, with_tangent)
        _scatter_mapped(link.dofs, f_l, K_l, link.targets, R, buf, with_tangent)
        if system.pin_radius > 0.0:
            pins = history.slider
            f_p, K_p, pin_ft, pin_S, pin_stick, pin_N = shackle_pins(
                Ul[0], link.X0a[0], link.X0b[0], link.EA[0], pins[3:5], pins[5:7], pins[7:9] > 0.5,
                system.slider_mu_s, system.slider_mu_d, system.friction_code, law.stick_stiffness,
                dt, law.stiction_velocity, law.transition_velocity, system.pin_radius)
            _scatter_mapped(link.dofs, f_p.reshape((1, 6)), K_p.reshape((1, 6, 6)), link.targets, R,
                            buf, with_tangent)
    bushings = system.bushings
    if bushings.dofs.shape[0] > 0:
        f_b, K_b = bushing_forces(bushings, u, v, c_factor)
        _scatter_mapped(bushings.dofs, f_b, K_b, bushings.targets, R, buf, with_tangent)
    c = system.contact
    fc, Kc, _, active, gap, Fn, S, ft, stick, xi = _contact_kernel(
        c.X0, _gather(u, c.dofs), _gather(v, c.dofs), c.offset, c.side, c.arc0, c.len0,
        law.stiffness, law.exponent, law.linear_stiffness, law.damping, law.damping_ramp,
        history.f, history.S, history.stick, system.mu_s, system.mu_d, system.friction_code,
        law.stick_stiffness, law.stiction_velocity, law.transition_velocity, dt, c_factor,
        with_tangent)
    _scatter_active(c.dofs, fc, Kc, active, c.targets, R, buf)
    if system.clamp.bolt.shape[0] > 0:
        f_u, K_u = u_bolt_forces(system.clamp, u)
        _scatter_mapped(system.clamp.bolt.reshape((1, 2)), f_u, K_u, system.clamp.bolt_targets, R,
                        buf, with_tangent)
    s_ft, s_S, s_stick, s_N = 0.0, 0.0, True, 0.0
    sdofs, sslider = system.slider.dofs, history.slider
    if sdofs.shape[0] > 0:
        rx, rz = sdofs[0], sdofs[1]
        fs, Ks, s_ft, s_S, s_stick, s_N = joints_slider(
            u[rx], u[rz], sslider[0], sslider[1], sslider[2] > 0.5, system.slider_mu_s,
            system.slider_mu_d, system.friction_code, law.stick_stiffness, dt,
            law.stiction_velocity, law.transition_velocity, v[rz], beta_d, c_factor,
            system.slider.penalty)
        _scatter_mapped(sdofs.reshape(1, 2), fs.reshape(1, 2), Ks.reshape(1, 2, 2),
                        system.slider.targets, R, buf, with_tangent)
    fold_clamp(R, system.clamp)
    return Evaluation(R, band, K_uk, K_ku, K_kk, local, length, f_e, gap, Fn, S, ft, stick, xi,
                      s_ft, s_S, s_stick, s_N, pin_ft, pin_S, pin_stick, pin_N)
