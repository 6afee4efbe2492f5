"""Road load at the wheel and the equivalent (rotating) mass (docs/physics.md §5).

    F = F0 + F1·v + F2·v² + m·g·sin θ      (the formula: :mod:`hhvalid.roadload`)
    m_eq = m + (J_wheels + J_driveline)/r² + J_engine·(i_gear·i_final)²/r²

The dyno coefficients F0, F1, F2 come from the vehicle file (road_load.*), with the mechanism scales
``road_load.f0_scale`` and ``road_load.f2_scale`` applied by :func:`coefficients`.
"""

from __future__ import annotations

import numpy as np

from hhvalid.roadload import G_M_PER_S2, MOVING_SPEED_M_PER_S, road_load_force_n
from hhvalid.vehicle import Vehicle

__all__ = ["G_M_PER_S2", "MOVING_SPEED_M_PER_S", "coefficients", "equivalent_mass_kg", "road_load_force_n"]


def coefficients(vehicle: Vehicle) -> tuple[float, float, float]:
    """(F0 [N], F1 [N/(m/s)], F2 [N/(m/s)²]) with the mechanism scales applied."""
    rl = vehicle.road_load
    return rl.f0_n * rl.f0_scale, rl.f1_n_per_m_per_s, rl.f2_n_per_m2_per_s2 * rl.f2_scale


def equivalent_mass_kg(vehicle: Vehicle, gear_ratio_total: np.ndarray | float) -> np.ndarray:
    """Translational equivalent mass [kg]; ``gear_ratio_total`` = gearbox × final drive (0 = declutched)."""
    r = vehicle.driveline.wheel_radius_m
    base = vehicle.mass.test_mass_kg + (vehicle.mass.wheel_inertia_kg_m2 + vehicle.mass.driveline_inertia_kg_m2) / r**2
    i = np.asarray(gear_ratio_total, dtype=float)
    return base + vehicle.engine.inertia_kg_m2 * i * i / r**2
