"""Accumulator cooling: the thermal time constant τ from standstill-after-charge pressure sag.

Physics (docs/physics.md §1.5, §2.2). The gas is a closed system with Newtonian heat exchange,
``δq/dt = cv (T_w − T)/τ``. Written with the *measured* pressure as the input instead of the oil flow
(no flow integration, so no drift), the energy equation ``cv dT + T (∂P/∂T)_v dv = δq`` with
``dv = (dp − (∂P/∂T)_v dT)/(∂P/∂v)_T`` becomes

    cp dT/dt = (cv/τ)(T_w − T) − T (∂P/∂T)_v/(∂P/∂v)_T · dp/dt,   cp = cv − T (∂P/∂T)_v²/(∂P/∂v)_T

(real-gas cp of the BWR equation, hhvalid.model.gas). Below the pre-charge the gas fills the vessel:
its specific volume is the pre-charge one and it relaxes at constant volume.

In a standstill window the oil does not move (no DDPM flow), so the gas specific volume ``v_w`` is fixed
and ``p(t) = P(v_w, T(t))`` with ``T(t) = T_w + (T_s − T_w) e^{−t/τ}``. ``T_s`` comes from the
reconstruction above and ``v_w`` from ``p(t_s)`` and ``T_s``, so the end point ``P∞ = P(v_w, T_w)`` is
fixed by the gas law at wall temperature, not a free parameter: foam τ can be far longer than a
standstill, and a free P∞ would trade off against τ. One τ is fitted per session across all its windows.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd
from numba import njit

from hhvalid import units as u
from hhvalid.errors import HhvalidError
from hhvalid.model import ddpm, gas
from hhvalid.stats.least_squares import ParamSpec, effective_n, solve

#: window selection: roller speed below this counts as standstill [m/s]
STANDSTILL_SPEED_M_PER_S = 0.1
#: |displacement fraction| below this means no DDPM flow
NO_FLOW_FRACTION = 0.02
#: a window must last at least this long to carry a sag [s]
MIN_WINDOW_S = 10.0
#: skip the first seconds of a standstill (brake release of the dyno, last strokes of the DDPM) [s]
SETTLE_S = 1.0
#: the window must follow a charge: pressure rose by at least this much in the preceding LOOKBACK_S [Pa]
MIN_CHARGE_PA = 5.0e5
LOOKBACK_S = 30.0
#: floor on a window's residual scatter (the resolution of a logged pressure) [Pa]
PRESSURE_RESOLUTION_PA = 1.0e3
#: the pressure at the window start is the mean over this long (sensor noise) [s]
ANCHOR_S = 1.0


@dataclass(frozen=True)
class CoolingWindow:
    session_id: str
    t_start_s: float   # session (logger) time
    t_end_s: float
    p_start_pa: float
    p_end_pa: float
    gas_temp_start_k: float
    p_inf_pa: float
    sag_test_pa: float
    sag_fit_pa: float


@dataclass(frozen=True)
class CoolingFit:
    session_id: str
    tau_s: float
    tau_ci_s: tuple[float, float]
    tau_se_s: float
    wall_temp_k: float
    n_windows: int
    rms_residual_pa: float
    windows: tuple[CoolingWindow, ...]

    def to_json(self) -> dict:
        return {"session": self.session_id, "tau_s": self.tau_s, "tau_ci_s": list(self.tau_ci_s),
                "wall_temp_k": self.wall_temp_k, "n_windows": self.n_windows,
                "rms_residual_bar": self.rms_residual_pa / u.BAR,
                "windows": [{"t_start_s": w.t_start_s, "t_end_s": w.t_end_s,
                             "p_start_bar": w.p_start_pa / u.BAR, "sag_test_bar": w.sag_test_pa / u.BAR,
                             "sag_fit_bar": w.sag_fit_pa / u.BAR, "p_inf_bar": w.p_inf_pa / u.BAR,
                             "gas_temp_start_k": w.gas_temp_start_k} for w in self.windows]}


@njit(cache=True)
def _dpdv_t(v: float, t: float) -> float:
    h = v * 1e-6
    return (gas.pressure_pa_scalar(v + h, t) - gas.pressure_pa_scalar(v - h, t)) / (2.0 * h)


@njit(cache=True)
def _dtemp(temp: float, p: float, dp: float, dt: float, tau: float, t_wall: float, v_max: float,
           tau_exp: float, v_pre: float) -> float:
    v = gas.specific_volume_scalar(max(p, 1e5), temp)
    if v >= v_max:  # below pre-charge: the gas fills the vessel, constant volume
        v = v_max
        dp = 0.0
    tau_eff = tau * (v_pre / v) ** tau_exp
    cv = gas.cv_scalar(v, temp)
    pt = gas.dpdt_v_scalar(v, temp)
    pv = _dpdv_t(v, temp)
    cp = cv - temp * pt * pt / pv
    return (cv / tau_eff * (t_wall - temp) * dt - temp * pt / pv * dp) / cp


@njit(cache=True)
def _reconstruct(time_s: np.ndarray, p: np.ndarray, tau: float, t_wall: float, t0: float, v_max: float,
                 tau_exp: float, v_pre: float) -> np.ndarray:
    n = time_s.size
    out = np.empty(n)
    out[0] = t0
    for k in range(n - 1):
        dt = time_s[k + 1] - time_s[k]
        dp = p[k + 1] - p[k]
        t = out[k]
        k1 = _dtemp(t, p[k], dp, dt, tau, t_wall, v_max, tau_exp, v_pre)
        k2 = _dtemp(t + k1, p[k + 1], dp, dt, tau, t_wall, v_max, tau_exp, v_pre)
        out[k + 1] = t + 0.5 * (k1 + k2)  # Heun
    return out


def gas_temperature_k(time_s: np.ndarray, hp_pressure_pa: np.ndarray, tau_s: float, wall_temp_k: float,
                      precharge_pa: float, precharge_temp_k: float, *, initial_temp_k: float | None = None,
                      tau_pressure_exponent: float = 0.0) -> np.ndarray:
    """Gas temperature [K] reconstructed from the measured HP pressure [Pa] for a thermal constant τ [s].

    ``initial_temp_k`` defaults to the wall temperature (a soaked accumulator). NaN pressures are
    bridged by linear interpolation (the reconstruction needs a continuous trace).
    """
    t = np.asarray(time_s, dtype=float)
    p = pd.Series(np.asarray(hp_pressure_pa, dtype=float)).interpolate(limit_direction="both").to_numpy()
    if not np.all(np.isfinite(p)):
        raise HhvalidError("no finite HP pressure to reconstruct the gas temperature from", field="hp_pressure_pa")
    v_pre = float(gas.specific_volume_scalar(precharge_pa, precharge_temp_k))
    t0 = wall_temp_k if initial_temp_k is None else initial_temp_k
    return _reconstruct(t, p, float(tau_s), float(wall_temp_k), float(t0), v_pre, float(tau_pressure_exponent),
                        v_pre)


def standstill_windows(frame: pd.DataFrame, *, min_window_s: float = MIN_WINDOW_S) -> list[tuple[float, float]]:
    """Standstill-after-charge windows ``(t_start, t_end)`` [s] of a session frame (index ``time_s``).

    Standstill: roller speed below STANDSTILL_SPEED_M_PER_S and no DDPM flow (|displacement| below
    NO_FLOW_FRACTION where logged, else |pm torque| below 2 % of its range); the first SETTLE_S is dropped.
    After a charge: the pressure rose by MIN_CHARGE_PA or more within LOOKBACK_S before the stop.
    """
    for col in ("vehicle_speed_m_per_s", "hp_pressure_pa"):
        if col not in frame.columns:
            raise HhvalidError("signal needed for the cooling analysis is not logged", field=col)
    t = frame.index.to_numpy(dtype=float)
    still = np.abs(frame["vehicle_speed_m_per_s"].to_numpy(float)) < STANDSTILL_SPEED_M_PER_S
    if "pm_displacement_fraction" in frame.columns:
        still &= np.abs(np.nan_to_num(frame["pm_displacement_fraction"].to_numpy(float))) < NO_FLOW_FRACTION
    elif "pm_torque_nm" in frame.columns:
        tq = np.nan_to_num(frame["pm_torque_nm"].to_numpy(float))
        still &= np.abs(tq) < 0.02 * max(np.nanmax(np.abs(tq)), 1.0)
    p = frame["hp_pressure_pa"].to_numpy(float)
    out: list[tuple[float, float]] = []
    edges = np.flatnonzero(np.diff(np.r_[0, still.astype(np.int8), 0]))
    for a, b in zip(edges[::2], edges[1::2]):
        ts, te = t[a] + SETTLE_S, t[b - 1]
        if te - ts < min_window_s:
            continue
        before = (t >= t[a] - LOOKBACK_S) & (t <= t[a])
        if not np.any(before):
            continue
        p_at_stop = np.nanmedian(p[(t >= ts) & (t < ts + ANCHOR_S + 0.05)])
        if p_at_stop - np.nanmin(p[before]) < MIN_CHARGE_PA:
            continue
        out.append((float(ts), float(te)))
    return out


@njit(cache=True)
def _window_ode(tw: np.ndarray, v0: float, temp0: float, tau: float, t_wall: float, tau_exp: float, v_pre: float,
                leak_per_mass: float, n_leak: float, p_lp: float, leak_until_s: float = np.inf) -> np.ndarray:
    """p(t) [Pa] of the closed gas relaxing to the wall while the DDPM leaks oil out of the HP side.

    ``leak_per_mass`` = k_leak / m_gas, so dv/dt = k_leak·Δp^n / m (the gas expands as oil leaks out), up
    to ``leak_until_s`` (an isolation valve's closing; ∞ without one).
    """
    n = tw.size
    out = np.empty(n)
    v, temp = v0, temp0
    out[0] = gas.pressure_pa_scalar(v, temp)
    for k in range(n - 1):
        h = (tw[k + 1] - tw[k]) / 4.0
        for _ in range(4):
            p = gas.pressure_pa_scalar(v, temp)
            dp = p - p_lp
            dv = leak_per_mass * dp ** n_leak * h if dp > 0.0 and tw[k] < leak_until_s else 0.0
            tau_eff = tau * (v_pre / v) ** tau_exp
            temp += (t_wall - temp) / tau_eff * h - temp / gas.cv_scalar(v, temp) * gas.dpdt_v_scalar(v, temp) * dv
            v = min(v + dv, v_pre)
        out[k + 1] = gas.pressure_pa_scalar(v, temp)
    return out


def _leakage(vehicle: Any, frame: pd.DataFrame, mask: np.ndarray) -> tuple[float, float, float]:
    """(k_leak·scale [m³/s/Pa^n], n, leaking until [s]) of the vehicle's stated DDPM leakage in a window;
    0 when isolated. A stated isolation valve (``ddpm.isolation_valve_close_delay_s``) stops the leak its
    close delay after the unit last stroked (the logged displacement; else the standstill's start)."""

    if not vehicle.ddpm.enabled:
        return 0.0, 1.0, np.inf
    c = ddpm.coefficients_for(vehicle)
    ix = ddpm.COEFF_INDEX
    if c[ix["leak_when_idle"]] < 0.5:
        return 0.0, 1.0, np.inf
    if "pto_engaged" in frame.columns and not np.nanmean(frame["pto_engaged"].to_numpy(float)[mask]) > 0.5:
        return 0.0, 1.0, np.inf
    until = np.inf
    delay = vehicle.ddpm.isolation_valve_close_delay_s
    if delay is not None:
        t = frame.index.to_numpy(float)
        if "pm_displacement_fraction" in frame.columns:
            stroking = np.abs(np.nan_to_num(frame["pm_displacement_fraction"].to_numpy(float))) >= NO_FLOW_FRACTION
        else:  # no logged displacement: the unit last moved oil when the standstill began
            stroking = t <= float(t[mask][0]) - SETTLE_S
        open_ = ddpm.isolation_valve_open(t, stroking, float(delay))[mask]
        until = float(t[mask][np.argmin(open_)]) if not open_.all() else np.inf
    return float(c[ix["k_leak"]] * vehicle.ddpm.leakage_scale), float(c[ix["n_leak"]]), until


def fit_session_tau(session_id: str, frame: pd.DataFrame, vehicle: Any, *,
                    tau_bounds_s: tuple[float, float] = (5.0, 3.0e4), wall_temp_k: float | None = None,
                    windows: list[tuple[float, float]] | None = None) -> CoolingFit | None:
    """One τ [s] for a session, fitted across its standstill-after-charge windows (None: no window).

    ``vehicle`` gives the accumulator (pre-charge, its temperature, volume, wall temperature, τ(p)
    exponent) and the DDPM's stated leakage, which drains the accumulator at standstill too (a DD
    machine's poppet valves are its only isolation) and would otherwise be read as cooling. Residuals
    are pressure errors in Pa; the interval counts each window's samples as ``effective_n`` independent
    ones (the residual is autocorrelated).
    """
    wins = standstill_windows(frame) if windows is None else windows
    if not wins:
        return None
    acc = vehicle.accumulator
    t_wall = float(wall_temp_k if wall_temp_k is not None else acc.wall_temp_k)  # type: ignore[attr-defined]
    p_pre, t_pre = float(acc.precharge_pa), float(acc.precharge_temp_k)  # type: ignore[attr-defined]
    n_exp = float(acc.tau_pressure_exponent)  # type: ignore[attr-defined]
    v_pre = float(gas.specific_volume_scalar(p_pre, t_pre))
    time_s = frame.index.to_numpy(dtype=float)
    p_all = frame["hp_pressure_pa"].to_numpy(float)
    masks = [(time_s >= a) & (time_s <= b) & np.isfinite(p_all) for a, b in wins]
    gas_mass = acc.volume_m3 * (1.0 - acc.foam_solid_fraction) / v_pre
    leaks = [_leakage(vehicle, frame, m) for m in masks]
    p_lp = float(vehicle.ddpm.lp_pressure_pa)

    def per_window(tau: float) -> list[tuple[np.ndarray, np.ndarray, float, float, float]]:
        temp = gas_temperature_k(time_s, p_all, tau, t_wall, p_pre, t_pre, tau_pressure_exponent=n_exp)
        res = []
        for m, (k_leak, n_leak, leak_until) in zip(masks, leaks):
            tw, pw = time_s[m], p_all[m]
            anchor = tw < tw[0] + ANCHOR_S
            # the reconstructed T follows the pressure noise sample by sample: read the start state as
            # a mean over the anchor interval, placed at its mean time
            p_s = float(np.mean(pw[anchor]))
            temp_s = float(np.mean(temp[m][anchor]))
            t_anchor = float(np.mean(tw[anchor]))
            v_w = min(float(gas.specific_volume_scalar(p_s, temp_s)), v_pre)
            tau_eff = tau * (v_pre / v_w) ** n_exp
            temp0 = t_wall + (temp_s - t_wall) * float(np.exp((t_anchor - tw[0]) / tau_eff))
            pred = _window_ode(tw, v_w, temp0, tau, t_wall, n_exp, v_pre, k_leak / gas_mass, n_leak, p_lp,
                               leak_until)
            # the level of each window is a nuisance (eliminated in closed form): anchoring it on a noisy
            # start sample would bias τ; the sag *shape and size* carry τ
            pred += float(np.mean(pw - pred))
            tail = tw > tw[-1] - ANCHOR_S
            sag_fit = float(np.mean(pred[anchor]) - np.mean(pred[tail]))
            res.append((tw, pred - pw, temp_s, float(gas.pressure_pa_scalar(v_w, t_wall)), sag_fit))
        return res

    def residual(theta: dict[str, float]) -> np.ndarray:
        return np.concatenate([r for _, r, *_ in per_window(theta["tau_s"])])

    def n_eff(r: np.ndarray) -> float:
        sizes = np.cumsum([int(m.sum()) for m in masks])[:-1]
        # one level per window is eliminated, so each window gives up one degree of freedom
        return float(sum(max(effective_n(part) - 1.0, 0.0) for part in np.split(r, sizes)))

    spec = ParamSpec.auto("tau_s", *tau_bounds_s)
    fit = solve(residual, [spec], x0={"tau_s": 300.0}, n_eff=n_eff, diff_step=1e-3, max_nfev=80)
    tau = fit.values["tau_s"]
    detail = per_window(tau)
    windows_out = []
    for (a, b), m, (tw, _r, temp_s, p_inf, sag_fit) in zip(wins, masks, detail):
        pw = p_all[m]
        anchor = tw < tw[0] + ANCHOR_S
        p_s = float(np.mean(pw[anchor]))
        p_e = float(np.mean(pw[tw > tw[-1] - ANCHOR_S]))
        windows_out.append(CoolingWindow(session_id, a, b, p_s, p_e, temp_s, p_inf, p_s - p_e, sag_fit))
    rms = float(np.sqrt(np.mean(fit.residuals**2)))
    ci, se = fit.ci["tau_s"], fit.se["tau_s"]
    if len(wins) >= 3:
        birge = _birge_ratio(per_window, tau, [int(m.sum()) for m in masks])
        if birge > 1.0:
            # the windows scatter more than their own noise explains (the start state T_s is read from a
            # noisy pressure and is not in the Jacobian interval): inflate by the Birge ratio
            lo, hi = ci
            se *= birge
            z = min(birge * float(np.log(hi / tau)), 700.0), min(birge * float(np.log(tau / lo)), 700.0)
            ci = (tau * float(np.exp(-z[1])), tau * float(np.exp(z[0])))
    return CoolingFit(session_id, tau, ci, se, t_wall, len(wins), rms, tuple(windows_out))


def _birge_ratio(per_window: Any, tau: float, sizes: list[int]) -> float:
    """√(χ²/(n−1)) of per-window log τ about ``tau``, each window's τ and se from a parabola in log τ.

    Per-window sums of squares are tabulated on a log grid around ``tau`` (one temperature
    reconstruction per grid point serves every window).
    """
    grid = tau * np.exp(np.linspace(-1.2, 1.2, 25))
    sse = np.array([[float(np.sum(r**2)) for _, r, *_ in per_window(g)] for g in grid])  # (grid, window)
    lg = np.log(grid)
    est, var = [], []
    for j, n in enumerate(sizes):
        k = int(np.clip(np.argmin(sse[:, j]), 1, lg.size - 2))
        a, b_, c = np.polyfit(lg[k - 1:k + 2], sse[k - 1:k + 2, j], 2)
        if a <= 0 or n < 3:
            continue
        l0 = -b_ / (2 * a)
        # floor: a 500 bar transducer read by a 16-bit converter resolves ~0.01 bar
        s2 = max(float(c - b_**2 / (4 * a)) / (n - 2), PRESSURE_RESOLUTION_PA**2)
        est.append(float(np.clip(l0, lg[0], lg[-1])))
        var.append(s2 / a)
    if len(est) < 3:
        return 1.0
    e, w = np.array(est), 1.0 / np.array(var)
    mean = float(np.sum(w * e) / np.sum(w))
    chi2 = float(np.sum(w * (e - mean) ** 2))
    return float(np.sqrt(chi2 / (len(est) - 1)))


def pooled_tau(fits: list[CoolingFit]) -> tuple[float, tuple[float, float]]:
    """Inverse-variance pooled τ [s] over sessions, in log space (intervals are log-symmetric)."""
    ok = [f for f in fits if np.isfinite(f.tau_se_s) and f.tau_se_s > 0]
    if not ok:
        return float("nan"), (float("nan"), float("nan"))
    logs = np.array([np.log(f.tau_s) for f in ok])
    se_log = np.array([f.tau_se_s / f.tau_s for f in ok])
    w = 1.0 / se_log**2
    mu = float(np.sum(w * logs) / np.sum(w))
    se = float(np.sqrt(1.0 / np.sum(w)))
    return float(np.exp(mu)), (float(np.exp(mu - 1.96 * se)), float(np.exp(mu + 1.96 * se)))
