"""Friction laws for one contact (numba-compiled scalars), docs/specification.md §4.3.

Both laws return the tangential force f conjugate to the slip coordinate S (the force
resisting S increasing). They accept complex arguments (complex-step tangents): every
branch decision uses the real part, so each branch is analytic in its inputs.

``elastic_slip``: return mapping of a stiff stick spring k_t. Trial f = f_old + k_t·ΔS;
stick while |f_trial| <= μ·F_n > 0 with μ = μ_s if the contact was sticking, μ_d if it was
slipping (so a slipping contact keeps slipping at μ_d until the slip reverses);
otherwise slip at |f| = μ_d·F_n. True stick at zero slip rate, rate independent.

``velocity_regularised``: the MSC.ADAMS law. μ(v) rises through zero with v between
±v_s (stiction velocity) to μ_s, then falls to μ_d at v_t (transition velocity), with
ADAMS' cubic STEP; f = μ(v)·F_n·sign(v). There is no force at zero slip rate, so a
loaded spring creeps and the quasi-static loop depends on the rate.
"""
from __future__ import annotations

import numpy as np

from .jit import callee

ELASTIC_SLIP, VELOCITY_REGULARISED = 0, 1
MODEL_CODES = {"elastic-slip": ELASTIC_SLIP, "velocity-regularised": VELOCITY_REGULARISED}


@callee
def elastic_slip(f_old, dS, F_n, stick_old, mu_s, mu_d, k_t):
    """Return mapping. Returns (f, stick). Without a friction limit (μ·F_n = 0: no
    friction, or an open contact) nothing sticks, not even at zero slip, where the
    tangent would otherwise be the stick spring's."""
    f_trial = f_old + k_t * dS
    limit = (mu_s if stick_old else mu_d) * F_n.real
    if limit > 0.0 and abs(f_trial.real) <= limit:
        return f_trial, True
    sign = 1.0 if f_trial.real > 0.0 else -1.0
    return mu_d * F_n * sign, False


@callee
def adams_step(x, x0, h0, x1, h1):
    """MSC.ADAMS STEP: cubic from (x0, h0) to (x1, h1), constant outside."""
    if x.real <= x0:
        return h0 + 0.0 * x
    if x.real >= x1:
        return h1 + 0.0 * x
    s = (x - x0) / (x1 - x0)
    return h0 + (h1 - h0) * s * s * (3.0 - 2.0 * s)


@callee
def velocity_regularised(v, F_n, mu_s, mu_d, v_s, v_t):
    """ADAMS friction force for slip velocity v (m/s). Returns (f, stick) with
    stick = |v| < v_s (the stiction regime)."""
    sign = 1.0 if v.real >= 0.0 else -1.0
    speed = sign * v
    if speed.real < v_s:
        return adams_step(v, -v_s, -mu_s, v_s, mu_s) * F_n, True
    return adams_step(speed, v_s, mu_s, v_t, mu_d) * F_n * sign, False


@callee
def friction_force(model, f_old, dS, F_n, stick_old, mu_s, mu_d, k_t, dt, v_s, v_t):
    """Dispatch on the law code (ELASTIC_SLIP | VELOCITY_REGULARISED)."""
    if model == ELASTIC_SLIP:
        return elastic_slip(f_old, dS, F_n, stick_old, mu_s, mu_d, k_t)
    return velocity_regularised(dS / dt, F_n, mu_s, mu_d, v_s, v_t)


@callee
def commit(model, k_t, f_old, S_old, F_n, f_t, stick, S):
    """Friction history after a converged step, per contact (arrays (n,)): committed
    force and stick flag (an open contact forgets its force and sticks when it closes),
    slip coordinate, and the friction work dissipated over the step (J, summed)."""
    n = f_old.shape[0]
    f_new = np.empty(n)
    stick_new = np.empty(n, dtype=np.bool_)
    work = 0.0
    for i in range(n):
        closed = F_n[i] > 0.0
        f_new[i] = f_t[i] if closed else 0.0
        stick_new[i] = stick[i] if closed else True
        dS = S[i] - S_old[i]
        work += 0.5 * (f_old[i] + f_new[i]) * dS
        if model == ELASTIC_SLIP:            # less the change of the stick spring's energy
            work -= (f_new[i] ** 2 - f_old[i] ** 2) / (2.0 * k_t)
    return f_new, stick_new, S.copy(), work
