"""Uncertainty and identifiability of a least-squares fit, from its Jacobian.

For residuals r (m,) of a fit of n parameters p with Jacobian J = ∂r/∂p (m, n) at the
optimum, the usual linearised estimate (e.g. Seber & Wild, Nonlinear Regression, §2.1):

    s² = rᵀr / (m − n),        Cov(p) = s² (JᵀJ)⁻¹,        σ_i = √Cov_ii,
    ρ_ij = Cov_ij / (σ_i σ_j).

Identifiability is read from the column-normalised Jacobian Ĵ = J D⁻¹ (D = column
norms, so the units of the parameters drop out): its singular values and condition
number κ = s_max / s_min; the right singular vector of the smallest singular value is
the combination of parameters the data determine worst. A parameter whose column is
zero does not change the force at all (no influence); a pair with |ρ| ≥ ``CORRELATED``
cannot be told apart (only a combination of the two is determined).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

CORRELATED = 0.95            # |ρ| from which two parameters count as indistinguishable
NO_INFLUENCE = 1e-9          # column norm, relative to the largest, counted as zero
ILL_CONDITIONED = 1e3        # κ of the normalised Jacobian above which the fit is flagged


@dataclass(frozen=True)
class Uncertainty:
    """Linearised uncertainty of fitted parameters ``names`` (n,) (units of the
    Jacobian's columns). σ is inf for a parameter without influence."""
    names: tuple
    sigma: np.ndarray              # (n,)
    correlation: np.ndarray        # (n, n), nan in rows/columns without influence
    singular_values: np.ndarray    # (n_influential,), of the normalised Jacobian, descending
    condition_number: float
    weakest: dict                  # parameter -> component of the worst-determined direction
    no_influence: tuple            # names whose column is zero
    indistinguishable: tuple       # (name_i, name_j, ρ_ij) with |ρ| >= CORRELATED
    residual_variance: float       # s² (units of r squared)
    dof: int                       # m − n_influential

    def as_dict(self) -> dict:
        corr = [[None if not np.isfinite(v) else round(float(v), 6) for v in row] for row in self.correlation]
        return {"names": list(self.names),
                "correlation": corr,
                "singular_values": [float(s) for s in self.singular_values],
                "condition_number": float(self.condition_number),
                "ill_conditioned": bool(self.condition_number > ILL_CONDITIONED),
                "weakest_combination": {k: round(float(v), 6) for k, v in self.weakest.items()},
                "no_influence": list(self.no_influence),
                "indistinguishable": [{"parameters": [a, b], "correlation": round(float(r), 6)}
                                      for a, b, r in self.indistinguishable],
                "degrees_of_freedom": self.dof}

    def statements(self) -> list[str]:
        """What the data cannot tell, in words (empty: every parameter is determined)."""
        out = [f"{n}: no influence on the force near the fitted value (the test does not "
               f"determine it)" for n in self.no_influence]
        out += [f"{a} and {b} cannot be told apart (correlation {r:+.3f}): only a combination "
                f"of the two is determined" for a, b, r in self.indistinguishable]
        if self.condition_number > ILL_CONDITIONED:
            combo = " ".join(f"{v:+.2f}·{k}" for k, v in self.weakest.items() if abs(v) >= 0.05)
            out.append(f"near-singular JᵀJ (condition number {self.condition_number:.3g} of the "
                       f"normalised Jacobian): worst-determined direction {combo}")
        return out


def uncertainty(jacobian, residuals, names) -> Uncertainty:
    """``Uncertainty`` of the fit with Jacobian (m, n) and residuals (m,) at the optimum."""
    J = np.asarray(jacobian, dtype=float)
    r = np.asarray(residuals, dtype=float)
    m, n = J.shape
    if len(names) != n:
        raise ValueError(f"{len(names)} names for a Jacobian of {n} columns")
    norms = np.linalg.norm(J, axis=0)
    live = norms > NO_INFLUENCE * max(float(norms.max(initial=0.0)), np.finfo(float).tiny)
    k = int(live.sum())
    dof = m - k
    s2 = float(r @ r) / dof if dof > 0 else float("inf")
    sigma = np.full(n, np.inf)
    corr = np.full((n, n), np.nan)
    weakest: dict = {}
    if k:
        Jn = J[:, live] / norms[live]                      # (m, k)
        _, sv, vt = np.linalg.svd(Jn, full_matrices=False)
        cond = float(sv[0] / sv[-1]) if sv[-1] > 0.0 else float("inf")
        weakest = {name: float(v) for name, v in zip(np.array(names)[live], vt[-1])}
        # Cov of the normalised parameters: s² V S⁻² Vᵀ (pinv where s = 0), then undo D
        inv_s2 = np.where(sv > 0.0, 1.0 / np.where(sv > 0.0, sv, 1.0) ** 2, np.inf)
        cov_n = (vt.T * inv_s2) @ vt if np.all(np.isfinite(inv_s2)) else np.full((k, k), np.inf)
        cov = s2 * cov_n / np.outer(norms[live], norms[live])
        sd = np.sqrt(np.diag(cov))
        sigma[live] = sd
        with np.errstate(invalid="ignore", divide="ignore"):
            corr[np.ix_(live, live)] = cov / np.outer(sd, sd)
    else:
        sv, cond = np.zeros(0), float("inf")
    live_names = [nm for nm, ok in zip(names, live) if ok]
    pairs = []
    idx = np.flatnonzero(live)
    for a in range(len(idx)):
        for b in range(a + 1, len(idx)):
            rho = corr[idx[a], idx[b]]
            if not np.isfinite(rho) or abs(rho) >= CORRELATED:
                pairs.append((live_names[a], live_names[b], float(rho)))
    return Uncertainty(names=tuple(names), sigma=sigma, correlation=corr, singular_values=sv,
                       condition_number=cond, weakest=weakest,
                       no_influence=tuple(nm for nm, ok in zip(names, live) if not ok),
                       indistinguishable=tuple(pairs), residual_variance=s2, dof=dof)
