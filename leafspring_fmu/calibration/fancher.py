"""The Fancher envelope model of a leaf spring's hysteresis, and its fit to a rig test.

Fancher et al. (UMTRI, SAE 800905, 1980) describe the measured loop by two envelopes
and an exponential approach to them. Here the envelopes are straight lines a band ΔF
apart about the midline through (z_ref, F_ref) with the static rate k_s:

    F_up(z) = F_ref + k_s (z − z_ref) + ΔF/2        (loading, z increasing)
    F_lo(z) = F_ref + k_s (z − z_ref) − ΔF/2        (unloading)

and on every monotone leg, from the last reversal (z_r, F_r) on,

    F(z) = F_env(z) + (F_r − F_env(z_r)) · exp(−|z − z_r| / β)

with F_env the envelope of the leg's direction and β the decay length: the closed form
in the deflection since the last reversal (sample to sample, the deviation D = F − F_env
decays as D_i = D_{i−1}·exp(−|z_i − z_{i−1}|/β), which chains to it exactly, so the
result does not depend on the sampling). The force is continuous at each reversal. Loading history: the spring comes
from its free shape, so the record starts on the loading envelope, F_r = F_up(z_0).

Reversals are the turning points of ``record.turning_points``. SI inside (m, N, N/m).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from .record import REVERSAL_TOLERANCE, turning_points
from .statistics import Uncertainty, uncertainty

MM = 1e-3
NAMES = ("reference_force_N", "static_rate_N_per_mm", "friction_band_N", "decay_length_mm")


@dataclass(frozen=True)
class FancherParameters:
    """Envelope parameters (SI); ``z_ref`` (m) is fixed, the others are fitted."""
    reference_force: float     # N, the midline at z_ref
    static_rate: float         # N/m
    friction_band: float       # N, ΔF between the envelopes
    decay_length: float        # m, β
    z_ref: float               # m

    def report(self) -> dict:
        """In report units, keyed by ``NAMES`` (+ reference_deflection_mm)."""
        return dict(zip(NAMES, (self.reference_force, self.static_rate * MM, self.friction_band,
                                self.decay_length / MM)), reference_deflection_mm=self.z_ref / MM)


def fancher_force(z, p: FancherParameters, tolerance: float = REVERSAL_TOLERANCE) -> np.ndarray:
    """The model's force (N, (n,)) along the deflection record z (m, (n,))."""
    z = np.asarray(z, dtype=float)
    turns = turning_points(z, tolerance)
    F = np.empty_like(z)

    def envelope(zz, direction):
        return p.reference_force + p.static_rate * (zz - p.z_ref) + 0.5 * direction * p.friction_band

    F_r = envelope(z[0], +1.0)
    F[0] = F_r
    for a, b in zip(turns[:-1], turns[1:]):
        direction = 1.0 if z[b] >= z[a] else -1.0
        zz = z[a:b + 1]
        F[a:b + 1] = envelope(zz, direction) + (F_r - envelope(z[a], direction)) * np.exp(
            -np.abs(zz - z[a]) / p.decay_length)
        F_r = F[b]
    return F


@dataclass(frozen=True)
class FancherFit:
    parameters: FancherParameters
    uncertainty: Uncertainty          # in report units (NAMES)
    force: np.ndarray                 # (n,) model force at the rows, N
    rms: float                        # N

    def report(self) -> dict:
        values = self.parameters.report()
        sigma = dict(zip(NAMES, self.uncertainty.sigma))
        return {"parameters": {k: {"value": float(v), "sigma": _finite(sigma.get(k))} for k, v in values.items()},
                "rms_force_error_N": self.rms,
                "identifiability": self.uncertainty.as_dict()}


def _finite(v):
    return None if v is None or not np.isfinite(v) else float(v)


def fit_fancher(z, F, tolerance: float = REVERSAL_TOLERANCE) -> FancherFit:
    """Least-squares fit of the envelope model to the record z (m), F (N), (n,)."""
    z, F = np.asarray(z, float), np.asarray(F, float)
    z_ref = float(np.mean(z))
    k0, f0 = np.polyfit(z - z_ref, F, 1)                     # the midline, roughly
    band0 = max(2.0 * float(np.std(F - (f0 + k0 * (z - z_ref)))), 1.0)
    span = max(float(np.ptp(z)), 1e-6)

    def params(x):      # x in report units: N, N/mm, N, mm
        return FancherParameters(x[0], x[1] / MM, x[2], x[3] * MM, z_ref)

    def residual(x):
        return fancher_force(z, params(x), tolerance) - F

    lower = [-np.inf, 0.0, 0.0, 1e-4 * span / MM]
    upper = [np.inf, np.inf, np.inf, 10.0 * span / MM]
    best = None
    for beta0 in (0.02, 0.1, 0.4):                            # β is not convex: a few starts
        x0 = [f0, max(k0, 1.0) * MM, band0, beta0 * span / MM]
        sol = least_squares(residual, x0, bounds=(lower, upper), x_scale=[band0, max(k0 * MM, 1.0),
                                                                          band0, 0.1 * span / MM],
                            method="trf")
        if best is None or sol.cost < best.cost:
            best = sol
    force = best.fun + F
    unc = uncertainty(best.jac, best.fun, NAMES)
    return FancherFit(parameters=params(best.x), uncertainty=unc, force=force,
                      rms=float(np.sqrt(np.mean(best.fun ** 2))))
