"""Road load at the wheel from dyno coefficients: the one formula and its standstill rule.

    F = F0 + F1·v + F2·v² + m·g·sin θ      (F0 only while moving: no rolling resistance at rest)

A base-layer module because the model (tractive force), align (SAE J2951's cycle energy) and the report
(energy flow) all read the same road load; the mechanism scales on F0 and F2 are the model's
(:func:`hhvalid.model.roadload.coefficients`). See docs/physics.md §5.
"""

from __future__ import annotations

import numpy as np

G_M_PER_S2 = 9.80665  # standard gravity (CGPM 1901)
#: below this speed the truck stands: the rolling-resistance term F0 is off (no force at rest)
MOVING_SPEED_M_PER_S = 1.0e-3


def road_load_force_n(speed_m_per_s: np.ndarray | float, f0_n: float, f1: float, f2: float,
                      grade_rad: np.ndarray | float = 0.0, mass_kg: float = 0.0) -> np.ndarray:
    """Resistive force at the wheel [N]: dyno road load plus grade, for speeds ≥ 0 [m/s].

    f1 [N/(m/s)], f2 [N/(m/s)²]; grade [rad] (uphill positive) needs ``mass_kg``.
    """
    v = np.asarray(speed_m_per_s, dtype=float)
    moving = v > MOVING_SPEED_M_PER_S
    force = np.where(moving, f0_n + f1 * v + f2 * v * v, 0.0)
    return force + mass_kg * G_M_PER_S2 * np.sin(np.asarray(grade_rad, dtype=float))
