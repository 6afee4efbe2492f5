"""Write hhvalid's own 3.0 l 130 kW map as a supplier would hand it over (folder ``supplier/``).

Run from the repository root:  python hhvalid/data/engine/make_supplier_maps.py

The fuel values are the Willans model of ``make_default_map.py`` (the same engine as the built-in
``generic-3l-130kw`` grid), sampled the way engine makers and the VECTO engine test (Regulation (EU)
2017/2400, Annex V) lay out a steady-state map: on speed lines, at torques that are fractions of the
full-load torque at that speed (so the torque levels differ from speed to speed: a scattered map), plus
the motoring point of each speed line with zero fuel. Written as

- ``generic-3l-130kw.vmap`` / ``.vfld`` / ``.veng``: VECTO's fuel map, full-load/motoring curve and engine
  file (the headers and JSON layout of VECTO 3.x declaration files);
- ``generic-3l-130kw.scattered.csv``: the same points as CSV with units in the headers, fuel in g/h;
- ``generic-3l-130kw.fullload.csv`` is not repeated: the .vfld holds the same curve.
- ``generic-3l-130kw.vgbs``: shift lines of a light-truck AMT (engine torque against down- and up-shift
  speeds) that reduce to the paper truck's fixed 1000/1800 rpm at part load.

Licence: MIT (the project's own); none of these numbers come from VECTO's generic engines.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from make_default_map import FULL_LOAD_NM, FULL_LOAD_RPM, V_D_M3, friction_mep_pa, fuel_rate_kg_per_s  # noqa: E402

NAME = "generic-3l-130kw"
MAP_SPEEDS_RPM = np.array([600, 800, 1000, 1250, 1500, 1750, 2000, 2250, 2500, 2750, 3000, 3250, 3500], float)
LOAD_FRACTIONS = np.array([0.0, 0.1, 0.25, 0.4, 0.55, 0.7, 0.85, 1.0])
NOTICE = "hhvalid's own 3.0 l 130 kW diesel map (Willans model, make_default_map.py). Licence: MIT (project's own)."


def points() -> list[tuple[float, float, float]]:
    rows = []
    for n in MAP_SPEEDS_RPM:
        t_fl = float(np.interp(n, FULL_LOAD_RPM, FULL_LOAD_NM))
        t_mot = float(-friction_mep_pa(n) * V_D_M3 / (4.0 * math.pi))
        rows.append((n, round(t_mot, 2), 0.0))
        for frac in LOAD_FRACTIONS:
            t = round(frac * t_fl, 1)
            rows.append((n, t, float(fuel_rate_kg_per_s(n, t)) * 3.6e6))
    return rows


def main(out_dir: Path) -> None:
    out_dir.mkdir(exist_ok=True)
    pts = points()
    body = "\n".join(f"{n:.0f},{t:.2f},{f:.3f},0" for n, t, f in pts)
    (out_dir / f"{NAME}.vmap").write_text(
        "engine speed [rpm], torque [Nm], fuel consumption [g/h],whr power electrical [W]\n" + body + "\n",
        encoding="utf-8")
    body = "\n".join(f"{n:.0f},{t:.2f},{f:.3f}" for n, t, f in pts)
    (out_dir / f"{NAME}.scattered.csv").write_text(
        f"# {NOTICE}\n# steady-state points on speed lines at fractions of full load, with each line's motoring "
        "point (fuel cut)\nengine_speed_rpm,torque_nm,fuel_g_per_h\n" + body + "\n", encoding="utf-8")
    motoring = -friction_mep_pa(FULL_LOAD_RPM) * V_D_M3 / (4.0 * math.pi)
    body = "\n".join(f"{n:.2f},{a:.2f},{b:.2f}" for n, a, b in zip(FULL_LOAD_RPM, FULL_LOAD_NM, motoring))
    (out_dir / f"{NAME}.vfld").write_text(
        "engine speed [1/min], full load torque [Nm], motoring torque [Nm]\n" + body + "\n", encoding="utf-8")
    veng = {"Header": {"CreatedBy": "hhvalid make_supplier_maps.py", "Date": "2026-01-01T00:00:00Z",
                       "AppVersion": "3", "FileVersion": 5},
            "Body": {"SavedInDeclMode": False, "ModelName": "hhvalid generic 3.0 l 130 kW (MIT)",
                     "Displacement": "3000", "IdlingSpeed": 700.0, "Inertia": 0.35,
                     "Fuels": [{"WHTC-Urban": 1.0, "WHTC-Rural": 1.0, "WHTC-Motorway": 1.0,
                                "WHTC-Engineering": 1.0, "ColdHotBalancingFactor": 1.0, "CFRegPer": 1.0,
                                "FuelMap": f"{NAME}.vmap", "FuelType": "DieselCI"}],
                     "RatedPower": 130000.0, "RatedSpeed": 3200.0, "MaxTorque": 430.0,
                     "FullLoadCurve": f"{NAME}.vfld", "WHRType": ["None"], "WHRCorrectionFactors": {}}}
    (out_dir / f"{NAME}.veng").write_text(json.dumps(veng, indent=2) + "\n", encoding="utf-8")
    # below 150 N·m the lines sit at the fixed 1000/1800 rpm; with load they move up (more reserve)
    lines = [(-100.0, 1000.0, 1800.0), (150.0, 1000.0, 1800.0), (300.0, 1150.0, 2100.0), (430.0, 1300.0, 2400.0)]
    (out_dir / f"{NAME}.vgbs").write_text(
        "engine torque [Nm], downshift rpm [1/min], upshift rpm [1/min]\n"
        + "\n".join(f"{t:.0f},{d:.0f},{u:.0f}" for t, d, u in lines) + "\n", encoding="utf-8")


if __name__ == "__main__":
    main(Path(__file__).parent / "supplier")
