"""Normal modes and Craig–Bampton reduction of the solid leaves, with modal stress shapes.

Each leaf is reduced separately (the MSC.ADAMS modal neutral file of the paper):
its generalised coordinates are the in-plane DOFs (u_x, u_z, theta_y) of its dummy parts'
independent nodes (constraint modes: the static response to a unit interface motion with
the other interface DOFs fixed) followed by the amplitudes of the fixed-interface normal
modes below a frequency cut-off. Only modes symmetric about the x–z plane are kept (the
planar spring loads nothing else; the antisymmetric lateral/torsion modes do not couple
with the in-plane interface). Each coordinate carries its nodal displacement and stress
shape, so a reduced solution recovers the 3D displacement and stress fields linearly.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ..design import Design
from . import assembly
from .dummy import RigidTies, dummy_parts, rigid_ties
from .mesh import Resolution, SolidMesh, mesh_design

DEFAULT_CUTOFF_HZ = 2000.0


@dataclass(frozen=True, eq=False)
class Modes:
    """Natural frequencies and mass-normalised mode shapes."""
    frequencies: np.ndarray   # (n_modes,) Hz
    shapes: np.ndarray        # (n_dof, n_modes)


def _inverse(k: sp.spmatrix) -> spla.LinearOperator:
    lu = spla.splu(sp.csc_matrix(k))
    return spla.LinearOperator(k.shape, matvec=lu.solve, dtype=float)


def normal_modes(k: sp.spmatrix, m: sp.spmatrix, n_modes: int,
                 k_inverse: spla.LinearOperator | None = None) -> Modes:
    """The ``n_modes`` lowest modes of (K - w² M) phi = 0, shift-invert Lanczos about 0.

    K must be positive definite (constrained); ``k_inverse`` reuses a factorisation.
    """
    n_modes = min(n_modes, k.shape[0] - 2)
    inv = _inverse(k) if k_inverse is None else k_inverse
    w2, phi = spla.eigsh(k, n_modes, M=m, sigma=0.0, which="LM", OPinv=inv)
    order = np.argsort(w2)
    return Modes(np.sqrt(np.abs(w2[order])) / (2 * np.pi), phi[:, order])


def modes_below(k: sp.spmatrix, m: sp.spmatrix, cutoff_hz: float,
                k_inverse: spla.LinearOperator | None = None, start: int = 16) -> Modes:
    """Every mode below ``cutoff_hz`` (Hz): asks for twice as many until one lies above."""
    inv = _inverse(k) if k_inverse is None else k_inverse
    n = start
    while True:
        modes = normal_modes(k, m, n, inv)
        if modes.frequencies[-1] > cutoff_hz or n >= k.shape[0] - 2:
            keep = modes.frequencies <= cutoff_hz
            return Modes(modes.frequencies[keep], modes.shapes[:, keep])
        n *= 2


@dataclass(frozen=True, eq=False)
class CraigBampton:
    """Craig–Bampton basis of one body: q = [boundary DOFs, fixed-interface amplitudes]."""
    basis: np.ndarray         # (n_dof, n_boundary + n_modes)
    stiffness: np.ndarray     # (n_q, n_q) N/m, N/rad, ...
    mass: np.ndarray          # (n_q, n_q)
    frequencies: np.ndarray   # (n_modes,) fixed-interface natural frequencies (Hz)


def craig_bampton(k: sp.spmatrix, m: sp.spmatrix, boundary: np.ndarray, cutoff_hz: float,
                  keep=None) -> CraigBampton:
    """Reduce (K, M) to the ``boundary`` DOFs plus fixed-interface modes below ``cutoff_hz``.

    ``keep(shapes) -> bool mask`` may drop fixed-interface modes (columns of the full-DOF
    ``shapes`` with zero boundary rows).
    """
    k, m = sp.csr_matrix(k), sp.csr_matrix(m)
    n = k.shape[0]
    interior = np.setdiff1d(np.arange(n), boundary)
    k_ii, m_ii = k[interior][:, interior], m[interior][:, interior]
    lu = spla.splu(sp.csc_matrix(k_ii))
    inv = spla.LinearOperator(k_ii.shape, matvec=lu.solve, dtype=float)
    nb = len(boundary)
    basis_c = np.zeros((n, nb))
    basis_c[boundary, np.arange(nb)] = 1.0
    basis_c[interior] = -lu.solve(k[interior][:, boundary].toarray())         # constraint modes
    modes = modes_below(k_ii, m_ii, cutoff_hz, inv)
    basis_n = np.zeros((n, len(modes.frequencies)))
    basis_n[interior] = modes.shapes
    mask = np.ones(basis_n.shape[1], bool) if keep is None else keep(basis_n)
    basis = np.hstack([basis_c, basis_n[:, mask]])
    k_r, m_r = basis.T @ (k @ basis), basis.T @ (m @ basis)
    return CraigBampton(basis, 0.5 * (k_r + k_r.T), 0.5 * (m_r + m_r.T),
                        modes.frequencies[mask])


@dataclass(frozen=True, eq=False)
class ReducedLeaf:
    """One leaf as a reduced flexible body (the modal neutral file's content).

    Coordinates ``q`` (n_q,): (u_x, u_z, theta_y) of each interface node in the order of
    ``interface_names`` (m, m, rad; theta_y right-handed about +y), then the amplitudes of
    the fixed-interface modes (mass-normalised, kg^0.5·m).
    """
    leaf: int                       # 0 = main leaf
    interface_names: tuple[str, ...]
    interface_positions: np.ndarray  # (n_interface, 2) x, z in the free shape (m)
    stiffness: np.ndarray           # (n_q, n_q)
    mass: np.ndarray                # (n_q, n_q)
    frequencies: np.ndarray         # (n_modes,) fixed-interface natural frequencies (Hz)
    nodes: np.ndarray               # (n_leaf_nodes,) global node indices of the leaf
    displacement: np.ndarray        # (n_q, n_leaf_nodes, 3) m per unit q
    stress: np.ndarray              # (n_q, n_leaf_nodes, 6) Pa per unit q, Voigt order

    @property
    def n_interface(self) -> int:
        return len(self.interface_names)


@dataclass(frozen=True, eq=False)
class SolidModel:
    """The full (unreduced) solid spring in the RBE2 coordinates q of :class:`RigidTies`."""
    mesh: SolidMesh
    parts: tuple
    ties: RigidTies
    stiffness: sp.csr_matrix        # (n_q, n_q)
    mass: sp.csr_matrix             # (n_q, n_q)
    stress: sp.csr_matrix           # (6 n_nodes, n_q) nodal stresses from q


def solid_model(design: Design, resolution: str | Resolution = "coarse",
                station_spacing: float | None = None) -> SolidModel:
    """Mesh, assemble and tie the leaves of ``design`` (with contact stations
    ``station_spacing`` (m) apart, ``dummy.contact_stations``; None: the paper's parts)."""
    mesh = mesh_design(design, resolution)
    elements = assembly.element_matrices(mesh, design.material)
    parts = dummy_parts(design, mesh, station_spacing)
    ties = rigid_ties(mesh, parts)
    t = ties.transformation
    k = t.T @ assembly.stiffness(mesh, elements) @ t
    m = t.T @ assembly.mass(mesh, design.material) @ t
    tied = np.full(mesh.n_nodes, -1)
    for i, p in enumerate(parts):
        tied[p.nodes] = i
    owner = tied[mesh.elements]                                               # (n_elem, 8)
    rigid = (owner[:, 0] >= 0) & (owner == owner[:, :1]).all(axis=1)          # all in one part
    stress = assembly.nodal_stress(mesh, elements, ~rigid) @ t
    return SolidModel(mesh, parts, ties, sp.csr_matrix(k), sp.csr_matrix(m), sp.csr_matrix(stress))


def in_plane(model: SolidModel, shapes: np.ndarray) -> np.ndarray:
    """Mask ``(n_shapes,)``: shapes ``(n_q, n_shapes)`` symmetric about the x–z plane."""
    u = (model.ties.transformation @ shapes).reshape(model.mesh.n_nodes, 3, -1)
    mirrored = u[model.mesh.mirror()] * np.array([1.0, -1.0, 1.0])[None, :, None]
    return np.linalg.norm(u - mirrored, axis=(0, 1)) < np.linalg.norm(u, axis=(0, 1))


def leaf_coordinates(model: SolidModel, leaf: int) -> tuple[np.ndarray, np.ndarray]:
    """q indices of leaf ``leaf``: (interface DOFs (n_interface * 3,), all of the leaf's)."""
    lm = model.mesh.leaves[leaf]
    owned = np.zeros(3 * model.mesh.n_nodes, bool)
    owned[3 * lm.first_node: 3 * (lm.first_node + lm.n_nodes)] = True
    parts = [i for i, p in enumerate(model.parts) if p.leaf == leaf]
    interface = model.ties.part_dofs[parts].ravel()
    retained = np.flatnonzero(owned[model.ties.retained])
    return interface, np.concatenate([retained, interface])


def reduce_leaf(model: SolidModel, leaf: int, cutoff_hz: float) -> ReducedLeaf:
    """Craig–Bampton reduction of one leaf with displacement and stress shapes."""
    interface, dofs = leaf_coordinates(model, leaf)
    local_boundary = np.arange(len(dofs) - len(interface), len(dofs))
    k = model.stiffness[dofs][:, dofs]
    m = model.mass[dofs][:, dofs]

    def keep(shapes):
        full = np.zeros((model.stiffness.shape[0], shapes.shape[1]))
        full[dofs] = shapes
        return in_plane(model, full)

    cb = craig_bampton(k, m, local_boundary, cutoff_hz, keep)
    lm = model.mesh.leaves[leaf]
    nodes = lm.nodes.ravel()
    full = np.zeros((model.stiffness.shape[0], cb.basis.shape[1]))
    full[dofs] = cb.basis
    u = (model.ties.transformation @ full).reshape(model.mesh.n_nodes, 3, -1)[nodes]
    s = (model.stress @ full).reshape(model.mesh.n_nodes, 6, -1)[nodes]
    parts = [p for p in model.parts if p.leaf == leaf]
    return ReducedLeaf(leaf, tuple(p.name for p in parts), np.array([p.position for p in parts]),
                       cb.stiffness, cb.mass, cb.frequencies, nodes,
                       np.ascontiguousarray(u.transpose(2, 0, 1)),
                       np.ascontiguousarray(s.transpose(2, 0, 1)))


@dataclass(frozen=True, eq=False)
class ReducedSpring:
    """All leaves reduced, with the mesh they came from."""
    design_hash: str
    resolution: Resolution
    cutoff_hz: float
    coordinates: np.ndarray         # (n_nodes, 3) m
    elements: np.ndarray            # (n_elem, 8)
    element_leaf: np.ndarray        # (n_elem,)
    leaves: tuple[ReducedLeaf, ...]
    seconds: float                  # wall time of meshing, assembly and reduction (s)
    station_spacing: float | None = None   # m, of its contact stations (None: none)

    def recover(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Nodal displacement (m, (n_nodes, 3)) and stress (Pa, (n_nodes, 6)) from the
        leaves' coordinates stacked in leaf order, ``(sum n_q,)``."""
        u = np.zeros((len(self.coordinates), 3))
        s = np.zeros((len(self.coordinates), 6))
        start = 0
        for leaf in self.leaves:
            q_leaf = q[start:start + len(leaf.stiffness)]
            u[leaf.nodes] = np.tensordot(q_leaf, leaf.displacement, axes=1)
            s[leaf.nodes] = np.tensordot(q_leaf, leaf.stress, axes=1)
            start += len(leaf.stiffness)
        return u, s


def reduce_spring(design: Design, resolution: str | Resolution = "coarse",
                  cutoff_hz: float = DEFAULT_CUTOFF_HZ, design_hash: str = "",
                  progress: bool = False, station_spacing: float | None = None) -> ReducedSpring:
    """Mesh, assemble and Craig–Bampton-reduce every leaf of ``design`` (``progress``: a
    tqdm bar over the leaves; ``station_spacing`` as ``solid_model``)."""
    from tqdm import tqdm
    start = time.perf_counter()
    model = solid_model(design, resolution, station_spacing)
    leaves = tuple(reduce_leaf(model, k, cutoff_hz)
                   for k in tqdm(range(len(design.leaves)), desc="Craig-Bampton", unit="leaf",
                                 disable=not progress))
    mesh = model.mesh
    return ReducedSpring(design_hash, mesh.resolution, float(cutoff_hz), mesh.coordinates,
                         mesh.elements, mesh.element_leaf, leaves, time.perf_counter() - start,
                         None if station_spacing is None else float(station_spacing))
