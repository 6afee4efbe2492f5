"""What both rig plants write the same way: the fuel sheet's rows, the campaign id, the vehicle truth.

These are records of a test, not physics, so the independent plant (which shares no physics with the
model) and the shared plant use one copy.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import numpy as np

from hhvalid import units as u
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
