"""What both rig plants record the same way: the measurement chain's errors, the fuel sheet's rows, the
campaign id, the vehicle truth.

These are records of a test, not physics, so the independent plant (which shares no physics with the
model) and the shared plant use one copy.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from hhvalid import units as u
from hhvalid.rig import effects as fx
from hhvalid.vehicle import MECHANISM_PARAMETERS, Vehicle

FUEL_SHEET_ML = 3.0              # fuel sheet noise, 1 σ [ml] (a weighed or burette reading)


def campaign_id(out_dir: Path) -> str:
    """The campaign id from its folder name (characters a manifest id allows)."""
    cid = re.sub(r"[^A-Za-z0-9_.\-]", "-", out_dir.name).strip("-")
    return cid or "rig-campaign"


def fuel_sheet_rows(session_id: str, cycle_truth: list[dict[str, Any]], density_kg_per_m3: float,
                    rng: np.random.Generator) -> list[str]:
    """``session,cycle,t_start_s,t_end_s,fuel_g`` rows: the true fuel plus the reading's noise, in grams."""
    rows = []
    for c in cycle_truth:
        noise_g = FUEL_SHEET_ML * density_kg_per_m3 * 1e-3 * rng.standard_normal()
        rows.append(f"{session_id},{c['index']},{c['t_start_s']:.2f},{c['t_end_s']:.2f},"
                    f"{round(c['fuel_kg'] * u.G_PER_KG + noise_g):.0f}")
    return rows


def vehicle_truth(true: Vehicle, logger_true_w: float, **more: Any) -> dict[str, Any]:
    """The hidden truth of every mechanism parameter, the dyno's F0/F2 and the logger's real power."""
    out = {d: true.get(d) for ds in MECHANISM_PARAMETERS.values() for d in ds}
    out.update({"road_load.f0_n": true.road_load.f0_n,
                "road_load.f2_n_per_m2_per_s2": true.road_load.f2_n_per_m2_per_s2,
                "auxiliary.logger_power_w": logger_true_w, **more})
    return out


@dataclass(frozen=True)
class MeasurementChain:
    """The recording chain's errors of one campaign: what every real ECU and logger carry, plus the
    measurement effects hidden in it."""

    can_gain: float                  # CAN fuel rate / true fuel rate
    can_offset_l_per_h: float
    can_delay_s: float
    clock_offset_s: float            # t_logger = t_can + offset
    logger_true_w: float
    logger_stated_w: float

    def truth(self) -> dict[str, float]:
        """The truth JSON's ``measurement`` block."""
        return {"can_time_offset_s": self.clock_offset_s, "can_fuel_gain": self.can_gain,
                "can_fuel_offset_m3_per_s": self.can_offset_l_per_h * u.L_PER_H,
                "can_fuel_delay_s": self.can_delay_s, "logger_power_w": self.logger_true_w,
                "logger_power_stated_w": self.logger_stated_w}


def measurement_chain(rng: np.random.Generator, effects: dict[str, fx.Effect], logger_stated_w: float, *,
                      gain_spread: float, offset_l_per_h: float, delay_range_s: tuple[float, float]
                      ) -> MeasurementChain:
    """Draw the ECU's always-present fuel-rate error (uniform ±``gain_spread``, ±``offset_l_per_h``, a delay in
    ``delay_range_s``) and apply the hidden measurement effects (CAN fuel gain, CAN clock, logger power)."""
    gain = 1.0 + rng.uniform(-gain_spread, gain_spread)
    offset = rng.uniform(-offset_l_per_h, offset_l_per_h)
    delay = rng.uniform(*delay_range_s)
    e_gain = effects.get("can_fuel_gain")
    if isinstance(e_gain, fx.CanFuelGain):
        gain, offset = e_gain.gain, offset + e_gain.offset_l_per_h
    e_clock = effects.get("can_time_offset")
    clock = e_clock.offset_s if isinstance(e_clock, fx.CanTimeOffset) else 0.0
    e_log = effects.get("logger_power")
    logger_w = e_log.true_power_w(logger_stated_w) if isinstance(e_log, fx.LoggerPower) else logger_stated_w
    return MeasurementChain(gain, offset, delay, clock, logger_w, logger_stated_w)
