"""Model-agnostic bounded least squares with honest confidence intervals.

The optimiser works on a *unit* vector ``u ∈ [0, 1]^p``: each named parameter maps linearly (or
logarithmically, for positive parameters whose bounds span more than a decade) onto its bounds, so one
finite-difference step (``diff_step`` of the range) suits every parameter. The model behind a residual
is piecewise (gear shifts, mode switches), so the step is deliberately large: a few per cent of the
range, not machine precision.

Confidence intervals (delta method, Jacobian at the optimum):
``cov = s² (JᵀJ)⁻¹`` with ``s² = Σr² / (n_eff − p)`` when the residuals carry degrees of freedom
(``n_eff`` counts *independent* observations, not samples of an autocorrelated trace), else
``s² = 1`` (residuals are already divided by their standard uncertainty). Intervals use Student's t
with ``n_eff − p`` degrees of freedom (normal when none). Log-mapped parameters get their interval in log
space, so it stays positive and asymmetric.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy import optimize, stats

from hhvalid.errors import HhvalidError


@dataclass(frozen=True)
class ParamSpec:
    """A named parameter with bounds; ``log`` maps it logarithmically onto [0, 1]."""

    name: str
    lo: float
    hi: float
    log: bool = False

    def __post_init__(self) -> None:
        if not (np.isfinite(self.lo) and np.isfinite(self.hi) and self.hi > self.lo):
            raise HhvalidError(f"bounds {self.lo}:{self.hi} are not an increasing finite pair",
                               field=self.name, hint="give NAME=lo:hi with lo < hi")
        if self.log and self.lo <= 0:
            raise HhvalidError("a log-scaled parameter needs a positive lower bound", field=self.name)

    @staticmethod
    def auto(name: str, lo: float, hi: float) -> ParamSpec:
        """Log mapping when the bounds are positive and span more than a factor of 10."""
        return ParamSpec(name, float(lo), float(hi), log=bool(lo > 0 and hi / lo > 10.0))

    def to_unit(self, value: float) -> float:
        if self.log:
            return float((np.log(value) - np.log(self.lo)) / (np.log(self.hi) - np.log(self.lo)))
        return float((value - self.lo) / (self.hi - self.lo))

    def from_unit(self, u: float) -> float:
        u = float(np.clip(u, 0.0, 1.0))
        if self.log:
            return float(np.exp(np.log(self.lo) + u * (np.log(self.hi) - np.log(self.lo))))
        return float(self.lo + u * (self.hi - self.lo))

    def dvalue_du(self, value: float) -> float:
        """d(value)/du at ``value`` (the chain rule from unit space to physical space)."""
        if self.log:
            return float(value * (np.log(self.hi) - np.log(self.lo)))
        return float(self.hi - self.lo)


@dataclass(frozen=True)
class CoreFit:
    """Result of :func:`solve`: values, standard errors, 95 % intervals and covariance (physical units)."""

    names: tuple[str, ...]
    values: dict[str, float]
    se: dict[str, float]
    ci: dict[str, tuple[float, float]]
    cov: np.ndarray
    residuals: np.ndarray
    cost: float
    n_obs: int
    n_eff: float
    dof: float
    s2: float
    success: bool
    message: str
    nfev: int
    at_bound: tuple[str, ...] = ()
    identifiable: dict[str, bool] = field(default_factory=dict)


def solve(residual: Callable[[dict[str, float]], np.ndarray], specs: Sequence[ParamSpec],
          x0: dict[str, float] | None = None, *, n_eff: float | Callable[[np.ndarray], float] | None = None,
          diff_step: float = 0.02, max_nfev: int = 60, level: float = 0.95,
          s2_floor: float | None = None) -> CoreFit:
    """Minimise ``Σ residual(θ)²`` over the named parameters within their bounds.

    Parameters
    ----------
    residual : θ (name → value, physical units) → residual vector (weighted, dimensionless).
    specs : the parameters and their bounds.
    x0 : start values (default: the middle of each range in unit space).
    n_eff : independent observations in the residual vector (a number, or a function of the final
        residual vector); default its length. Sets ``s²`` and the t degrees of freedom.
    diff_step : finite-difference step as a fraction of each parameter's range.
    max_nfev : budget of residual evaluations for the optimiser.
    level : confidence level of the intervals.
    s2_floor : lower bound on ``s²`` — 1 when the residuals are divided by their stated standard
        uncertainties, so the fit never claims more precision than those (a Birge-ratio inflation only).
    """
    if not specs:
        raise HhvalidError("no parameters to fit", hint="name at least one parameter")
    names = tuple(s.name for s in specs)
    if len(set(names)) != len(names):
        raise HhvalidError("a parameter is named twice", field=",".join(names))

    def theta(u: np.ndarray) -> dict[str, float]:
        return {s.name: s.from_unit(ui) for s, ui in zip(specs, u)}

    def fun(u: np.ndarray) -> np.ndarray:
        r = np.asarray(residual(theta(u)), dtype=float)
        if not np.all(np.isfinite(r)):
            raise HhvalidError("the residual is not finite", field=",".join(names),
                               hint="check the bounds: the model fails inside them")
        return r

    u0 = np.array([s.to_unit((x0 or {}).get(s.name, s.from_unit(0.5))) for s in specs])
    u0 = np.clip(u0, 1e-6, 1 - 1e-6)
    sol = optimize.least_squares(fun, u0, bounds=(0.0, 1.0), diff_step=diff_step, method="trf",
                                 max_nfev=max_nfev, x_scale=1.0)
    return _summarise(sol.x, sol.fun, sol.jac, specs, n_eff, level, bool(sol.success), str(sol.message),
                      int(sol.nfev), s2_floor)


def _summarise(u: np.ndarray, r: np.ndarray, jac_u: np.ndarray, specs: Sequence[ParamSpec],
               n_eff: float | Callable[[np.ndarray], float] | None, level: float, success: bool,
               message: str, nfev: int, s2_floor: float | None = None) -> CoreFit:
    names = tuple(s.name for s in specs)
    p = len(specs)
    values = {s.name: s.from_unit(ui) for s, ui in zip(specs, u)}
    n_obs = int(r.size)
    ne = float(n_eff(r) if callable(n_eff) else (n_eff if n_eff is not None else n_obs))
    dof = ne - p
    s2 = float(np.sum(r**2) / dof) if dof > 0 else 1.0
    if s2_floor is not None:
        s2 = max(s2, s2_floor)
    at_bound = tuple(s.name for s, ui in zip(specs, u) if ui <= 1e-4 or ui >= 1 - 1e-4)
    # covariance in unit space over the parameters inside their bounds: one held at a bound is an active
    # constraint, fixed for the others' covariance (its own interval is unbounded); left in, its near-zero
    # Jacobian column would make the whole matrix singular and every interval infinite
    jtj = jac_u.T @ jac_u
    free = np.array([s.name not in at_bound for s in specs])
    ident = {}
    cov_u = np.full((p, p), np.inf)
    singular = not free.any()
    if free.any():
        sub = jtj[np.ix_(free, free)]
        try:
            block = np.linalg.inv(sub) * s2
            eig = np.linalg.eigvalsh(sub)
            singular = bool(eig.min() <= 1e-12 * max(eig.max(), 1e-300))
        except np.linalg.LinAlgError:
            block = np.full(sub.shape, np.inf)
            singular = True
        fixed = ~free
        cov_u[np.ix_(free, free)] = block
        cov_u[np.ix_(free, fixed)] = 0.0
        cov_u[np.ix_(fixed, free)] = 0.0
    tq = float(stats.t.ppf(0.5 + level / 2, dof)) if dof > 0 else float(stats.norm.ppf(0.5 + level / 2))
    se: dict[str, float] = {}
    ci: dict[str, tuple[float, float]] = {}
    scale = np.array([s.dvalue_du(values[s.name]) for s in specs])
    cov = cov_u * np.outer(scale, scale)
    for i, s in enumerate(specs):
        se_u = float(np.sqrt(cov_u[i, i])) if np.isfinite(cov_u[i, i]) and cov_u[i, i] >= 0 else np.inf
        ident[s.name] = bool(not singular and np.isfinite(se_u) and se_u < 1.0)
        v = values[s.name]
        if s.log:
            # interval in log space: log(v) ± t·se_u·ln(hi/lo)
            span = np.log(s.hi) - np.log(s.lo)
            se_log = se_u * span
            se[s.name] = float(v * se_log)
            z = min(tq * se_log, 700.0)  # an unidentified parameter: an (almost) unbounded interval
            ci[s.name] = (float(v * np.exp(-z)), float(v * np.exp(z)))
        else:
            se[s.name] = float(se_u * (s.hi - s.lo))
            ci[s.name] = (v - tq * se[s.name], v + tq * se[s.name])
    return CoreFit(names=names, values=values, se=se, ci=ci, cov=cov, residuals=r,
                   cost=float(0.5 * np.sum(r**2)), n_obs=n_obs, n_eff=ne, dof=dof, s2=s2, success=success,
                   message=message, nfev=nfev, at_bound=at_bound, identifiable=ident)


def effective_n(residual: np.ndarray) -> float:
    """Effective number of independent samples of an autocorrelated series (AR(1) approximation).

    ``n_eff = n (1 − ρ₁)/(1 + ρ₁)`` with ρ₁ the lag-1 autocorrelation (clipped to [0, 0.999]); the
    usual correction for serially correlated residuals (e.g. Bretherton et al. 1999, J. Climate 12).
    """
    r = np.asarray(residual, dtype=float)
    r = r[np.isfinite(r)]
    n = r.size
    if n < 3:
        return float(n)
    d = r - r.mean()
    den = float(np.dot(d, d))
    if den <= 0:
        return float(n)
    rho = float(np.clip(np.dot(d[:-1], d[1:]) / den, 0.0, 0.999))
    return float(max(1.0, n * (1 - rho) / (1 + rho)))
