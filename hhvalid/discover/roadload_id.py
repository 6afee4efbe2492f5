"""Road load identified from declutched coast-downs, apart from the engine map and the closed loop.

Where the driveline is open (logged clutch open, or the gear in neutral) and no brake acts (the brake
switch when logged) and the DDPM carries no torque, the roller decelerates under the road load alone:

    F(v) = −m_eff · a,      m_eff = m + (J_wheels + J_driveline)/r²   (gear ratio 0)

with ``a`` the slope of a straight line through the roller speed over each coast window (its edges
trimmed by ``EDGE_S``: a clutch opening or a shift's torque ramp is not a coast). ``F − F1·v`` (F1 as
stated) is regressed on the stated ``F0`` and ``F2·v²`` columns, so the coefficients are the F0 and F2
scales; their standard errors are Newey–West with the windows as groups (panel HAC,
:func:`hhvalid.discover.stats.hac_ols`), the 95 % interval is formed on the log scale.

An AMT's shift neutrals (0.3–1.5 s) are shorter than ``MIN_COAST_S`` and are not coasts. Without
``MIN_WINDOWS`` coasts the result is not usable (``note`` says why); steady cruise through the engine
torque is then the only route, and it carries the ECU's torque definition (indicated or brake, with or
without accessories), so it is not taken here.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy import ndimage, stats

from hhvalid.discover.stats import hac_ols
from hhvalid.drivesignals import clutch_engaged, gearbox_input_speed_rad_per_s
from hhvalid.model.roadload import equivalent_mass_kg

#: a coast lasts at least this long [s] after trimming (longer than any AMT shift neutral, 1.5 s)
MIN_COAST_S = 3.0
#: [s] trimmed at each end of a coast: the clutch's opening and the 1 s speed-derivative window
EDGE_S = 0.5
#: coasts above this roller speed [m/s] (below, tyre rolling resistance on the roller is not F0's)
MIN_SPEED_M_PER_S = 2.0
#: the DDPM carries no torque below this [N·m]
PM_ZERO_TORQUE_NM = 5.0
#: without a brake switch, a deceleration beyond this [m/s²] is braking (road load alone gives
#: < 0.3 m/s² on a light truck at 90 km/h; the discovery traces' braking threshold)
COAST_DECEL_LIMIT_M_PER_S2 = 0.3
#: fewer coast windows than this: F0 and F2 are not identified
MIN_WINDOWS = 3


@dataclass(frozen=True)
class RoadLoadId:
    """F0 and F2 scales (against the vehicle as stated) with log-scale 95 % intervals."""

    f0_scale: float
    f2_scale: float
    f0_ci: tuple[float, float]
    f2_ci: tuple[float, float]
    n_windows: int
    n_samples: int
    source: str = "declutched coast-downs"
    note: str = ""
    windows: list[tuple[str, float, float]] = field(default_factory=list)  # (key, start s, length s)

    @property
    def usable(self) -> bool:
        return bool(np.all(np.isfinite([self.f0_scale, self.f2_scale, *self.f0_ci, *self.f2_ci])))

    def to_json(self) -> dict[str, Any]:
        return {"f0_scale": self.f0_scale, "f2_scale": self.f2_scale, "f0_ci": list(self.f0_ci),
                "f2_ci": list(self.f2_ci), "n_windows": self.n_windows, "n_samples": self.n_samples,
                "source": self.source, "note": self.note,
                "method": "F = −m_eff·a on declutched coasts, F − F1·v on (F0, F2·v²), Newey–West by window, "
                          "log-scale interval"}


def coast_mask(time_s: np.ndarray, speed_m_per_s: np.ndarray, driveline_open: np.ndarray,
               brake: np.ndarray | None = None, pm_torque_nm: np.ndarray | None = None,
               min_coast_s: float = MIN_COAST_S, edge_s: float = EDGE_S) -> np.ndarray:
    """Samples of declutched, unbraked coasts with the DDPM at zero torque, edges trimmed."""
    t = np.asarray(time_s, float)
    v = np.asarray(speed_m_per_s, float)
    ok = np.asarray(driveline_open, bool) & np.isfinite(v) & (v > MIN_SPEED_M_PER_S)
    if brake is not None:
        b = np.asarray(brake, float)
        ok &= np.isfinite(b) & (b < 0.5)
    else:
        ok &= np.gradient(v, t) > -COAST_DECEL_LIMIT_M_PER_S2
    if pm_torque_nm is not None:
        tq = np.asarray(pm_torque_nm, float)
        ok &= np.isfinite(tq) & (np.abs(tq) < PM_ZERO_TORQUE_NM)
    dt = float(np.median(np.diff(t))) if t.size > 1 else 1.0
    k = int(round(edge_s / dt))
    if k > 0:
        ok = ndimage.binary_erosion(ok, np.ones(2 * k + 1, bool), border_value=0)
    lab, n = ndimage.label(ok)
    for i in range(1, n + 1):
        idx = lab == i
        if idx.sum() * dt < min_coast_s:
            ok[idx] = False
    return np.asarray(ok, bool)


def smoothed_accel(time_s: np.ndarray, speed_m_per_s: np.ndarray, half_window_s: float = 0.5) -> np.ndarray:
    """Centred-difference acceleration over ±``half_window_s`` (NaN at the ends): the roller speed's
    noise would dominate a sample-to-sample slope."""
    t = np.asarray(time_s, float)
    v = np.asarray(speed_m_per_s, float)
    dt = float(np.median(np.diff(t)))
    k = max(int(round(half_window_s / dt)), 1)
    a = np.full(v.size, np.nan)
    a[k:-k] = (v[2 * k:] - v[:-2 * k]) / (t[2 * k:] - t[:-2 * k])
    return a


def fit_coasts(speed: Sequence[np.ndarray], accel: Sequence[np.ndarray], m_eff_kg: float,
               f0_n: float, f1_n_per_m_per_s: float, f2_n_per_m2_per_s2: float,
               level: float = 0.95) -> RoadLoadId:
    """F0 and F2 scales from coast windows (one speed/acceleration array per window)."""
    if len(speed) < MIN_WINDOWS:
        nan = (float("nan"), float("nan"))
        return RoadLoadId(float("nan"), float("nan"), nan, nan, len(speed), int(sum(map(len, speed))),
                          note=f"{len(speed)} declutched coast(s) of ≥ {MIN_COAST_S:g} s: need ≥ {MIN_WINDOWS}")
    v = np.concatenate([np.asarray(s, float) for s in speed])
    a = np.concatenate([np.asarray(s, float) for s in accel])
    g = np.concatenate([np.full(len(s), i) for i, s in enumerate(speed)])
    y = -m_eff_kg * a - f1_n_per_m_per_s * v
    x = np.column_stack([np.full(v.size, f0_n), f2_n_per_m2_per_s2 * v * v])
    fit = hac_ols(y, x, groups=g)
    q = float(stats.norm.ppf(0.5 + level / 2))
    cis = []
    for b, se in zip(fit.beta, fit.se):
        if b > 0 and np.isfinite(se):
            cis.append((float(b * np.exp(-q * se / b)), float(b * np.exp(q * se / b))))  # delta method on log b
        else:
            cis.append((float("nan"), float("nan")))
    return RoadLoadId(float(fit.beta[0]), float(fit.beta[1]), cis[0], cis[1], len(speed), int(fit.n))


def identify_road_load(cycles: Sequence[Any], vehicle_for: Any, driveline_open_for: Any) -> RoadLoadId:
    """Road load over ``cycles`` (:class:`hhvalid.contracts.CycleData`) from their logged coasts.

    ``vehicle_for(cycle)``: the stated vehicle; ``driveline_open_for(cycle)``: bool per sample, the
    logged clutch open or the gear in neutral (:func:`hhvalid.drivesignals.clutch_engaged`, slip
    fallback), or None when unknown.
    """
    speeds, accels, keys = [], [], []
    veh = None
    for c in cycles:
        f = c.frame
        if "vehicle_speed_m_per_s" not in f:
            continue
        open_ = driveline_open_for(c)
        if open_ is None:
            continue
        veh = vehicle_for(c)
        t = f.index.to_numpy(float)
        v = f["vehicle_speed_m_per_s"].to_numpy(float)
        mask = coast_mask(t, v, open_, f["brake"].to_numpy(float) if "brake" in f else None,
                          f["pm_torque_nm"].to_numpy(float) if "pm_torque_nm" in f else None)
        a = smoothed_accel(t, v)
        lab, n = ndimage.label(mask & np.isfinite(a))
        for i in range(1, n + 1):
            idx = np.flatnonzero(lab == i)
            speeds.append(v[idx])
            accels.append(a[idx])
            keys.append((c.key, float(t[idx[0]]), float(t[idx[-1]] - t[idx[0]])))
    if veh is None:
        nan = (float("nan"), float("nan"))
        return RoadLoadId(float("nan"), float("nan"), nan, nan, 0, 0, note="no cycle with a known clutch state")
    rl = veh.road_load
    # the stated coefficients without the mechanism scales: the coefficients are the scales themselves
    out = fit_coasts(speeds, accels, float(equivalent_mass_kg(veh, 0.0)), rl.f0_n, rl.f1_n_per_m_per_s,
                     rl.f2_n_per_m2_per_s2)
    return RoadLoadId(out.f0_scale, out.f2_scale, out.f0_ci, out.f2_ci, out.n_windows, out.n_samples,
                      out.source, out.note, keys)


def driveline_open(frame: Any, vehicle: Any) -> np.ndarray | None:
    """Per sample: the wheels are not driven (logged gear neutral, or the clutch open by the logged
    switch, else by slip; :func:`hhvalid.drivesignals.clutch_engaged`); None without a usable state.
    An unknown sample is not open."""
    d = vehicle.driveline
    g = frame["gear"].to_numpy(float) if "gear" in frame else None
    neutral = np.isfinite(g) & (np.rint(g) == 0) if g is not None else None
    w_e = frame["engine_speed_rad_per_s"].to_numpy(float) if "engine_speed_rad_per_s" in frame else None
    w_in = (gearbox_input_speed_rad_per_s(frame["vehicle_speed_m_per_s"].to_numpy(float), g, d.gear_ratios,
                                          d.final_drive_ratio, d.wheel_radius_m) if g is not None else None)
    state = clutch_engaged(frame["clutch_engaged"].to_numpy(float) if "clutch_engaged" in frame else None, w_e, w_in,
                           clutch_switch_pressed=frame["clutch_switch"].to_numpy(float) if "clutch_switch" in frame
                           else None)
    if state is None:
        return neutral
    is_open = ~state.engaged.filled(True) if state.source == "switch" else np.zeros(len(frame), bool)
    return is_open | neutral if neutral is not None else is_open


#: parameters this module identifies, in the order of :class:`RoadLoadId`'s scales
PARAMETERS = ("road_load.f0_scale", "road_load.f2_scale")
CI_METHOD = ("declutched coast-downs: F = −m_eff·a, F − F1·v on (F0, F2·v²), Newey–West by coast window, "
             "log-scale 95 % interval (roadload_id)")


def identify_campaign(model: Any, cycles: Sequence[Any]) -> RoadLoadId:
    """:func:`identify_road_load` over a discovery model's ``cycles`` (the vehicles as stated)."""
    return identify_road_load(cycles, lambda c: model.vehicle_for(c, {}),
                              lambda c: driveline_open(c.frame, model.vehicle_for(c, {})))
