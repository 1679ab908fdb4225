"""Contact along the whole overlap of neighbouring leaves (the beam fidelity; the modal
fidelity's contact stations), ``leaf_gaps``, and the refusal of free shapes whose leaves
overlap.

References: an independent measurement of the gaps from the nodal displacements (the
lower leaf's top fibre against the polyline of the upper leaf's bottom fibre); the
bending of n equal frictionless leaves (n times one leaf); the deflection of a stack of
graduated leaves that touch at the tips of the shorter ones (Castigliano, solved here)
and the handbook's beam of uniform strength, δ = 6 P a³ / (E n b t³) (docs/specification.md
§4.2 derives both for this geometry).
"""
from __future__ import annotations

import numpy as np
import pytest

from leafspring_fmu import LeafSpring
from leafspring_fmu.design import design_from_dict
from leafspring_fmu.errors import DesignError
from leafspring_fmu.records import LEAF_GAP_DTYPE

E, WIDTH, CLAMP = 200e9, 0.09, 0.15
PENETRATION_LIMIT = 1e-3        # m: penalty penetration only (the issue's bound)
SAGITTA = 0.25e-3               # m: a 60 mm chord of a 1.8 m radius fibre (leaf_gaps measures
                                # to the chord with the free shape's sagitta taken out)


def _fibre_points(mesh, nodal, nodes, sign, pad=0.0):
    """Top (sign +1) or bottom (−1) fibre points (m, 2) of ``nodes`` displaced by ``nodal``;
    ``pad``: a height (m) on top of the last node (a tip pad)."""
    th = nodal[nodes, 2]
    height = 0.5 * mesh.thickness[nodes]
    height[-1] += pad
    off = sign * height[:, None] * mesh.normal0[nodes]
    c, s = np.cos(th), np.sin(th)
    return (mesh.X0[nodes] + nodal[nodes, :2]
            + np.column_stack([c * off[:, 0] - s * off[:, 1], s * off[:, 0] + c * off[:, 1]]))


def fibre_gaps(spring) -> np.ndarray:
    """Gap (m, + open) of the lower leaf's top fibre (its pad's top at the tip) at each of
    its nodes outside the clamp to the polyline through the upper leaf's bottom-fibre
    points, from the nodal displacements alone; in the order of ``leaf_gaps``' rows."""
    mesh = spring.structure.mesh
    nodal = spring.nodal_displacements(spring.state.u)
    gaps, pads = [], iter(mesh.pad_thickness[mesh.contact_pad])
    for k in range(1, mesh.n_leaf):
        for si, side in enumerate((1, -1)):
            upper = _fibre_points(mesh, nodal, mesh.half_nodes[2 * (k - 1) + si], -1.0)
            top = _fibre_points(mesh, nodal, mesh.half_nodes[2 * k + si][1:], 1.0, next(pads))
            j = np.clip(np.searchsorted(np.abs(upper[:, 0]), np.abs(top[:, 0])) - 1, 0,
                        len(upper) - 2)
            tau = upper[j + 1] - upper[j]
            tau /= np.linalg.norm(tau, axis=1)[:, None]
            nu = side * np.column_stack([-tau[:, 1], tau[:, 0]])
            gaps.append(np.einsum("ij,ij->i", upper[j] - top, nu))
    return np.concatenate(gaps)


@pytest.mark.parametrize("name", ["multileaf-8", "taper-4leaf"])
def test_leaves_do_not_pass_through_each_other(name):
    """From the rebound limit to 60 % of the jounce limit the leaves touch with penalty
    penetration only, at every node inside every overlap; ``leaf_gaps`` agrees with the
    fibres measured from the nodal displacements within a chord's sagitta."""
    spring = LeafSpring(name, quasi_static=True)
    d = spring.design
    free = spring.leaf_gaps()
    assert free.dtype == LEAF_GAP_DTYPE
    n_lower = sum(len(h) - 1 for h in spring.structure.mesh.half_nodes[2:])
    assert len(free) == n_lower                        # every lower-leaf node outside the clamp
    assert np.all(free["lower"] == free["upper"] + 1)
    assert free["gap"].min() > -1e-9                   # touching or open in the free shape
    lowest, lowest_fibre = np.inf, np.inf
    for z in np.linspace(-d.rebound_limit, 0.6 * d.jounce_limit, 9):
        spring.preload(z)
        gaps, measured = spring.leaf_gaps(), fibre_gaps(spring)
        assert np.abs(gaps["gap"] - measured).max() < SAGITTA
        lowest, lowest_fibre = min(lowest, gaps["gap"].min()), min(lowest_fibre, measured.min())
    assert lowest > -PENETRATION_LIMIT
    assert lowest_fibre > -PENETRATION_LIMIT
    assert lowest < 0.0                                # the leaves did press on each other


# --------------------------------------------------------------------------- flat stacks
def flat_stack(lengths_mm, thickness_mm, name):
    """A flat (camber 0) stack of leaves of the given centre-to-end lengths, frictionless,
    with a stiff contact (stiffness 1e9 N/mm², exponent 2: 0.4 µm of penetration per
    160 N) so that the stiffness is the leaves'."""
    leaves = [{"front_length_mm": L, "thickness_centre_mm": thickness_mm} for L in lengths_mm]
    return design_from_dict({
        "name": name, "geometry": {"width_mm": WIDTH / 1e-3, "clamp_length_mm": CLAMP / 1e-3,
                                   "camber_mm": 0.0}, "leaf": leaves,
        "contact": {"stiffness_N_per_mm": 1e9, "exponent": 2.0},
        "friction": {"interleaf_static": 0.0, "interleaf_dynamic": 0.0,
                     "shackle_static": 0.0, "shackle_dynamic": 0.0},
        "mesh": {"elements_per_half_leaf": 16}})


def secant_rate(design, z):
    """Seat force over deflection (N/m) loaded quasi-statically from the free shape to z,
    and the largest contact penetration (m)."""
    spring = LeafSpring(design, quasi_static=True)
    spring.preload(z, increment=z / 4)
    gaps = spring.leaf_gaps()["gap"]
    return spring.outputs()["Fz"] / z, max(0.0, -gaps.min()) if len(gaps) else 0.0


Z_SMALL = 2e-3          # m of seat travel on 400 mm cantilevers: rotations < 1 %


@pytest.mark.parametrize("n", [2, 4])
def test_equal_frictionless_leaves_are_n_times_as_stiff(n):
    """n equal flat leaves in frictionless contact bend about their own neutral axes: the
    stack is n times as stiff as one leaf. Tolerance: the contact compliance in series,
    the penetration over the deflection, with margin (2 % of the penetration ratio + 0.2 %
    for the slip of the lower leaves' tips along the chord of the upper ones)."""
    one, _ = secant_rate(flat_stack([475.0], 10.0, "one"), Z_SMALL)
    stack, pen = secant_rate(flat_stack([475.0] * n, 10.0, f"equal-{n}"), Z_SMALL)
    assert pen < 1e-3 * Z_SMALL
    assert stack / one == pytest.approx(n, rel=2e-3 + 2.0 * n * pen / Z_SMALL)


def tip_contact_stack(a, EI, P):
    """Tip deflection (m) of the top leaf of a stack of cantilevers of lengths a (m,
    decreasing, common EI) under a tip load P (N) when each shorter leaf touches the one
    above at its tip only (Castigliano; compatibility at each of those tips)."""
    def w(F, c, x):                     # deflection at x of a cantilever loaded by F at c
        return np.where(x <= c, F * x**2 * (3 * c - x), F * c**2 * (3 * x - c)) / (6 * EI)
    n = len(a)
    A, b = np.zeros((n - 1, n - 1)), np.zeros(n - 1)
    for k in range(n - 1):              # w_k(a_{k+1}) = w_{k+1}(a_{k+1}), unknowns R_k
        x = a[k + 1]
        b[k] = -w(P, a[0], x) if k == 0 else 0.0
        if k > 0:
            A[k, k - 1] = w(1.0, a[k], x)
        A[k, k] = -2.0 * w(1.0, x, x)
        if k + 2 < n:
            A[k, k + 1] = w(1.0, a[k + 2], x)
    R = np.linalg.solve(A, b)
    return float(w(P, a[0], a[0]) - w(R[0], a[1], a[0])), R


def test_graduated_leaves_against_uniform_strength_beam():
    """Four flat graduated leaves, a_k = a (n − k + 1)/n beyond the clamp. The model
    converges under mesh refinement to the stack that touches at the shorter leaves' tips
    (solved above): the node-to-chord contact does not see a master element's bending
    sagitta h²Δκ/8, which presses leaves whose true gap is ≈ 0 near the clamp, an error
    of order h² (measured 2.4, 1.2, 0.29 % at 8, 16, 32 elements per half leaf); at 32 it
    is within 0.5 % (plus the penalty penetration over the deflection, with margin).
    Against the handbook's triangular plate δ = 6 P a³ / (E n b t³) the stepped stack is
    stiffer by the factor δ_step/δ_plate that docs/specification.md §4.2 derives (0.904
    for n = 4 with tip contact; 0.837 for the stepped beam that shares one curvature), so
    the model's δ/δ_plate must lie in [0.837, 1]."""
    n, a, t = 4, 0.4, 0.010
    lengths = CLAMP / 2 + a * (n - np.arange(n)) / n
    design = flat_stack(list(lengths / 1e-3), t / 1e-3, "graduated-4")
    EI = E * WIDTH * t**3 / 12
    P = 1.0
    delta_tip, R = tip_contact_stack(lengths - CLAMP / 2, EI, P)
    assert np.all(R > 0)                                  # every tip presses
    errors = []
    for elements in (8, 16, 32):
        rate, pen = secant_rate(design.with_mesh(elements), Z_SMALL)
        errors.append(rate / (2 * P / delta_tip) - 1.0)
    assert 0.0 < errors[2] < 5e-3 + 2.0 * n * pen / Z_SMALL
    assert errors[0] > 1.8 * errors[1] > 1.8**2 * errors[2]    # h², at least
    delta_plate = 6 * P * a**3 / (E * n * WIDTH * t**3)
    H = np.sum(1.0 / np.arange(1, n + 1))
    stepped = (1.5 * n**2 - 1.5 * n + H) / (1.5 * n**2)   # stepped beam / triangular plate
    ratio = (2 * P / rate) / delta_plate
    assert stepped < ratio < 1.0


# --------------------------------------------------------------------------- bad input
def _two_leaves(camber_mm, lengths_mm, thickness_mm=17.0):
    return {"name": "two", "geometry": {"camber_mm": camber_mm, "clamp_length_mm": 150.0},
            "leaf": [{"front_length_mm": L, "thickness_centre_mm": thickness_mm}
                     for L in lengths_mm]}


def test_free_shape_with_folded_leaves_is_refused():
    """Reverse camber tighter than the stack: R = span²/(2|camber|) = 225² / 400 = 126.6 mm
    at the clamp edge, leaf 6's bottom fibre 5 × 25 + 12.5 = 137.5 mm below the line."""
    doc = _two_leaves(-200.0, [300.0] * 6, 25.0)
    with pytest.raises(DesignError) as err:
        design_from_dict(doc)
    text = str(err.value)
    assert "leaf 6: overlaps the leaf above in the free shape at x = ±75.0 mm by 10.94 mm" in text
    assert "leaf 5: overlaps" not in text                # 4 × 25 + 12.5 = 112.5 < 126.6 mm


def test_pad_beyond_the_leaf_above_is_refused():
    """Reverse camber, equal lengths: along the normals the lower leaf's tip pad leans out
    by (t₁ + t₂)/2 · slope beyond the end of the leaf above."""
    doc = _two_leaves(-60.0, [800.0, 800.0])
    with pytest.raises(DesignError) as err:
        design_from_dict(doc)
    problems = err.value.problems
    assert len(problems) == 2                              # front and rear pad
    slope = 2 * 0.06 / (0.8 - 0.075)
    amount = 0.017 * slope / np.sqrt(1 + slope**2)         # (17 + 17)/2 mm along the normal
    for p, x in zip(problems, ("800.0", "-800.0")):
        assert p.startswith(f"leaf 2: its tip pad at x = {x} mm sits ")
        assert "beyond the end of leaf 1" in p
        assert float(p.split(" sits ")[1].split(" mm")[0]) == pytest.approx(amount / 1e-3, rel=0.05)
    design_from_dict(_two_leaves(60.0, [800.0, 800.0]))   # cambered the usual way: fine


def test_modal_leaves_do_not_pass_through_each_other(tmp_path):
    """The modal fidelity's leaves (taper-4leaf, contacts at the tip pads only) from the
    rebound limit to 60 % of the jounce limit: the recovered faces of neighbouring leaves
    never overlap by more than the penalty penetration (``leaf_gaps`` on the faces, the
    pads' own gaps at the tips)."""
    spring = LeafSpring("taper-4leaf", fidelity="modal", quasi_static=True, cache_dir=tmp_path)
    d = spring.design
    free = spring.leaf_gaps()
    assert free.dtype == LEAF_GAP_DTYPE
    assert set(free["upper"]) == {1, 2, 3} and np.all(free["lower"] == free["upper"] + 1)
    assert free["gap"].min() > -1e-6                       # the solid leaves nest in the free shape
    lowest = np.inf
    for z in np.linspace(-d.rebound_limit, 0.6 * d.jounce_limit, 9):
        spring.preload(z)
        lowest = min(lowest, spring.leaf_gaps()["gap"].min())
    assert -PENETRATION_LIMIT < lowest < 0.0


def test_modal_contact_stations_along_the_overlap(tmp_path):
    """The modal fidelity with contact stations 100 mm apart (``station_spacing``) on
    multileaf-8, whose constant-thickness leaves nest along their whole length: stations in
    every overlap, front and rear, from one element outside the clamp to one inside the tip
    pad's area; in the free shape each station's gap is 0 (the nested faces); from the
    rebound limit to 60 % of the jounce limit it equals the gap of the recovered 3D faces
    at its section (``leaf_gaps``, measured on the mesh, within a chord's sagitta),
    stations close with penalty penetration only and carry load next to the clamp, and
    the force stays within 1.5 % of the pads-only model (measured −1.1 % at the rebound
    limit, +0.3 … +0.7 % in jounce: the leaves of a graduated stack open between the
    tips, docs/specification.md §4.2)."""
    stations = LeafSpring("multileaf-8", fidelity="modal", quasi_static=True, cache_dir=tmp_path,
                          station_spacing=0.1)
    pads = LeafSpring("multileaf-8", fidelity="modal", quasi_static=True, cache_dir=tmp_path)
    st, d = stations.structure, stations.design
    n_pads = 2 * (len(d.leaves) - 1)
    assert pads.structure.n_contacts == n_pads and st.n_contacts == n_pads + len(st.stations)
    clamp_edge = d.geometry.clamp_length / 2
    for k in range(1, len(d.leaves)):
        for side in (1, -1):
            x = sorted(side * st._mesh.leaves[k].x[s.lower_section]
                       for s in st.stations if s.lower == k and s.side == side)
            span = d.leaves[k].length(side) - 0.03 - clamp_edge      # to the pad's area
            assert len(x) == int((span - 2 * 0.025) // 0.1) + 1
            assert clamp_edge < x[0] < clamp_edge + 0.04 and x[-1] < clamp_edge + span

    def station_and_face_gaps():
        faces = stations.leaf_gaps()
        gap = st.evaluate(stations.state.u, stations.state.v, stations.state, 1.0)["contact"]
        pairs = []
        for c, s in enumerate(st.stations, start=n_pads):
            lm = st._mesh.leaves[s.lower]
            x_top = lm.x[s.lower_section] + 0.5 * lm.thickness[s.lower_section] * lm.normal[s.lower_section, 0]
            rows = faces[faces["lower"] == s.lower + 1]
            pairs.append((gap.gap[c], gap.F_n[c], rows["gap"][np.argmin(np.abs(rows["x"] - x_top))]))
        return np.array(pairs).T

    g, _, _ = station_and_face_gaps()
    assert np.abs(g).max() < 1e-12
    lowest = np.inf
    for z in np.linspace(-d.rebound_limit, 0.6 * d.jounce_limit, 5):
        stations.preload(z)
        pads.preload(z)
        g, F_n, face = station_and_face_gaps()
        assert np.abs(g - face).max() < SAGITTA
        lowest = min(lowest, g.min())
        assert stations.outputs()["Fz"] / pads.outputs()["Fz"] - 1 == pytest.approx(0.0, abs=0.015)
    assert -PENETRATION_LIMIT < lowest < 0.0
    assert F_n.max() > 100.0                                  # N: a station carries load
    loaded = [st._mesh.leaves[s.lower].x[s.lower_section] for s, f in zip(st.stations, F_n) if f > 0]
    assert np.abs(loaded).min() < clamp_edge + 0.04          # next to the clamp


def test_station_spacing_is_checked_and_a_reduced_body_keeps_its_stations(tmp_path):
    with pytest.raises(DesignError, match=r"contact station spacing = -0.1 m: must be > 0"):
        LeafSpring("multileaf-8", fidelity="modal", cache_dir=tmp_path, station_spacing=-0.1)
    made = LeafSpring("taper-4leaf", fidelity="modal", cache_dir=tmp_path, station_spacing=0.2)
    body = made.structure.reduced_body_path
    again = LeafSpring("taper-4leaf", fidelity="modal", reduced_body=body)
    assert again.structure.n_contacts == made.structure.n_contacts > 6
    with pytest.raises(DesignError, match=r"station_spacing = 0.1 m: the reduced body .* has "
                                          r"stations 0.2 m apart"):
        LeafSpring("taper-4leaf", fidelity="modal", reduced_body=body, station_spacing=0.1)
