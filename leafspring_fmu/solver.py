"""Time integration coefficients and banded linear algebra.

Generalized-α (Chung & Hulbert 1993) with spectral radius ρ∞:
α_m = (2ρ∞ − 1)/(ρ∞ + 1), α_f = ρ∞/(ρ∞ + 1), γ = ½ − α_m + α_f, β = ¼(1 − α_m + α_f)².
Equilibrium at the intermediate point:
M[(1 − α_m)a₁ + α_m a₀] + (1 − α_f) f(u₁, v₁) + α_f f₀ = 0 (prescribed seat motion
enters through f), Newmark updates for u₁, v₁.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import llvmlite.binding as llvm
import numpy as np
from numba import config, types, uint64
from numba.extending import get_cython_function_address

from .assembly import RESIDUAL_ONLY, TANGENT, assemble_system
from .jit import callee, inlined, kernel
from .records import History, Jacobian
from .substeps import StepControl


@dataclass(frozen=True)
class GeneralizedAlpha:
    """The integrator with spectral radius ``rho_inf`` and the sub-stepping of its
    dynamic steps (``substeps.StepControl``)."""
    rho_inf: float = 0.8
    step_control: StepControl = field(default_factory=StepControl)

    @property
    def alpha_m(self) -> float:
        return (2 * self.rho_inf - 1) / (self.rho_inf + 1)

    @property
    def alpha_f(self) -> float:
        return self.rho_inf / (self.rho_inf + 1)

    @property
    def gamma(self) -> float:
        return 0.5 - self.alpha_m + self.alpha_f

    @property
    def beta(self) -> float:
        return 0.25 * (1 - self.alpha_m + self.alpha_f) ** 2


@inlined
def copy_into(target, source):
    """target[:] = source for 1-D arrays of the same length, as a loop: numba's slice
    assignment compiles a formatted shape-mismatch message into every kernel that uses
    it (seconds of compile time each)."""
    for i in range(source.shape[0]):
        target[i] = source[i]


@inlined
def same_values(a, b):
    """``np.array_equal`` of 1-D arrays, as a loop (numba's version compiles a broadcasting
    comparison for each pair of array types)."""
    if a.shape[0] != b.shape[0]:
        return False
    for i in range(a.shape[0]):
        if a[i] != b[i]:
            return False
    return True


@callee
def dynamic_residual(mass, a, a0, R, f0, alpha_m, alpha_f, n):
    """Generalized-α residual of the unknowns, (n,), and its max norm; ``mass`` the mass
    rows of ``records.Control`` (n, 2km + 1): M[i, i + j − km] at [i, j]."""
    res = np.empty(n)
    norm = 0.0
    km = mass.shape[1] // 2
    for i in range(n):
        if km == 0:         # lumped (the beam): no inner loop, a quarter of the time
            inertia = mass[i, 0] * ((1.0 - alpha_m) * a[i] + alpha_m * a0[i])
        else:
            inertia = 0.0
            for j in range(max(0, km - i), min(2 * km + 1, n + km - i)):
                col = i + j - km
                inertia += mass[i, j] * ((1.0 - alpha_m) * a[col] + alpha_m * a0[col])
        r = inertia + (1.0 - alpha_f) * R[i] + alpha_f * f0[i]
        res[i] = r
        if not abs(r) <= norm:          # also catches NaN
            norm = abs(r) if r == r else np.inf
    return res, norm


@callee
def add_mass(band, mass, coef, weight, ku):
    """The inertia term of the Jacobian: the diagonal coef·M_ii (n,) to hand to ``factor``
    (as its ``diag``), and the off-diagonal coef·M_ij / weight added into ``band``
    (n, ldab) (``factor`` scales the band by ``weight``); ``mass`` as
    ``dynamic_residual``'s (lumped: nothing off the diagonal)."""
    n = mass.shape[0]
    km = mass.shape[1] // 2
    diag = np.empty(n)
    for i in range(n):
        diag[i] = coef * mass[i, km]
    if km > 0 and coef != 0.0:
        for i in range(n):
            for j in range(max(0, km - i), min(2 * km + 1, n + km - i)):
                col = i + j - km
                if col != i:
                    band[col, ku + i - col] += coef * mass[i, j] / weight
    return diag


@callee
def newmark_predict(u, v, a, u0, v0, a0, dudz, seat_lead, h, beta, gamma, n):
    """Predictor of the unknowns (in place): constant-velocity extrapolation plus the
    static following ``dudz`` of how far the seat leads its own extrapolation
    (``seat_lead`` = Δz − h·ż₀, m), with the Newmark acceleration and velocity."""
    for i in range(n):
        u[i] = u0[i] + h * v0[i] + dudz[i] * seat_lead
        a[i] = (u[i] - u0[i] - h * v0[i] - h * h * (0.5 - beta) * a0[i]) / (beta * h * h)
        v[i] = v0[i] + h * ((1.0 - gamma) * a0[i] + gamma * a[i])


@callee
def newmark_correct(u, v, a, du, u0, v0, a0, h, beta, gamma, n):
    """u += du for the unknowns and the Newmark acceleration and velocity that go with it
    (in place)."""
    for i in range(n):
        u[i] += du[i]
        a[i] = (u[i] - u0[i] - h * v0[i] - h * h * (0.5 - beta) * a0[i]) / (beta * h * h)
        v[i] = v0[i] + h * ((1.0 - gamma) * a0[i] + gamma * a[i])


# LAPACK's banded LU, callable from compiled (and cached) code: scipy's Cython LAPACK
# (Fortran ABI) registered as external symbols
llvm.add_symbol("leafspring_dgbtrf", get_cython_function_address("scipy.linalg.cython_lapack", "dgbtrf"))
llvm.add_symbol("leafspring_dgbtrs", get_cython_function_address("scipy.linalg.cython_lapack", "dgbtrs"))
_VP = types.voidptr
_dgbtrf = types.ExternalFunction("leafspring_dgbtrf", types.void(*[_VP] * 8))
_dgbtrs = types.ExternalFunction("leafspring_dgbtrs", types.void(*[_VP] * 11))


@callee
def lapack_band(band, kl):
    """The band (n, kl + ku + 1) with the kl rows on top that LAPACK's pivoted LU fills."""
    n, ldab = band.shape
    ab = np.zeros((n, ldab + kl))
    for i in range(n):
        copy_into(ab[i, kl:], band[i])
    return ab


@callee
def band_factor(ab, kl, ku, piv):
    """In-place LU of ``ab`` (n, 2kl+ku+1) = LAPACK column-major (``lapack_band``);
    returns info."""
    n, ldab = ab.shape
    dims = np.array([n, kl, ku, ldab, 0], dtype=np.int32)
    _dgbtrf(dims[0:].ctypes, dims[0:].ctypes, dims[1:].ctypes, dims[2:].ctypes, ab.ctypes,
            dims[3:].ctypes, piv.ctypes, dims[4:].ctypes)
    return dims[4]


@callee
def band_solve(ab, kl, ku, piv, rhs):
    """Solve with the factors of ``band_factor``; returns a new vector."""
    n, ldab = ab.shape
    dims = np.array([n, kl, ku, 1, ldab, 0], dtype=np.int32)
    trans = np.array([78], dtype=np.uint8)          # 'N'
    x = rhs.copy()
    _dgbtrs(trans.ctypes, dims[0:].ctypes, dims[1:].ctypes, dims[2:].ctypes, dims[3:].ctypes,
            ab.ctypes, dims[4:].ctypes, piv.ctypes, x.ctypes, dims[0:].ctypes, dims[5:].ctypes)
    return x


PIVOT_FLOOR = 1e-13     # smallest pivot of the LU without pivoting, relative to the largest
                        # diagonal entry; below it LAPACK's pivoted LU takes over


# The profile LU and its solves index the band as a flat vector with unsigned offsets:
# numba checks every signed index for wrap-around (negative indices), which keeps LLVM
# from vectorising these short inner loops (3x slower). Run as Python (NUMBA_DISABLE_JIT)
# they index with ints: numba's uint64() there is a call of ~10 µs, 80 % of such a run.
if config.DISABLE_JIT:
    uint64 = int
@callee
def profile_factor(ab, kl, ku, reach):
    """In-place LU without pivoting of the band ``ab`` (n, kl+ku+1) (the storage of
    ``assembly.BandedAssembler``), inside the envelope: column k of L and row k of U end at row/column ``reach[k]``
    (fill included; ``DofMap.reach``). A fifth of the time of LAPACK's pivoted band LU
    for the leaf stack. Returns False (``ab`` then spoilt) when a pivot falls below
    PIVOT_FLOOR: the matrix needs pivoting."""
    n, ldab = ab.shape
    d = ku
    a = ab.reshape(-1)
    scale = 0.0
    for k in range(n):
        scale = max(scale, abs(a[uint64(k * ldab + d)]))
    floor = PIVOT_FLOOR * scale
    for k in range(n):
        col_k = uint64(k * ldab + d + 1)            # a[col_k + m] = A[k + 1 + m, k]
        p = a[col_k - uint64(1)]
        if not abs(p) > floor:                      # also NaN
            return False
        w = uint64(reach[k] - k)
        inv = 1.0 / p
        for m in range(w):
            a[col_k + uint64(m)] *= inv             # l_ik
        # the updates run over whole vectors of 4: past the envelope l_ik = 0 and the
        # band still has room (w4 <= kl), so they subtract exact zeros (10 % faster)
        w4 = min((w + uint64(3)) & ~uint64(3), uint64(kl))
        for j in range(k + 1, reach[k] + 1):
            col_j = uint64(j * ldab + d - j + k + 1)    # a[col_j + m] = A[k + 1 + m, j]
            akj = a[col_j - uint64(1)]
            if akj != 0.0:
                for m in range(w4):
                    a[col_j + uint64(m)] -= a[col_k + uint64(m)] * akj
    return True


@callee
def profile_solve(ab, kl, ku, reach, rhs):
    """Solve with the factors of ``profile_factor`` (same ``reach``); returns a new vector."""
    n, ldab = ab.shape
    d = ku
    a = ab.reshape(-1)
    x = rhs.copy()
    for k in range(n):                              # L y = b, unit lower, column k of L
        xk = x[k]                                   # ends at row reach[k]
        col_k = uint64(k * ldab + d + 1)
        row = uint64(k + 1)
        for m in range(uint64(reach[k] - k)):
            x[row + uint64(m)] -= a[col_k + uint64(m)] * xk
    top = n - 1
    for k in range(n - 1, -1, -1):                  # U x = y, column k of U starts at the
        while top > 0 and reach[top - 1] >= k:      # first row whose reach gets to k
            top -= 1
        x[k] /= a[uint64(k * ldab + d)]
        xk = x[k]
        col_k = uint64(k * ldab + d - k + top)      # a[col_k + m] = A[top + m, k]
        for m in range(uint64(k - top)):
            x[uint64(top) + uint64(m)] -= a[col_k + uint64(m)] * xk
    return x


@kernel
def profile_bilinear(ab, kl, ku, reach, b, c):
    """cᵀ·A⁻¹·b with the factors of ``profile_factor`` for b, c (n,) that are zero before
    some index (a coupling to a few DOFs): the forward sweep starts at b's first nonzero,
    the backward sweep stops at c's (the seat sits mid-band: half a solve)."""
    n, ldab = ab.shape
    d = ku
    a = ab.reshape(-1)
    first_b, first_c = n, n
    for k in range(n - 1, -1, -1):
        if b[k] != 0.0:
            first_b = k
        if c[k] != 0.0:
            first_c = k
    x = b.copy()
    for k in range(first_b, n):                     # L y = b from b's first nonzero
        xk = x[k]
        col_k = uint64(k * ldab + d + 1)
        row = uint64(k + 1)
        for m in range(uint64(reach[k] - k)):
            x[row + uint64(m)] -= a[col_k + uint64(m)] * xk
    top = n - 1
    for k in range(n - 1, first_c - 1, -1):         # U x = y down to c's first nonzero
        while top > 0 and reach[top - 1] >= k:
            top -= 1
        x[k] /= a[uint64(k * ldab + d)]
        xk = x[k]
        col_k = uint64(k * ldab + d - k + top)
        for m in range(uint64(k - top)):
            x[uint64(top) + uint64(m)] -= a[col_k + uint64(m)] * xk
    return np.dot(c[first_c:], x[first_c:]) if first_c < n else 0.0


@kernel
def factor(band, weight, diag, kl, ku, reach):
    """LU factors of weight·band + diag(diag) without pivoting, in place of ``band``
    (n, kl+ku+1). Returns (factors, pivots, ok); pivots[0] == 0 marks unpivoted factors
    (LAPACK's are 1-based). ok False: the matrix needs pivoting and ``band`` is spoilt;
    ``pivoted_factor`` of the matrix assembled again does it."""
    for i in range(band.shape[0]):
        for j in range(band.shape[1]):
            band[i, j] *= weight
        band[i, ku] += diag[i]
    return band, np.zeros(band.shape[0], dtype=np.int32), profile_factor(band, kl, ku, reach)


@kernel
def pivoted_factor(band, weight, diag, kl, ku):
    """LAPACK's pivoted LU of weight·band + diag(diag) (band intact). Returns (factors,
    pivots, ok)."""
    lu = lapack_band(band, kl)
    for i in range(band.shape[0]):
        for j in range(kl, lu.shape[1]):
            lu[i, j] *= weight
        lu[i, kl + ku] += diag[i]
    piv = np.zeros(band.shape[0], dtype=np.int32)
    return lu, piv, band_factor(lu, kl, ku, piv) == 0


@kernel
def solve(lu, kl, ku, reach, piv, rhs):
    """Solve with the factors of ``factor``; returns a new vector."""
    if piv.shape[0] > 0 and piv[0] == 0:
        return profile_solve(lu, kl, ku, reach, rhs)
    return band_solve(lu, kl, ku, piv, rhs)


CONVERGED, NOT_CONVERGED, SINGULAR, NON_FINITE = 0, 1, 2, 3


@callee
def _newton_correct(u, v, a, du, u0, v0, a0, h, beta, gamma, n, quasi_static):
    if quasi_static:
        for i in range(n):
            u[i] += du[i]
    else:
        newmark_correct(u, v, a, du, u0, v0, a0, h, beta, gamma, n)


@callee
def _mask(ev):
    """Friction and contact status of an evaluation: stick flags, closed flags, slider."""
    stick, Fn = ev.stick, ev.F_n
    m = np.empty(2 * stick.shape[0] + 1, dtype=np.bool_)
    for i in range(stick.shape[0]):
        m[i] = stick[i]
        m[stick.shape[0] + i] = Fn[i] > 0.0
    m[-1] = ev.slider_stick
    return m


@callee
def stick_slip_cycles(history, ev, slipped, cycling) -> bool:
    """Record in ``slipped`` (n_c + 3: the contacts, the slider, the shackle link's two
    pins) which of the closed friction contacts committed as sticking slip at this
    iterate ``ev``; mark in ``cycling`` those that slipped at an earlier iterate of the
    step and stick again at this one (an open contact neither sticks nor slips). True if
    any does."""
    n_c = history.stick.shape[0]
    found = False
    for c in range(n_c + 3):
        if c < n_c:
            committed, closed, sticks = history.stick[c], ev.F_n[c] > 0.0, ev.stick[c]
        elif c == n_c:
            committed, closed, sticks = history.slider[2] > 0.5, True, ev.slider_stick
        else:
            j = c - n_c - 1
            committed, closed = history.slider[7 + j] > 0.5, ev.pin_N[j] != 0.0
            sticks = ev.pin_stick[j]
        if not (committed and closed):
            continue
        if not sticks:
            slipped[c] = True
        elif slipped[c]:
            cycling[c] = True
            found = True
    return found


@callee
def broken_away(history, cycling):
    """``history`` with the contacts, the slider and the pins marked in ``cycling``
    (``stick_slip_cycles``) sliding from the step's start: the static limit was passed
    within the step."""
    stick, slider = history.stick.copy(), history.slider.copy()
    n_c = stick.shape[0]
    for c in range(n_c):
        if cycling[c]:
            stick[c] = False
    if cycling[n_c]:
        slider[2] = 0.0
    for j in range(2):
        if cycling[n_c + 1 + j]:
            slider[7 + j] = 0.0
    return History(history.f, history.S, stick, history.elem, slider)


@inlined
def newton_solve(trial, start, f0, h, quasi_static, control, jacobian, system, history):
    """Modified Newton for one step (compiled): the factorised Jacobian is kept across
    iterations and steps while the residual contracts by ``control.contraction`` per
    iteration; otherwise the iterate goes back and takes a full Newton step, and a full
    step that increases the residual is backtracked (down to ``control.min_step``).

    trial: ``records.Motion`` (u, v, a) entering as the predictor (knowns set), updated
    in place; start: the Motion of the step's start and f0 its internal force; control
    (``records.Control``), system (``records.System``), history (``records.History``:
    the committed friction history); jacobian: ``records.Jacobian``, only read (a renewal
    allocates new factors, so a saved state keeps its own). Inlined into
    ``step_kernel.advance`` (its only caller): as a kernel of its own, the assembly,
    factorisations and solves it calls would be optimised and compiled once more.

    Break-away: at the static limit (μs > μd) a sticking contact's discrete step can have
    no consistent solution, sticking beyond the limit and slipping below it, and the
    iterates cycle between the two at any step size. A contact (or the slider) that still
    goes from slip back to stick in the second half of the iterations has passed its
    static limit within the step: it slides from the step's start (``broken_away``; the
    commit does not read the stick flags, so it needs no other history).
    Returns (status, iterations, ``records.Evaluation``, the Jacobian, norm, scale)."""
    u, v, a = trial
    u0, v0, a0 = start
    lu, piv, have_lu = jacobian
    beta, gamma, alpha_f = control.beta, control.gamma, control.alpha_f
    max_iter, min_step = control.max_iter, control.min_step
    n, kl, ku, reach = system.n, system.kl, system.ku, system.reach
    c_factor = 0.0 if quasi_static else gamma / (beta * h)
    mass_coef = 0.0 if quasi_static else (1.0 - control.alpha_m) / (beta * h * h)
    fresh = False
    norm_prev = np.inf
    step_length = 1.0
    mask_prev = np.zeros(0, dtype=np.bool_)
    last_u, last_v, last_a = u.copy(), v.copy(), a.copy()
    du = np.zeros(n)
    have_last = False
    # the tangent is assembled only where a factorisation needs it: with a kept
    # Jacobian an iteration costs one residual evaluation
    ev = assemble_system(u, v, h, c_factor, system, history, not have_lu)
    last_ev = ev
    res = np.zeros(n)
    last_res = res
    norm, scale = np.inf, 0.0
    slipped = np.zeros(history.stick.shape[0] + 3, dtype=np.bool_)
    cycling = np.zeros_like(slipped)
    for it in range(max_iter):
        if it > 0:
            ev = assemble_system(u, v, h, c_factor, system, history, RESIDUAL_ONLY)
        R = ev.R
        if quasi_static:
            res = R[:n].copy()
            norm = 0.0
            for i in range(n):
                if not abs(res[i]) <= norm:
                    norm = abs(res[i]) if res[i] == res[i] else np.inf
        else:
            res, norm = dynamic_residual(control.mass, a, a0, R, f0, control.alpha_m, alpha_f, n)
        scale = control.force_floor
        for i in range(n, R.shape[0]):
            scale = max(scale, abs(R[i]))
        mask = _mask(ev)
        settled = mask_prev.shape[0] == 0 or same_values(mask, mask_prev) or it >= max_iter // 2
        if norm <= control.rtol * scale and settled:
            return CONVERGED, it, ev, Jacobian(lu, piv, have_lu), norm, scale
        if stick_slip_cycles(history, ev, slipped, cycling) and it >= max_iter // 2:
            history = broken_away(history, cycling)
            have_lu, have_last = False, False
            mask_prev = np.zeros(0, dtype=np.bool_)
            continue
        if have_last and norm > control.contraction * norm_prev:
            if not fresh:
                copy_into(u, last_u)
                copy_into(v, last_v)
                copy_into(a, last_a)
                ev, res, norm = last_ev, last_res, norm_prev
                mask = _mask(ev)
                have_lu = False
            elif norm > norm_prev and step_length > min_step:
                step_length *= 0.5
                copy_into(u, last_u)
                copy_into(v, last_v)
                copy_into(a, last_a)
                _newton_correct(u, v, a, step_length * du, u0, v0, a0, h, beta, gamma, n,
                                quasi_static)
                continue
        mask_prev = mask
        if not have_lu:
            if not np.isfinite(norm):
                return NON_FINITE, it, ev, Jacobian(lu, piv, have_lu), norm, scale
            if ev.band.shape[0] == 0:
                ev = assemble_system(u, v, h, c_factor, system, history, TANGENT)
            weight = 1.0 if quasi_static else 1.0 - alpha_f
            diag = add_mass(ev.band, control.mass, mass_coef, weight, ku)
            lu, piv, ok = factor(ev.band, weight, diag, kl, ku, reach)     # the band is spent
            if not ok:
                band = assemble_system(u, v, h, c_factor, system, history, TANGENT).band
                diag = add_mass(band, control.mass, mass_coef, weight, ku)
                lu, piv, ok = pivoted_factor(band, weight, diag, kl, ku)
            if not ok:
                return SINGULAR, it, ev, Jacobian(lu, piv, False), norm, scale
            have_lu = True
            fresh = True
        else:
            fresh = False
        norm_prev = norm
        copy_into(last_u, u)
        copy_into(last_v, v)
        copy_into(last_a, a)
        last_ev, last_res = ev, res
        have_last = True
        du = solve(lu, kl, ku, reach, piv, -res)
        step_length = 1.0
        _newton_correct(u, v, a, du, u0, v0, a0, h, beta, gamma, n, quasi_static)
    return NOT_CONVERGED, max_iter, ev, Jacobian(lu, piv, have_lu), norm, scale
