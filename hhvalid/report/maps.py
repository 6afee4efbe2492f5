"""Background maps for the operating-point plots, evaluated from the model's own components.

Each returns ``(x_grid, y_grid, z[y, x], label)`` ready for a contour: the engine's BSFC over speed [rpm]
and torque [N·m] inside its full-load curve, and the DDPM's overall efficiency over shaft speed [rpm] and
ideal torque [N·m] at the paper's Figure 5 pressure (200 bar), pumping below zero, motoring above.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from hhvalid.model.ddpm import coefficients_for, efficiency
from hhvalid.model.engine import EngineMap
from hhvalid.units import BAR, RPM

#: the paper's Figure 5 shows the DDPM efficiency map at 200 bar
DDPM_MAP_PRESSURE_PA = 200.0 * BAR
#: BSFC above this is idle-like operation; clipping keeps the contour colours on the useful range
BSFC_CLIP_G_PER_KWH = 600.0


def engine_bsfc_map(vehicle: Any, n: int = 40) -> tuple[np.ndarray, np.ndarray, np.ndarray, str]:

    em = EngineMap.for_vehicle(vehicle)
    speed = np.linspace(em.speed_grid_rad_per_s[0], em.speed_grid_rad_per_s[-1], n)
    torque = np.linspace(0.0, float(em.full_load_torque_nm.max()), n)
    s, t = np.meshgrid(speed, torque)  # z[torque, speed]
    z = em.bsfc_g_per_kwh(s, t)
    z = np.where(t <= em.max_torque_nm(s), np.minimum(z, BSFC_CLIP_G_PER_KWH), np.nan)
    return speed / RPM, torque, z, "BSFC [g/kWh]"


def ddpm_efficiency_map(vehicle: Any, n_speed: int = 30, n_x: int = 41
                        ) -> tuple[np.ndarray, np.ndarray, np.ndarray, str] | None:

    d = vehicle.ddpm
    if not d.enabled:
        return None
    coeffs = coefficients_for(vehicle)
    speed = np.linspace(0.05, 1.0, n_speed) * d.max_speed_rad_per_s
    xs = np.linspace(-1.0, 1.0, n_x)
    z = np.full((n_x, n_speed), np.nan)
    for i, x in enumerate(xs):
        if abs(x) < 1e-9:
            continue  # no flow: efficiency undefined
        mode = "motor" if x > 0 else "pump"
        for j, w in enumerate(speed):
            z[i, j] = 100.0 * efficiency(d.kind, mode, abs(float(x)), float(w), DDPM_MAP_PRESSURE_PA, coeffs,
                                         d.loss_scale, d.leakage_scale)
    torque = xs * d.displacement_m3_per_rev * DDPM_MAP_PRESSURE_PA / (2.0 * math.pi)
    return speed / RPM, torque, z, "efficiency at 200 bar [%]"
