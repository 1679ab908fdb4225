"""The banded linear algebra of the hot path against numpy's dense solve: the profile LU
without pivoting, its pivoted fallback, and the static stiffness (a Schur complement)."""
import numpy as np
import pytest

from leafspring_fmu import LeafSpring
from leafspring_fmu.solver import factor, pivoted_factor, profile_bilinear, solve

KL = KU = 5


def _profile_matrix(rng, n, dominant=True):
    """A random matrix with a symmetric profile inside the band; returns the dense matrix,
    its band (n, kl+ku+1) and the envelope ``reach``."""
    first = np.maximum(np.arange(n) - rng.integers(0, KL + 1, n), 0)
    A = np.zeros((n, n))
    for i in range(n):
        for j in range(first[i], i):
            A[i, j], A[j, i] = rng.normal(), rng.normal()
        A[i, i] = (2 * KL + 2) * (1 if dominant else 0) + rng.uniform(0.5, 1.0)
    band = np.zeros((n, KL + KU + 1))
    for j in range(n):
        for i in range(max(0, j - KU), min(n, j + KL + 1)):
            band[j, KU + i - j] = A[i, j]
    reach = np.arange(n)
    for i in range(n):
        reach[first[i]:i] = np.maximum(reach[first[i]:i], i)
    return A, band, reach


def test_profile_lu_solves_like_numpy():
    rng = np.random.default_rng(3)
    n = 60
    A, band, reach = _profile_matrix(rng, n)
    mass = rng.uniform(1.0, 2.0, n)
    b = rng.normal(size=n)
    lu, piv, ok = factor(band.copy(), 0.7, mass, KL, KU, reach)
    assert ok and piv[0] == 0
    x = solve(lu, KL, KU, reach, piv, b)
    np.testing.assert_allclose(x, np.linalg.solve(0.7 * A + np.diag(mass), b), rtol=1e-12, atol=1e-13)


@pytest.mark.parametrize("first_b, first_c", [(27, 31), (31, 27), (0, 0), (59, 59)])
def test_bilinear_form_of_the_inverse_sweeps_only_where_b_and_c_are_nonzero(first_b, first_c):
    """cᵀA⁻¹b with b zero before first_b and c before first_c (as the seat couples to a
    few DOFs mid-band) equals the dense answer."""
    rng = np.random.default_rng(5)
    n = 60
    A, band, reach = _profile_matrix(rng, n)
    b, c = rng.normal(size=n), rng.normal(size=n)
    b[:first_b], c[:first_c] = 0.0, 0.0
    lu, piv, ok = factor(band.copy(), 1.0, np.zeros(n), KL, KU, reach)
    assert ok
    assert profile_bilinear(lu, KL, KU, reach, b, c) == pytest.approx(c @ np.linalg.solve(A, b),
                                                                       rel=1e-12)


def test_a_matrix_that_needs_pivoting_goes_to_lapack():
    rng = np.random.default_rng(4)
    n = 40
    A, band, reach = _profile_matrix(rng, n)
    A[0, 0] = band[0, KU] = 0.0                     # a zero first pivot
    A[1, 0] = A[0, 1] = band[0, KU + 1] = band[1, KU - 1] = 3.0
    b = rng.normal(size=n)
    _, _, ok = factor(band.copy(), 1.0, np.zeros(n), KL, KU, reach)
    assert not ok
    lu, piv, ok = pivoted_factor(band, 1.0, np.zeros(n), KL, KU)
    assert ok and piv[0] >= 1
    x = solve(lu, KL, KU, reach, piv, b)
    np.testing.assert_allclose(x, np.linalg.solve(A, b), rtol=1e-11, atol=1e-12)


@pytest.mark.parametrize("z", [0.02, 0.05003])
def test_static_stiffness_is_the_schur_complement_of_the_dense_tangent(z):
    spring = LeafSpring("taper-4leaf")
    spring.quasi_static([z], increment=2e-3)
    st = spring.state
    before, h = st.tangent
    ev = spring.structure.evaluate(st.u, np.zeros_like(st.u), before, h, 0.0)
    n, kl, ku = spring.dofs.n_unknown, spring.structure.asm.kl, spring.structure.asm.ku
    K = np.zeros((n, n))
    band = ev["band"]                               # (ldab, n) view
    for j in range(n):
        for i in range(max(0, j - ku), min(n, j + kl + 1)):
            K[i, j] = band[ku + i - j, j]
    iz = spring.dofs.seat_z - n
    dense = ev["K_kk"][iz, iz] - ev["K_ku"][iz] @ np.linalg.solve(K, ev["K_uk"][:, iz])
    assert spring.stiffness() == pytest.approx(dense, rel=1e-9)
