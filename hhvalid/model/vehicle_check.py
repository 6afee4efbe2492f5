"""What a vehicle file implies, in figures a test engineer can check against the supplier's data sheet.

:func:`check_vehicle` reads every data file the vehicle names (map, curves, shift lines), validates them
(:class:`~hhvalid.errors.VehicleError` with file and line on bad data) and returns idle fuel at idle
speed, best BSFC and where, peak torque and rated power, top speed per gear, road load and power at 50
and 80 km/h and the accumulator's usable energy between p_min and p_max. :func:`map_coverage` tells, for
logged operating points, how many fall outside the map's stated points (where the outside-hull rule of
:mod:`hhvalid.enginemaps` decides the fuel) or above the full-load curve.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from hhvalid import enginemaps, units
from hhvalid.model import accumulator, gearbox, roadload
from hhvalid.model.engine import BUILTIN_PREFIX, EngineMap, builtin_map_path, fullload_path_for
from hhvalid.vehicle import Vehicle

SCHEMA_VERSION = 1
ROAD_LOAD_SPEEDS_KM_PER_H = (50.0, 80.0)
# operating points below this fraction of idle speed are cranking or a stalled engine, not the map's
RUNNING_IDLE_FRACTION = 0.8


def _validate_files(vehicle: Vehicle, emap: EngineMap) -> None:
    """The project's own grid format is read by :meth:`EngineMap.from_csv`; check its rows too."""
    if emap.stated is not None:
        return
    mp = vehicle.map_path()
    path = builtin_map_path(mp[len(BUILTIN_PREFIX):]) if isinstance(mp, str) else mp
    fl = vehicle.data_path("engine.full_load_file") or fullload_path_for(path)
    enginemaps.check_map(enginemaps.read_map_points(path), enginemaps.read_torque_curves(fl))


def _engine_figures(vehicle: Vehicle, emap: EngineMap) -> dict[str, Any]:
    e = vehicle.engine
    idle = e.idle_speed_rad_per_s
    aux_nm = vehicle.auxiliary.power_w / idle
    fuel_idle = float(emap.fuel_rate_kg_per_s(idle, 0.0))
    fuel_idle_aux = float(emap.fuel_rate_kg_per_s(idle, aux_nm))
    sg = np.linspace(max(emap.speed_grid_rad_per_s[0], idle), min(emap.speed_grid_rad_per_s[-1], e.max_speed_rad_per_s),
                     200)
    s, frac = np.meshgrid(sg, np.linspace(0.02, 1.0, 200), indexing="ij")
    t = frac * emap.max_torque_nm(s)
    bsfc = emap.bsfc_g_per_kwh(s, t)
    k = np.unravel_index(np.nanargmin(bsfc), bsfc.shape)
    power = sg * emap.max_torque_nm(sg)
    per_l = 1e3 / e.fuel_density_kg_per_m3 * 3600.0
    return {
        "map_file": emap.source, "full_load_file": emap.full_load_source or None,
        "scheme": "grid (kept node for node)" if emap.stated is None else "Delaunay-linear, resampled",
        "idle_speed_rpm": idle / units.RPM,
        "idle_fuel_g_per_h": fuel_idle * 3.6e6, "idle_fuel_l_per_h": fuel_idle * per_l,
        "idle_fuel_with_accessories_l_per_h": fuel_idle_aux * per_l,
        "best_bsfc_g_per_kwh": float(bsfc[k]), "best_bsfc_speed_rpm": float(s[k] / units.RPM),
        "best_bsfc_torque_nm": float(t[k]),
        "best_efficiency": float(3.6e9 / (bsfc[k] * e.lhv_j_per_kg)),
        "peak_torque_nm": float(emap.max_torque_nm(sg).max()),
        "peak_torque_speed_rpm": float(sg[np.argmax(emap.max_torque_nm(sg))] / units.RPM),
        "rated_power_kw": float(power.max() / 1e3), "rated_speed_rpm": float(sg[np.argmax(power)] / units.RPM),
    }


def _gear_figures(vehicle: Vehicle, emap: EngineMap) -> list[dict[str, Any]]:
    d, e = vehicle.driveline, vehicle.engine
    f0, f1, f2 = roadload.coefficients(vehicle)
    eta = gearbox.driveline_efficiency(vehicle)
    rows = []
    for g, ratio in enumerate(gearbox.total_ratios(vehicle), start=1):
        v_gov = e.max_speed_rad_per_s * d.wheel_radius_m / ratio
        v = np.linspace(0.5, v_gov, 400)
        w = v / d.wheel_radius_m * ratio
        spare = ((emap.max_torque_nm(w) - vehicle.auxiliary.power_w / w) * ratio * eta / d.wheel_radius_m
                 - roadload.road_load_force_n(v, f0, f1, f2, 0.0, vehicle.mass.test_mass_kg))
        top = float(v[spare >= 0].max()) if (spare >= 0).any() else 0.0
        rows.append({"gear": g, "total_ratio": float(ratio), "governor_speed_km_h": v_gov / units.KMH,
                     "top_speed_km_h": top / units.KMH,
                     "limited_by": "governor" if top >= v[-1] - 1e-9 else "road load"})
    return rows


def _road_load(vehicle: Vehicle) -> list[dict[str, float]]:
    f0, f1, f2 = roadload.coefficients(vehicle)
    eta = gearbox.driveline_efficiency(vehicle)
    out = []
    for kmh in ROAD_LOAD_SPEEDS_KM_PER_H:
        v = kmh * units.KMH
        f = float(roadload.road_load_force_n(v, f0, f1, f2, 0.0, vehicle.mass.test_mass_kg))
        out.append({"speed_km_h": kmh, "force_n": f, "power_kw": f * v / 1e3,
                    "engine_power_kw": (f * v / eta + vehicle.auxiliary.power_w) / 1e3})
    return out


def _accumulator(vehicle: Vehicle) -> dict[str, Any] | None:
    if not vehicle.ddpm.enabled:
        return None
    p_min, p_max = accumulator.pressure_limits_pa(vehicle)
    e = float(accumulator.stored_energy_j(vehicle, p_max)) - float(accumulator.stored_energy_j(vehicle, p_min))
    return {"p_min_bar": p_min / units.BAR, "p_max_bar": p_max / units.BAR, "usable_energy_kj": e / 1e3,
            "at_gas_temp_k": vehicle.accumulator.wall_temp_k}


def _shift(vehicle: Vehicle) -> dict[str, Any]:
    sch = gearbox.shift_schedule(vehicle)
    lines = gearbox.shift_lines_for(vehicle)
    return {"gear_strategy": vehicle.driveline.gear_strategy,
            "upshift_rpm": sch.upshift_rad_per_s / units.RPM, "downshift_rpm": sch.downshift_rad_per_s / units.RPM,
            "coasting_downshift_rpm": sch.coasting_downshift_rad_per_s / units.RPM,
            "braking_downshift_rpm": sch.braking_downshift_rad_per_s / units.RPM,
            "braking_downshift_to_rpm": (sch.braking_to_rad_per_s / units.RPM) or None,
            "lowest_braking_gear": sch.lowest_braking_gear,
            "shift_lines_file": None if lines is None else lines.source,
            "shift_line_rows": None if lines is None else int(lines.torque_nm.size)}


def check_vehicle(vehicle: Vehicle) -> dict[str, Any]:
    """Validate every file the vehicle names and return what the vehicle file implies (JSON-able)."""
    emap = EngineMap.for_vehicle(vehicle)
    _validate_files(vehicle, emap)
    return {"schema_version": SCHEMA_VERSION, "vehicle": vehicle.vehicle.id,
            "engine": _engine_figures(vehicle, emap), "gears": _gear_figures(vehicle, emap),
            "road_load": _road_load(vehicle), "accumulator": _accumulator(vehicle), "shift": _shift(vehicle)}


def map_coverage(emap: EngineMap, speed_rad_per_s: np.ndarray, torque_nm: np.ndarray,
                 idle_speed_rad_per_s: float) -> dict[str, Any]:
    """Share of running operating points outside the map's stated points and above full load."""
    s = np.asarray(speed_rad_per_s, float)
    t = np.asarray(torque_nm, float)
    ok = np.isfinite(s) & np.isfinite(t) & (s >= RUNNING_IDLE_FRACTION * idle_speed_rad_per_s)
    s, t = s[ok], t[ok]
    if s.size == 0:
        return {"n_points": 0, "outside_stated_share": None, "above_full_load_share": None}
    above = t > emap.max_torque_nm(s) * 1.02  # 2 %: the resolution of J1939's 1 % torque steps, twice
    outside = ~emap.inside_stated_points(s, t) & ~above
    below_speed = s < emap.speed_grid_rad_per_s[0]
    above_speed = s > emap.speed_grid_rad_per_s[-1]
    return {"n_points": int(s.size), "outside_stated_share": float(outside.mean()),
            "above_full_load_share": float(above.mean()),
            "below_map_speed_share": float(below_speed.mean()), "above_map_speed_share": float(above_speed.mean())}
