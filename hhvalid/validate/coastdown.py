"""Road load identified from declutched coast-downs, apart from the engine map and the closed loop: the
dyno-setting check of a test plan, read by validate, calibrate and discovery.

Where the driveline is open (logged clutch open, or the gear in neutral) and no brake acts (the brake
switch when logged) and the DDPM carries no torque, the roller decelerates under the road load alone:

    F(v) = −m_eff · a + F_pm,      m_eff = m + (J_wheels + J_driveline)/r²   (gear ratio 0)

with ``a`` the ±0.5 s centred difference of the roller speed inside each coast (its edges trimmed by
``EDGE_S``: a clutch opening or a shift's torque ramp is not a coast) and ``F_pm`` the DDPM's logged
force at the wheels (torque × shaft speed / roller speed: an idling unit that turns with the wheels
drags). ``F − F1·v`` (F1 as
stated) is regressed on the stated ``F0`` and ``F2·v²`` columns, so the coefficients are the F0 and F2
scales; their standard errors are Newey–West with the windows as groups (panel HAC,
:func:`hhvalid.stats.hac.hac_ols`), the 95 % interval is formed on the log scale.

Coasts are searched in the cycles and, where the campaign's sessions hold them, outside the cycle
windows: the test plan's dyno coast-down (SAE J2263, the WLTP dyno-setting check: from ~80 km/h in
neutral, no brake, down to ~10 km/h) runs after the last cycle. Each coast is cut into 10 km/h speed
bands, as the WLTP coast-down evaluates it (UN GTR 15 Annex 4: one force per band v ± 5 km/h, then F on
(1, v²)); each band is a window of the panel HAC. The bands only cut the Newey–West autocovariance sum
at their borders: the residual's correlation length (the 1 s difference window, a few samples beyond)
is short against a band (≥ ``MIN_COAST_S``, 10–40 s on a coast-down), so a long coast is not claimed
to hold more information than it does; the interval is the normal-quantile Newey–West one whatever the
number of windows. The manifest's test-mass uncertainty scales F = −m_eff·a on every window alike and
is added in quadrature on the log scale (it does not average out).

An AMT's shift neutrals (0.3–1.5 s) are shorter than ``MIN_COAST_S`` and are not coasts. Without
``MIN_WINDOWS`` windows the result is not usable (``note`` says why); steady cruise through the engine
torque is then the only route, and it carries the ECU's torque definition (indicated or brake, with or
without accessories), so it is not taken here.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy import ndimage, stats

from hhvalid import units as u
from hhvalid.drivesignals import clutch_engaged, gearbox_input_speed_rad_per_s
from hhvalid.model.roadload import equivalent_mass_kg
from hhvalid.stats.hac import hac_ols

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
#: width of the speed bands a coast is cut into [m/s] (10 km/h: the WLTP coast-down's v ± 5 km/h)
BAND_M_PER_S = 10.0 * u.KMH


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
    #: distinct coasts behind the windows (a coast spans one or more speed bands)
    n_coasts: int = 0
    #: coasts outside the cycle windows (the test plan's dyno coast-down)
    n_coast_downs: int = 0
    #: relative standard uncertainty of m_eff (test mass) in the intervals
    mass_u_rel: float = 0.0

    @property
    def ci_method(self) -> str:
        """Which coasts and statistics the interval comes from."""
        where = (f"{self.n_coast_downs} dyno coast-down(s) outside the cycles + "
                 f"{self.n_coasts - self.n_coast_downs} in-cycle coast(s)")
        return (f"{where}, {self.n_windows} windows (coast × 10 km/h band): F = −m_eff·a, F − F1·v on "
                f"(F0, F2·v²), Newey–West by window ⊕ test-mass u {100 * self.mass_u_rel:.2g} %, log-scale "
                "95 % interval (roadload_id)")

    @property
    def usable(self) -> bool:
        return bool(np.all(np.isfinite([self.f0_scale, self.f2_scale, *self.f0_ci, *self.f2_ci])))

    def to_json(self) -> dict[str, Any]:
        return {"f0_scale": self.f0_scale, "f2_scale": self.f2_scale, "f0_ci": list(self.f0_ci),
                "f2_ci": list(self.f2_ci), "n_windows": self.n_windows, "n_samples": self.n_samples,
                "source": self.source, "note": self.note, "n_coasts": self.n_coasts,
                "n_coast_downs": self.n_coast_downs, "mass_u_rel": self.mass_u_rel,
                "method": self.ci_method}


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
    dt = float(np.median(np.diff(t))) if t.size > 1 else 1.0
    if pm_torque_nm is not None:
        tq = np.asarray(pm_torque_nm, float)
        # the level over ±0.5 s (median): a torque sensor's noise spike (σ ≈ 1.5 N·m at 10 Hz reaches
        # 5 N·m a few times a minute) is no torque, a carried torque lasts longer than half a second
        size = max(int(round(1.0 / dt)) | 1, 1)
        level = ndimage.median_filter(np.where(np.isfinite(tq), np.abs(tq), np.inf), size=size, mode="nearest")
        ok &= np.isfinite(tq) & (level < PM_ZERO_TORQUE_NM)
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


def speed_bands(time_s: np.ndarray, speed_m_per_s: np.ndarray, band_m_per_s: float = BAND_M_PER_S,
                min_s: float = MIN_COAST_S) -> list[np.ndarray]:
    """One coast's samples cut into speed bands (index arrays, in time order); a piece shorter than
    ``min_s`` joins its neighbour, so every window holds at least ``min_s`` of coast when the coast does."""
    t = np.asarray(time_s, float)
    band = np.floor(np.asarray(speed_m_per_s, float) / band_m_per_s)
    cuts = np.flatnonzero(np.diff(band) != 0) + 1
    pieces = [p for p in np.split(np.arange(t.size), cuts) if p.size]
    merged: list[np.ndarray] = []
    for p in pieces:
        if merged and (t[merged[-1][-1]] - t[merged[-1][0]] < min_s or t[p[-1]] - t[p[0]] < min_s):
            merged[-1] = np.concatenate([merged[-1], p])
        else:
            merged.append(p)
    return merged


def fit_coasts(speed: Sequence[np.ndarray], accel: Sequence[np.ndarray], m_eff_kg: float,
               f0_n: float, f1_n_per_m_per_s: float, f2_n_per_m2_per_s2: float,
               level: float = 0.95, mass_u_kg: float = 0.0,
               pm_force: Sequence[np.ndarray] | None = None) -> RoadLoadId:
    """F0 and F2 scales from coast windows (one speed/acceleration array per window).

    ``mass_u_kg``: standard uncertainty of m_eff (the test mass), shared by every window: added in
    quadrature to each scale's log-scale standard error (F ∝ m_eff). ``pm_force``: per window the DDPM's
    force at the wheels [N] (+ driving; an idling unit that turns with the wheels drags), so the road
    load is −m_eff·a + F_pm."""
    u_rel = float(mass_u_kg) / m_eff_kg if m_eff_kg > 0 else 0.0
    if len(speed) < MIN_WINDOWS:
        nan = (float("nan"), float("nan"))
        return RoadLoadId(float("nan"), float("nan"), nan, nan, len(speed), int(sum(map(len, speed))),
                          note=f"{len(speed)} declutched coast window(s) of ≥ {MIN_COAST_S:g} s: "
                               f"need ≥ {MIN_WINDOWS}", mass_u_rel=u_rel)
    v = np.concatenate([np.asarray(s, float) for s in speed])
    a = np.concatenate([np.asarray(s, float) for s in accel])
    g = np.concatenate([np.full(len(s), i) for i, s in enumerate(speed)])
    y = -m_eff_kg * a - f1_n_per_m_per_s * v
    if pm_force is not None:
        y = y + np.concatenate([np.asarray(f, float) for f in pm_force])
    x = np.column_stack([np.full(v.size, f0_n), f2_n_per_m2_per_s2 * v * v])
    fit = hac_ols(y, x, groups=g)
    q = float(stats.norm.ppf(0.5 + level / 2))
    cis = []
    for b, se in zip(fit.beta, fit.se):
        if b > 0 and np.isfinite(se):
            se_log = float(np.hypot(se / b, u_rel))  # delta method on log b ⊕ the shared mass error
            cis.append((float(b * np.exp(-q * se_log)), float(b * np.exp(q * se_log))))
        else:
            cis.append((float("nan"), float("nan")))
    return RoadLoadId(float(fit.beta[0]), float(fit.beta[1]), cis[0], cis[1], len(speed), int(fit.n),
                      mass_u_rel=u_rel)


@dataclass(frozen=True, eq=False)
class SessionSpan:
    """A session's samples outside its cycle windows, where the test plan's coast-down runs."""

    key: str
    frame: Any                 # the session's frame (logger time index)
    vehicle: Any               # the stated vehicle of its configuration
    outside: np.ndarray        # bool per sample: outside every cycle window of the session


def pm_wheel_force_n(time_s: np.ndarray, speed_m_per_s: np.ndarray, pm_torque_nm: np.ndarray | None,
                     pm_shaft_speed_rad_per_s: np.ndarray | None) -> np.ndarray:
    """The DDPM's force at the wheels [N] from its logged torque and shaft speed, by power (T·ω/v), over
    the same ±0.5 s as the acceleration. Where the unit turns with the wheels (a PTO on the gearbox
    output, or on the input with a gear engaged) its idle drag (a few N·m) brakes the coast: on an
    output PTO ≈ 5 % of F0. 0 where either channel is not logged (no unit fitted, or none measured: the
    coast's load then holds whatever the unit drags); NaN at a sample where a logged channel is NaN
    (unknown there, so not a coast sample)."""
    v = np.asarray(speed_m_per_s, float)
    if pm_torque_nm is None or pm_shaft_speed_rad_per_s is None:
        return np.zeros(v.size)
    tq = np.asarray(pm_torque_nm, float)
    w = np.asarray(pm_shaft_speed_rad_per_s, float)
    with np.errstate(divide="ignore", invalid="ignore"):
        f = np.where(v > MIN_SPEED_M_PER_S, tq * w / v, 0.0)
    t = np.asarray(time_s, float)
    k = max(int(round(1.0 / float(np.median(np.diff(t))))), 1) if t.size > 1 else 1
    ok = np.isfinite(f)
    # a running mean that does not carry a NaN past its window (scipy's running sum would)
    total = ndimage.uniform_filter1d(np.where(ok, f, 0.0), size=k, mode="nearest")
    share = ndimage.uniform_filter1d(ok.astype(float), size=k, mode="nearest")
    return np.where(share > 1.0 - 1e-9, total / np.maximum(share, 1e-12), np.nan)


def frame_coasts(key: str, frame: Any, open_: np.ndarray, keep: np.ndarray | None = None
                  ) -> list[tuple[tuple[str, float, float], float, np.ndarray, np.ndarray, np.ndarray]]:
    """((key, start, length), start of its coast [s], speed, acceleration, DDPM force at the wheels) per
    window: each coast in ``frame`` cut into its speed bands."""
    t = frame.index.to_numpy(float)
    v = frame["vehicle_speed_m_per_s"].to_numpy(float)
    allowed = np.asarray(open_, bool) if keep is None else np.asarray(open_, bool) & keep
    mask = coast_mask(t, v, allowed, frame["brake"].to_numpy(float) if "brake" in frame else None,
                      frame["pm_torque_nm"].to_numpy(float) if "pm_torque_nm" in frame else None)
    a = smoothed_accel(t, v)
    f_pm = pm_wheel_force_n(t, v, frame["pm_torque_nm"].to_numpy(float) if "pm_torque_nm" in frame else None,
                            frame["pm_shaft_speed_rad_per_s"].to_numpy(float)
                            if "pm_shaft_speed_rad_per_s" in frame else None)
    # a coast is one run of the open driveline: a torque or brake blip inside it cuts windows, not coasts
    episode, _ = ndimage.label(allowed & (v > MIN_SPEED_M_PER_S))
    out = []
    lab, n = ndimage.label(mask & np.isfinite(a) & np.isfinite(f_pm))
    for i in range(1, n + 1):
        idx = np.flatnonzero(lab == i)
        start = float(t[np.flatnonzero(episode == episode[idx[0]])[0]])
        for band in speed_bands(t[idx], v[idx]):
            j = idx[band]
            out.append(((key, float(t[j[0]]), float(t[j[-1]] - t[j[0]])), start, v[j], a[j], f_pm[j]))
    return out


def identify_road_load(cycles: Sequence[Any], vehicle_for: Any, driveline_open_for: Any,
                       sessions: Sequence[SessionSpan] = (), mass_u_kg: float = 0.0) -> RoadLoadId:
    """Road load over ``cycles`` (:class:`hhvalid.contracts.CycleData`) and the ``sessions``' samples
    outside their cycles, from their logged coasts.

    ``vehicle_for(cycle)``: the stated vehicle; ``driveline_open_for(cycle)``: bool per sample, the
    logged clutch open or the gear in neutral (:func:`hhvalid.drivesignals.clutch_engaged`, slip
    fallback), or None when unknown. ``mass_u_kg``: the test mass's standard uncertainty.
    """
    w = coast_windows(cycles, vehicle_for, driveline_open_for, sessions)
    if w.vehicle is None:
        nan = (float("nan"), float("nan"))
        return RoadLoadId(float("nan"), float("nan"), nan, nan, 0, 0, note="no cycle with a known clutch state")
    rl = w.vehicle.road_load
    # the stated coefficients without the mechanism scales: the coefficients are the scales themselves
    out = fit_coasts(w.speeds, w.accels, float(equivalent_mass_kg(w.vehicle, 0.0)), rl.f0_n, rl.f1_n_per_m_per_s,
                     rl.f2_n_per_m2_per_s2, mass_u_kg=mass_u_kg, pm_force=w.forces)
    source = "declutched coast-downs" + (" (the test plan's dyno coast-down)" if w.n_coast_downs else "")
    return RoadLoadId(out.f0_scale, out.f2_scale, out.f0_ci, out.f2_ci, out.n_windows, out.n_samples,
                      source, out.note, w.keys, n_coasts=w.n_coasts, n_coast_downs=w.n_coast_downs,
                      mass_u_rel=out.mass_u_rel)


@dataclass
class CoastWindows:
    speeds: list[np.ndarray] = field(default_factory=list)
    accels: list[np.ndarray] = field(default_factory=list)
    forces: list[np.ndarray] = field(default_factory=list)
    keys: list[tuple[str, float, float]] = field(default_factory=list)
    n_coasts: int = 0
    n_coast_downs: int = 0
    vehicle: Any = None


def coast_windows(cycles: Sequence[Any], vehicle_for: Any, driveline_open_for: Any,
                   sessions: Sequence[SessionSpan] = ()) -> CoastWindows:
    """The coast windows of ``cycles`` and of the ``sessions`` outside their cycles (identify_road_load)."""
    out = CoastWindows()
    coasts: set[tuple[str, float]] = set()

    def add(key: str, frame: Any, open_: np.ndarray, keep: np.ndarray | None) -> int:
        new = 0
        for w, start, v, a, fp in frame_coasts(key, frame, open_, keep=keep):
            out.speeds.append(v)
            out.accels.append(a)
            out.forces.append(fp)
            out.keys.append(w)
            new += (key, start) not in coasts
            coasts.add((key, start))
        return new

    for c in cycles:
        open_ = driveline_open_for(c) if "vehicle_speed_m_per_s" in c.frame else None
        if open_ is None:
            continue
        out.vehicle = vehicle_for(c)
        add(c.key, c.frame, open_, None)
    for sp in sessions:
        open_ = driveline_open(sp.frame, sp.vehicle) if "vehicle_speed_m_per_s" in sp.frame else None
        if open_ is None:
            continue
        out.vehicle = out.vehicle or sp.vehicle
        out.n_coast_downs += add(sp.key, sp.frame, open_, np.asarray(sp.outside, bool))
    out.n_coasts = len(coasts)
    return out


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
CI_METHOD = ("declutched coasts (the test plan's dyno coast-down outside the cycles, in-cycle coasts): "
             "F = −m_eff·a, F − F1·v on (F0, F2·v²), Newey–West by coast × 10 km/h band window ⊕ the "
             "test-mass uncertainty, log-scale 95 % interval (roadload_id)")


def coast_force_rms_n(cycles: Sequence[Any], vehicle_for: Any, sessions: Sequence[SessionSpan],
                      f0_scale: float, f2_scale: float) -> float:
    """RMS [N] of the coast force residual over the coasts of ``cycles`` and of the ``sessions`` outside
    their cycles (the dyno coast-down): −m_eff·a + F_pm − F1·v against f0_scale·F0 + f2_scale·F2·v² of the
    stated vehicle (``vehicle_for(cycle)``). Measured where the road load acts alone (the open driveline),
    apart from the engine map. NaN without a coast window."""
    w = coast_windows(cycles, vehicle_for, lambda c: driveline_open(c.frame, vehicle_for(c)), sessions=sessions)
    if w.vehicle is None or not w.speeds:
        return float("nan")
    rl = w.vehicle.road_load
    v, a, fp = (np.concatenate(x) for x in (w.speeds, w.accels, w.forces))
    res = (-float(equivalent_mass_kg(w.vehicle, 0.0)) * a + fp - rl.f1_n_per_m_per_s * v
           - f0_scale * rl.f0_n - f2_scale * rl.f2_n_per_m2_per_s2 * v * v)
    return float(np.sqrt(np.mean(res * res)))


def session_spans(prep: Any, cycles: Sequence[Any], vehicle_for: Any, ignored: Any = ()) -> list[SessionSpan]:
    """The sessions of ``cycles`` (of the prepared campaign ``prep``) outside every one of their cycle
    windows (warm-up and quarantined cycles included, so no cycle's samples come in twice or unasked), with
    the stated vehicle ``vehicle_for(cycle)``; sessions in ``ignored`` are left out."""
    by_session: dict[str, Any] = {}
    for c in cycles:
        by_session.setdefault(c.session_id, c)
    out = []
    for s in prep.sessions:
        if s.session_id not in by_session or s.session_id in ignored:
            continue
        t = s.frame.index.to_numpy(float)
        outside = np.ones(t.size, bool)
        for c in prep.cycles:
            if c.session_id == s.session_id:
                outside &= (t < c.t_start_logger_s) | (t > c.t_end_logger_s)
        out.append(SessionSpan(s.session_id, s.frame, vehicle_for(by_session[s.session_id]), outside))
    return out


def identify_prepared(prep: Any, cycles: Sequence[Any], vehicle_for: Any, ignored: Any = ()) -> RoadLoadId:
    """:func:`identify_road_load` over ``cycles`` of the prepared campaign ``prep`` and their sessions'
    samples outside the cycles (the vehicles ``vehicle_for(cycle)`` as stated; the manifest's test-mass
    uncertainty)."""
    unc = getattr(prep.manifest, "uncertainty", None)
    return identify_road_load(cycles, vehicle_for, lambda c: driveline_open(c.frame, vehicle_for(c)),
                              sessions=session_spans(prep, cycles, vehicle_for, ignored),
                              mass_u_kg=float(unc.mass_kg) if unc is not None else 0.0)
