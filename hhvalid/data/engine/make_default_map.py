"""Generate hhvalid's own default fuel map for a ~3 l, ~130 kW light-truck diesel (Willans model).

Run from the repository root:  python hhvalid/data/engine/make_default_map.py

Model (Guzzella & Sciarretta, *Vehicle Propulsion Systems*, ch. 3; docs/physics.md §4.1):

    fuel_rate = (T·ω + P0(ω)) / (e(p_me)·H_l),   P0 = p_me0(ω)·V_d·ω/(4π)

with V_d = 3.0 l, H_l = 43.0 MJ/kg and a Willans slope that depends on speed: e(n) = 0.41 up to 1000 rpm,
rising linearly to 0.45 at 2200 rpm and above (docs/physics.md §4.1 range 0.40–0.46; heat loss per cycle
grows as the cycle slows, so the marginal efficiency falls at low speed), falling slightly at high BMEP
(e·(1 − 0.07·(p_me/p_me,max)²), the richer, retarded full-load calibration, so that the best BSFC sits
at 60–85 % load as docs/physics.md §4.2 describes), and friction mean effective pressure
p_me0 = 0.68 bar + 0.06 bar·(n/1000 rpm)² (the accessories are a separate load here,
auxiliary.power_w). The friction level was chosen so that the paper-truck baseline matches the paper's
modelled 6.14 km/l with the docs/physics.md §5 road load; bench/bench_engine_map.py puts the resulting BSFC
within about 4 % of the VECTO generic 3.0 l 130 kW map on their common region, whose own marginal
efficiency rises the same way (about 0.41 at 800–1200 rpm, 0.45 at 2000–2600 rpm). Below the motoring torque −P0/ω the engine is in fuel cut (fuel = 0), which is also the motoring
curve. The full-load curve is an assumed shape of a 3.0 l 130 kW light-truck diesel: 430 N·m from
1600 to 2600 rpm, 130 kW at 3200 rpm (rated), 3500 rpm governor.

None of these numbers come from the VECTO generic map; bench/bench_engine_map.py compares the two.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

V_D_M3 = 3.0e-3
LHV_J_PER_KG = 43.0e6
WILLANS_SLOPE = 0.45
LOW_SPEED_SLOPE = 0.41
SLOPE_RPM = (1000.0, 2200.0)
FRICTION_BASE_PA = 0.68e5
HIGH_LOAD_DROP = 0.07
FULL_LOAD_RPM = np.array([600, 800, 1000, 1200, 1400, 1600, 2000, 2600, 2900, 3200, 3500], float)
FULL_LOAD_NM = np.array([150, 200, 270, 340, 400, 430, 430, 430, 415, 388, 330], float)
RPM = 2.0 * math.pi / 60.0


def friction_mep_pa(speed_rpm: np.ndarray) -> np.ndarray:
    return FRICTION_BASE_PA + 0.06e5 * (np.asarray(speed_rpm) / 1000.0) ** 2


def willans_slope(speed_rpm: np.ndarray) -> np.ndarray:
    # Heat loss per cycle grows as the cycle gets slower, so the marginal efficiency falls at low speed.
    frac = np.clip((np.asarray(speed_rpm, float) - SLOPE_RPM[0]) / (SLOPE_RPM[1] - SLOPE_RPM[0]), 0.0, 1.0)
    return LOW_SPEED_SLOPE + (WILLANS_SLOPE - LOW_SPEED_SLOPE) * frac


def fuel_rate_kg_per_s(speed_rpm: np.ndarray, torque_nm: np.ndarray) -> np.ndarray:
    omega = np.asarray(speed_rpm, float) * RPM
    p0_w = friction_mep_pa(speed_rpm) * V_D_M3 * omega / (4.0 * math.pi)
    p_me_pa = 4.0 * math.pi * np.asarray(torque_nm, float) / V_D_M3
    p_me_max = 4.0 * math.pi * FULL_LOAD_NM.max() / V_D_M3
    e = willans_slope(speed_rpm) * (1.0 - HIGH_LOAD_DROP * np.clip(p_me_pa / p_me_max, 0.0, None) ** 2)
    return np.maximum(torque_nm * omega + p0_w, 0.0) / (e * LHV_J_PER_KG)


def main(out_dir: Path) -> None:
    speeds = np.arange(600.0, 3501.0, 100.0)
    torques = np.arange(-100.0, 461.0, 10.0)
    s, t = np.meshgrid(speeds, torques, indexing="ij")
    fuel_g_per_s = fuel_rate_kg_per_s(s, t) * 1e3
    header = ("# hhvalid default fuel map: 3.0 l 130 kW light-truck diesel, Willans model "
              "(hhvalid/data/engine/make_default_map.py). Licence: MIT (project's own).\n"
              "# columns: engine_speed_rpm [rpm], torque_nm [N·m brake torque], fuel_rate_g_per_s [g/s]; "
              "fuel 0 below the motoring torque (fuel cut)\n")
    rows = "\n".join(f"{a:.0f},{b:.0f},{c:.6f}" for a, b, c in zip(s.ravel(), t.ravel(), fuel_g_per_s.ravel()))
    (out_dir / "generic-3l-130kw.fuelmap.csv").write_text(
        header + "engine_speed_rpm,torque_nm,fuel_rate_g_per_s\n" + rows + "\n", encoding="utf-8")
    motoring = -friction_mep_pa(FULL_LOAD_RPM) * V_D_M3 / (4.0 * math.pi)
    header = ("# hhvalid default full-load and motoring curves: 3.0 l 130 kW light-truck diesel "
              "(assumed shape; make_default_map.py). Licence: MIT (project's own).\n"
              "# columns: engine_speed_rpm [rpm], full_load_torque_nm [N·m], motoring_torque_nm [N·m, negative]\n")
    rows = "\n".join(f"{a:.0f},{b:.1f},{c:.2f}" for a, b, c in zip(FULL_LOAD_RPM, FULL_LOAD_NM, motoring))
    (out_dir / "generic-3l-130kw.fullload.csv").write_text(
        header + "engine_speed_rpm,full_load_torque_nm,motoring_torque_nm\n" + rows + "\n", encoding="utf-8")


if __name__ == "__main__":
    main(Path(__file__).parent)
