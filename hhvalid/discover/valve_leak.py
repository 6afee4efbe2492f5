"""DDPM leakage read where the isolation valve closes, from the logged pressure and displacement alone.

A unit behind an isolation valve (``ddpm.isolation_valve_close_delay_s``, docs/physics.md §3.4) leaks
only while the valve is open, and there is no standstill sag to read it from. After the unit's last
stroke the valve stays open, with the unit idle, for the stated close delay, then shuts. Across that
instant the gas's own cooling is smooth (its temperature is continuous, no oil moves: no stirring by the
flow either), but the leak stops: the pressure's slope changes at the close by the leak's share. Each
close is a window from a guard after the last stroke to a few seconds after the close (or a guard
before the next stroke); in it the logged pressure is regressed on a per-window quadratic in time (the
cooling, whatever its law) plus s·φ(t), φ the model accumulator's pressure response to the model's
leakage law at scale 1 while the valve is open (:func:`hhvalid.model.accumulator.simulate_gas`, from
the window's logged start; it carries the gas stiffness dp/dV). s is the leakage scale, one for all
windows (pooled least squares after projecting out each window's quadratic).

Why not the whole-trace replay (:mod:`hhvalid.discover.accumulator_id`) for this: with the valve rule
the replay's leak acts only while the unit strokes and just after, exactly where a real accumulator's
heat transfer is stirred by the flow (the independent plant doubles its hA at 90 l/min); a single-τ
gas then reads the extra cooling after a charge as leakage (measured on clean independent campaigns,
seeds 0–2: leakage scale 5.5–11 with the valve rule, 2.1–4.5 with the always-on one, for a truth of 0.9;
bench/bench_leak_isolation.py). The close step sees no flow.

Interval: windows are the clusters (each its own quadratic); the cluster-robust (sandwich) standard
error with G/(G−1), Student t with G−1 degrees of freedom; linear in s (the estimator is linear in it; on
a clean truck it can read below zero). What it reads is the leak while the unit idles with the valve
open, mostly at standstill: a law with a speed or pressure-exponent term reads lower there than over
its strokes (the independent plant: 0.89 of its whole-open-time equivalent; hhvalid.harness
``model_leakage_scale_at_closes``). Measured there (docs/methods.md): the truth plus an offset fixed per
campaign whatever the leak (−3.4 to +2.3 stated leaks on seeds 0–4), which the statistical interval does
not hold (it covers the truth in 11 of 20); the model-form allowance of the reported interval does.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy import stats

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
#: how long after the close a window runs at most [s] (as long as the open part: the two slopes are
#: estimated about equally well) and at least
AFTER_MAX_S = 8.0
AFTER_MIN_S = 2.0
#: the open idle part a window needs [s]: a slope from fewer seconds of a 0.15 bar-noise sensor is noise
OPEN_MIN_S = 1.5
#: windows a pooled estimate needs: the cluster-robust variance has G − 1 degrees of freedom
MIN_WINDOWS = 5
METHOD = ("slope change of the logged pressure at each isolation-valve close (per-window quadratic "
          "cooling, the model's leak response as regressor), windows as clusters, Student t")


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
    #: each window's own estimate (its quadratic and φ alone), for the spread
    per_window: tuple[float, ...] = field(default_factory=tuple)
    #: each window's weight in the pooled estimate (Σφ̃²): a leak scale s_w in window w is read as
    #: Σ w·s_w / Σ w (how another leakage law maps onto the model's, hhvalid.harness)
    weights: tuple[float, ...] = field(default_factory=tuple)
    windows: tuple[CloseWindow, ...] = field(default_factory=tuple, repr=False)

    def excludes(self, value: float) -> bool:
        return not self.ci[0] <= value <= self.ci[1]

    def to_json(self) -> dict[str, Any]:
        return {"parameter": LEAKAGE, "value": self.scale, "ci": list(self.ci), "stated": self.stated,
                "scale": "linear", "n_windows": self.n_windows, "cycles": list(self.cycle_keys),
                "per_window": list(self.per_window), "method": METHOD}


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


def _residualised(w: CloseWindow) -> tuple[np.ndarray, np.ndarray]:
    """Pressure and φ with the window's quadratic in time projected out."""
    tau = w.time_s - w.t_close_s
    q, _ = np.linalg.qr(np.c_[np.ones(tau.size), tau, tau * tau])
    return w.pressure_pa - q @ (q.T @ w.pressure_pa), w.phi_pa - q @ (q.T @ w.phi_pa)


def valve_leak(cycles: Sequence[tuple[str, Any]], vehicle: Any) -> ValveLeak | None:
    """The leakage scale from the valve closes of ``cycles`` ((key, frame) pairs) under the stated
    ``vehicle`` (its valve's close delay, leakage law and gas), or None: no stated valve, too few
    windows, or none with a leak response."""
    wins = [w for k, f in cycles for w in close_windows(k, f, vehicle)]
    if len(wins) < MIN_WINDOWS:
        return None
    parts = [_residualised(w) for w in wins]
    sxx = float(sum(fr @ fr for _, fr in parts))
    if not sxx > 0.0:
        return None
    s = float(sum(fr @ yr for yr, fr in parts)) / sxx
    g = len(parts)
    meat = float(sum((fr @ (yr - s * fr)) ** 2 for yr, fr in parts)) * g / (g - 1)
    half = float(stats.t.ppf(0.975, g - 1)) * math.sqrt(meat) / sxx
    own = tuple(float(fr @ yr / (fr @ fr)) if fr @ fr > 0 else float("nan") for yr, fr in parts)
    keys = tuple(dict.fromkeys(w.key for w in wins))
    weights = tuple(float(fr @ fr) for _, fr in parts)
    return ValveLeak(s, (s - half, s + half), float(vehicle.ddpm.leakage_scale), g, keys, own, weights, tuple(wins))


def close_step_rms_pa(key: str, frame: Any, vehicle: Any) -> float:
    """RMS [Pa] of the residual's part along the leak's signature around the cycle's valve closes: in each
    window the logged pressure less its quadratic and the leak at ``vehicle``'s leakage scale, projected
    on the leak response φ̃ (what a leak explains; the sensor noise elsewhere would swamp it), pooled over
    the windows' samples. From the logs, the same samples whatever the scale; NaN without a close."""
    wins = close_windows(key, frame, vehicle)
    parts = [(yr, fr) for yr, fr in map(_residualised, wins) if fr @ fr > 0.0]
    if not parts:
        return float("nan")
    s = float(vehicle.ddpm.leakage_scale)
    along = sum(float(fr @ (yr - s * fr)) ** 2 / float(fr @ fr) for yr, fr in parts)
    return math.sqrt(along / sum(fr.size for _, fr in parts))
