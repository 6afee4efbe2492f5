"""The independent truck's diesel: its own reading of the fuel map, interpolation and transients.

The vehicle file's map (``<name>.fuelmap.csv`` + ``<name>.fullload.csv``, hhvalid/data/engine/README.md)
is read here directly and resampled once onto a fine regular grid (25 rpm × 5 N·m) through a
smoothing bicubic spline in speed and torque (scipy ``RectBivariateSpline``), so the compiled loop
reads it by index arithmetic. The full-load and motoring curves are resampled the same way
(piecewise-cubic Hermite, monotone). Fuel is 0 on and below the motoring curve (fuel cut).

Transients: the torque above the naturally aspirated share (``NA_SHARE`` of full load) comes with the
turbocharger's boost, which builds with ``BOOST_TAU_UP_S`` and decays with ``BOOST_TAU_DOWN_S``.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from importlib import resources
from pathlib import Path

import numpy as np
from numba import njit

from hhvalid import units as u
from hhvalid.errors import VehicleError
from hhvalid.vehicle import Vehicle

FINE_SPEED_RPM = 25.0
FINE_TORQUE_NM = 5.0
NA_SHARE = 0.55          # torque share available without boost (light-duty turbo-diesel)
BOOST_TAU_UP_S = 0.8
BOOST_TAU_DOWN_S = 0.25
BUILTIN = "builtin:"


@dataclass(frozen=True, eq=False)
class EngineTables:
    w0: float                 # first speed [rad/s]
    dw: float                 # speed step [rad/s]
    t0: float                 # first torque [N·m]
    dtq: float                # torque step [N·m]
    fuel_kg_per_s: np.ndarray  # (n_w, n_t)
    full_nm: np.ndarray        # (n_w,)
    motoring_nm: np.ndarray    # (n_w,)
    source: str


def map_paths(vehicle: Vehicle) -> tuple[Path, Path]:
    """(fuel map, full-load curve) files named by the vehicle file."""
    mf = vehicle.engine.map_file
    if mf.startswith(BUILTIN):
        fm = Path(str(resources.files("hhvalid") / "data" / "engine" / f"{mf[len(BUILTIN):]}.fuelmap.csv"))
    else:
        fm = Path(vehicle.base_dir) / mf
    if not fm.is_file():
        raise VehicleError("engine fuel map not found", file=fm, field="engine.map_file")
    stem = fm.name[: -len(".fuelmap.csv")] if fm.name.endswith(".fuelmap.csv") else fm.stem
    fl = fm.with_name(stem + ".fullload.csv")
    if not fl.is_file():
        raise VehicleError("full-load curve beside the fuel map not found", file=fl, field="engine.map_file",
                           hint="a fuel map x.fuelmap.csv needs its curves in x.fullload.csv")
    return fm, fl


@lru_cache(maxsize=8)
def _tables(fm: str, fl: str) -> EngineTables:
    import pandas as pd
    from scipy.interpolate import PchipInterpolator, RectBivariateSpline

    m = pd.read_csv(fm, comment="#")
    c = pd.read_csv(fl, comment="#").sort_values("engine_speed_rpm")
    for need, frame, path in ((("engine_speed_rpm", "torque_nm", "fuel_rate_g_per_s"), m, fm),
                              (("engine_speed_rpm", "full_load_torque_nm", "motoring_torque_nm"), c, fl)):
        missing = [k for k in need if k not in frame.columns]
        if missing:
            raise VehicleError(f"column {missing[0]!r} missing", file=Path(path), hint=f"columns: {', '.join(need)}")
    grid = m.pivot_table(index="engine_speed_rpm", columns="torque_nm", values="fuel_rate_g_per_s")
    if grid.isna().to_numpy().any():
        raise VehicleError("fuel map is not a full rectangular grid", file=Path(fm))
    n_rpm = grid.index.to_numpy(float)
    t_nm = grid.columns.to_numpy(float)
    spline = RectBivariateSpline(n_rpm, t_nm, grid.to_numpy(float), kx=3, ky=3, s=0.0)
    fine_n = np.arange(n_rpm[0], n_rpm[-1] + 1e-9, FINE_SPEED_RPM)
    fine_t = np.arange(t_nm[0], t_nm[-1] + 1e-9, FINE_TORQUE_NM)
    fuel = spline(fine_n, fine_t) * u.G
    cn = c["engine_speed_rpm"].to_numpy(float)
    full = PchipInterpolator(cn, c["full_load_torque_nm"].to_numpy(float), extrapolate=True)(fine_n)
    mot = PchipInterpolator(cn, c["motoring_torque_nm"].to_numpy(float), extrapolate=True)(fine_n)
    # fuel cut at and below the motoring curve; never a negative rate from the spline's overshoot
    fuel = np.where(fine_t[None, :] <= mot[:, None], 0.0, np.maximum(fuel, 0.0))
    return EngineTables(float(fine_n[0] * u.RPM), FINE_SPEED_RPM * u.RPM, float(fine_t[0]), FINE_TORQUE_NM,
                        np.ascontiguousarray(fuel), full, mot, fm)


def engine_tables(vehicle: Vehicle) -> EngineTables:
    fm, fl = map_paths(vehicle)
    return _tables(str(fm.resolve()), str(fl.resolve()))


@njit(cache=True)
def curve(y: np.ndarray, w0: float, dw: float, w: float) -> float:
    f = min(max((w - w0) / dw, 0.0), y.size - 1.000001)
    i = int(f)
    a = f - i
    return (1 - a) * y[i] + a * y[i + 1]


@njit(cache=True)
def fuel_rate(tab: np.ndarray, w0: float, dw: float, t0: float, dtq: float, w: float, torque: float) -> float:
    """Fuel [kg/s] at engine speed ``w`` and brake torque ``torque`` (clamped to the map)."""
    nw, nt = tab.shape
    fw = min(max((w - w0) / dw, 0.0), nw - 1.000001)
    ft = min(max((torque - t0) / dtq, 0.0), nt - 1.000001)
    i = int(fw)
    j = int(ft)
    a = fw - i
    b = ft - j
    return ((1 - a) * (1 - b) * tab[i, j] + a * (1 - b) * tab[i + 1, j]
            + (1 - a) * b * tab[i, j + 1] + a * b * tab[i + 1, j + 1])


@njit(cache=True)
def boost_step(boost: float, wanted: float, dt: float) -> float:
    tau = BOOST_TAU_UP_S if wanted > boost else BOOST_TAU_DOWN_S
    return boost + (wanted - boost) * min(dt / tau, 1.0)
