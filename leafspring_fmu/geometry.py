"""Free (unloaded, nested) shape of the spring: neutral lines, nodes, elements, pads and
the contact and joint topology.

Conventions (docs/specification.md §2): planar x–z, x forward (towards the front eye), z up.
The main leaf's neutral line is flat over the clamp (|x| <= c/2) at z = -camber and
parabolic outside it, reaching z = 0 at the eye centres (the main leaf ends):

    z1(u) = -camber + camber * ((u - c/2) / (L - c/2))**2,   u = |x| >= c/2.

Every lower leaf's neutral line is parallel to it, offset along the unit normal by the
stack height H_k. Each half-leaf is a chain of elements from the clamp edge (node 0,
tied to the seat) to its end. Leaves below the main leaf carry a pad at their ends that
fills the gap to the leaf above, so that in the free shape the pads just touch.
The eye centre is taken on the main leaf's neutral line at its end (no eye offset).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .design import Design

GAUSS_POINTS, GAUSS_WEIGHTS = np.polynomial.legendre.leggauss(8)
GAUSS_POINTS = 0.5 * (GAUSS_POINTS + 1.0)       # on [0, 1]
GAUSS_WEIGHTS = 0.5 * GAUSS_WEIGHTS


@dataclass(frozen=True)
class Mesh:
    """Nodes, elements and topology of the free shape (SI)."""
    X0: np.ndarray            # (n_node, 2) free-shape positions
    normal0: np.ndarray       # (n_node, 2) unit normal of the leaf (pointing up)
    thickness: np.ndarray     # (n_node,) leaf thickness at the node
    node_leaf: np.ndarray     # (n_node,) leaf index, 0 = main leaf
    node_side: np.ndarray     # (n_node,) +1 front half, -1 rear half
    conn: np.ndarray          # (n_elem, 2) node indices, from the clamp outwards
    elem_leaf: np.ndarray     # (n_elem,)
    elem_side: np.ndarray     # (n_elem,)
    EA: np.ndarray            # (n_elem,) effective axial stiffness (N)
    kb: np.ndarray            # (n_elem, 2, 2) bending stiffness, local end rotations -> end moments
    mass_node: np.ndarray     # (n_node,) lumped translational mass (kg)
    inertia_node: np.ndarray  # (n_node,) lumped rotary inertia (kg m²)
    clamp_nodes: np.ndarray   # (n_half,) node 0 of every half-leaf
    tip_nodes: np.ndarray     # (n_leaf, 2) end node of [front, rear] half of every leaf
    half_nodes: tuple         # per (leaf, side): node indices from clamp to tip
    half_elems: tuple         # per (leaf, side): element indices from clamp to tip
    # contacts: slave point = pad top of a lower leaf's tip, master = upper leaf's bottom fibre
    contact_slave: np.ndarray     # (n_c,) slave node
    contact_offset0: np.ndarray   # (n_c, 2) slave point offset from its node, free shape
    contact_master_leaf: np.ndarray  # (n_c,)
    contact_side: np.ndarray      # (n_c,)
    contact_elem0: np.ndarray     # (n_c,) initial master element
    contact_xi0: np.ndarray       # (n_c,) initial position on it
    pad_thickness: np.ndarray     # (n_c,)
    fibre_offset0: np.ndarray     # (n_node, 2) bottom-fibre offset of every node, free shape
    fibre_arc0: np.ndarray        # (n_elem,) arc coordinate of the bottom fibre at node a of each element
    fibre_len0: np.ndarray        # (n_elem,) free length of each element's bottom-fibre segment
    front_eye: int
    rear_eye: int

    @property
    def n_node(self) -> int:
        return len(self.X0)

    @property
    def n_elem(self) -> int:
        return len(self.conn)

    @property
    def n_leaf(self) -> int:
        return len(self.tip_nodes)


def _main_leaf_line(camber: float, half_clamp: float, length: float, u: np.ndarray):
    """Main-leaf neutral line z(u) and slope dz/du at horizontal distance u (one side)."""
    span = length - half_clamp
    s = np.clip((u - half_clamp) / span, 0.0, None)
    return -camber + camber * s**2, 2.0 * camber * s / span


def _half_leaf_breakpoints(design: Design, k: int, side: int, half_clamp: float) -> np.ndarray:
    """Horizontal distances that must be nodes of leaf ``k``'s half: clamp edge, taper
    limits, end, and an element centred on the tip of the leaf below (where it touches)."""
    leaf = design.leaves[k]
    length = leaf.length(side)
    h = (length - half_clamp) / design.elements_per_half_leaf
    points = [half_clamp, length]
    if leaf.taper != "none":
        points += [leaf.taper_start, leaf.taper_end]
    if k + 1 < len(design.leaves):
        tip_below = design.leaves[k + 1].length(side)
        points += [tip_below - 0.5 * h, tip_below + 0.5 * h]
    points = np.array(sorted(p for p in points if half_clamp <= p <= length))
    keep = np.concatenate([[True], np.diff(points) > 0.2 * h])
    points = points[keep]
    points[-1] = length
    return points


def _subdivide(points: np.ndarray, n_target: int) -> np.ndarray:
    """Nodes on [points[0], points[-1]] with every breakpoint a node, about n_target elements."""
    h = (points[-1] - points[0]) / n_target
    nodes = [points[:1]]
    for a, b in zip(points[:-1], points[1:]):
        n = max(1, int(round((b - a) / h)))
        nodes.append(np.linspace(a, b, n + 1)[1:])
    return np.concatenate(nodes)


def build_mesh(design: Design) -> Mesh:
    """Mesh the free shape of ``design`` (see the module docstring for the conventions)."""
    geo, mat = design.geometry, design.material
    c2 = geo.clamp_length / 2.0
    main = design.leaves[0]
    thick_c = np.array([lf.thickness_centre for lf in design.leaves])
    stack = np.concatenate([[0.0], np.cumsum(0.5 * (thick_c[:-1] + thick_c[1:]))])  # H_k

    X, N, T, leaf_of, side_of, d_of = [], [], [], [], [], []
    conn, e_leaf, e_side, half_nodes, half_elems = [], [], [], [], []
    EA, kb, m_node_e = [], [], []
    tip_nodes = np.zeros((len(design.leaves), 2), dtype=int)
    for k, leaf in enumerate(design.leaves):
        for si, side in enumerate((1, -1)):
            L1 = main.length(side)
            u_dense = np.linspace(c2, L1, 4001)
            z1, dz1 = _main_leaf_line(geo.camber, c2, L1, u_dense)
            nrm = 1.0 / np.sqrt(1.0 + dz1**2)
            # leaf k = main line - H_k * normal; normal = (-side*dz1, 1) * nrm in (x, z)
            xk = side * u_dense + stack[k] * side * dz1 * nrm
            zk = z1 - stack[k] * nrm
            dk = np.abs(xk)                                  # horizontal distance, increasing
            d_nodes = _subdivide(_half_leaf_breakpoints(design, k, side, c2),
                                 design.elements_per_half_leaf)
            u_nodes = np.interp(d_nodes, dk, u_dense)
            _, dz_n = _main_leaf_line(geo.camber, c2, L1, u_nodes)
            nrm_n = 1.0 / np.sqrt(1.0 + dz_n**2)
            start = len(X)
            pts = np.column_stack([np.interp(d_nodes, dk, xk), np.interp(d_nodes, dk, zk)])
            pts[0] = [side * c2, -geo.camber - stack[k]]     # exact clamp edge
            X.extend(pts)
            N.extend(np.column_stack([-side * dz_n * nrm_n, nrm_n]))
            T.extend(leaf.thickness(d_nodes))
            leaf_of.extend([k] * len(d_nodes))
            side_of.extend([side] * len(d_nodes))
            d_of.extend(d_nodes)
            nodes = np.arange(start, start + len(d_nodes))
            tip_nodes[k, si] = nodes[-1]
            e0 = len(conn)
            for a, b in zip(nodes[:-1], nodes[1:]):
                conn.append((a, b))
                e_leaf.append(k)
                e_side.append(side)
            half_nodes.append(nodes)
            half_elems.append(np.arange(e0, len(conn)))
            # section properties integrated over each element (flexibility formulation)
            da, db = d_nodes[:-1], d_nodes[1:]
            pa, pb = pts[:-1], pts[1:]
            lengths = np.linalg.norm(pb - pa, axis=1)                      # (n_e,)
            dq = da[:, None] + (db - da)[:, None] * GAUSS_POINTS[None, :]   # (n_e, n_gp)
            t_q = leaf.thickness(dq)
            EI_q = mat.youngs_modulus * geo.width * t_q**3 / 12.0
            EA_q = mat.youngs_modulus * geo.width * t_q
            w = GAUSS_WEIGHTS[None, :]
            xi = GAUSS_POINTS[None, :]
            f11 = lengths * np.sum(w * (1 - xi) ** 2 / EI_q, axis=1)
            f22 = lengths * np.sum(w * xi**2 / EI_q, axis=1)
            f12 = -lengths * np.sum(w * (1 - xi) * xi / EI_q, axis=1)
            flex = np.stack([np.stack([f11, f12], -1), np.stack([f12, f22], -1)], -2)
            kb.extend(np.linalg.inv(flex))
            EA.extend(1.0 / np.sum(w / EA_q, axis=1))
            rho_b = mat.density * geo.width
            m_a = rho_b * lengths * np.sum(w * (1 - xi) * t_q, axis=1)
            m_b = rho_b * lengths * np.sum(w * xi * t_q, axis=1)
            m_e = m_a + m_b
            j_e = m_e * lengths**2 / 78.0 + rho_b * lengths * np.sum(w * t_q**3, axis=1) / 12.0
            m_node_e.append((nodes[:-1], nodes[1:], m_a, m_b, 0.5 * j_e))
    X0 = np.array(X)
    n_node = len(X0)
    mass = np.zeros(n_node)
    inertia = np.zeros(n_node)
    for na, nb, m_a, m_b, j_half in m_node_e:
        np.add.at(mass, na, m_a)
        np.add.at(mass, nb, m_b)
        np.add.at(inertia, na, j_half)
        np.add.at(inertia, nb, j_half)
    normal0 = np.array(N)
    thickness = np.array(T)
    conn = np.array(conn, dtype=int)
    fibre_offset0 = -0.5 * thickness[:, None] * normal0
    fa = X0[conn[:, 0]] + fibre_offset0[conn[:, 0]]
    fb = X0[conn[:, 1]] + fibre_offset0[conn[:, 1]]
    fibre_len0 = np.linalg.norm(fb - fa, axis=1)
    fibre_arc0 = np.zeros(len(conn))
    for elems in half_elems:
        fibre_arc0[elems] = np.concatenate([[0.0], np.cumsum(fibre_len0[elems])[:-1]])

    # contacts: pad of leaf k (k >= 1) at its tip against leaf k-1's bottom fibre
    slave, offset, m_leaf, c_side, elem0, xi0, pads = [], [], [], [], [], [], []
    node_leaf = np.array(leaf_of)
    node_side = np.array(side_of)
    for k in range(1, len(design.leaves)):
        for si, side in enumerate((1, -1)):
            tip = tip_nodes[k, si]
            top = X0[tip] + 0.5 * thickness[tip] * normal0[tip]
            elems = half_elems[2 * (k - 1) + si]
            a, b = conn[elems, 0], conn[elems, 1]
            fa_, fb_ = X0[a] + fibre_offset0[a], X0[b] + fibre_offset0[b]
            seg = fb_ - fa_
            xi = np.einsum("ij,ij->i", top - fa_, seg) / np.einsum("ij,ij->i", seg, seg)
            j = int(np.argmin(np.abs(xi - 0.5)))
            tau = seg[j] / np.linalg.norm(seg[j])
            nu_up = side * np.array([-tau[1], tau[0]])
            gap = float(np.dot(fa_[j] - top, nu_up))
            slave.append(tip)
            offset.append((0.5 * thickness[tip] + gap) * normal0[tip])
            pads.append(gap)
            m_leaf.append(k - 1)
            c_side.append(side)
            elem0.append(elems[j])
            xi0.append(xi[j])
    return Mesh(
        X0=X0, normal0=normal0, thickness=thickness, node_leaf=node_leaf, node_side=node_side,
        conn=conn, elem_leaf=np.array(e_leaf), elem_side=np.array(e_side), EA=np.array(EA),
        kb=np.array(kb), mass_node=mass, inertia_node=inertia,
        clamp_nodes=np.array([hn[0] for hn in half_nodes]), tip_nodes=tip_nodes,
        half_nodes=tuple(half_nodes), half_elems=tuple(half_elems),
        contact_slave=np.array(slave, dtype=int), contact_offset0=np.array(offset).reshape(-1, 2),
        contact_master_leaf=np.array(m_leaf, dtype=int), contact_side=np.array(c_side, dtype=int),
        contact_elem0=np.array(elem0, dtype=int), contact_xi0=np.array(xi0),
        pad_thickness=np.array(pads), fibre_offset0=fibre_offset0, fibre_arc0=fibre_arc0,
        fibre_len0=fibre_len0, front_eye=int(tip_nodes[0, 0]), rear_eye=int(tip_nodes[0, 1]))
