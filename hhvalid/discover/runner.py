"""The from-variant model of a campaign, driven by each cycle's measured speed, with parameter overrides.

Simulations are cached by (cycle, overrides), so the signature screens, the fold fits and the final
gain reuse every run. Overrides are applied *after* the variant preset (a discovered value is never
overwritten by the preset it was found against); baseline cycles ignore the hydraulic sections.
"""

from __future__ import annotations

import tomllib
from collections import OrderedDict
from collections.abc import Sequence
from importlib import resources
from typing import Any

import numpy as np

from hhvalid.contracts import Configuration, CycleData, PreparedCampaign
from hhvalid.discover.screen import SEA_LEAD_S, SEA_POST_S, SEA_PRE_S
from hhvalid.discover.stats import excess_kernel
from hhvalid.discover.traces import (
    STANDSTILL_M_PER_S,
    CycleTrace,
    make_trace,
    measured_signals,
    motoring_declutched_measured,
    motoring_declutched_simulated,
)
from hhvalid.pipeline import logger_fuel_rate_kg_per_s
from hhvalid.validate.simulation import HYDRAULIC_SECTIONS, campaign_vehicle, cycle_vehicle, simulate_cycle
from hhvalid.vehicle import Vehicle

MAX_CACHED = 96  # simulated traces kept (least recently used dropped): ~1 MB each at 10 Hz
MOVING_AVERAGE_S = 2.0  # fuel residual metric: 2 s mean (CAN fuel rate delay and jitter ≈ 0.1–0.5 s)


def _key(overrides: dict[str, Any]) -> tuple:
    return tuple(sorted((k, round(v, 12) if isinstance(v, float) else v) for k, v in overrides.items()))


def variant_overrides(name: str | None) -> dict[str, Any]:
    """The dotted parameters a variant preset sets (``hhvalid/data/variants.toml``); none for None."""
    if name is None:
        return {}
    text = (resources.files("hhvalid") / "data" / "variants.toml").read_text(encoding="utf-8")
    return dict(tomllib.loads(text).get(name, {}).get("overrides", {}))


def start_vehicle(prep: PreparedCampaign, configuration: Configuration, from_variant: str | None,
                  vehicle: Vehicle | None = None) -> Vehicle:
    """The model discovery starts from for cycles of ``configuration``.

    ``from_variant=None`` is the vehicle file as stated (the campaign's, or ``vehicle``) on hybrid
    cycles; a variant name applies that preset on top of it (the paper's story starts from
    ``hybrid-initial``). Baseline cycles always use the baseline preset (PTO disengaged).
    """
    if from_variant is None and configuration != "baseline":
        return campaign_vehicle(prep, vehicle)
    return cycle_vehicle(prep, configuration, from_variant or "baseline", vehicle)


def start_label(from_variant: str | None) -> str:
    return "the vehicle file as stated" if from_variant is None else f"the {from_variant} preset"


class CampaignModel:
    """Simulate a campaign's usable cycles with the start model and optional overrides."""

    def __init__(self, prep: PreparedCampaign, from_variant: str | None = None,
                 vehicle: Vehicle | None = None) -> None:
        self.prep = prep
        self.from_variant = from_variant
        #: {copy: original} of sessions that repeat another byte for byte: left out, not counted twice
        self.ignored_sessions: dict[str, str] = prep.duplicate_sessions()
        self.cycles: list[CycleData] = [c for c in prep.usable_cycles() if c.session_id not in self.ignored_sessions]
        configs = sorted({c.configuration for c in self.cycles})
        self.base: dict[str, Vehicle] = {cfg: start_vehicle(prep, cfg, from_variant, vehicle)  # type: ignore[arg-type]
                                         for cfg in configs}
        #: parameters the from-variant preset sets: properties of that model variant, so a discovered
        #: value replaces them on the variant's (hybrid) cycles only, never on the baseline preset's
        self.variant_keys = frozenset(variant_overrides(from_variant))
        self._cache: OrderedDict[tuple, CycleTrace] = OrderedDict()
        self._meas: dict[str, dict[str, np.ndarray]] = {}
        self.n_simulations = 0
        #: validate's cooling fits by (cycle, accumulator and DDPM sections): see fitting.cooling_tau
        self.cooling_fits: dict[tuple[str, str, str], Any] = {}
        #: the isolation-valve close-step estimates by (cycles, what they read of the vehicle): see
        #: mechanisms.pump_leakage (the pooled estimate, and each cycle's windows for the held-out metric)
        self.valve_fits: dict[tuple, Any] = {}

    def for_configuration(self, configuration: str, overrides: dict[str, Any]) -> dict[str, Any]:
        """The overrides that apply to cycles of ``configuration``."""
        if configuration != "baseline":
            return dict(overrides)
        return {k: v for k, v in overrides.items()
                if k.split(".")[0] not in HYDRAULIC_SECTIONS and k not in self.variant_keys}

    def vehicle_for(self, cycle: CycleData, overrides: dict[str, Any]) -> Vehicle:
        ov = self.for_configuration(cycle.configuration, overrides)
        base = self.base[cycle.configuration]
        return base.with_overrides(ov) if ov else base

    def value(self, name: str, overrides: dict[str, Any], configuration: str = "hybrid") -> Any:
        if name in overrides:
            return overrides[name]
        cfg = configuration if configuration in self.base else next(iter(self.base))
        return self.base[cfg].get(name)

    def trace(self, cycle: CycleData, overrides: dict[str, Any]) -> CycleTrace:
        ov = self.for_configuration(cycle.configuration, overrides)
        key = (cycle.key, _key(ov))
        tr = self._cache.get(key)
        if tr is not None:
            self._cache.move_to_end(key)
            return tr
        veh = self.vehicle_for(cycle, ov)
        tr = make_trace(cycle, simulate_cycle(veh, cycle), self.measured(cycle))
        self.n_simulations += 1
        self._cache[key] = tr
        while len(self._cache) > MAX_CACHED:
            self._cache.popitem(last=False)
        return tr

    def measured(self, cycle: CycleData) -> dict[str, np.ndarray]:
        """The cycle's measured signals (cached; fuel logger-corrected)."""
        if cycle.key not in self._meas:
            t = cycle.frame.index.to_numpy(float)
            veh = self.vehicle_for(cycle, {})
            rate = None
            if cycle.logger_power_w:
                rate = logger_fuel_rate_kg_per_s(cycle.frame, cycle.logger_power_w, self.prep.manifest, veh)
            self._meas[cycle.key] = measured_signals(cycle, float(np.median(np.diff(t))), rate)
        return self._meas[cycle.key]

    def traces(self, overrides: dict[str, Any], cycles: Sequence[CycleData] | None = None) -> list[CycleTrace]:
        return [self.trace(c, overrides) for c in (self.cycles if cycles is None else cycles)]

    def relevant_for(self, m: Any) -> list[CycleData]:
        """Cycles that can show mechanism ``m`` (its configurations and signals; a parameter the
        from-variant preset sets only on that variant's hybrid cycles)."""
        cfgs = tuple(m.configurations)
        if any(p in self.variant_keys for p in m.parameters):
            cfgs = tuple(c for c in cfgs if c != "baseline")
        return self.relevant(cfgs, m.needs)

    def relevant(self, configurations: Sequence[str], needs: Sequence[str] = ()) -> list[CycleData]:
        """Usable cycles of the given configurations that log every needed signal."""
        return [c for c in self.cycles if c.configuration in configurations
                and all(n in c.frame.columns and c.frame[n].notna().mean() > 0.5 for n in needs)]


# -- residual channels and metrics -------------------------------------------------------------------

def moving_average(x: np.ndarray, n: int) -> np.ndarray:
    if n <= 1:
        return x
    k = np.ones(n) / n
    return np.convolve(np.nan_to_num(x), k, mode="same")


def channel_residual(tr: CycleTrace, channel: str) -> np.ndarray | None:
    """Residual of a channel (measured − model), SI; ``fuel`` is the 2 s moving mean."""
    if channel == "fuel":
        return moving_average(tr.fuel_residual(), max(int(round(MOVING_AVERAGE_S / tr.dt_s)), 1))
    if channel == "pressure":
        return tr.pressure_residual()
    if channel == "pm_torque":
        if "pm_torque_nm" in tr.meas and "pm_torque_nm" in tr.sim:
            return tr.meas["pm_torque_nm"] - tr.sim["pm_torque_nm"]
        return None
    if channel == "gear":
        g = tr.gear_residual()
        if g is None:
            return None
        return np.where((tr.speed() > STANDSTILL_M_PER_S) & np.isfinite(g), (np.abs(g) > 0.5).astype(float), np.nan)
    raise ValueError(channel)


METRIC_NAMES = {"fuel": "fuel_rate_rmse_kg_per_s (2 s mean)", "pressure": "hp_pressure_rmse_pa",
                "pm_torque": "pm_torque_rmse_nm", "gear": "gear_mismatch_fraction (moving)",
                "cumulative_fuel": "cycle_fuel_error_kg",
                "pv": "|pre-charge from the held-out p–V − model|_pa",
                "sea": "|fuel excess per logged downshift|_kg (SEA)",
                "declutched_motoring": "motoring-while-declutched disagreement (share of moving time)",
                # the residual −m_eff·a + F_pm − F1·v − road load (roadload_id.coast_force_rms_n)
                "coast_force": "coast_force_rms_n (declutched coasts and the dyno coast-down)"}


def channel_metric(tr: CycleTrace, channel: str, vehicle: Vehicle | None = None) -> float:
    """RMS of the channel residual over the cycle (gear: share of moving time in another gear;
    sea: |fuel excess per logged downshift|; declutched_motoring: share of moving time where the
    model's motoring-while-declutched disagrees with the logs)."""
    if channel == "cumulative_fuel":
        return float(abs(tr.cumulative_fuel_residual()[-1]))
    if channel == "sea":
        ev = tr.measured_downshifts()
        k = excess_kernel(tr.fuel_residual(), tr.dt_s, SEA_PRE_S, SEA_POST_S, SEA_LEAD_S)[ev]
        k = k[np.isfinite(k)]
        return float(abs(k.mean())) if k.size else float("nan")
    if channel == "declutched_motoring":
        logged = motoring_declutched_measured(tr, vehicle.driveline) if vehicle is not None else None
        if logged is None:
            return float("nan")
        meas, known = logged
        moving = (tr.speed() > STANDSTILL_M_PER_S) & known
        return float(np.mean((motoring_declutched_simulated(tr) != meas)[moving])) if moving.any() else float("nan")
    r = channel_residual(tr, channel)
    if r is None:
        return float("nan")
    r = r[np.isfinite(r)]
    if channel == "gear":
        return float(r.mean()) if r.size else float("nan")
    return float(np.sqrt(np.mean(r**2))) if r.size else float("nan")
