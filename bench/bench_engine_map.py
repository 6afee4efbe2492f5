"""hhvalid's default engine map against the published VECTO generic 3.0 l 130 kW map (BSFC).

    python bench/bench_engine_map.py [--vecto-dir ../shared/data/engine_map] [--min-load 0.2]

The VECTO generic medium-lorry engine (EUPL; ``../shared/data/engine_map``, read here only, never
copied into the project) and hhvalid's own Willans map (``hhvalid/data/engine``) are compared at
VECTO's measured grid points that lie inside both full-load curves and above ``--min-load`` of the
lower full-load torque (BSFC is ill-conditioned near zero load). For each point
BSFC = fuel / brake power; the difference is (hhvalid − VECTO)/VECTO. Printed: a table by speed and
load band, the mean signed difference, and the mean absolute difference (the headline).

Last line: ``engine_map_bsfc_diff: value=X %`` (mean absolute relative BSFC difference).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import pandas as pd

from hhvalid.model.engine import RPM, EngineMap
from hhvalid.vehicle import load_vehicle

DEFAULT_DIR = Path(__file__).resolve().parents[2] / "shared" / "data" / "engine_map"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--vecto-dir", type=Path, default=DEFAULT_DIR)
    ap.add_argument("--min-load", type=float, default=0.2, help="fraction of the lower full-load torque")
    args = ap.parse_args()

    vm = pd.read_csv(args.vecto_dir / "vecto_generic_ML_3.0l_130kW_fuelmap_tidy.csv")
    vf = pd.read_csv(args.vecto_dir / "vecto_generic_ML_3.0l_130kW_fullload_tidy.csv").sort_values("engine_speed_rpm")
    ours = EngineMap.for_vehicle(load_vehicle("paper-truck"))

    n, t = vm["engine_speed_rpm"].to_numpy(float), vm["torque_Nm"].to_numpy(float)
    w = n * RPM
    full_v = np.interp(n, vf["engine_speed_rpm"], vf["full_load_torque_Nm"])
    full_o = ours.max_torque_nm(w)
    lower = np.minimum(full_v, full_o)
    inside = ((n >= max(vf["engine_speed_rpm"].min(), ours.speed_grid_rad_per_s[0] / RPM))
              & (n <= min(vf["engine_speed_rpm"].max(), ours.speed_grid_rad_per_s[-1] / RPM))
              & (t >= args.min_load * lower) & (t <= lower) & (t > 0))
    power_kw = w * t / 1e3
    with np.errstate(divide="ignore", invalid="ignore"):
        bsfc_v = vm["fuel_g_per_h"].to_numpy(float) / power_kw
    bsfc_o = np.asarray(ours.bsfc_g_per_kwh(w, t))
    rel = (bsfc_o - bsfc_v) / bsfc_v
    pts = pd.DataFrame({"rpm": n, "load": t / lower, "bsfc_vecto": bsfc_v, "bsfc_hhvalid": bsfc_o,
                        "diff_pct": 100 * rel})[inside]
    pts["speed_band"] = pd.cut(pts["rpm"], [0, 1200, 1800, 2400, 3000, 4000])
    pts["load_band"] = pd.cut(pts["load"], [0, 0.4, 0.6, 0.8, 1.0001])
    table = pts.pivot_table(index="speed_band", columns="load_band", values="diff_pct", aggfunc="mean",
                            observed=True)
    print(f"VECTO generic 3.0 l 130 kW vs hhvalid default map, {len(pts)} common points "
          f"(load ≥ {args.min_load:.0%} of the lower full-load torque)")
    print("mean BSFC difference (hhvalid − VECTO)/VECTO [%] by speed [rpm] × load band:")
    print(table.round(1).to_string())
    best_v = pts.loc[pts["bsfc_vecto"].idxmin()]
    best_o = pts.loc[pts["bsfc_hhvalid"].idxmin()]
    print(f"best BSFC on the common points: VECTO {best_v.bsfc_vecto:.0f} g/kWh at {best_v.rpm:.0f} rpm, "
          f"hhvalid {best_o.bsfc_hhvalid:.0f} g/kWh at {best_o.rpm:.0f} rpm")
    full_diff = 100 * (ours.max_torque_nm(vf["engine_speed_rpm"].to_numpy() * RPM) / vf["full_load_torque_Nm"] - 1)
    print("full-load torque difference [%] at VECTO's speeds: "
          + ", ".join(f"{a:.0f}: {b:+.0f}" for a, b in zip(vf["engine_speed_rpm"], full_diff)))
    print(f"mean signed difference {pts['diff_pct'].mean():+.1f} %, mean absolute {pts['diff_pct'].abs().mean():.1f} %")
    print(f"engine_map_bsfc_diff: value={pts['diff_pct'].abs().mean():.1f} %")


if __name__ == "__main__":
    main()
