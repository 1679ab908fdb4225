"""Independent checks of the core model against closed forms and references computed here.

Every reference below is derived in this file from beam theory (or solved with scipy),
not taken from the model:

- flat constant-thickness leaf, simply supported (front pin, rear frictionless slider),
  seat pushed up at the centre over a rigid clamp of length c: each half is a cantilever
  of length a = L - c/2 from the clamp edge with a purely vertical end force F/2, so
  k = 2 * 3EI/a^3 (= 48EI/(2L)^3 for c = 0);
- the same leaf at large deflection (a quarter of the half-span) against the inextensible
  elastica of that cantilever, solved with ``scipy.integrate.solve_bvp``;
- a single parabolic leaf whose virtual t^2 apex sits at the leaf end: rate from
  Castigliano (``scipy.integrate.quad`` of (L - d)^2 / EI(d)) and the constant surface
  stress 6P(L - d0)/(b t0^2) along the parabolic part;
- statics of the eye reactions, mesh convergence of the built-in taper-4leaf spring,
  central-difference checks of the beam and contact tangents, and design validation.
"""
from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import quad, solve_bvp, solve_ivp
from scipy.optimize import brentq

from leafspring_fmu import DesignError, LeafSpring, load_design
from leafspring_fmu.beam import corotational
from leafspring_fmu.contact import NormalLaw, node_to_segment
from leafspring_fmu.design import Friction, design_from_dict

E = 200e9            # Pa, the designs' default Young's modulus
WIDTH = 0.090        # m
MM = 1e-3

FRICTIONLESS = {"interleaf_static": 0.0, "interleaf_dynamic": 0.0,
                "shackle_static": 0.0, "shackle_dynamic": 0.0}


def single_leaf_doc(leaf: dict, clamp_mm: float, n_elem: int) -> dict:
    return {"name": "single", "geometry": {"width_mm": WIDTH / MM, "clamp_length_mm": clamp_mm,
                                           "camber_mm": 0.0},
            "leaf": [leaf], "friction": dict(FRICTIONLESS),
            "mesh": {"elements_per_half_leaf": n_elem}}


# ----------------------------------------------------------------------------- flat leaf

FLAT_L, FLAT_T = 0.500, 0.020          # half length (m), thickness (m)
FLAT_EI = E * WIDTH * FLAT_T**3 / 12.0


def flat_spring(clamp_mm: float, n_elem: int = 24) -> LeafSpring:
    doc = single_leaf_doc({"front_length_mm": FLAT_L / MM, "thickness_centre_mm": FLAT_T / MM},
                          clamp_mm, n_elem)
    return LeafSpring(design_from_dict(doc))


@pytest.mark.parametrize("clamp_mm", [0.0, 100.0])
def test_flat_leaf_small_deflection_rate(clamp_mm):
    a = FLAT_L - 0.5 * clamp_mm * MM
    k_ref = 2.0 * 3.0 * FLAT_EI / a**3
    if clamp_mm == 0.0:
        assert k_ref == pytest.approx(48.0 * FLAT_EI / (2 * FLAT_L) ** 3, rel=1e-12)
    spring = flat_spring(clamp_mm)
    z = 0.1 * MM
    r = spring.quasi_static([z], increment=z)
    k_secant = r.Fz[-1] / r.z[-1]
    assert r.Fz[-1] > 0.0
    assert k_secant == pytest.approx(k_ref, rel=0.01), (k_secant, k_ref)
    assert r.stiffness[0] == pytest.approx(k_ref, rel=0.01), (r.stiffness[0], k_ref)   # tangent at z = 0
    # the two supports share the load equally (symmetric, frictionless)
    assert r.front_eye_Fz[-1] == pytest.approx(0.5 * r.Fz[-1], rel=1e-4)
    assert r.rear_eye_Fz[-1] == pytest.approx(0.5 * r.Fz[-1], rel=1e-4)


def test_frictionless_tangent_at_rest_is_the_sliding_one():
    # A cambered leaf on a frictionless rear slider: at rest (zero slip) the static
    # tangent must be the rate of the sliding spring, as one small step later and as the
    # finite difference of Fz over the first step, not that of a slider stuck by the
    # stick spring (which made it 14 times too stiff).
    doc = single_leaf_doc({"front_length_mm": FLAT_L / MM, "thickness_centre_mm": FLAT_T / MM},
                          100.0, 24)
    doc["geometry"]["camber_mm"] = 60.0
    r = LeafSpring(design_from_dict(doc)).quasi_static([0.1 * MM], increment=0.05 * MM)
    first_difference = (r.Fz[1] - r.Fz[0]) / (r.z[1] - r.z[0])
    assert r.stiffness[0] == pytest.approx(first_difference, rel=1e-3)
    assert r.stiffness[0] == pytest.approx(r.stiffness[1], rel=1e-3)


def elastica_cantilever(delta: float):
    """Inextensible elastica of a cantilever (clamped at s = 0, slope 0) with a vertical,
    direction-fixed end force and no end moment, for tip deflection ``delta`` (fraction
    of the length). Arc length s in [0, 1]; EI θ'' = -P cos θ, θ(0) = 0, θ'(1) = 0.
    Returns (α = P a²/EI, x_tip/a, θ_tip)."""
    s = np.linspace(0.0, 1.0, 201)

    def rhs(s, y, p):
        th, kappa, x, w = y
        return np.vstack([kappa, -p[0] * np.cos(th), np.cos(th), np.sin(th)])

    def bc(ya, yb, p):
        return np.array([ya[0], ya[2], ya[3], yb[1], yb[3] - delta])

    a0 = 3.0 * delta                        # linear theory as the first guess
    y0 = np.vstack([a0 * (s - s**2 / 2), a0 * (1 - s), s, a0 * (s**2 / 2 - s**3 / 6)])
    sol = solve_bvp(rhs, bc, s, y0, p=[a0], tol=1e-10, max_nodes=100000)
    assert sol.success, sol.message
    return float(sol.p[0]), float(sol.y[2, -1]), float(sol.y[0, -1])


def test_elastica_reference_itself():
    """The reference solver: linear limit α = 3δ, and Bisshopp & Drucker (1945):
    PL²/EI = 1 gives δ/L = 0.30172, horizontal tip shortening 0.05643 (checked here also
    by independent shooting with solve_ivp)."""
    alpha, x_tip, _ = elastica_cantilever(1e-4)
    assert alpha == pytest.approx(3e-4, rel=1e-6)

    def tip(kappa0, alpha=1.0):
        r = solve_ivp(lambda s, y: [y[1], -alpha * np.cos(y[0]), np.cos(y[0]), np.sin(y[0])],
                      (0.0, 1.0), [0.0, kappa0, 0.0, 0.0], rtol=1e-12, atol=1e-12)
        return r.y[:, -1]

    k0 = brentq(lambda k: tip(k)[1], 0.0, 1.0)
    th, _, x, w = tip(k0)
    assert w == pytest.approx(0.30172, abs=2e-5)
    assert 1.0 - x == pytest.approx(0.05643, abs=2e-5)
    alpha, x_tip, _ = elastica_cantilever(w)
    assert alpha == pytest.approx(1.0, rel=1e-6)
    assert x_tip == pytest.approx(x, rel=1e-6)


@pytest.mark.parametrize("clamp_mm", [0.0, 100.0])
def test_flat_leaf_large_deflection_elastica(clamp_mm):
    """z = a quarter of the half-span: force, rear-slider travel and clamp-edge stress
    against the elastica (each half: a cantilever of length a with a vertical end force
    F/2; the rear slider carries no horizontal force, so neither does the front pin)."""
    a = FLAT_L - 0.5 * clamp_mm * MM
    z = 0.25 * FLAT_L
    alpha, x_tip, _ = elastica_cantilever(z / a)
    P = alpha * FLAT_EI / a**2
    F_ref = 2.0 * P
    travel_ref = 2.0 * a * (1.0 - x_tip)       # both halves shorten; the front eye is fixed
    sigma_ref = 6.0 * P * a * x_tip / (WIDTH * FLAT_T**2)   # M = P · horizontal arm at the clamp
    spring = flat_spring(clamp_mm)
    r = spring.quasi_static([z], increment=2.5 * MM)
    assert r.z[-1] == pytest.approx(z)
    assert r.Fz[-1] == pytest.approx(F_ref, rel=0.01), (r.Fz[-1], F_ref)
    # the nonlinearity is real: the linear rate would be off by more than the tolerance
    assert abs(2 * 3 * FLAT_EI / a**3 * z / F_ref - 1.0) > 0.03
    assert r.shackle_travel[-1] == pytest.approx(travel_ref, rel=0.01), (r.shackle_travel[-1], travel_ref)
    assert r.stress_max[-1] == pytest.approx(sigma_ref, rel=0.01), (r.stress_max[-1], sigma_ref)
    assert r.front_eye_Fx[-1] == pytest.approx(0.0, abs=1e-6 * F_ref)


# ----------------------------------------------------------------------------- parabolic leaf

PAR_L, PAR_C = 0.600, 0.100            # half length, clamp length (m)
PAR_D0, PAR_D1 = PAR_C / 2, 0.500      # taper start (= clamp edge) and end (m)
PAR_T0 = 0.024
PAR_T1 = PAR_T0 * np.sqrt((PAR_L - PAR_D1) / (PAR_L - PAR_D0))   # t² apex at the leaf end


def parabolic_thickness(d):
    """Thickness written out here (not Leaf.thickness): t² ∝ (L - d) on [d0, d1], t1 beyond."""
    return PAR_T0 * np.sqrt((PAR_L - d) / (PAR_L - PAR_D0)) if d <= PAR_D1 else PAR_T1


def parabolic_rate() -> float:
    """Castigliano: δ/P = ∫ (L - d)² / EI(d) dd over a half, k = 2P/δ."""
    def integrand(d):
        return (PAR_L - d) ** 2 / (E * WIDTH * parabolic_thickness(d) ** 3 / 12.0)
    flex = quad(integrand, PAR_D0, PAR_D1, epsabs=0, epsrel=1e-12)[0] \
        + quad(integrand, PAR_D1, PAR_L, epsabs=0, epsrel=1e-12)[0]
    # the same in closed form: parabolic part ∝ ∫(L-d)^½, constant-thickness tip (L-d1)³/3EI1
    EI0, EI1 = E * WIDTH * PAR_T0**3 / 12, E * WIDTH * PAR_T1**3 / 12
    closed = (PAR_L - PAR_D0) ** 1.5 / EI0 * (2 / 3) * ((PAR_L - PAR_D0) ** 1.5 - (PAR_L - PAR_D1) ** 1.5) \
        + (PAR_L - PAR_D1) ** 3 / (3 * EI1)
    assert flex == pytest.approx(closed, rel=1e-9)
    return 2.0 / flex


@pytest.fixture(scope="module")
def parabolic_result():
    leaf = {"front_length_mm": PAR_L / MM, "thickness_centre_mm": PAR_T0 / MM,
            "thickness_end_mm": PAR_T1 / MM, "taper": "parabolic",
            "taper_start_mm": PAR_D0 / MM, "taper_end_mm": PAR_D1 / MM}
    spring = LeafSpring(design_from_dict(single_leaf_doc(leaf, PAR_C / MM, 24)))
    z = 1.0 * MM
    return spring.quasi_static([z], increment=z)


def test_parabolic_leaf_rate(parabolic_result):
    r = parabolic_result
    k_ref = parabolic_rate()
    assert r.Fz[-1] / r.z[-1] == pytest.approx(k_ref, rel=0.02), (r.Fz[-1] / r.z[-1], k_ref)
    assert r.stiffness[0] == pytest.approx(k_ref, rel=0.02)


def test_parabolic_leaf_constant_surface_stress(parabolic_result):
    r = parabolic_result
    z = r.z[-1]
    P = 0.5 * parabolic_rate() * z                           # end force of each half
    sigma_ref = 6.0 * P * (PAR_L - PAR_D0) / (WIDTH * PAR_T0**2)
    leaf = r.field.leaf_view(0)
    d = np.abs(leaf["x0"])
    par = (d >= PAR_D0 + 0.1 * (PAR_D1 - PAR_D0)) & (d <= PAR_D1)
    assert par.sum() >= 20
    # seat pushed up between the end supports: hogging, top fibre in tension
    np.testing.assert_allclose(leaf["sigma_top"][par], sigma_ref, rtol=0.02)
    np.testing.assert_allclose(leaf["sigma_bottom"][par], -sigma_ref, rtol=0.02)
    # beyond the taper (constant t1) the stress falls linearly to zero at the end
    tip = d > PAR_D1
    assert tip.sum() >= 2
    sigma_tip = 6.0 * P * (PAR_L - d[tip]) / (WIDTH * PAR_T1**2)
    np.testing.assert_allclose(leaf["sigma_top"][tip], sigma_tip, rtol=0, atol=0.02 * sigma_ref)


# ----------------------------------------------------------------------------- taper-4leaf

Z_ANCHOR = 50.03 * MM


@pytest.fixture(scope="module")
def taper4():
    design = load_design("taper-4leaf")
    out = {}
    for label, n in (("default", design.elements_per_half_leaf),
                     ("fine", 4 * design.elements_per_half_leaf)):
        out[label] = LeafSpring(design.with_mesh(n)).quasi_static([Z_ANCHOR], increment=2.0 * MM)
    return out


def test_taper4_statics(taper4):
    r = taper4["default"]
    Fz = r.Fz[-1]
    assert r.z[-1] == pytest.approx(Z_ANCHOR)
    assert Fz > 0
    # vertical: the seat force is carried by the two eyes
    assert r.front_eye_Fz[-1] + r.rear_eye_Fz[-1] == pytest.approx(Fz, rel=1e-6)
    # horizontal: the seat is fore-aft free (Fx = 0), so the pin balances the slider friction
    assert abs(r.front_eye_Fx[-1] + r.rear_eye_Fx[-1]) <= 1e-6 * Fz
    # the slider slides at the end of a monotone path: |Fx| = μ_d·N at the rear eye
    mu_d = load_design("taper-4leaf").friction.shackle_dynamic
    assert abs(r.rear_eye_Fx[-1]) == pytest.approx(mu_d * r.rear_eye_Fz[-1], rel=1e-6)


def test_taper4_mesh_convergence(taper4):
    coarse, fine = taper4["default"], taper4["fine"]
    assert coarse.Fz[-1] == pytest.approx(fine.Fz[-1], rel=0.01), (coarse.Fz[-1], fine.Fz[-1])
    assert coarse.stress_max[-1] == pytest.approx(fine.stress_max[-1], rel=0.02), \
        (coarse.stress_max[-1], fine.stress_max[-1])
    assert coarse.stress_max_leaf[-1] == fine.stress_max_leaf[-1]
    h = (0.864 - 0.075) / load_design("taper-4leaf").elements_per_half_leaf
    assert abs(coarse.stress_max_position[-1] - fine.stress_max_position[-1]) <= h


# ----------------------------------------------------------------------------- beam tangent

def _beam_energy(X0a, X0b, da, db, EA, kb):
    """Strain energy of each element from the definitions (docs/specification.md §9), written here."""
    e0 = X0b - X0a
    e = e0 + db[:, :2] - da[:, :2]
    l0, l = np.hypot(*e0.T), np.hypot(*e.T)
    rot = np.unwrap(np.arctan2(e[:, 1], e[:, 0]) - np.arctan2(e0[:, 1], e0[:, 0]))
    rot = (rot + np.pi) % (2 * np.pi) - np.pi                   # β - β0 in (-π, π]
    th = np.stack([da[:, 2] - rot, db[:, 2] - rot], axis=1)
    return 0.5 * EA * (l - l0) ** 2 / l0 + 0.5 * np.einsum("ni,nij,nj->n", th, kb, th)


def _random_elements(rng, n, balanced):
    l0 = rng.uniform(0.02, 0.08, n)
    beta0 = rng.uniform(-np.pi, np.pi, n)
    X0a = rng.normal(0.0, 0.5, (n, 2))
    X0b = X0a + l0[:, None] * np.stack([np.cos(beta0), np.sin(beta0)], axis=1)
    t = rng.uniform(0.010, 0.025, n)
    EI = E * WIDTH * t**3 / 12
    EA = E * WIDTH * t
    if balanced:
        EA = EI / l0**2 * rng.uniform(2.0, 10.0, n)     # all K terms of one magnitude
    # a tapered element: a non-diagonal SPD end-moment matrix around EI/l0·[[4, 2], [2, 4]]
    kb = (EI / l0)[:, None, None] * np.array([[4.0, 2.0], [2.0, 4.0]])
    kb = kb * (1 + 0.3 * rng.uniform(-1, 1, (n, 1, 1)))
    kb[:, 0, 0] *= rng.uniform(0.7, 1.3, n)
    # large rigid rotation + moderate deformation
    phi = rng.uniform(-1.2, 1.2, n)
    stretch = rng.uniform(-0.05, 0.05, n) if balanced else rng.uniform(-2e-3, 2e-3, n)
    ea = rng.normal(0.0, 0.2, (n, 2)) * l0[:, None]
    e_new = (1 + stretch)[:, None] * np.stack([np.cos(beta0 + phi), np.sin(beta0 + phi)], 1) * l0[:, None]
    da = np.column_stack([ea, phi + rng.uniform(-0.3, 0.3, n)])
    db = np.column_stack([ea + e_new - (X0b - X0a), phi + rng.uniform(-0.3, 0.3, n)])
    return X0a, X0b, da, db, EA, kb, l0


@pytest.mark.parametrize("balanced", [True, False])
def test_corotational_force_and_tangent_by_central_differences(balanced):
    rng = np.random.default_rng(20261213 + balanced)
    n = 40
    X0a, X0b, da, db, EA, kb, l0 = _random_elements(rng, n, balanced)
    f, K, local, l = corotational(X0a, X0b, da, db, EA, kb)
    assert f.shape == (n, 6) and K.shape == (n, 6, 6)
    d = np.concatenate([da, db], axis=1)                        # (n, 6)
    scale = np.array([1, 1, 0, 1, 1, 0])[None, :] * l0[:, None] + np.array([0, 0, 1, 0, 0, 1])[None, :]
    h = 1e-6 * scale                                            # (n, 6): m for x, z; rad for θ
    f_fd = np.zeros_like(f)
    K_fd = np.zeros_like(K)
    for j in range(6):
        dp, dm = d.copy(), d.copy()
        dp[:, j] += h[:, j]
        dm[:, j] -= h[:, j]
        f_fd[:, j] = (_beam_energy(X0a, X0b, dp[:, :3], dp[:, 3:], EA, kb)
                      - _beam_energy(X0a, X0b, dm[:, :3], dm[:, 3:], EA, kb)) / (2 * h[:, j])
        fp = corotational(X0a, X0b, dp[:, :3], dp[:, 3:], EA, kb)[0]
        fm = corotational(X0a, X0b, dm[:, :3], dm[:, 3:], EA, kb)[0]
        K_fd[:, :, j] = (fp - fm) / (2 * h[:, j])[:, None]
    # f is the gradient of the strain energy (so the element is conservative) ...
    err_f = np.abs(f_fd - f).max(axis=1) / np.abs(f).max(axis=1)
    assert err_f.max() < 1e-5, err_f.max()
    # ... and K is the derivative of f
    err_K = np.abs(K_fd - K).max(axis=(1, 2)) / np.abs(K).max(axis=(1, 2))
    assert err_K.max() < 1e-5, err_K.max()
    # the tangent of a hyperelastic element is symmetric
    np.testing.assert_allclose(K, np.swapaxes(K, 1, 2), rtol=0, atol=1e-9 * np.abs(K).max())
    # local forces: N = EA (l - l0)/l0
    np.testing.assert_allclose(local[:, 0], EA * (l - l0) / l0, rtol=1e-10)


def test_corotational_residual_only_path_matches_the_full_one():
    """The force-only path (Newton's residual evaluations) gives the forces of the path
    with the tangent, damping forces included, and leaves the tangent empty."""
    rng = np.random.default_rng(11)
    n = 30
    X0a, X0b, da, db, EA, kb, l0 = _random_elements(rng, n, balanced=False)
    va, vb = rng.normal(0, 0.5, (n, 3)), rng.normal(0, 0.5, (n, 3))
    full = corotational(X0a, X0b, da, db, EA, kb, va, vb, 2e-4, 3e3, True)
    lean = corotational(X0a, X0b, da, db, EA, kb, va, vb, 2e-4, 3e3, False)
    np.testing.assert_allclose(lean[0], full[0], rtol=1e-12, atol=1e-12 * np.abs(full[0]).max())
    np.testing.assert_array_equal(lean[2], full[2])
    np.testing.assert_array_equal(lean[3], full[3])
    assert lean[1].shape == (0, 6, 6)
    # the damping forces are there: without velocities the forces differ
    still = corotational(X0a, X0b, da, db, EA, kb, 0 * va, 0 * vb, 2e-4, 3e3, False)[0]
    assert np.abs(still - lean[0]).max() > 1e-3 * np.abs(lean[0]).max()


def test_corotational_rigid_body_motion_is_stress_free():
    rng = np.random.default_rng(7)
    n = 10
    X0a, X0b, _, _, EA, kb, l0 = _random_elements(rng, n, balanced=False)
    phi = rng.uniform(-2.5, 2.5, n)
    c, s = np.cos(phi), np.sin(phi)
    R = np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)          # (n, 2, 2)
    shift = rng.normal(0, 0.3, (n, 2))
    da = np.column_stack([np.einsum("nij,nj->ni", R, X0a) + shift - X0a, phi])
    db = np.column_stack([np.einsum("nij,nj->ni", R, X0b) + shift - X0b, phi])
    f, _, local, _ = corotational(X0a, X0b, da, db, EA, kb)
    assert np.abs(f).max() <= 1e-9 * np.abs(EA).max()
    assert np.abs(local[:, 1:]).max() <= 1e-9 * np.abs(kb).max()


# ----------------------------------------------------------------------------- contact tangent

LAW = NormalLaw(stiffness=1e11, exponent=2.0, linear_stiffness=1e6, damping=1e4, ramp=1e-4)
FRICTION = Friction(stick_stiffness=2e8)
MU_S, MU_D = 0.25, 0.15


def _rot(o, th):
    c, s = np.cos(th), np.sin(th)
    return np.stack([o[..., 0] * c - o[..., 1] * s, o[..., 0] * s + o[..., 1] * c], axis=-1)


def _contact_points(X0, q, off0):
    pos = X0 + np.stack([q[:, 0::3], q[:, 1::3]], axis=-1) + _rot(off0, q[:, 2::3])
    return pos[:, 0], pos[:, 1], pos[:, 2]


def _contact_states(rng, n, penetration):
    """Random node-to-segment states: a pad point of a lower leaf's node against the
    bottom-fibre segment of the leaf above, front (+1) or rear (-1) half, displaced and
    rotated, then moved along the normal to the given penetration (m)."""
    side = rng.choice([-1.0, 1.0], n)
    seg = rng.uniform(0.03, 0.07, n)
    beta = rng.uniform(-0.3, 0.3, n)
    tau0 = side[:, None] * np.stack([np.cos(beta), np.sin(beta)], axis=-1)   # clamp -> tip
    up0 = np.stack([-np.sin(beta), np.cos(beta)], axis=-1)
    t_m, t_s = rng.uniform(0.012, 0.024, n), rng.uniform(0.012, 0.024, n)
    pad = rng.uniform(0.0, 0.01, n)
    Xa = rng.normal(0.0, 0.3, (n, 2))
    Xb = Xa + seg[:, None] * tau0
    fibre = Xa + rng.uniform(0.2, 0.8, n)[:, None] * (Xb - Xa) - 0.5 * t_m[:, None] * up0
    Xs = fibre - (0.5 * t_s + pad)[:, None] * up0
    X0 = np.stack([Xs, Xa, Xb], axis=1)                                       # (n, 3, 2)
    off0 = np.stack([(0.5 * t_s + pad)[:, None] * up0, -0.5 * t_m[:, None] * up0,
                     -0.5 * t_m[:, None] * up0], axis=1)
    q = np.zeros((n, 9))
    q[:, [0, 1, 3, 4, 6, 7]] = rng.normal(0.0, 2e-3, (n, 6))
    q[:, [2, 5, 8]] = rng.normal(0.0, 0.03, (n, 3))
    P, A, B = _contact_points(X0, q, off0)
    tau = (B - A) / np.linalg.norm(B - A, axis=1)[:, None]
    nu = side[:, None] * np.stack([-tau[:, 1], tau[:, 0]], axis=-1)
    g = np.einsum("ij,ij->i", A - P, nu)
    q[:, :2] += (g + penetration)[:, None] * nu      # move P along ν: gap becomes -penetration
    arc0 = rng.uniform(0.0, 0.5, n)
    return X0, q, off0, side, arc0, seg


def _gap_and_slip(case, q):
    """Gap g = (A - P)·ν and slip coordinate S = S_A + ξ·L0, ξ = (P - A)·τ / |B - A|,
    from the kinematics written out here (docs/specification.md §9)."""
    X0, _, off0, side, arc0, len0 = case
    P, A, B = _contact_points(X0, q, off0)
    L = np.linalg.norm(B - A, axis=1)
    tau = (B - A) / L[:, None]
    nu = side[:, None] * np.stack([-tau[:, 1], tau[:, 0]], axis=-1)
    g = np.einsum("ij,ij->i", A - P, nu)
    xi = np.einsum("ij,ij->i", P - A, tau) / L
    return g, arc0 + xi * len0


def _contact_call(case, q, qdot, f_old, S_old, stick_old):
    X0, _, off0, side, arc0, len0 = case
    n = len(side)
    return node_to_segment(X0, q, qdot, off0, side, arc0, len0, LAW, f_old, S_old, stick_old,
                           np.full(n, MU_S), np.full(n, MU_D), FRICTION, 1e-3)


@pytest.mark.parametrize("penetration", [5e-5, 3e-4])   # inside / beyond the damping ramp
@pytest.mark.parametrize("moving", [False, True])
@pytest.mark.parametrize("regime", ["stick", "slip"])
def test_contact_tangent_by_central_differences(penetration, moving, regime):
    rng = np.random.default_rng([int(penetration * 1e6), int(moving), int(regime == "stick")])
    n = 8
    case = _contact_states(rng, n, penetration)
    q = case[1]
    qdot = rng.normal(0.0, 0.01, (n, 9)) if moving else np.zeros((n, 9))
    r0 = _contact_call(case, q, qdot, np.zeros(n), np.zeros(n), np.ones(n, dtype=bool))
    Fn, S = r0.F_n, r0.S
    assert np.all(Fn > 0)
    k_t = FRICTION.stick_stiffness
    sign = rng.choice([-1.0, 1.0], n)
    if regime == "stick":     # trial force well inside the cone: ±0.4 μ_s F_n
        f_old = 0.1 * MU_S * Fn * sign
        S_old = S - 0.3 * MU_S * Fn / k_t * sign
        stick_old = np.ones(n, dtype=bool)
    else:                     # trial force far outside: 5 μ_s F_n
        f_old = 0.5 * MU_D * Fn * sign
        S_old = S - 5.0 * MU_S * Fn / k_t * sign
        stick_old = rng.random(n) < 0.5
    r = _contact_call(case, q, qdot, f_old, S_old, stick_old)
    assert np.all(r.stick == (regime == "stick"))
    # the return mapping, written out
    if regime == "stick":
        np.testing.assert_allclose(r.f_t, f_old + k_t * (r.S - S_old), rtol=1e-10)
    else:
        np.testing.assert_allclose(r.f_t, MU_D * r.F_n * sign, rtol=1e-10)
    # the generalised force is work-conjugate to the gap and the slip coordinate:
    # f = -F_n ∂g/∂q + f_t ∂S/∂q, gradients by central differences of the kinematics above
    g_ref, S_ref = _gap_and_slip(case, q)
    np.testing.assert_allclose(r.gap, g_ref, rtol=1e-9)
    np.testing.assert_allclose(r.S, S_ref, rtol=1e-12, atol=1e-12)
    grad_g, grad_S = np.zeros((n, 9)), np.zeros((n, 9))
    for j in range(9):
        e = np.zeros(9)
        e[j] = 1e-7
        (gp, Sp), (gm, Sm) = _gap_and_slip(case, q + e), _gap_and_slip(case, q - e)
        grad_g[:, j], grad_S[:, j] = (gp - gm) / 2e-7, (Sp - Sm) / 2e-7
    f_ref = -r.F_n[:, None] * grad_g + r.f_t[:, None] * grad_S
    err_f = np.abs(r.f - f_ref).max(axis=1) / np.abs(f_ref).max(axis=1)
    assert err_f.max() < 1e-6, err_f
    if not moving:
        # gap and normal law, written out: F_n = k g^e + k_lin g (no damping at rest)
        np.testing.assert_allclose(r.gap, -penetration, rtol=1e-8)
        np.testing.assert_allclose(r.F_n, LAW.stiffness * penetration**LAW.exponent
                                   + LAW.linear_stiffness * penetration, rtol=1e-8)
    # central differences of the force, q only (velocities and history held)
    h = np.array([1e-8, 1e-8, 1e-7] * 3)                       # m, m, rad
    K_fd = np.zeros((n, 9, 9))
    for j in range(9):
        e = np.zeros(9)
        e[j] = h[j]
        fp = _contact_call(case, q + e, qdot, f_old, S_old, stick_old)
        fm = _contact_call(case, q - e, qdot, f_old, S_old, stick_old)
        assert np.all(fp.stick == r.stick) and np.all(fm.stick == r.stick)
        K_fd[:, :, j] = (fp.f - fm.f) / (2 * h[j])
    err = np.abs(K_fd - r.K).max(axis=(1, 2)) / np.abs(r.K).max(axis=(1, 2))
    assert err.max() < 1e-5, err


# ----------------------------------------------------------------------------- validation

def _valid_doc() -> dict:
    return {"name": "two-leaf", "geometry": {"width_mm": 90.0, "clamp_length_mm": 100.0,
                                             "camber_mm": 80.0},
            "leaf": [{"front_length_mm": 800.0, "thickness_centre_mm": 24.0,
                      "thickness_end_mm": 12.0, "taper": "parabolic",
                      "taper_start_mm": 60.0, "taper_end_mm": 700.0},
                     {"front_length_mm": 700.0, "thickness_centre_mm": 20.0}],
            "friction": {"interleaf_static": 0.25, "interleaf_dynamic": 0.15}}


def test_valid_design_loads():
    d = design_from_dict(_valid_doc())
    assert len(d.leaves) == 2
    assert d.leaves[0].thickness_end == pytest.approx(0.012)
    assert d.leaves[1].rear_length == pytest.approx(0.700)       # rear defaults to front


def _bad(change):
    doc = _valid_doc()
    change(doc)
    with pytest.raises(DesignError) as info:
        design_from_dict(doc)
    return info.value


@pytest.mark.parametrize("change, field, value", [
    (lambda d: d["leaf"][1].update(thickness_centre_mm=-5.0), "leaf[2].thickness_centre_mm", "-5"),
    (lambda d: d["leaf"][0].update(thickness_end_mm=30.0), "leaf[1].thickness_end_mm", "30"),
    (lambda d: d["leaf"][1].update(front_length_mm=850.0), "leaf[2].front_length_mm", "850"),
    (lambda d: d["geometry"].update(camber_inch=3.0), "geometry.camber_inch", "unknown"),
    (lambda d: d["friction"].update(interleaf_dynamic=0.3), "friction.interleaf_dynamic", "0.3"),
])
def test_bad_design_names_the_field(change, field, value):
    err = _bad(change)
    assert isinstance(err, ValueError)
    message = str(err)
    assert field in message, message
    assert value in message, message
    assert any(field in p for p in err.problems)


def test_bad_design_reports_every_problem():
    def change(d):
        d["leaf"][1]["thickness_centre_mm"] = -5.0
        d["friction"]["interleaf_dynamic"] = 0.3
        d["geometry"]["camber_inch"] = 3.0
    err = _bad(change)
    for field in ("leaf[2].thickness_centre_mm", "friction.interleaf_dynamic", "geometry.camber_inch"):
        assert any(field in p for p in err.problems), err.problems
