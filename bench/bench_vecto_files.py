"""The published VECTO generic 3.0 l 130 kW engine read as VECTO files through ``hhvalid.enginemaps``.

    python bench/bench_vecto_files.py [--vecto-dir ../shared/data/engine_map] [--cycle wltc-3b-no-xh]

The ``.veng`` (EUPL; ``../shared/data/engine_map``, read here only, never copied into the project) is
named as ``engine.engine_file`` of a copy of the paper truck written to a temporary folder beside the
three VECTO files, loaded with ``load_vehicle`` and checked: idle speed, inertia and displacement
come from the ``.veng``; the resampled map reproduces every stated ``.vmap`` point within the full-load
curve; then the truck is simulated over the cycle with the VECTO engine and with hhvalid's own map.

Last line: ``vecto_stated_point_max_diff: value=X %`` (largest relative difference of the model's map
from a stated point inside full load).
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
from importlib import resources
from pathlib import Path

import numpy as np

from hhvalid import enginemaps
from hhvalid.cycles import load_cycle
from hhvalid.model import apply_variant, simulate
from hhvalid.model.engine import EngineMap
from hhvalid.units import RPM
from hhvalid.vehicle import load_vehicle

DEFAULT_DIR = Path(__file__).resolve().parents[2] / "shared" / "data" / "engine_map"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--vecto-dir", type=Path, default=DEFAULT_DIR)
    ap.add_argument("--cycle", default="wltc-3b-no-xh")
    args = ap.parse_args()
    veng = next(args.vecto_dir.glob("*.veng"))
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        for f in args.vecto_dir.iterdir():
            if f.suffix in (".veng", ".vmap", ".vfld"):
                shutil.copy(f, folder / f.name)
        src = Path(str(resources.files("hhvalid") / "data" / "vehicles" / "paper-truck.toml")).read_text()
        text = src.replace('map_file = "builtin:generic-3l-130kw"', f'engine_file = "{veng.name}"')
        text = "\n".join(line for line in text.splitlines()
                         if not line.startswith(("displacement_m3 =", "idle_speed_rad_per_s =", "inertia_kg_m2 =")))
        (folder / "truck.toml").write_text(text)
        veh = load_vehicle(str(folder / "truck.toml"))
        e = veh.engine
        print(f"from {veng.name}: idle {e.idle_speed_rad_per_s / RPM:.0f} rpm, inertia {e.inertia_kg_m2} kg·m², "
              f"displacement {e.displacement_m3 * 1e3:.2f} l, map {e.map_file}, curves {e.full_load_file}")
        emap = EngineMap.for_vehicle(veh)
        pts = enginemaps.read_map_points(folder / e.map_file)
        s, t, f = pts.speed_rad_per_s, pts.torque_nm, pts.fuel_rate_kg_per_s
        inside = (t > emap.motoring_torque_nm_at(s) + 1e-6) & (t <= emap.max_torque_nm(s))
        diff = np.abs(emap.fuel_rate_kg_per_s(s[inside], t[inside]) / f[inside] - 1.0)
        cyc = load_cycle(args.cycle)
        for variant in ("baseline", "hybrid-improved"):
            vecto = simulate(apply_variant(veh, variant), cyc.time_s, cyc.speed_m_per_s, with_series=False)
            ours = simulate(apply_variant(load_vehicle("paper-truck"), variant), cyc.time_s, cyc.speed_m_per_s,
                            with_series=False)
            print(f"{variant:16s} {args.cycle}: VECTO engine {vecto.summary.km_per_l:.3f} km/l, "
                  f"hhvalid map {ours.summary.km_per_l:.3f} km/l")
    print(f"vecto_stated_point_max_diff: value={100 * diff.max():.2e} %")


if __name__ == "__main__":
    main()
