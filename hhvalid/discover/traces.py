"""Measured and simulated traces of one cycle on one raster, and the residuals discovery analyses.

A :class:`CycleTrace` pairs a cycle's measured canonical signals with the model's series interpolated
onto the same time grid (held signals such as gear by zero-order hold). Residuals are measured −
simulated, in SI: fuel rate [kg/s], cumulative fuel [kg], accumulator pressure [Pa] and stored energy
[J], gear [-]. Operating-condition masks (standstill, cruise, engine on, ...) come from the *logs*, never
from the model, so a mechanism's "where" is a property of the test, not of the hypothesis.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np
import pandas as pd

from hhvalid.drivesignals import clutch_engaged, engaged_gear, gearbox_input_speed_rad_per_s, shift_events
from hhvalid.model.simulate import SimResult, SimSummary

#: model series columns held (zero-order) rather than interpolated when resampled
HELD_SIM = ("gear", "engine_on", "clutch_engaged", "mode", "downshift")

STANDSTILL_M_PER_S = 0.1       # roller speed below which the truck stands
CRUISE_ACCEL_M_PER_S2 = 0.10   # |a| below which a moving sample counts as cruise
CRUISE_MIN_M_PER_S = 3.0       # cruise only above this speed (launch and creep excluded)


@dataclass(frozen=True)
class CycleTrace:
    key: str
    session_id: str
    configuration: str
    index: int
    dt_s: float
    time_s: np.ndarray
    meas: dict[str, np.ndarray]
    sim: dict[str, np.ndarray]
    measured_fuel_kg: float | None = None
    sim_summary: SimSummary | None = None  # the run's totals, where the trace came from a SimResult

    # -- residuals --------------------------------------------------------------------------------
    def fuel_residual(self) -> np.ndarray:
        """Measured − simulated fuel rate [kg/s]."""
        return self.meas["fuel_rate_kg_per_s"] - self.sim["fuel_rate_kg_per_s"]

    def cumulative_fuel_residual(self) -> np.ndarray:
        """Measured − simulated cumulative fuel [kg]."""
        return np.nancumsum(self.fuel_residual()) * self.dt_s

    def pressure_residual(self) -> np.ndarray | None:
        """Measured − simulated accumulator pressure [Pa] (None without a logged or a simulated one)."""
        if "hp_pressure_pa" not in self.meas or "hp_pressure_pa" not in self.sim:
            return None
        return self.meas["hp_pressure_pa"] - self.sim["hp_pressure_pa"]

    def gear_residual(self) -> np.ndarray | None:
        """Engaged gear (AMT neutral phases bridged) − the model's gear; NaN where the gear is unknown."""
        g = self.engaged_gear
        if g is None or "gear" not in self.sim:
            return None
        return g - self.sim["gear"]

    @cached_property
    def engaged_gear(self) -> np.ndarray | None:
        """The logged gear with the neutral (0) an AMT's ETC2 current gear reads through every shift
        bridged by the gear engaged before it (:func:`hhvalid.drivesignals.engaged_gear`); None unlogged."""
        if "gear" not in self.meas:
            return None
        return engaged_gear(self.meas["gear"], self.time_s, self.speed())

    # -- conditions from the logs -----------------------------------------------------------------
    def speed(self) -> np.ndarray:
        return self.meas["vehicle_speed_m_per_s"]

    def accel(self) -> np.ndarray:
        v = self.speed()
        # 1 s centred difference: the roller speed's noise would dominate a sample-to-sample slope
        k = max(int(round(0.5 / self.dt_s)), 1)
        a = np.full(v.size, np.nan)
        a[k:-k] = (v[2 * k:] - v[:-2 * k]) / (2 * k * self.dt_s)
        return np.nan_to_num(a)

    def standstill(self) -> np.ndarray:
        return self.speed() < STANDSTILL_M_PER_S

    def engine_on(self, idle_rad_per_s: float) -> np.ndarray:
        if "engine_speed_rad_per_s" in self.meas:
            return self.meas["engine_speed_rad_per_s"] > 0.5 * idle_rad_per_s
        return np.ones(self.time_s.size, bool)

    def cruise(self) -> np.ndarray:
        return (self.speed() > CRUISE_MIN_M_PER_S) & (np.abs(self.accel()) < CRUISE_ACCEL_M_PER_S2)

    def braking(self) -> np.ndarray:
        if "brake" in self.meas:
            return self.meas["brake"] > 0.5
        return self.accel() < -0.3

    def measured_downshifts(self) -> np.ndarray:
        """Sample indices of the logged downshifts while moving: engaged gear after < engaged gear before,
        timed at the neutral onset (3 → 0 → 2 is one downshift; :func:`hhvalid.drivesignals.shift_events`)."""
        if "gear" not in self.meas:
            return np.empty(0, int)
        idx = shift_events(self.time_s, self.meas["gear"], self.speed()).downshift_index
        return idx[self.speed()[idx] > STANDSTILL_M_PER_S]

    def gear_changes(self) -> np.ndarray:
        if "gear" not in self.meas:
            return np.empty(0, int)
        g = np.round(np.nan_to_num(self.meas["gear"])).astype(int)
        return np.flatnonzero(np.diff(g) != 0) + 1


def motoring_declutched_measured(tr: CycleTrace, driveline: Any) -> tuple[np.ndarray, np.ndarray] | None:
    """Logged DDPM motoring while the engine is not clutched to the wheels: (state, known) per sample.

    The clutch state is the logged one (``clutch_engaged``, or the J1939 ``clutch_switch`` as sent: 1 =
    pressed = open) when it is usable; a switch "not available" on every sample
    (SPN 598 on many trucks) is no signal, and the state follows from slip (engine speed against the
    gearbox input implied by the roller in the engaged gear; :func:`hhvalid.drivesignals.clutch_engaged`).
    With slip, no engaged gear (neutral) or an engine at rest means declutched; an unknown switch
    sample is unknown (``known`` false), never "declutched". None without the signals.
    """
    if "pm_torque_nm" in tr.meas:
        motoring = np.nan_to_num(tr.meas["pm_torque_nm"]) > 10.0
    elif "pm_displacement_fraction" in tr.meas:
        motoring = np.nan_to_num(tr.meas["pm_displacement_fraction"]) > 0.05
    else:
        return None
    w_e = tr.meas.get("engine_speed_rad_per_s")
    g = tr.engaged_gear
    w_in = (gearbox_input_speed_rad_per_s(tr.speed(), g, driveline.gear_ratios, driveline.final_drive_ratio,
                                          driveline.wheel_radius_m) if g is not None else None)
    state = clutch_engaged(tr.meas.get("clutch_engaged"), w_e, w_in, clutch_switch_pressed=tr.meas.get("clutch_switch"))
    if state is None:
        return None
    if state.source == "switch":
        declutched = ~state.engaged.filled(True)
        known = ~np.ma.getmaskarray(state.engaged)
    else:
        # masked by slip: no forward gear or the engine below cranking speed: the wheels are not driven
        # by the engine; unknown only where the engine speed itself is not logged
        declutched = ~state.engaged.filled(False)
        known = np.isfinite(np.asarray(w_e, float)) if w_e is not None else np.zeros(motoring.size, bool)
    return motoring & declutched & (tr.speed() > STANDSTILL_M_PER_S), known


def motoring_declutched_simulated(tr: CycleTrace) -> np.ndarray:
    """The model's DDPM motoring (mode 2) with its clutch open, while moving."""
    mode = np.nan_to_num(tr.sim.get("mode", np.zeros(tr.time_s.size)))
    clutch = np.nan_to_num(tr.sim.get("clutch_engaged", np.ones(tr.time_s.size)))
    return (mode == 2) & (clutch < 0.5) & (tr.speed() > STANDSTILL_M_PER_S)


#: the model's accumulator state columns
GAS_STATE = ("hp_pressure_pa", "gas_temp_k")


def _resample(series: pd.DataFrame, time_s: np.ndarray) -> dict[str, np.ndarray]:
    t = series.index.to_numpy(float)
    out: dict[str, np.ndarray] = {}
    for col in series.columns:
        y = series[col].to_numpy()
        if y.dtype == bool or col in HELD_SIM:
            j = np.clip(np.searchsorted(t, time_s, side="right") - 1, 0, t.size - 1)
            out[col] = y.astype(float)[j]
        elif np.issubdtype(y.dtype, np.number):
            out[col] = np.interp(time_s, t, y.astype(float))
    return out


def series_of(result: Any) -> pd.DataFrame:
    """The model's time series from a simulation result (``.series``) or a DataFrame itself."""
    s = getattr(result, "series", result)
    if not isinstance(s, pd.DataFrame):
        raise TypeError(f"expected a simulation result with .series, got {type(result).__name__}")
    return s


def make_trace(cycle: Any, sim_result: Any, meas: dict[str, np.ndarray], dt_s: float | None = None) -> CycleTrace:
    """Pair a :class:`~hhvalid.contracts.CycleData` with its simulation on the cycle's raster.

    ``meas``: the cycle's measured signals (:func:`measured_signals`), the fuel rate with the datalogger's
    share removed as the fuel stage booked it: the model runs without the logger's load, so the fuel
    residual compares like with like.
    """
    frame = cycle.frame
    t = frame.index.to_numpy(float)
    dt = float(dt_s if dt_s is not None else np.median(np.diff(t)))
    series = series_of(sim_result)
    if cycle.configuration == "baseline":
        # with the PTO disengaged the accumulator rests outside the model: its state columns hold the
        # initial value, not a prediction
        series = series.drop(columns=[c for c in GAS_STATE if c in series.columns])
    sim = _resample(series, t - t[0])
    summary = sim_result.summary if isinstance(sim_result, SimResult) else None
    return CycleTrace(key=cycle.key, session_id=cycle.session_id, configuration=cycle.configuration,
                      index=cycle.index, dt_s=dt, time_s=t, meas=meas, sim=sim,
                      measured_fuel_kg=cycle.measured_fuel_kg, sim_summary=summary)


def measured_signals(cycle: Any, dt_s: float, logger_rate_kg_per_s: np.ndarray | None) -> dict[str, np.ndarray]:
    """The cycle's numeric canonical signals as float arrays, fuel rate logger-corrected.

    ``logger_rate_kg_per_s``: the logger's fuel at each sample as the fuel stage books it
    (:func:`hhvalid.pipeline.logger_fuel_rate_kg_per_s`); None where the cycle has no logger share."""
    frame = cycle.frame
    meas = {c: frame[c].to_numpy(float) for c in frame.columns if np.issubdtype(frame[c].dtype, np.number)
            or frame[c].dtype == bool}
    if "fuel_rate_kg_per_s" in meas:
        meas["fuel_rate_kg_per_s"] = _logger_corrected(meas["fuel_rate_kg_per_s"], cycle, dt_s, logger_rate_kg_per_s)
    return meas


def _logger_corrected(q: np.ndarray, cycle: Any, dt: float, logger_rate: np.ndarray | None) -> np.ndarray:
    disp, corr = getattr(cycle, "dispensed_fuel_kg", None), getattr(cycle, "measured_fuel_kg", None)
    if logger_rate is None or logger_rate.size != q.size or disp is None or corr is None or disp <= corr:
        return q
    total = float(np.nansum(q) * dt)
    if abs(total - disp) >= abs(total - corr):
        return q  # already logger-corrected upstream
    return q - logger_rate
