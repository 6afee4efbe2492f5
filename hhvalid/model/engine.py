"""Diesel engine: fuel map (speed × brake torque → fuel rate), full-load and motoring curves.

Two ways in. The project's own format (see ``hhvalid/data/engine/``), read as before:

- ``<name>.fuelmap.csv``: ``engine_speed_rpm, torque_nm, fuel_rate_g_per_s`` on a full rectangular grid;
- ``<name>.fullload.csv`` beside it: ``engine_speed_rpm, full_load_torque_nm, motoring_torque_nm``.

And maps as suppliers and VECTO give them (``engine.full_load_file`` set, or any other map file):
CSV with the unit in each header, scattered or gridded, VECTO ``.vmap``/``.vfld``, read and resampled
onto the model's grid by :mod:`hhvalid.enginemaps` (Delaunay-linear, with its explicit rule outside the
stated points), :meth:`EngineMap.from_files`.

Lines starting with ``#`` are comments. Units are converted to SI once, on load. Inside the model the
map is evaluated by the numba functions :func:`interp2_fuel` and :func:`interp1` so that the compiled
core loop can use it; the :class:`EngineMap` methods are the vectorised numpy equivalents.
Fuel at or below the motoring torque is 0 (fuel cut, :func:`fuel_rate_scalar`); speeds and torques outside the grid are clamped to
its edge (the model flags demands above full load separately, it never relies on extrapolation).
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np
import pandas as pd
from numba import njit

from hhvalid import enginemaps
from hhvalid.errors import VehicleError
from hhvalid.units import RPM, G

BUILTIN_PREFIX = "builtin:"


@njit(cache=True)
def _bracket(x: float, xg: np.ndarray) -> tuple[int, float]:
    """Index i and weight w with x ≈ xg[i]·(1−w) + xg[i+1]·w, clamped to the grid."""
    n = xg.shape[0]
    if x <= xg[0]:
        return 0, 0.0
    if x >= xg[n - 1]:
        return n - 2, 1.0
    # uniform grids (the usual map) are indexed directly; the guess is verified, else bisection
    g = int((x - xg[0]) / (xg[n - 1] - xg[0]) * (n - 1))
    if g > n - 2:
        g = n - 2
    if xg[g] <= x < xg[g + 1]:
        return g, (x - xg[g]) / (xg[g + 1] - xg[g])
    lo, hi = 0, n - 1
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if xg[mid] <= x:
            lo = mid
        else:
            hi = mid
    return lo, (x - xg[lo]) / (xg[lo + 1] - xg[lo])


@njit(cache=True)
def interp1(x: float, xg: np.ndarray, yg: np.ndarray) -> float:
    """Linear interpolation of yg(xg) at x, clamped at the ends (scalar, numba)."""
    i, w = _bracket(x, xg)
    return yg[i] * (1.0 - w) + yg[i + 1] * w


@njit(cache=True)
def interp2_fuel(speed: float, torque: float, sg: np.ndarray, tg: np.ndarray, fg: np.ndarray) -> float:
    """Bilinear fuel rate [kg/s] at (speed [rad/s], torque [N·m]) on grid fg[speed, torque] (numba)."""
    i, wi = _bracket(speed, sg)
    j, wj = _bracket(torque, tg)
    f = ((fg[i, j] * (1.0 - wj) + fg[i, j + 1] * wj) * (1.0 - wi)
         + (fg[i + 1, j] * (1.0 - wj) + fg[i + 1, j + 1] * wj) * wi)
    return f if f > 0.0 else 0.0


@njit(cache=True)
def fuel_rate_scalar(speed: float, torque: float, sg: np.ndarray, tg: np.ndarray, fg: np.ndarray,
                     motoring: np.ndarray) -> float:
    """Fuel rate [kg/s] with the fuel cut on the motoring curve itself (numba).

    Exactly 0 at or below the motoring torque at this speed. In the torque cell that straddles the
    curve the plain bilinear value (:func:`interp2_fuel`) blends a cut node with a fuelled one and gives
    fuel on and below the curve; there the rate rises linearly from 0 on the curve to the bilinear value
    at the cell's upper node (fuel is linear in torque at fixed speed, the Willans line). Elsewhere it is
    the bilinear value."""
    t_mot = interp1(speed, sg, motoring)
    if torque <= t_mot:
        return 0.0
    j, _ = _bracket(torque, tg)
    if tg[j] >= t_mot or torque >= tg[j + 1]:
        return interp2_fuel(speed, torque, sg, tg, fg)
    top = interp2_fuel(speed, tg[j + 1], sg, tg, fg)
    return top * (torque - t_mot) / (tg[j + 1] - t_mot)


def _read_csv(path: Path, columns: tuple[str, ...]) -> pd.DataFrame:
    if not path.is_file():
        raise VehicleError("engine map file not found", file=path,
                           hint="engine.map_file names the .fuelmap.csv; its .fullload.csv must be beside it")
    try:
        df = pd.read_csv(path, comment="#")
    except (pd.errors.ParserError, UnicodeDecodeError, pd.errors.EmptyDataError) as exc:
        raise VehicleError(f"not a readable CSV: {exc}", file=path) from None
    df.columns = [str(c).strip() for c in df.columns]
    missing = [c for c in columns if c not in df.columns]
    if missing:
        raise VehicleError(f"missing column(s) {', '.join(missing)}", file=path,
                           field=missing[0], hint=f"expected columns: {', '.join(columns)}")
    values = df[list(columns)].apply(pd.to_numeric, errors="coerce")
    bad = values.isna().any(axis=1)
    if bad.any():
        row = int(np.flatnonzero(bad.to_numpy())[0])
        raise VehicleError(f"non-numeric or empty value in data row {row + 1}", file=path,
                           field=str(values.columns[values.iloc[row].isna().to_numpy()][0]))
    return values


def fullload_path_for(fuelmap_path: Path) -> Path:
    """``x.fuelmap.csv`` → ``x.fullload.csv`` (the curves that go with a fuel map)."""
    name = fuelmap_path.name
    stem = name[: -len(".fuelmap.csv")] if name.endswith(".fuelmap.csv") else fuelmap_path.stem
    return fuelmap_path.with_name(stem + ".fullload.csv")


def builtin_map_path(name: str) -> Path:
    folder = resources.files("hhvalid") / "data" / "engine"
    path = Path(str(folder / f"{name}.fuelmap.csv"))
    if not path.is_file():
        known = sorted(p.name[: -len(".fuelmap.csv")] for p in Path(str(folder)).glob("*.fuelmap.csv"))
        raise VehicleError(f"unknown built-in engine map {name!r}", field="engine.map_file",
                           hint=f"built-in: {', '.join('builtin:' + k for k in known)}, or a CSV path")
    return path


@dataclass(frozen=True, eq=False)
class EngineMap:
    """Fuel map and torque curves in SI.

    speed_grid_rad_per_s : (n,) ascending engine speeds [rad/s]
    torque_grid_nm : (m,) ascending brake torques [N·m]
    fuel_grid_kg_per_s : (n, m) fuel rate [kg/s], 0 at or below the motoring torque
    full_load_torque_nm, motoring_torque_nm : (n,) on speed_grid_rad_per_s [N·m]; motoring < 0
    """

    speed_grid_rad_per_s: np.ndarray
    torque_grid_nm: np.ndarray
    fuel_grid_kg_per_s: np.ndarray
    full_load_torque_nm: np.ndarray
    motoring_torque_nm: np.ndarray
    source: str = ""
    # the stated points' triangulation (supplier maps), for "is this operating point stated?"
    stated: enginemaps.Triangulation | None = None
    full_load_source: str = ""

    @classmethod
    def from_files(cls, map_path: str | Path, full_load_path: str | Path) -> EngineMap:
        """A supplier map (CSV with units in the headers or VECTO .vmap) with its curves (CSV or .vfld)."""
        points = enginemaps.read_map_points(map_path)
        curves = enginemaps.read_torque_curves(full_load_path)
        sg, tg, fuel, full, motoring = enginemaps.grid_map(points, curves)
        return cls(sg, tg, fuel, full, motoring, source=str(map_path),
                   stated=enginemaps.triangulate(points, curves), full_load_source=str(full_load_path))

    def inside_stated_points(self, speed_rad_per_s, torque_nm) -> np.ndarray:
        """True where (speed, torque) is covered by the stated points or at/below motoring (fuel cut).

        For a map given as a full grid every point within the grid counts as stated."""
        s, t = np.broadcast_arrays(np.asarray(speed_rad_per_s, float), np.asarray(torque_nm, float))
        cut = t <= self.motoring_torque_nm_at(s)
        if self.stated is None:
            sg, tg = self.speed_grid_rad_per_s, self.torque_grid_nm
            return cut | ((s >= sg[0]) & (s <= sg[-1]) & (t >= tg[0]) & (t <= tg[-1]))
        return cut | self.stated.inside(s, t)

    @classmethod
    def from_csv(cls, path: str | Path) -> EngineMap:
        path = Path(path)
        fm = _read_csv(path, ("engine_speed_rpm", "torque_nm", "fuel_rate_g_per_s"))
        speeds = np.unique(fm["engine_speed_rpm"].to_numpy())
        torques = np.unique(fm["torque_nm"].to_numpy())
        if speeds.size < 2 or torques.size < 2 or len(fm) != speeds.size * torques.size:
            raise VehicleError(f"fuel map is not a full rectangular grid ({len(fm)} rows for "
                               f"{speeds.size} speeds × {torques.size} torques)", file=path,
                               hint="give one row per (engine_speed_rpm, torque_nm) grid point")
        grid = (fm.pivot_table(index="engine_speed_rpm", columns="torque_nm", values="fuel_rate_g_per_s")
                .reindex(index=speeds, columns=torques))
        if grid.isna().to_numpy().any():
            raise VehicleError("fuel map has duplicate or missing grid points", file=path)
        fuel = grid.to_numpy() * G
        if (fuel < 0).any():
            raise VehicleError("negative fuel rate in the map", file=path, field="fuel_rate_g_per_s")
        fl_path = fullload_path_for(path)
        fl = _read_csv(fl_path, ("engine_speed_rpm", "full_load_torque_nm", "motoring_torque_nm"))
        fl = fl.sort_values("engine_speed_rpm")
        if (fl["motoring_torque_nm"] > 0).any():
            raise VehicleError("motoring torque must be negative (drag)", file=fl_path, field="motoring_torque_nm")
        sg = speeds * RPM
        fl_speed = fl["engine_speed_rpm"].to_numpy() * RPM
        full = np.interp(sg, fl_speed, fl["full_load_torque_nm"].to_numpy())
        motoring = np.interp(sg, fl_speed, fl["motoring_torque_nm"].to_numpy())
        # fuel cut below the motoring curve, whatever the table says there
        fuel = np.where(torques[None, :] < motoring[:, None], 0.0, fuel)
        return cls(sg, torques.astype(float), np.ascontiguousarray(fuel), full, motoring, source=str(path))

    @classmethod
    def for_vehicle(cls, vehicle) -> EngineMap:
        mp = vehicle.map_path()
        fl = vehicle.data_path("engine.full_load_file")
        if isinstance(mp, str) and mp.startswith(BUILTIN_PREFIX):
            mp = builtin_map_path(mp[len(BUILTIN_PREFIX):])
        mp = Path(mp).resolve()
        if fl is None and mp.name.endswith(".fuelmap.csv"):
            return _cached(str(mp))  # the project's own format, its curves beside it
        if fl is None:
            raise VehicleError("engine.full_load_file is not set", field="engine.full_load_file",
                               hint=f"name the full-load/motoring curves (CSV or VECTO .vfld) for {mp.name}, "
                                    "or give engine.engine_file (.veng)")
        return _cached(str(mp), str(fl.resolve()))

    def fuel_rate_kg_per_s(self, speed_rad_per_s, torque_nm) -> np.ndarray:
        s = np.clip(np.asarray(speed_rad_per_s, float), self.speed_grid_rad_per_s[0], self.speed_grid_rad_per_s[-1])
        t = np.clip(np.asarray(torque_nm, float), self.torque_grid_nm[0], self.torque_grid_nm[-1])
        s, t = np.broadcast_arrays(s, t)
        i = np.clip(np.searchsorted(self.speed_grid_rad_per_s, s, side="right") - 1, 0, len(self.speed_grid_rad_per_s) - 2)
        j = np.clip(np.searchsorted(self.torque_grid_nm, t, side="right") - 1, 0, len(self.torque_grid_nm) - 2)
        sg, tg, fg = self.speed_grid_rad_per_s, self.torque_grid_nm, self.fuel_grid_kg_per_s
        wi = (s - sg[i]) / (sg[i + 1] - sg[i])
        wj = (t - tg[j]) / (tg[j + 1] - tg[j])
        f = ((fg[i, j] * (1 - wj) + fg[i, j + 1] * wj) * (1 - wi) + (fg[i + 1, j] * (1 - wj) + fg[i + 1, j + 1] * wj) * wi)
        # fuel cut on the motoring curve itself (as fuel_rate_scalar): 0 at or below it, and in the torque
        # cell straddling it a line from 0 on the curve to the bilinear value at the cell's upper node
        t_mot = self.motoring_torque_nm_at(s)
        straddle = (tg[j] < t_mot) & (t < tg[j + 1])
        top = (fg[i, j + 1] * (1 - wi) + fg[i + 1, j + 1] * wi)
        f = np.where(straddle, top * (t - t_mot) / (tg[j + 1] - t_mot), f)
        f = np.where(t <= t_mot, 0.0, f)
        return np.maximum(f, 0.0)

    def max_torque_nm(self, speed_rad_per_s) -> np.ndarray:
        return np.interp(np.asarray(speed_rad_per_s, float), self.speed_grid_rad_per_s, self.full_load_torque_nm)

    def motoring_torque_nm_at(self, speed_rad_per_s) -> np.ndarray:
        return np.interp(np.asarray(speed_rad_per_s, float), self.speed_grid_rad_per_s, self.motoring_torque_nm)

    def bsfc_g_per_kwh(self, speed_rad_per_s, torque_nm) -> np.ndarray:
        """Brake-specific fuel consumption [g/kWh]; NaN where the brake power is not positive."""
        p_kw = np.asarray(speed_rad_per_s, float) * np.asarray(torque_nm, float) / 1e3
        fuel_g_per_h = self.fuel_rate_kg_per_s(speed_rad_per_s, torque_nm) * 3.6e6
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(p_kw > 0, fuel_g_per_h / p_kw, np.nan)

    def best_efficiency(self, lhv_j_per_kg: float) -> float:
        """Best brake thermal efficiency on the map within the full-load curve."""
        s, t = np.meshgrid(self.speed_grid_rad_per_s, self.torque_grid_nm, indexing="ij")
        ok = (t > 0) & (t <= self.full_load_torque_nm[:, None])
        fuel = self.fuel_grid_kg_per_s
        eff = np.where(ok & (fuel > 0), s * t / np.where(fuel > 0, fuel * lhv_j_per_kg, 1.0), 0.0)
        return float(eff.max())


_CACHE: dict[str, EngineMap] = {}


def _cached(path: str, full_load: str | None = None) -> EngineMap:
    key = ":".join(f"{p}:{Path(p).stat().st_mtime_ns if Path(p).exists() else 0}"
                   for p in (path, full_load) if p is not None)
    if key not in _CACHE:
        _CACHE[key] = EngineMap.from_csv(path) if full_load is None else EngineMap.from_files(path, full_load)
    return _CACHE[key]
