"""Rigid dummy parts (the paper's Fig. 4): independent nodes tied to areas of a leaf by RBE2.

Where the beam model has a contact, a joint or the seat, the solid leaf gets a dummy part:
an independent node with the in-plane DOFs (u_x, u_z, theta_y) and the mesh nodes of the
area, tied to it rigidly. theta_y is the right-handed rotation about +y (y = z × x), so a
dependent node at offset (dx, dz) moves by (theta_y·dz, -theta_y·dx); the planar model
fixes the out-of-plane motion of the tied nodes (u_y = 0). The parts are

- ``clamp``: every node of the leaf with |s| <= clamp_length / 2 (U-bolt seat, rigid);
- ``eye_front`` / ``eye_rear`` (leaves with eyes): the end section, node at the eye centre;
- ``pad_front`` / ``pad_rear`` (leaves below the main leaf): the top-face nodes over the
  last ``PAD_LENGTH`` of the leaf; the node is the pad's top point (the pad is rigid and
  massless, its thickness fills the gap to the leaf above, so pads just touch);
- ``contact_front`` / ``contact_rear`` (leaves with a leaf below): the bottom-face nodes over
  ``PATCH_LENGTH`` centred on the point the pad of the leaf below touches; the node is
  that point, so in the free shape it coincides with the pad's node;
- ``station{i}_front`` / ``station{i}_rear`` (with a station spacing, ``contact_stations``):
  the nodes of mesh section i on its mid-width line through the thickness, the node on the
  neutral line (a rigid line: the section turns as a plane there, its width is left free,
  which a fully tied section stiffens: +7 % on multileaf-8), where a lower leaf touches the leaf
  above between the clamp and its tip pad, and where the leaf above is touched.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from ..design import Design
from ..errors import DesignError
from .mesh import LeafMesh, SolidMesh, end_parameter, neutral_line, stack_offsets

PAD_LENGTH = 0.03     # m, length of the leaf-tip area tied to the pad
PATCH_LENGTH = 0.03   # m, length of the contact area on the bottom of the leaf above


@dataclass(frozen=True, eq=False)
class DummyPart:
    """An independent node and the mesh nodes tied to it."""
    name: str
    leaf: int                 # 0 = main leaf
    position: np.ndarray      # (2,) x, z of the independent node in the free shape (m)
    nodes: np.ndarray         # (n_dependent,) global node indices


def _nearest_sections(x: np.ndarray, centre: float, half_length: float) -> np.ndarray:
    """Sections within ``half_length`` of ``centre`` (m), at least the two nearest."""
    inside = np.flatnonzero(np.abs(x - centre) <= half_length + 1e-12)
    return inside if len(inside) >= 2 else np.sort(np.argsort(np.abs(x - centre))[:2])


def contact_point(design: Design, leaf: int, side: int) -> np.ndarray:
    """(x, z) of the top of leaf ``leaf``'s tip pad = bottom of the leaf above there (m)."""
    lf_lower, lf_upper = design.leaves[leaf], design.leaves[leaf - 1]
    s_end = end_parameter(design, leaf, side)
    x, z, n = neutral_line(design, leaf, s_end)
    h = stack_offsets(design)
    d = lf_lower.length(side)
    pad = h[leaf] - h[leaf - 1] - 0.5 * (lf_upper.thickness(d) + lf_lower.thickness(d))
    return np.array([x, z]) + (0.5 * lf_lower.thickness(d) + pad) * n


def _leaf_parts(design: Design, lm: LeafMesh) -> list[DummyPart]:
    k, nodes = lm.leaf, lm.nodes                          # nodes (n_sec, n_t + 1, n_w + 1)
    half_clamp = 0.5 * design.geometry.clamp_length
    centre = neutral_line(design, k, 0.0)
    parts = [DummyPart("clamp", k, np.array([centre[0], centre[1]]),
                       nodes[np.abs(lm.s) <= half_clamp + 1e-12].ravel())]
    for side, tag, end in ((1, "front", -1), (-1, "rear", 0)):
        if design.leaves[k].eyes:
            parts.append(DummyPart(f"eye_{tag}", k, np.array([lm.x[end], lm.z[end]]),
                                   nodes[end].ravel()))
        if k > 0:
            tip = _nearest_sections(lm.x, lm.x[end] - side * 0.5 * PAD_LENGTH, 0.5 * PAD_LENGTH)
            parts.append(DummyPart(f"pad_{tag}", k, contact_point(design, k, side),
                                   nodes[tip, -1].ravel()))
        if k + 1 < len(design.leaves):
            point = contact_point(design, k + 1, side)
            patch = _nearest_sections(lm.x, point[0], 0.5 * PATCH_LENGTH)
            parts.append(DummyPart(f"contact_{tag}", k, point, nodes[patch, 0].ravel()))
    return parts


@dataclass(frozen=True)
class ContactStation:
    """A contact station: section ``lower_section`` of leaf ``lower`` (its top face) against
    section ``upper_section`` of the leaf above (its bottom face), on one side."""
    lower: int                # leaf index, >= 1
    side: int                 # +1 front, -1 rear
    lower_section: int        # section index in the lower leaf's mesh
    upper_section: int        # section index in the upper leaf's mesh

    @property
    def tag(self) -> str:
        return "front" if self.side > 0 else "rear"

    @property
    def parts(self) -> tuple[tuple[int, str], tuple[int, str]]:
        """(leaf, dummy-part name) of its lower and its upper section."""
        return ((self.lower, f"station{self.lower_section}_{self.tag}"),
                (self.lower - 1, f"station{self.upper_section}_{self.tag}"))


def contact_stations(design: Design, mesh: SolidMesh, spacing: float | None,
                     taken: set | None = None) -> list[ContactStation]:
    """The contact stations of every pair of neighbouring leaves (lower leaves in order,
    front then rear), ``spacing`` (m) apart along x from one element outside the clamp to
    one element inside the lower leaf's tip pad area (None: none, the paper's dummy parts).
    The stations of all pairs lie on one grid per side, so a section carries one station
    for the leaf above and one for the leaf below. Each station takes the lower leaf's
    section nearest to its grid point and the upper leaf's section nearest in the main-leaf
    parameter s (both on one normal of the stack), of the sections not in ``taken``
    ((leaf, section) pairs tied to other parts)."""
    if spacing is None:
        return []
    if not spacing > 0.0:
        raise DesignError(f"contact station spacing = {spacing!r} m: must be > 0 (or None: "
                          "contacts at the tip pads only)")
    taken = taken or set()
    margin = mesh.resolution.element_length
    first = 0.5 * design.geometry.clamp_length + margin
    stations = []
    for k in range(1, len(design.leaves)):
        lower, upper = mesh.leaves[k], mesh.leaves[k - 1]
        for side in (1, -1):
            last = design.leaves[k].length(side) - PAD_LENGTH - margin
            for d in np.arange(first, last + 1e-9, spacing):
                i = _nearest_free(side * lower.x, d, k, taken)
                j = _nearest_free(np.where(side * upper.x > 0, upper.s, np.inf), lower.s[i],
                                  k - 1, taken)
                stations.append(ContactStation(k, side, i, j))
    return stations


def _nearest_free(values: np.ndarray, target: float, leaf: int, taken: set) -> int:
    order = np.argsort(np.abs(values - target))
    return int(next(i for i in order if (leaf, int(i)) not in taken))


def design_stations(design: Design, mesh: SolidMesh, spacing) -> list[ContactStation]:
    """The contact stations of ``design`` on ``mesh`` (``contact_stations``) clear of the
    clamp, eye, pad and patch areas: the stations ``dummy_parts`` ties."""
    taken = set()
    for p in (p for lm in mesh.leaves for p in _leaf_parts(design, lm)):
        lm = mesh.leaves[p.leaf]
        local = (np.asarray(p.nodes) - lm.first_node) // (lm.shape[1] * lm.shape[2])
        taken.update((p.leaf, int(i)) for i in np.unique(local))
    return contact_stations(design, mesh, spacing, taken)


def station_parts(design: Design, mesh: SolidMesh, spacing) -> list[DummyPart]:
    """The rigid sections of the contact stations (``design_stations``), one per section."""
    sections = {}                       # (leaf, section) -> the part's name
    for st in design_stations(design, mesh, spacing):
        (lower, lower_name), (upper, upper_name) = st.parts
        sections[(lower, st.lower_section)] = lower_name
        sections[(upper, st.upper_section)] = upper_name
    out = []
    for (k, i), name in sorted(sections.items()):
        lm = mesh.leaves[k]
        out.append(DummyPart(name, k, np.array([lm.x[i], lm.z[i]]),
                             lm.nodes[i, :, lm.shape[2] // 2].ravel()))
    return out


def dummy_parts(design: Design, mesh: SolidMesh,
                station_spacing: float | None = None) -> tuple[DummyPart, ...]:
    """All dummy parts, leaf by leaf, then the stations' rigid sections (``station_spacing``,
    m; None: none); raises DesignError if two areas share a node."""
    parts = tuple(p for lm in mesh.leaves for p in _leaf_parts(design, lm))
    parts += tuple(station_parts(design, mesh, station_spacing))
    tied = np.concatenate([p.nodes for p in parts])
    if len(np.unique(tied)) != len(tied):
        raise DesignError("solid mesh: dummy-part areas overlap (leaf lengths differ by less "
                          f"than the {PAD_LENGTH * 1e3:g} mm pad + {PATCH_LENGTH * 500:g} mm "
                          "half contact patch, or the clamp reaches a tip)")
    return parts


@dataclass(frozen=True, eq=False)
class RigidTies:
    """RBE2 transformation u = T q of the whole mesh.

    ``q`` holds first the DOFs of every untied node (``retained``, full DOF numbers, in
    ascending order), then (u_x, u_z, theta_y) of every independent node (``part_dofs``).
    """
    transformation: sp.csr_matrix   # (3 n_nodes, n_q)
    retained: np.ndarray            # (n_retained,) full DOF numbers
    part_dofs: np.ndarray           # (n_parts, 3) indices into q


def rigid_ties(mesh: SolidMesh, parts: tuple[DummyPart, ...]) -> RigidTies:
    """The RBE2 transformation of ``parts`` on ``mesh``."""
    n_dof = 3 * mesh.n_nodes
    tied = np.concatenate([p.nodes for p in parts])                           # (n_tied,)
    owner = np.repeat(np.arange(len(parts)), [len(p.nodes) for p in parts])   # (n_tied,)
    free_node = np.ones(mesh.n_nodes, bool)
    free_node[tied] = False
    retained = np.flatnonzero(np.repeat(free_node, 3))
    n_r = len(retained)
    part_dofs = n_r + np.arange(3 * len(parts)).reshape(-1, 3)
    centre = np.array([p.position for p in parts])[owner]                     # (n_tied, 2)
    dx = mesh.coordinates[tied, 0] - centre[:, 0]
    dz = mesh.coordinates[tied, 2] - centre[:, 1]
    one = np.ones_like(dx)
    rows = np.concatenate([retained, 3 * tied, 3 * tied, 3 * tied + 2, 3 * tied + 2])
    cols = np.concatenate([np.arange(n_r), part_dofs[owner, 0], part_dofs[owner, 2],
                           part_dofs[owner, 1], part_dofs[owner, 2]])
    vals = np.concatenate([np.ones(n_r), one, dz, one, -dx])
    t = sp.csr_matrix((vals, (rows, cols)), shape=(n_dof, n_r + 3 * len(parts)))
    return RigidTies(t, retained, part_dofs)
