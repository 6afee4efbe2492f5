"""DDPM leakage read where the isolation valve closes, from the logged pressure and displacement alone.

A unit behind an isolation valve (``ddpm.isolation_valve_close_delay_s``, docs/physics.md §3.4) leaks
only while the valve is open, and there is no standstill sag to read it from. After the unit's last
stroke the valve stays open, with the unit idle, for the stated close delay, then shuts. Across that
instant the gas's own cooling is smooth (its temperature is continuous, no oil moves: no stirring by the
flow either), but the leak stops: the pressure's slope changes at the close by the leak's share. Each
close is a window from a guard after the last stroke to up to 40 s after the close (or a guard before
the next stroke); in it the logged pressure is regressed on the window's own level and cooling plus
s·φ(t), φ the model accumulator's pressure response to the model's leakage law at scale 1 while the
valve is open (:func:`hhvalid.model.accumulator.simulate_gas`, from the window's logged start; it
carries the gas stiffness dp/dV). The cooling is the gas relaxing toward the wall: two slopes of the
window's own (its gas's temperature difference) decaying at a fast and a slow rate that all windows
share. s and the rates are fitted jointly (the competing mechanisms on the one subsystem: a gas that
cools faster than the model's bends the pressure the way a stopping leak does), s by pooled least
squares after projecting out each window's level and cooling, the rates by minimising the pooled
residual. Two rates, not one: a gas whose wall heat transfer grows with its temperature difference
relaxes faster early than one exponential allows, and with one rate that bend read as a leak that
stops at the close (the independent plant's heat-loss campaigns, τ 33–63 s and no hidden leak: 4.4–8.1
stated leaks with one rate, −2.1 … +0.9 with two; docs/methods.md). The fast rate is bounded below by
twice the close delay, where a relaxation is over within a window's open part and becomes the step.

Why the cooling is not a free quadratic per window: the curvature a window's quadratic takes is nearly
the slope change itself over a few seconds, so it eats most of the signal (a clean campaign's interval
±3–4 stated leaks with 8 s windows, against ±1.1–1.8 here); the cooling's curvature is one property of the
gas, shared by the windows, which also lets a window run long after the close and pin the slope there.

Why not the whole-trace replay (:mod:`hhvalid.discover.accumulator_id`) for this: with the valve rule
the replay's leak acts only while the unit strokes and just after, exactly where a real accumulator's
heat transfer is stirred by the flow (the independent plant doubles its hA at 90 l/min); a single-τ
gas then reads the extra cooling after a charge as leakage (measured on clean independent campaigns,
seeds 0–2: leakage scale 5.5–11 with the valve rule, 2.1–4.5 with the always-on one, for a truth of 0.9;
bench/bench_leak_isolation.py). The close step sees no flow.

Interval: windows are the clusters; the cluster-robust (sandwich) covariance of s and the log rates
not at a bound, from the fit's linearisation, each window's level and slopes projected out, with
G/(G−1), Student t with G − 1 − (free rates) degrees of freedom; linear in s (the estimator is linear in it; on a clean truck it can read below
zero). What it reads is the leak while the unit idles with the valve open, mostly at standstill: a
law with a speed or pressure-exponent term reads lower there than over its strokes (the independent
plant: 0.89 of its whole-open-time equivalent; hhvalid.harness ``model_leakage_scale_at_closes``).

What limits it is the pressure transducer's white noise (0.15 bar on the rig, 10 Hz raster): the
residual is white (lag-1 autocorrelation |r| < 0.03) at 0.15 bar and the windows scatter as that
noise predicts (Birge ratio² 0.8–1.7), so a clean campaign's interval is ±1.1–1.8 stated leaks for
a truth of 0.8 and its log deviation from the stated scale is that noise read on a log scale, not model
form. An offset that a seed keeps at every hidden amplitude is that seed's own sensor noise (the rig
draws it from the seed), not a property of the truck.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy import optimize, stats

from hhvalid.model.accumulator import simulate_gas
from hhvalid.model.ddpm import coefficients_for, isolation_valve_open
from hhvalid.validate.cooling import gas_temperature_k

NEED = ("hp_pressure_pa", "pm_displacement_fraction")
LEAKAGE = "ddpm.leakage_scale"
#: |x| above which the unit strokes (validate's charging-event threshold, accumulator_id.STROKE_X)
STROKE_X = 0.02
#: guard after the last stroke and before the next one [s]: the displacement's valve lag (~0.04 s), the
#: 0.1 s raster and the flow's stirring of the gas die out well within it
GUARD_S = 0.5
#: how long after the close a window runs at most [s]: the open idle part (at most the close delay less
#: the guard) is what limits the slope change; the part after it pins the window's own cooling slope and,
#: with every window's, the cooling's shared curvature (τ_eff). Measured on the clean independent
#: campaigns of seeds 0–6 (bench/bench_leak_isolation.py): 8 / 20 / 40 / 60 s gave a largest |log|
#: deviation of 1.04 / 0.74 / 0.59 / 0.63, the interval at 40 s about 0.55 of its width at 8 s
AFTER_MAX_S = 40.0
AFTER_MIN_S = 2.0
#: the open idle part a window needs [s]: a slope from fewer seconds of a 0.15 bar-noise sensor is noise
OPEN_MIN_S = 1.5
#: windows a pooled estimate needs: the cluster-robust variance has G − 1 degrees of freedom
MIN_WINDOWS = 5
#: bounds of the windows' shared cooling time constant τ_eff [log s]: a bare steel vessel (~5 s) to
#: a foam-filled one (~1 h, docs/physics.md §2.1); beyond that the cooling is a straight line over a window
LOG_TAU_EFF_BOUNDS = (math.log(5.0), math.log(5000.0))
#: the fast relaxation's lower bound in close delays: a relaxation over within the open part of a window
#: (the close delay less the guard) is indistinguishable from the step the close makes
FAST_MIN_FACTOR = 2.0
METHOD = ("slope change of the logged pressure at each isolation-valve close (per-window level and two "
          "cooling slopes, the cooling's fast and slow relaxation times shared and fitted jointly, the model's "
          "leak response as regressor), windows as clusters, Student t")


@dataclass(frozen=True)
class CloseWindow:
    """One valve close: the logged pressure around it and the model's response to a unit-scale leak."""

    key: str
    t_close_s: float
    time_s: np.ndarray
    pressure_pa: np.ndarray
    phi_pa: np.ndarray
    dp_pa: np.ndarray              # the pressure difference the leak sees (logged HP − LP)
    shaft_speed_rad_per_s: np.ndarray  # logged (NaN where not logged): where another law's speed term acts


@dataclass(frozen=True)
class ValveLeak:
    """The pooled close-step estimate of the leakage scale with its 95 % interval."""

    scale: float
    ci: tuple[float, float]
    stated: float
    n_windows: int
    cycle_keys: tuple[str, ...]
    #: each window's own estimate (its level, cooling and φ alone, at the shared τ_eff), for the spread
    per_window: tuple[float, ...] = field(default_factory=tuple)
    #: each window's weight in the pooled estimate (Σφ̃²): a leak scale s_w in window w is read as
    #: Σ w·s_w / Σ w (how another leakage law maps onto the model's, hhvalid.harness)
    weights: tuple[float, ...] = field(default_factory=tuple)
    windows: tuple[CloseWindow, ...] = field(default_factory=tuple, repr=False)
    #: the pressure's slow and fast relaxation times over the windows, fitted with the scale [s]
    tau_eff_s: float = math.nan
    tau_fast_s: float = math.nan

    def excludes(self, value: float) -> bool:
        return not self.ci[0] <= value <= self.ci[1]

    def to_json(self) -> dict[str, Any]:
        return {"parameter": LEAKAGE, "value": self.scale, "ci": list(self.ci), "stated": self.stated,
                "scale": "linear", "n_windows": self.n_windows, "cycles": list(self.cycle_keys),
                "per_window": list(self.per_window), "cooling_tau_eff_s": self.tau_eff_s,
                "cooling_tau_fast_s": self.tau_fast_s, "method": METHOD}


def close_windows(key: str, frame: Any, vehicle: Any) -> list[CloseWindow]:
    """The valve-close windows of one cycle's frame (none without a stated valve or the channels)."""
    delay = vehicle.ddpm.isolation_valve_close_delay_s
    if delay is None or delay - GUARD_S < OPEN_MIN_S or not all(c in frame.columns for c in NEED):
        return []
    t = frame.index.to_numpy(float)
    x = np.nan_to_num(frame["pm_displacement_fraction"].to_numpy(float))
    p = frame["hp_pressure_pa"].to_numpy(float)
    lp = frame["lp_pressure_pa"].to_numpy(float) if "lp_pressure_pa" in frame.columns else np.full(t.size, np.nan)
    lp = np.nan_to_num(lp, nan=float(vehicle.ddpm.lp_pressure_pa))
    w = (frame["pm_shaft_speed_rad_per_s"].to_numpy(float) if "pm_shaft_speed_rad_per_s" in frame.columns
         else np.full(t.size, np.nan))
    stroking = np.abs(x) > STROKE_X
    opened = isolation_valve_open(t, stroking, float(delay))
    c = coefficients_for(vehicle)
    k_leak, n_leak = float(c[7]), float(c[8])
    # the gas temperature sets its stiffness dp/dV (∝ p²/T at a given pressure): after a charge the gas is
    # tens of kelvin above the wall, so φ starts from the temperature reconstructed from the logged
    # pressure with the stated τ (validate's cooling model), not from the wall's
    acc = vehicle.accumulator
    temp = gas_temperature_k(t, p, acc.tau_s, acc.wall_temp_k, acc.precharge_pa, acc.precharge_temp_k,
                             tau_pressure_exponent=acc.tau_pressure_exponent)
    out = []
    for i in np.flatnonzero(opened[:-1] & ~opened[1:]) + 1:
        t_close = t[i - 1] + 0.5 * (t[i] - t[i - 1])
        before = np.flatnonzero(stroking[:i])
        after = np.flatnonzero(stroking[i:])
        t_last = t[before[-1]] if before.size else t[0]
        t_next = t[i + after[0]] if after.size else t[-1] + GUARD_S
        a, b = t_last + GUARD_S, min(t_close + AFTER_MAX_S, t_next - GUARD_S)
        sel = (t >= a) & (t <= b) & np.isfinite(p)
        if b - t_close < AFTER_MIN_S or t_close - a < OPEN_MIN_S or sel.sum() < 10:
            continue
        ts, ps = t[sel], p[sel]
        dp = np.clip(ps - lp[sel], 0.0, None)
        q = np.where(ts < t_close, k_leak * dp ** n_leak, 0.0)
        p_start, t_start = float(np.median(ps[:5])), float(temp[sel][0])
        with_leak, _, _ = simulate_gas(vehicle, ts, -q, p_start, t_start)
        without, _, _ = simulate_gas(vehicle, ts, np.zeros(ts.size), p_start, t_start)
        out.append(CloseWindow(key, float(t_close), ts, ps, np.asarray(with_leak - without, float), dp, w[sel]))
    return out


def cooling_shape(tau_s: np.ndarray, log_tau_eff: float) -> np.ndarray:
    """The gas's relaxation toward the wall over a window, (1 − e^(−λτ))/λ with λ = 1/τ_eff: a slope
    that decays at the rate λ (with the window's level and slope its own, this is the cooling's shape)."""
    lam = math.exp(-log_tau_eff)
    return -np.expm1(-lam * tau_s) / lam


def _basis(tau: np.ndarray, rates: Sequence[float]) -> np.ndarray:
    """Orthonormal basis of the window's level and one relaxing slope per shared rate (rank-safe: two
    rates that merge span one slope)."""
    x = np.c_[np.ones(tau.size), *[cooling_shape(tau, u) for u in rates]]
    u_, sv, _ = np.linalg.svd(x, full_matrices=False)
    return u_[:, sv > sv[0] * 1e-9]


def _residualised(w: CloseWindow, rates: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
    """Pressure and φ with the window's level and cooling (slopes relaxing at the shared rates) projected out."""
    q = _basis(w.time_s - w.t_close_s, rates)
    return w.pressure_pa - q @ (q.T @ w.pressure_pa), w.phi_pa - q @ (q.T @ w.phi_pa)


def _pooled(wins: Sequence[CloseWindow], rates: Sequence[float]
            ) -> tuple[float, float, list[tuple[np.ndarray, np.ndarray]]]:
    """(pooled scale, residual sum of squares, per-window residualised (pressure, φ)) at the rates."""
    parts = [_residualised(w, rates) for w in wins]
    sxx = float(sum(fr @ fr for _, fr in parts))
    s = float(sum(fr @ yr for yr, fr in parts)) / sxx if sxx > 0.0 else math.nan
    sse = float(sum(float(np.sum((yr - s * fr) ** 2)) for yr, fr in parts)) if sxx > 0.0 else math.inf
    return s, sse, parts


def fit_cooling_rates(wins: Sequence[CloseWindow], fast_min_s: float) -> tuple[float, float]:
    """(log τ_fast, log τ_slow) [log s] of the cooling the windows share, fitted jointly with the pooled
    leakage scale (each window's level and two slopes its own). Two rates because a gas whose wall heat
    transfer grows with its temperature difference relaxes faster early than one exponential allows, and
    that bend reads as a stopping leak; the fast one is bounded below by ``fast_min_s``, where a
    relaxation would be over within the open part of a window and become the close step itself."""
    lo, hi = _log_fast_min(fast_min_s), LOG_TAU_EFF_BOUNDS[1]

    def sse(th: np.ndarray) -> float:
        return _pooled(wins, tuple(np.clip(th, lo, hi)))[1]

    one = optimize.minimize_scalar(lambda u: _pooled(wins, (u,))[1], bounds=LOG_TAU_EFF_BOUNDS,
                                   method="bounded", options={"xatol": 1e-3})
    best: tuple[float, np.ndarray] | None = None
    for start in ((lo + 0.2, float(one.x)), (lo + 1.0, math.log(300.0)), (lo + 0.2, math.log(60.0))):
        r = optimize.minimize(sse, np.clip(start, lo, hi), method="Nelder-Mead",
                              options={"xatol": 1e-3, "fatol": 1e-3 * float(one.fun) / max(len(wins), 1),
                                       "maxiter": 300})
        if best is None or r.fun < best[0]:
            best = (float(r.fun), np.clip(r.x, lo, hi))
    assert best is not None
    fast, slow = sorted(float(v) for v in best[1])
    return fast, slow


def _cluster_interval(wins: Sequence[CloseWindow], rates: Sequence[float], free: Sequence[bool], s: float,
                      parts: list[tuple[np.ndarray, np.ndarray]]) -> float:
    """Half-width of the 95 % interval of s, clusters = windows, the rates not at a bound estimated with
    it: the Gauss–Newton linearisation in (s, log rates) with each window's level and slopes projected
    out, the sandwich variance with G/(G−1), Student t with G − 1 − (free rates) degrees of freedom."""
    h = 1e-3
    g = len(wins)
    k = 1 + int(sum(free))
    a = np.zeros((k, k))
    scores = []
    for w, (yr, fr) in zip(wins, parts):
        tau = w.time_s - w.t_close_s
        x = np.c_[np.ones(tau.size), *[cooling_shape(tau, u) for u in rates]]
        coef, *_ = np.linalg.lstsq(x, w.pressure_pa - s * w.phi_pa, rcond=None)
        q = _basis(tau, rates)
        cols = [fr]
        for j, (u, is_free) in enumerate(zip(rates, free)):
            if not is_free:
                continue
            # the window's slope at this rate times the shape's change with its log rate, projected
            d = coef[1 + j] * (cooling_shape(tau, u + h) - cooling_shape(tau, u - h)) / (2.0 * h)
            cols.append(d - q @ (q.T @ d))
        z = np.column_stack(cols)
        e = yr - s * fr
        a += z.T @ z
        scores.append(z.T @ e)
    meat = sum(np.outer(sc, sc) for sc in scores) * g / (g - 1)
    ainv = np.linalg.pinv(a)
    var = float((ainv @ meat @ ainv)[0, 0])
    return float(stats.t.ppf(0.975, max(g - k, 1))) * math.sqrt(max(var, 0.0))


def _fast_min_s(vehicle: Any) -> float:
    return FAST_MIN_FACTOR * float(vehicle.ddpm.isolation_valve_close_delay_s or 0.0)


def _log_fast_min(fast_min_s: float) -> float:
    """The fast rate's lower bound [log s]: ``fast_min_s``, never below the shared rates' own bound."""
    return max(math.log(max(fast_min_s, 1e-9)), LOG_TAU_EFF_BOUNDS[0])


def valve_leak(cycles: Sequence[tuple[str, Any]], vehicle: Any) -> ValveLeak | None:
    """The leakage scale from the valve closes of ``cycles`` ((key, frame) pairs) under the stated
    ``vehicle`` (its valve's close delay, leakage law and gas), or None: no stated valve, too few
    windows, or none with a leak response. It reads of the vehicle only :func:`reads_key`'s parts and the
    stated leakage scale (``stated``), so a caller may reuse it across other parameters' overrides."""
    wins = [w for k, f in cycles for w in close_windows(k, f, vehicle)]
    if len(wins) < MIN_WINDOWS:
        return None
    fmin = _fast_min_s(vehicle)
    rates = fit_cooling_rates(wins, fmin)
    s, _sse, parts = _pooled(wins, rates)
    if not math.isfinite(s):
        return None
    lo = _log_fast_min(fmin)
    free = [lo + 1e-3 < u < LOG_TAU_EFF_BOUNDS[1] - 1e-3 for u in rates]
    if abs(rates[0] - rates[1]) < 1e-3:  # merged: one rate
        free = [False, free[1]]
    half = _cluster_interval(wins, rates, free, s, parts)
    own = tuple(float(fr @ yr / (fr @ fr)) if fr @ fr > 0 else float("nan") for yr, fr in parts)
    keys = tuple(dict.fromkeys(w.key for w in wins))
    weights = tuple(float(fr @ fr) for _, fr in parts)
    return ValveLeak(s, (s - half, s + half), float(vehicle.ddpm.leakage_scale), len(wins), keys, own, weights,
                     tuple(wins), math.exp(rates[1]), math.exp(rates[0]))


def reads_key(vehicle: Any) -> str:
    """What the close-step estimators read of a vehicle: its pump/motor but the leakage scale (the windows'
    φ is the response at scale 1) and its accumulator (the gas the response and the temperature come from).
    The key under which a caller may reuse :func:`valve_leak` and :func:`close_step_parts`."""
    return vehicle.ddpm.model_dump_json(exclude={"leakage_scale"}) + vehicle.accumulator.model_dump_json()


def close_step_parts(key: str, frame: Any, vehicle: Any) -> list[tuple[np.ndarray, np.ndarray]]:
    """Each of the cycle's close windows: the logged pressure and φ with the window's level and cooling
    projected out, at the windows' own cooling rates (fitted with the scale free): the same samples and
    shape whatever the leakage scale under test."""
    wins = close_windows(key, frame, vehicle)
    if not wins:
        return []
    rates = fit_cooling_rates(wins, _fast_min_s(vehicle))
    return [(yr, fr) for yr, fr in (_residualised(w, rates) for w in wins) if fr @ fr > 0.0]


def rms_along_pa(parts: Sequence[tuple[np.ndarray, np.ndarray]], leakage_scale: float) -> float:
    """RMS [Pa] of the windows' residual, less the leak at ``leakage_scale``, projected on the leak response
    (:func:`close_step_rms_pa`), from :func:`close_step_parts`; NaN without a window."""
    if not parts:
        return float("nan")
    along = sum(float(fr @ (yr - leakage_scale * fr)) ** 2 / float(fr @ fr) for yr, fr in parts)
    return math.sqrt(along / sum(fr.size for _, fr in parts))


def close_step_rms_pa(key: str, frame: Any, vehicle: Any) -> float:
    """RMS [Pa] of the residual's part along the leak's signature around the cycle's valve closes: in each
    window the logged pressure less its level, its cooling and the leak at ``vehicle``'s leakage scale, projected
    on the leak response φ̃ (what a leak explains; the sensor noise elsewhere would swamp it), pooled over
    the windows' samples. From the logs, the same samples whatever the scale; NaN without a close."""
    return rms_along_pa(close_step_parts(key, frame, vehicle), float(vehicle.ddpm.leakage_scale))
