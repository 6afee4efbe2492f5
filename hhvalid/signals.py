"""Canonical signals: the names every stage after ingest uses, in SI.

``SIGNALS[name]`` gives the dimension (for unit conversion), whether the signal is *held*
(integer/enum/bool: zero-order hold on resampling) or *physical* (linear interpolation), and a
plausibility range in SI that catches a wrong unit (a pressure logged in psi but stated in bar).
"""

from __future__ import annotations

from dataclasses import dataclass

from hhvalid import units as u


@dataclass(frozen=True)
class SignalSpec:
    name: str
    dimension: str
    held: bool
    lo: float
    hi: float
    description: str


_SPECS = [
    SignalSpec("vehicle_speed_m_per_s", u.SPEED, False, -1.0, 45.0, "roller (dyno) speed"),
    SignalSpec("demand_speed_m_per_s", u.SPEED, False, -0.5, 45.0, "speed demand shown to the driver"),
    SignalSpec("wheel_speed_can_m_per_s", u.SPEED, False, -1.0, 45.0, "CAN wheel-based vehicle speed (CCVS1)"),
    SignalSpec("engine_speed_rad_per_s", u.ANGULAR_SPEED, False, 0.0, 500.0, "engine speed (EEC1)"),
    SignalSpec("engine_torque_nm", u.TORQUE, False, -600.0, 1200.0,
               "engine torque; CAN % of the vehicle file's reference torque → N·m"),
    SignalSpec("engine_torque_pct", u.FRACTION, False, -1.25, 1.25, "engine torque as CAN percent (raw)"),
    SignalSpec("can_fuel_rate_m3_per_s", u.VOLUME_FLOW, False, 0.0, 60.0 * u.L_PER_H, "raw CAN fuel rate (LFE1)"),
    SignalSpec("fuel_rate_kg_per_s", u.MASS_FLOW, False, 0.0, 0.02, "calibrated fuel rate"),
    SignalSpec("gear", u.DIMENSIONLESS, True, -1.0, 12.0, "current gear (0 = neutral)"),
    SignalSpec("selected_gear", u.DIMENSIONLESS, True, -1.0, 12.0,
               "gear the transmission is shifting to or holds (ETC2 SPN 524; stays set through neutral)"),
    SignalSpec("clutch_engaged", u.DIMENSIONLESS, True, 0.0, 1.0, "clutch engaged"),
    SignalSpec("clutch_switch", u.DIMENSIONLESS, True, 0.0, 1.0,
               "clutch switch (CCVS1 SPN 598): 1 = pressed (clutch disengaged), 0 = released"),
    SignalSpec("pto_engaged", u.DIMENSIONLESS, True, 0.0, 1.0, "PTO engaged"),
    SignalSpec("brake", u.DIMENSIONLESS, True, 0.0, 1.0, "brake switch"),
    SignalSpec("hp_pressure_pa", u.PRESSURE, False, -2.0e5, 5.0e7, "high-pressure accumulator pressure"),
    SignalSpec("lp_pressure_pa", u.PRESSURE, False, -2.0e5, 5.0e6, "low-pressure (tank/boost) pressure"),
    SignalSpec("pm_shaft_speed_rad_per_s", u.ANGULAR_SPEED, False, -50.0, 600.0, "DDPM shaft speed"),
    SignalSpec("pm_displacement_fraction", u.FRACTION, False, -1.05, 1.05,
               "DDPM displacement demand, −1..1 (positive = motoring)"),
    SignalSpec("pm_torque_nm", u.TORQUE, False, -900.0, 900.0, "DDPM shaft torque (positive = motoring)"),
    SignalSpec("logger_voltage_v", u.VOLTAGE, False, 0.0, 40.0, "datalogger supply voltage"),
    SignalSpec("logger_current_a", u.CURRENT, False, 0.0, 100.0, "datalogger supply current"),
    SignalSpec("coolant_temp_k", u.TEMPERATURE, False, 230.0, 400.0, "engine coolant temperature"),
    SignalSpec("oil_temp_k", u.TEMPERATURE, False, 230.0, 420.0, "hydraulic oil temperature"),
    SignalSpec("ambient_temp_k", u.TEMPERATURE, False, 230.0, 330.0, "ambient temperature"),
]

SIGNALS: dict[str, SignalSpec] = {s.name: s for s in _SPECS}

#: the signals a cycle must have to be validated at all
REQUIRED = ("vehicle_speed_m_per_s", "demand_speed_m_per_s", "can_fuel_rate_m3_per_s")
#: additionally required for hybrid sessions
REQUIRED_HYBRID = ("hp_pressure_pa",)

