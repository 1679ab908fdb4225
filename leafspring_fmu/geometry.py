"""Free (unloaded, nested) shape of the spring: neutral lines, nodes, elements, pads and
the contact and joint topology.

Conventions (docs/specification.md §2): planar x–z, x forward (towards the front eye), z up.
The main leaf's neutral line is flat over the clamp (|x| <= c/2) at z = -camber and
parabolic outside it, reaching z = 0 at the eye centres (the main leaf ends):

    z1(u) = -camber + camber * ((u - c/2) / (L - c/2))**2,   u = |x| >= c/2.

Every lower leaf's neutral line is parallel to it, offset along the unit normal by the
stack height H_k. Each half-leaf is a chain of elements from the clamp edge (node 0,
tied to the seat) to its end; with the U-bolt clamp (``mounting.clamp = "u_bolt"``) it
starts at the centre bolt instead (x = 0, the node shared by the leaf's two halves), with
``elements_per_half_clamp`` elements over the clamp before the clamp edge. Leaves below
the main leaf carry a pad at their ends that fills the gap to the leaf above, so that in
the free shape the pads just touch.
The eye centre is taken on the main leaf's neutral line at its end (no eye offset).

Contacts (docs/specification.md §4.2): every node of a lower leaf's half outside the
clamp is a slave against the bottom fibre of the leaf above — its top fibre, and at its
tip the pad top. Along a common normal of the parallel lines the free gap between the
two fibres is g0 = H_k − H_{k−1} − (t_{k−1} + t_k)/2 (zero where the leaves lie on each
other, the taper's opening elsewhere, zero at a pad by construction); each slave point
is offset along its node's normal so that its gap to the straight master segment is g0
in the free shape (the chord of a curved fibre would otherwise add its sagitta, up to
0.2 mm, as clearance or penetration). Master: the element the slave lies over, with the
neighbour it is nearer as a second candidate segment where the slip over the design's
travel can bring it there (``slip_bound``; ``contact._contact_kernel`` picks the
segment); beyond the window the segment is extended. With the U-bolt clamp the lower
leaves' nodes inside the clamp are slaves too, and the clamp adds two rigid masters that
move and turn with the seat: the top plate's bottom face (slaves: the main leaf's top
fibre nodes inside the clamp) and the seat pad's top face (slaves: the lowest leaf's
bottom fibre nodes inside the clamp), both flat over |x| <= c/2 and just touching in
the free shape. Their master points are given relative to the seat point (the kernel's
node of a clamp body, ``Mesh.contact_clamp``).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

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
    clamp_nodes: np.ndarray   # (n_half,) node 0 of every half-leaf (rigid clamp; U-bolt clamp: empty)
    tip_nodes: np.ndarray     # (n_leaf, 2) end node of [front, rear] half of every leaf
    half_nodes: tuple         # per (leaf, side): node indices from clamp (U-bolt: centre) to tip
    half_elems: tuple         # per (leaf, side): element indices from clamp (U-bolt: centre) to tip
    # contacts: slave point = a lower leaf's top fibre (pad top at its tip) at a node,
    # master = up to two segments of the upper leaf's bottom fibre (module docstring)
    contact_row: np.ndarray       # (n_leaf_c,) the interleaf contact's row in ``leaf_gaps``
                                  # (along each half-leaf); the clamp bodies' contacts come last
    contact_slave: np.ndarray     # (n_c,) slave node
    contact_offset0: np.ndarray   # (n_c, 2) slave point offset from its node, free shape
    contact_nodes: np.ndarray     # (n_c, 4) slave, master a, b, c (c = b: one segment;
                                  # -1: the clamp body of ``contact_clamp``)
    contact_elems: np.ndarray     # (n_c, 2) master elements a–b, b–c (equal: one segment; -1: a clamp body)
    contact_master_leaf: np.ndarray  # (n_c,) leaf above (0 = main; -1 the top plate, n_leaf the seat pad)
    contact_side: np.ndarray      # (n_c,)
    contact_pad: np.ndarray       # (n_c,) bool: the slave point is the tip pad's top
    contact_gap0: np.ndarray      # (n_c,) free gap g0 (m)
    pad_thickness: np.ndarray     # (n_c,) pad height above the top fibre (m, 0 off the tip)
    pad_outside: np.ndarray       # (n_c,) how far a pad lies beyond the end of the leaf above (m, <= 0 inside)
    contact_clamp: np.ndarray     # (n_c,) master: 0 the leaf above, 1 the top plate, 2 the seat pad
    contact_X0: np.ndarray        # (n_c, 4, 2) free positions of the kernel's four points' nodes
                                  # (a clamp body's: the seat point)
    contact_point_offset0: np.ndarray  # (n_c, 4, 2) the points' offsets from those nodes
    contact_arc0: np.ndarray      # (n_c, 2) master arc coordinate at the start of each segment (m)
    contact_len0: np.ndarray      # (n_c, 2) free length of each master segment (0: one segment)
    seat_point0: np.ndarray       # (2,) the seat point: x = 0 on the lowest leaf's bottom fibre
    centre_nodes: np.ndarray      # (n_leaf,) the centre-bolt node of every leaf (U-bolt clamp; else empty)
    clamp_edge_elems: np.ndarray  # (n_half,) the first element outside the clamp of every half-leaf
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


def _half_leaf_breakpoints(design, k: int, side: int, half_clamp: float) -> np.ndarray:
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


def build_mesh(design) -> Mesh:
    """Mesh the free shape of ``design`` (see the module docstring for the conventions)."""
    geo, mat = design.geometry, design.material
    c2 = geo.clamp_length / 2.0
    main = design.leaves[0]
    thick_c = np.array([lf.thickness_centre for lf in design.leaves])
    stack = np.concatenate([[0.0], np.cumsum(0.5 * (thick_c[:-1] + thick_c[1:]))])  # H_k

    u_bolt = design.mounting.clamp == "u_bolt"
    n_in = design.elements_per_half_clamp if u_bolt else 0     # elements inside the clamp
    X, N, T, leaf_of, side_of, d_of, u_of = [], [], [], [], [], [], []
    centre_nodes = []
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
            d_nodes = np.concatenate([np.linspace(0.0, c2, n_in + 1)[:-1],
                                      _subdivide(_half_leaf_breakpoints(design, k, side, c2),
                                                 design.elements_per_half_leaf)])
            inside = d_nodes < c2                            # flat: u = d, on the offset line
            u_nodes = np.where(inside, d_nodes, np.interp(d_nodes, dk, u_dense))
            _, dz_n = _main_leaf_line(geo.camber, c2, L1, u_nodes)
            nrm_n = 1.0 / np.sqrt(1.0 + dz_n**2)
            pts = np.column_stack([np.where(inside, side * d_nodes, np.interp(d_nodes, dk, xk)),
                                   np.where(inside, -geo.camber - stack[k], np.interp(d_nodes, dk, zk))])
            pts[n_in] = [side * c2, -geo.camber - stack[k]]  # exact clamp edge
            shared = 1 if (u_bolt and side < 0) else 0       # the rear half starts at the front's centre node
            start = len(X)
            X.extend(pts[shared:])
            N.extend(np.column_stack([-side * dz_n * nrm_n, nrm_n])[shared:])
            T.extend(leaf.thickness(d_nodes)[shared:])
            leaf_of.extend([k] * (len(d_nodes) - shared))
            side_of.extend([side] * (len(d_nodes) - shared))
            d_of.extend(d_nodes[shared:])
            u_of.extend(u_nodes[shared:])
            nodes = np.arange(start - shared, start + len(d_nodes) - shared)
            if shared:
                nodes[0] = centre_nodes[k]
            elif u_bolt:
                centre_nodes.append(start)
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

    node_leaf = np.array(leaf_of)
    node_side = np.array(side_of)
    lowest = len(design.leaves) - 1
    seat_point0 = np.array([0.0, -geo.camber - stack[lowest] - 0.5 * thick_c[lowest]])
    contacts = _contacts(design, np.array(d_of), np.array(u_of), stack, X0, normal0, thickness,
                         conn, fibre_offset0, fibre_len0, fibre_arc0, half_nodes, half_elems,
                         n_in, seat_point0)
    return Mesh(
        X0=X0, normal0=normal0, thickness=thickness, node_leaf=node_leaf, node_side=node_side,
        conn=conn, elem_leaf=np.array(e_leaf), elem_side=np.array(e_side), EA=np.array(EA),
        kb=np.array(kb), mass_node=mass, inertia_node=inertia,
        clamp_nodes=np.array([] if u_bolt else [hn[0] for hn in half_nodes], dtype=int),
        tip_nodes=tip_nodes, seat_point0=seat_point0, centre_nodes=np.array(centre_nodes, dtype=int),
        clamp_edge_elems=np.array([elems[n_in] for elems in half_elems]),
        half_nodes=tuple(half_nodes), half_elems=tuple(half_elems),
        **contacts, fibre_offset0=fibre_offset0, fibre_arc0=fibre_arc0,
        fibre_len0=fibre_len0, front_eye=int(tip_nodes[0, 0]), rear_eye=int(tip_nodes[0, 1]))


SLOPE_SWING = 3.0         # Δθ(s) ≤ SLOPE_SWING·travel·s/a²: a cantilever's slope change at s
                          # for a tip travel (3 for a uniform beam, 2 for uniform strength)


def slip_bound(design, d, thickness_pair):
    """The largest slip (m) between neighbouring leaves at horizontal distances d (m) over
    the whole travel (rebound to jounce limit): the fibres lie (t_{k−1} + t_k)/2 =
    ``thickness_pair`` apart and turn by Δθ(s) ≤ SLOPE_SWING·travel·s/a² (s = d − c/2,
    a = the main leaf's half length beyond the clamp)."""
    c2 = design.geometry.clamp_length / 2.0
    a = min(design.leaves[0].length(side) for side in (1, -1)) - c2
    travel = design.jounce_limit + design.rebound_limit
    return thickness_pair * SLOPE_SWING * travel * np.clip(d - c2, 0.0, None) / a**2


def _contacts(design, d_of, u_of, stack, X0, normal0, thickness, conn, fibre_offset0, fibre_len0,
              fibre_arc0, half_nodes, half_elems, n_in, seat_point0) -> dict:
    """The contact fields of ``Mesh`` (module docstring): d_of, u_of (n_node,) horizontal
    distance and main-line coordinate of every node, stack (n_leaf,) H_k, n_in the
    elements of a half-leaf inside the clamp (0: the rigid clamp)."""
    geo = design.geometry
    c2 = geo.clamp_length / 2.0
    main = design.leaves[0]
    out = {key: [] for key in ("slave", "offset", "nodes", "elems", "master", "side", "pad",
                               "gap0", "pad_thickness", "outside")}
    for k in range(1, len(design.leaves)):
        upper, lower = design.leaves[k - 1], design.leaves[k]
        for si, side in enumerate((1, -1)):
            elems = half_elems[2 * (k - 1) + si]
            a, b = conn[elems, 0], conn[elems, 1]
            fa, fb = X0[a] + fibre_offset0[a], X0[b] + fibre_offset0[b]
            seg = fb - fa                                              # (n_e, 2)
            seg_len2 = np.einsum("ij,ij->i", seg, seg)
            # outside the clamp (rigid clamp); with the U-bolt clamp all, the centre once
            nodes = half_nodes[2 * k + si][0 if (n_in and side > 0) else 1:]
            top = X0[nodes] + 0.5 * thickness[nodes, None] * normal0[nodes]
            xi = (np.einsum("cj,ej->ce", top, seg) - np.einsum("ej,ej->e", fa, seg)[None, :]) / seg_len2
            j = np.argmin(np.abs(xi - 0.5), axis=1)                    # the element it lies over
            xi_j = xi[np.arange(len(nodes)), j]
            tau = seg[j] / np.sqrt(seg_len2[j])[:, None]
            nu = side * np.column_stack([-tau[:, 1], tau[:, 0]])       # upward normal
            g_disc = np.einsum("ij,ij->i", fa[j] - top, nu)
            # the free gap along the common normal: the upper fibre at the same main-line u
            _, dz = _main_leaf_line(geo.camber, c2, main.length(side), u_of[nodes])
            d_up = u_of[nodes] + stack[k - 1] * dz / np.sqrt(1.0 + dz**2)
            gap0 = (stack[k] - stack[k - 1]
                    - 0.5 * (upper.thickness(d_up) + lower.thickness(d_of[nodes])))
            pad = nodes == nodes[-1]
            gap0[pad] = 0.0                                            # the pad fills the gap
            # a second candidate segment where the travel's slip reaches the next one
            reach = slip_bound(design, d_of[nodes], 0.5 * (thickness[nodes] + upper.thickness(d_up)))
            length = np.sqrt(seg_len2[j])
            lo = np.where((xi_j * length < reach) & (j > 0), j - 1, j)
            hi = np.where(((1.0 - xi_j) * length < reach) & (j < len(elems) - 1), j + 1, lo + (lo < j))
            window = np.column_stack([elems[lo], elems[hi]])
            out["slave"].extend(nodes)
            out["offset"].extend((0.5 * thickness[nodes] + g_disc - gap0)[:, None] * normal0[nodes])
            out["nodes"].extend(np.column_stack([nodes, conn[window[:, 0], 0], conn[window[:, 0], 1],
                                                 conn[window[:, 1], 1]]))
            out["elems"].extend(window)
            out["master"].extend([k - 1] * len(nodes))
            out["side"].extend([side] * len(nodes))
            out["pad"].extend(pad)
            out["gap0"].extend(gap0)
            out["pad_thickness"].extend(np.where(pad, g_disc, 0.0))
            # a pad beyond the end of the upper fibre; a leaf whose line would reach past the
            # main leaf's end is built short (its tip at the line's end): that shortfall too
            short = lower.length(side) - abs(X0[nodes[-1], 0])
            out["outside"].extend(np.where(pad, (xi_j - 1.0) * np.sqrt(seg_len2[j]) + short, -np.inf))
    arr = {key: np.array(value) for key, value in out.items()}
    arr["pad"] = arr["pad"].astype(bool)                              # (empty: one leaf)
    # the tip pads first (the contacts of the taper design, numbered as before the contacts
    # along the overlap), then the rest; ``contact_row`` keeps the order along the leaves
    order = np.concatenate([np.flatnonzero(arr["pad"]), np.flatnonzero(~arr["pad"])]).astype(int)
    arr = {key: value[order] for key, value in arr.items()}
    arr["nodes"] = arr["nodes"].astype(int).reshape(-1, 4)
    arr["elems"] = arr["elems"].astype(int).reshape(-1, 2)
    arr["offset"] = arr["offset"].reshape(-1, 2)
    arr["clamp"] = np.zeros(len(order), dtype=int)
    # the kernel's arrays: the points' nodes and offsets, the master segments' arcs
    nodes, e = arr["nodes"], arr["elems"]
    arr["X0"] = X0[nodes]
    arr["point_offset"] = np.concatenate([arr["offset"][:, None], fibre_offset0[nodes[:, 1:]]], axis=1)
    two = e[:, 1] != e[:, 0]
    arr["arc0"] = fibre_arc0[e].reshape(-1, 2)
    arr["len0"] = np.column_stack([fibre_len0[e[:, 0]], np.where(two, fibre_len0[e[:, 1]], 0.0)])
    if n_in:
        clamp = _clamp_body_contacts(design, X0, thickness, half_nodes, n_in, seat_point0)
        arr = {key: np.concatenate([arr[key], clamp[key]]) for key in arr}
    return dict(contact_row=order, contact_slave=arr["slave"].astype(int), contact_offset0=arr["offset"],
                contact_nodes=arr["nodes"], contact_elems=arr["elems"],
                contact_master_leaf=arr["master"].astype(int), contact_side=arr["side"].astype(int),
                contact_pad=arr["pad"].astype(bool), contact_gap0=arr["gap0"].astype(float),
                pad_thickness=arr["pad_thickness"].astype(float),
                pad_outside=arr["outside"].astype(float), contact_clamp=arr["clamp"],
                contact_X0=arr["X0"], contact_point_offset0=arr["point_offset"],
                contact_arc0=arr["arc0"], contact_len0=arr["len0"])


def _clamp_body_contacts(design, X0, thickness, half_nodes, n_in, seat_point0) -> dict:
    """The contacts of the U-bolt clamp's rigid bodies (module docstring), the fields of
    ``_contacts``: the main leaf's top fibre under the top plate (clamp 1) and the lowest
    leaf's bottom fibre on the seat pad (clamp 2), every node inside the clamp once."""
    c2 = design.geometry.clamp_length / 2.0
    lowest = len(design.leaves) - 1
    rows = []
    for body, leaf, fibre, side in ((1, 0, 0.5, 1), (2, lowest, -0.5, -1)):
        nodes = np.concatenate([half_nodes[2 * leaf][:n_in + 1], half_nodes[2 * leaf + 1][1:n_in + 1]])
        offset = np.column_stack([np.zeros(len(nodes)), fibre * thickness[nodes]])
        face = X0[nodes[0], 1] + offset[0, 1]                 # the plate's bottom / the pad's top
        ends = np.array([[-c2, face], [c2, face], [c2, face]]) - seat_point0
        rows.append(dict(
            slave=nodes, offset=offset, nodes=np.column_stack([nodes] + [np.full(len(nodes), -1)] * 3),
            elems=np.full((len(nodes), 2), -1), master=np.full(len(nodes), -1 if body == 1 else lowest + 1),
            side=np.full(len(nodes), side), pad=np.zeros(len(nodes), dtype=bool), gap0=np.zeros(len(nodes)),
            pad_thickness=np.zeros(len(nodes)), outside=np.full(len(nodes), -np.inf),
            clamp=np.full(len(nodes), body),
            X0=np.concatenate([X0[nodes][:, None], np.broadcast_to(seat_point0, (len(nodes), 3, 2))], axis=1),
            point_offset=np.concatenate([offset[:, None], np.broadcast_to(ends, (len(nodes), 3, 2))], axis=1),
            arc0=np.tile([0.0, 2.0 * c2], (len(nodes), 1)), len0=np.tile([2.0 * c2, 0.0], (len(nodes), 1))))
    return {key: np.concatenate([r[key] for r in rows]) for key in rows[0]}


OVERLAP_TOLERANCE = 1e-6      # m: free gap or pad overhang a design may have (round-off)


def free_shape_problems(design) -> list[str]:
    """Problems of the free shape of a design (a Design), each naming the leaf (1 = main),
    the position x (mm) and the amount (mm): leaves that overlap (a negative free gap g0
    between neighbouring leaves, or a leaf whose offset line folds because it lies farther
    below the main leaf's line than that line's radius of curvature), and tip pads that
    sit beyond the end of the leaf above."""
    problems = []
    geo = design.geometry
    c2 = geo.clamp_length / 2.0
    thick_c = np.array([lf.thickness_centre for lf in design.leaves])
    stack = np.concatenate([[0.0], np.cumsum(0.5 * (thick_c[:-1] + thick_c[1:]))])
    if geo.camber < 0.0:          # concave towards the leaves below: smallest radius at the clamp edge
        for k, leaf in enumerate(design.leaves):
            span = min(design.leaves[0].length(side) for side in (1, -1)) - c2
            radius = span**2 / (2.0 * -geo.camber)
            depth = stack[k] + 0.5 * leaf.thickness_centre
            if depth > radius:
                problems.append(
                    f"leaf {k + 1}: overlaps the leaf above in the free shape at x = "
                    f"±{c2 / 1e-3:.1f} mm by {(depth - radius) / 1e-3:.2f} mm (its bottom fibre "
                    f"lies {depth / 1e-3:.1f} mm below the main leaf's line, whose radius of "
                    f"curvature there is {radius / 1e-3:.1f} mm)")
    if problems:
        return problems
    mesh = build_mesh(design)
    x = mesh.X0[mesh.contact_slave, 0] / 1e-3
    for c in np.flatnonzero(mesh.contact_gap0 < -OVERLAP_TOLERANCE):
        problems.append(f"leaf {mesh.contact_master_leaf[c] + 2}: overlaps leaf "
                        f"{mesh.contact_master_leaf[c] + 1} in the free shape at x = {x[c]:.1f} mm "
                        f"by {-mesh.contact_gap0[c] / 1e-3:.2f} mm")
    for c in np.flatnonzero(mesh.pad_outside > OVERLAP_TOLERANCE):
        side, k = mesh.contact_side[c], mesh.contact_master_leaf[c] + 1
        tip = side * design.leaves[k].length(side) / 1e-3          # where the design puts it
        problems.append(f"leaf {k + 1}: its tip pad at x = {tip:.1f} mm "
                        f"sits {mesh.pad_outside[c] / 1e-3:.2f} mm beyond the end of leaf "
                        f"{mesh.contact_master_leaf[c] + 1} (allowed: on the leaf above)")
    return problems
