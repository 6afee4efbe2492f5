"""The mechanism catalogue (docs/design.md §5) as data: what each model mechanism is, which vehicle
parameter switches it on, which residual shows it, where, and how it is tested.

Kinds:

- ``event``: the residual responds around discrete events (downshifts) → superposed-epoch analysis,
  placebo = event times shuffled among non-event samples matched on speed band × gear.
- ``continuous``: a parameter with an amplitude → the model's own sensitivity to the parameter
  (``φ = ŝ(θ₀ + δ) − ŝ(θ₀)``, driven by the logs) regressed on the residual inside the mechanism's
  operating condition, Newey–West standard errors; placebo = circular shifts of φ (and its condition
  mask) against the residual within each cycle.
- ``structural``: a switch (gear strategy, clutched motoring) → its direct signature in the logs
  (gear trace, motoring while declutched) compared for the two settings, and the held-out gain.

``sign`` is the physical direction of the deviation the catalogue story describes (+1: the truck's
value is larger than the model's, −1 smaller, 0 either); a fitted change against it is rejected.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

from hhvalid.vehicle import MECHANISM_PARAMETERS, Vehicle

Kind = Literal["event", "continuous", "structural"]
Channel = Literal["fuel", "pressure", "pm_torque", "gear", "pv", "sea", "declutched_motoring"]


@dataclass(frozen=True)
class Mechanism:
    id: str
    kind: Kind
    parameters: tuple[str, ...]
    channel: Channel
    sign: int
    story: str
    where: str
    configurations: tuple[str, ...] = ("baseline", "hybrid")
    #: continuous: relative (log) or absolute sensitivity step per parameter
    step: tuple[float, ...] = ()
    log: tuple[bool, ...] = ()
    needs: tuple[str, ...] = ()

    def bounds(self, vehicle: Vehicle) -> list[tuple[float, float]]:
        """Physical search bounds of each parameter around the model's value."""
        return [_BOUNDS[p](float(vehicle.get(p))) for p in self.parameters]

    def perturbed(self, vehicle: Vehicle, scale: float = 1.0) -> dict[str, Any]:
        """Overrides moving each parameter by its sensitivity step (× ``scale``)."""
        out: dict[str, Any] = {}
        for p, s, lg in zip(self.parameters, self.step, self.log):
            v = float(vehicle.get(p))
            out[p] = v * float(s) ** scale if lg else v + s * scale
        return out


_BOUNDS = {
    "engine.downshift_fuel_g": lambda v: (0.0, v + 6.0),
    "engine.idle_extra_power_w": lambda v: (v - 3000.0, v + 8000.0),
    "road_load.f0_scale": lambda v: (0.6 * v, 1.5 * v),
    "road_load.f2_scale": lambda v: (0.6 * v, 1.5 * v),
    "accumulator.tau_s": lambda v: (max(v / 50.0, 2.0), v * 20.0),
    "ddpm.leakage_scale": lambda v: (max(v, 0.05) / 5.0, max(v, 0.05) * 60.0),
    "accumulator.precharge_pa": lambda v: (0.5 * v, 1.15 * v),
    "ddpm.pto_torque_limit_nm": lambda v: (0.2 * v, 1.3 * v),
}

CATALOGUE: dict[str, Mechanism] = {m.id: m for m in (
    Mechanism("downshift_fuelling", "event", MECHANISM_PARAMETERS["downshift_fuelling"], "sea", +1,
              "the ECU adds fuel during downshifts to synchronise",
              "fuel-rate residual after measured downshifts (CAN gear decrements)",
              step=(1.0,), log=(False,), needs=("gear",)),
    Mechanism("gear_strategy", "structural", MECHANISM_PARAMETERS["gear_strategy"], "gear", 0,
              "the AMT shifts differently from the model's map",
              "gear trace of the model vs CAN gear while moving", needs=("gear",)),
    Mechanism("clutched_motoring", "structural", MECHANISM_PARAMETERS["clutched_motoring"],
              "declutched_motoring", 0,
              "the DDPM can motor only with the engine clutched in (or also declutched)",
              "DDPM motoring while declutched during launches", configurations=("hybrid",),
              needs=("hp_pressure_pa",)),
    Mechanism("accumulator_heat_loss", "continuous", MECHANISM_PARAMETERS["accumulator_heat_loss"],
              "pressure", 0, "the gas cools after a charge with another time constant than the model's",
              "pressure sag at standstill with the DDPM idle", configurations=("hybrid",),
              # a large step: the sag's *shape* over a dwell (fast, then levelling off) only appears
              # for τ near the dwell length; a small step gives a near-linear sag like leakage's
              step=(0.2,), log=(True,), needs=("hp_pressure_pa",)),
    Mechanism("road_load_error", "continuous", MECHANISM_PARAMETERS["road_load_error"], "fuel", 0,
              "the dyno's real coefficients differ from the stated ones",
              "fuel-rate residual during steady cruise, ∝ 1 and ∝ v²", step=(0.15, 0.15), log=(False, False)),
    Mechanism("pto_torque_limit", "continuous", MECHANISM_PARAMETERS["pto_torque_limit"], "pm_torque", -1,
              "the DDPM torque is clipped lower than modelled", "DDPM torque where the model is at its limit",
              configurations=("hybrid",), step=(0.75,), log=(True,), needs=("pm_torque_nm",)),
    Mechanism("precharge_loss", "continuous", MECHANISM_PARAMETERS["precharge_loss"], "pv", -1,
              "accumulator pre-charge lower than stated", "pressure vs stored volume (all charged samples)",
              configurations=("hybrid",), step=(0.9,), log=(True,),
              needs=("hp_pressure_pa", "pm_displacement_fraction", "pm_shaft_speed_rad_per_s")),
    Mechanism("pump_leakage", "continuous", MECHANISM_PARAMETERS["pump_leakage"], "pressure", +1,
              "DDPM leakage higher than the loss model", "pressure decay ∝ p at standstill, PTO idle",
              # linear step: the leakage flow (and the sag it causes) is proportional to the scale
              configurations=("hybrid",), step=(3.0,), log=(False,), needs=("hp_pressure_pa",)),
    Mechanism("idle_fuel_offset", "continuous", MECHANISM_PARAMETERS["idle_fuel_offset"], "fuel", +1,
              "extra load at idle (auxiliaries)", "fuel-rate residual at standstill with the engine on",
              step=(1000.0,), log=(False,), needs=("engine_speed_rad_per_s",)),
)}

MEASUREMENT_IDS = ("can_time_offset", "can_fuel_gain", "logger_power")
