"""Engine data as suppliers and VECTO give it: fuel maps, full-load/motoring curves, engine files.

Readers (every value converted to SI once, here; each data row keeps its line number for errors):

- fuel map: CSV with the unit in each header (``engine_speed_rpm`` | ``engine_speed_rad_per_s``,
  ``torque_nm``, ``fuel_g_per_h`` | ``fuel_rate_g_per_s`` | ``fuel_kg_per_h`` | ...), scattered or
  gridded, or VECTO ``.vmap`` (``engine speed [rpm], torque [Nm], fuel consumption [g/h]``, extra
  columns such as the WHR power ignored);
- full-load and motoring curves: CSV (``engine_speed_rpm, full_load_torque_nm, motoring_torque_nm``) or
  VECTO ``.vfld`` (``engine speed [1/min], full load torque [Nm], motoring torque [Nm]``);
- VECTO ``.veng`` (JSON): idle speed, inertia, displacement and the names of its ``.vmap``/``.vfld``.

:func:`grid_map` turns stated points into the rectangular grid the model's compiled core evaluates
bilinearly. A full rectangular grid is kept node for node. Scattered points are interpolated linearly on
a Delaunay triangulation (scipy ``LinearNDInterpolator``), as VECTO itself does: a piecewise-linear
interpolant passes through every stated point, never overshoots between them (so it keeps fuel rising
with torque wherever the points do), and needs no smoothing parameter to choose; its error is the
curvature between points, which for a diesel map (fuel affine in torque at fixed speed, the Willans
line) is small along torque. The triangulation is built on speed and torque scaled to [0, 1] so that the
triangles do not depend on the units. The motoring curve enters as points of zero fuel (fuel cut).
Outside the stated points the rule is explicit and the same for every map:

- at or below the motoring torque the fuel rate is 0;
- between the stated points and the full-load torque, along torque at fixed speed, the Willans line
  through the two highest interpolated nodes inside the stated points is extended (fuel is affine in
  torque at fixed speed); speeds beyond the stated ones take the nearest stated speed's column;
- above the full-load torque the fuel rate is held at its full-load value (clamped): the map never
  extrapolates into torque the engine cannot give (the model limits torque to full load anyway).

:func:`outside_stated_points` says which operating points rely on those rules (``hhvalid vehicle
check --campaign``). Bad data raise :class:`~hhvalid.errors.VehicleError` naming the file, the line
and what is wrong.
"""

from __future__ import annotations

import csv
import json
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.interpolate import LinearNDInterpolator
from scipy.spatial import Delaunay, QhullError

from hhvalid import units
from hhvalid.errors import HhvalidError, VehicleError

# header quantity (normalised) → (canonical name, SI dimension)
_QUANTITIES = {
    "engine_speed": ("speed", units.ANGULAR_SPEED), "engine speed": ("speed", units.ANGULAR_SPEED),
    "torque": ("torque", units.TORQUE), "engine_torque": ("torque", units.TORQUE),
    "engine torque": ("torque", units.TORQUE),
    "fuel": ("fuel", units.MASS_FLOW), "fuel_rate": ("fuel", units.MASS_FLOW),
    "fuel consumption": ("fuel", units.MASS_FLOW), "fuel_consumption": ("fuel", units.MASS_FLOW),
    "full_load_torque": ("full_load", units.TORQUE), "full load torque": ("full_load", units.TORQUE),
    "motoring_torque": ("motoring", units.TORQUE), "motoring torque": ("motoring", units.TORQUE),
    "downshift_engine_speed": ("down", units.ANGULAR_SPEED), "downshift rpm": ("down", units.ANGULAR_SPEED),
    "upshift_engine_speed": ("up", units.ANGULAR_SPEED), "upshift rpm": ("up", units.ANGULAR_SPEED),
}
# snake-case unit suffixes of the project's CSV headers → unit strings of hhvalid.units
_SUFFIX_UNITS = {"rpm": "rpm", "rad_per_s": "rad/s", "nm": "Nm", "g_per_h": "g/h", "g_per_s": "g/s",
                 "kg_per_h": "kg/h", "kg_per_s": "kg/s"}
# VECTO's column order when a file's header names are not recognised (VECTO reads by position then)
_VECTO_ORDER = {".vmap": ("speed", "torque", "fuel"), ".vfld": ("speed", "full_load", "motoring"),
                ".vgbs": ("torque", "down", "up")}
_VECTO_UNITS = {"speed": "rpm", "torque": "Nm", "fuel": "g/h", "full_load": "Nm", "motoring": "Nm",
                "down": "rpm", "up": "rpm"}
# two stated speeds closer than this are one speed line of the map (rounding of logged set points)
SAME_SPEED_RPM = 1.0
# resampling grid for scattered maps: fine against the spacing of suppliers' points (≥ 100 rpm, ≥ 20 N·m)
# so that the bilinear evaluation adds far less than the triangulation's own interpolation error
GRID_SPEED_STEP_RPM = 25.0
GRID_TORQUE_STEP_NM = 5.0


@dataclass(frozen=True, eq=False)
class Table:
    """Numeric columns of a map file in SI, with the file line number of each row."""

    file: Path
    columns: dict[str, np.ndarray]
    lines: np.ndarray

    def line_of(self, i: int) -> str:
        return f"line {int(self.lines[i])}"


@dataclass(frozen=True, eq=False)
class MapPoints:
    """Stated fuel-map points in SI (speed [rad/s], brake torque [N·m], fuel [kg/s])."""

    table: Table

    @property
    def speed_rad_per_s(self) -> np.ndarray:
        return self.table.columns["speed"]

    @property
    def torque_nm(self) -> np.ndarray:
        return self.table.columns["torque"]

    @property
    def fuel_rate_kg_per_s(self) -> np.ndarray:
        return self.table.columns["fuel"]


@dataclass(frozen=True, eq=False)
class TorqueCurves:
    """Full-load and motoring torque [N·m] against engine speed [rad/s] (ascending)."""

    table: Table

    @property
    def speed_rad_per_s(self) -> np.ndarray:
        return self.table.columns["speed"]

    @property
    def full_load_torque_nm(self) -> np.ndarray:
        return self.table.columns["full_load"]

    @property
    def motoring_torque_nm(self) -> np.ndarray:
        return self.table.columns["motoring"]


@dataclass(frozen=True)
class EngineFile:
    """What a VECTO ``.veng`` states (SI); ``map_file``/``full_load_file`` are paths beside it."""

    file: Path
    model_name: str
    idle_speed_rad_per_s: float
    inertia_kg_m2: float
    displacement_m3: float
    map_file: Path
    full_load_file: Path


def _split_header(name: str, file: Path) -> tuple[str, str]:
    """``'engine speed [rpm]'`` → (``'engine speed'``, ``'rpm'``); ``'fuel_g_per_h'`` → (``'fuel'``, ``'g/h'``)."""
    text = name.strip().lower()
    m = re.fullmatch(r"(.+?)\s*[\[(](.*)[\])]", text)
    if m:
        return m.group(1).strip(), m.group(2).strip()
    for suffix, unit in sorted(_SUFFIX_UNITS.items(), key=lambda kv: -len(kv[0])):
        if text.endswith("_" + suffix):
            return text[: -len(suffix) - 1], unit
    return text, ""


def _rows(path: Path) -> list[tuple[int, list[str]]]:
    if not path.is_file():
        raise VehicleError("engine data file not found", file=path,
                           hint="paths in the vehicle file are relative to the vehicle file")
    try:
        text = path.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError as exc:
        raise VehicleError(f"not a text file: {exc}", file=path) from None
    rows = []
    for k, line in enumerate(text.splitlines(), start=1):
        s = line.strip()
        if s and not s.startswith("#"):
            rows.append((k, [c.strip() for c in next(csv.reader([s]))]))
    return rows


def read_table(path: str | Path, needed: tuple[str, ...]) -> Table:
    """Read the ``needed`` quantities of a CSV/VECTO table into SI, checking every value."""
    path = Path(path)
    rows = _rows(path)
    if len(rows) < 2:
        raise VehicleError("no data rows", file=path, hint="a header line and one row per point")
    (_, header), data = rows[0], rows[1:]
    found: dict[str, tuple[int, str, str]] = {}
    for i, name in enumerate(header):
        quantity, unit = _split_header(name, path)
        if quantity in _QUANTITIES:
            canon, _dim = _QUANTITIES[quantity]
            found.setdefault(canon, (i, unit, name))
    if any(q not in found for q in needed) and path.suffix.lower() in _VECTO_ORDER:
        order = _VECTO_ORDER[path.suffix.lower()]
        found = {q: (i, _VECTO_UNITS[q], header[i] if i < len(header) else q) for i, q in enumerate(order)}
    missing = [q for q in needed if q not in found]
    if missing:
        raise VehicleError(f"no column for {', '.join(missing)} in the header {', '.join(header)}", file=path,
                           field=missing[0],
                           hint="name columns with their unit, e.g. engine_speed_rpm, torque_nm, fuel_g_per_h")
    columns: dict[str, np.ndarray] = {}
    for q in needed:
        i, unit, name = found[q]
        dim = next(d for c, d in _QUANTITIES.values() if c == q)
        if not unit:
            raise VehicleError(f"column {name!r} states no unit", file=path, field=name,
                               hint="add it to the header, e.g. engine_speed_rpm or 'engine speed [rpm]'")
        values = np.empty(len(data))
        for r, (line, cells) in enumerate(data):
            try:
                values[r] = float(cells[i])
            except (IndexError, ValueError):
                raise VehicleError(f"line {line}: empty or non-numeric {name!r}", file=path, field=name,
                                   hint="every row needs a number in every column (a hole in the map?)") from None
            if not np.isfinite(values[r]):
                raise VehicleError(f"line {line}: {name!r} is not finite", file=path, field=name)
        try:
            columns[q] = units.to_si(values, unit, dim, where=name)
        except HhvalidError as exc:
            raise VehicleError(exc.message, file=path, field=name, hint=exc.hint) from None
    return Table(path, columns, np.array([line for line, _ in data]))


def read_map_points(path: str | Path) -> MapPoints:
    """A fuel map (CSV with units in the headers or VECTO ``.vmap``), checked row by row."""
    table = read_table(path, ("speed", "torque", "fuel"))
    pts = MapPoints(table)
    neg = np.flatnonzero(pts.fuel_rate_kg_per_s < 0)
    if neg.size:
        raise VehicleError(f"{table.line_of(neg[0])}: negative fuel rate", file=table.file, field="fuel",
                           hint="fuel is 0 in fuel cut, never below")
    if (pts.speed_rad_per_s <= 0).any():
        i = int(np.flatnonzero(pts.speed_rad_per_s <= 0)[0])
        raise VehicleError(f"{table.line_of(i)}: engine speed not positive", file=table.file, field="speed")
    key = np.c_[np.round(pts.speed_rad_per_s / units.RPM, 3), np.round(pts.torque_nm, 3)]
    _, first, counts = np.unique(key, axis=0, return_index=True, return_counts=True)
    if (counts > 1).any():
        dup = key[first[counts > 1][0]]
        rows = np.flatnonzero((key == dup).all(axis=1))
        raise VehicleError(f"{table.line_of(rows[1])}: the point ({dup[0]:g} rpm, {dup[1]:g} N·m) is stated twice "
                           f"(also {table.line_of(rows[0])})", file=table.file, hint="keep one row per point")
    return pts


def read_torque_curves(path: str | Path) -> TorqueCurves:
    """Full-load and motoring curves (CSV or VECTO ``.vfld``), checked row by row."""
    table = read_table(path, ("speed", "full_load", "motoring"))
    c = TorqueCurves(table)
    if len(c.speed_rad_per_s) < 2:
        raise VehicleError("need at least two engine speeds", file=table.file)
    bad = np.flatnonzero(np.diff(c.speed_rad_per_s) <= 0)
    if bad.size:
        raise VehicleError(f"{table.line_of(bad[0] + 1)}: engine speed not above the previous row's", file=table.file,
                           field="speed", hint="list the curve in ascending engine speed, each speed once")
    bad = np.flatnonzero(c.full_load_torque_nm <= c.motoring_torque_nm)
    if bad.size:
        raise VehicleError(f"{table.line_of(bad[0])}: full-load torque is not above the motoring torque",
                           file=table.file, field="full_load")
    bad = np.flatnonzero(c.motoring_torque_nm > 0)
    if bad.size:
        raise VehicleError(f"{table.line_of(bad[0])}: motoring torque must be negative (the engine's drag)",
                           file=table.file, field="motoring", hint="VECTO and hhvalid state drag as negative torque")
    return c


def read_veng(path: str | Path) -> EngineFile:
    """A VECTO engine file (``.veng``, JSON): idle speed, inertia, displacement, map and curve files."""
    path = Path(path)
    if not path.is_file():
        raise VehicleError("engine file not found", file=path)
    try:
        body = json.loads(path.read_text(encoding="utf-8-sig"))["Body"]
        fuels = body.get("Fuels") or [{}]
        map_name = fuels[0].get("FuelMap") or body["FuelMap"]
        values = {"IdlingSpeed": float(body["IdlingSpeed"]), "Inertia": float(body["Inertia"]),
                  "Displacement": float(body["Displacement"])}
        full_load = str(body["FullLoadCurve"])
    except (json.JSONDecodeError, KeyError, TypeError, ValueError, IndexError, AttributeError) as exc:
        raise VehicleError(f"not a VECTO engine file: {type(exc).__name__} {exc}", file=path,
                           hint="a .veng is JSON with Body.IdlingSpeed, Inertia, Displacement, FullLoadCurve, "
                                "Fuels[0].FuelMap") from None
    return EngineFile(path, str(body.get("ModelName", "")), values["IdlingSpeed"] * units.RPM,
                      values["Inertia"], values["Displacement"] * units.CC, path.parent / str(map_name),
                      path.parent / full_load)


def _speed_lines(speed_rad_per_s: np.ndarray) -> np.ndarray:
    """Label of the stated speed line each point is on (points within SAME_SPEED_RPM share one)."""
    rpm = speed_rad_per_s / units.RPM
    order = np.argsort(rpm, kind="stable")
    labels = np.empty(rpm.size, dtype=np.int64)
    labels[order] = np.cumsum(np.r_[0, np.diff(rpm[order]) > SAME_SPEED_RPM])
    return labels


def check_map(points: MapPoints, curves: TorqueCurves) -> None:
    """Raise :class:`VehicleError` (file, line, what) for a map no engine can have.

    Along each stated speed line the fuel rate must not fall as torque rises above the motoring
    curve; a map laid out as a grid must have no hole (a missing node between motoring and full load).
    """
    t = points.table
    s, tq, f = points.speed_rad_per_s, points.torque_nm, points.fuel_rate_kg_per_s
    t_mot = np.interp(s, curves.speed_rad_per_s, curves.motoring_torque_nm)
    fuelled = tq > t_mot + 1e-6
    lines = _speed_lines(s)
    for label in np.unique(lines):
        idx = np.flatnonzero((lines == label) & fuelled)
        idx = idx[np.argsort(tq[idx], kind="stable")]
        falls = np.flatnonzero(np.diff(f[idx]) < 0)
        if falls.size:
            a, b = idx[falls[0]], idx[falls[0] + 1]
            raise VehicleError(
                f"{t.line_of(b)}: fuel falls with torque at {s[b] / units.RPM:g} rpm "
                f"({tq[a]:g} N·m: {f[a] / units.G * 3600:g} g/h, {tq[b]:g} N·m: {f[b] / units.G * 3600:g} g/h, "
                f"{t.line_of(a)})", file=t.file, field="fuel",
                hint="more torque at the same speed takes more fuel; check the row for a typing or unit error")
    levels = np.unique(np.round(tq[fuelled], 3))
    n_lines = np.unique(lines).size
    if n_lines >= 2 and levels.size * n_lines <= 1.5 * fuelled.sum():
        # laid out as a grid: every level between motoring and full load on every speed line
        for label in np.unique(lines):
            on = np.flatnonzero(lines == label)
            speed = float(np.median(s[on]))
            have = set(np.round(tq[on], 3))
            lo = float(np.interp(speed, curves.speed_rad_per_s, curves.motoring_torque_nm))
            hi = float(np.interp(speed, curves.speed_rad_per_s, curves.full_load_torque_nm))
            span = tq[on][fuelled[on]]
            for level in levels:
                inside = lo < level <= hi and span.size and span.min() < level < span.max()
                if inside and level not in have:
                    near = on[np.argmin(np.abs(tq[on] - level))]
                    raise VehicleError(f"no point at ({speed / units.RPM:g} rpm, {level:g} N·m): a hole in the "
                                       f"gridded map (near {t.line_of(near)})", file=t.file,
                                       hint="add the missing row; a grid needs every torque level on every speed "
                                            "between motoring and full load")


def _motoring_points(points: MapPoints, curves: TorqueCurves) -> np.ndarray:
    """(speed, torque) of the motoring curve at its own speeds and at every stated speed line."""
    lines = _speed_lines(points.speed_rad_per_s)
    line_speeds = np.array([np.median(points.speed_rad_per_s[lines == k]) for k in np.unique(lines)])
    speeds = np.unique(np.r_[curves.speed_rad_per_s, line_speeds])
    return np.c_[speeds, np.interp(speeds, curves.speed_rad_per_s, curves.motoring_torque_nm)]


@dataclass(frozen=True, eq=False)
class Triangulation:
    """The stated points above motoring plus the motoring curve (fuel 0), triangulated on scaled axes."""

    speed_rad_per_s: np.ndarray
    torque_nm: np.ndarray
    fuel_rate_kg_per_s: np.ndarray
    scale: np.ndarray  # (2, 2): offset and span of speed and torque
    delaunay: Delaunay

    def scaled(self, speed_rad_per_s: np.ndarray, torque_nm: np.ndarray) -> np.ndarray:
        xy = np.c_[np.ravel(speed_rad_per_s), np.ravel(torque_nm)]
        return (xy - self.scale[0]) / self.scale[1]

    def inside(self, speed_rad_per_s: np.ndarray, torque_nm: np.ndarray) -> np.ndarray:
        """True where (speed, torque) lies within the stated points (the triangulation's hull)."""
        shape = np.broadcast(np.asarray(speed_rad_per_s), np.asarray(torque_nm)).shape
        s, t = np.broadcast_arrays(np.asarray(speed_rad_per_s, float), np.asarray(torque_nm, float))
        return (self.delaunay.find_simplex(self.scaled(s, t)) >= 0).reshape(shape)


def triangulate(points: MapPoints, curves: TorqueCurves) -> Triangulation:
    s, tq, f = points.speed_rad_per_s, points.torque_nm, points.fuel_rate_kg_per_s
    t_mot = np.interp(s, curves.speed_rad_per_s, curves.motoring_torque_nm)
    keep = tq > t_mot + 1e-6  # at or below motoring the curve decides: fuel cut
    # stated rows on the motoring curve (VECTO lists them) give way to the curve's own points
    mot = _motoring_points(points, curves)
    all_s = np.r_[s[keep], mot[:, 0]]
    all_t = np.r_[tq[keep], mot[:, 1]]
    all_f = np.r_[f[keep], np.zeros(len(mot))]
    lo = np.array([all_s.min(), all_t.min()])
    span = np.maximum(np.array([all_s.max(), all_t.max()]) - lo, 1e-9)
    xy = (np.c_[all_s, all_t] - lo) / span
    try:
        tri = Delaunay(xy)
    except QhullError as exc:
        raise VehicleError(f"the map's points cannot be triangulated ({str(exc).splitlines()[0]})",
                           file=points.table.file, hint="a map needs points at several speeds and torques") from None
    return Triangulation(all_s, all_t, all_f, np.vstack([lo, span]), tri)


def is_full_grid(points: MapPoints) -> bool:
    """Every (speed, torque) node of the stated speeds × stated torques is given."""
    ns = np.unique(np.round(points.speed_rad_per_s / units.RPM, 3)).size
    nt = np.unique(np.round(points.torque_nm, 3)).size
    return ns >= 2 and nt >= 2 and ns * nt == points.speed_rad_per_s.size


def _extend_column(t_grid: np.ndarray, f_col: np.ndarray, t_mot: float, t_fl: float) -> np.ndarray:
    """One speed column: NaN outside the stated points filled by the rule of the module docstring."""
    out = f_col.copy()
    inside = np.flatnonzero(np.isfinite(out) & (t_grid > t_mot))
    if inside.size == 0:
        return out  # no stated point at this speed: the caller takes the nearest column
    lo, hi = inside[0], inside[-1]
    # between motoring (fuel 0) and the lowest stated node: the line from the cut to that node
    below = np.flatnonzero((t_grid > t_mot) & (np.arange(t_grid.size) < lo))
    out[below] = out[lo] * (t_grid[below] - t_mot) / max(t_grid[lo] - t_mot, 1e-9)
    if hi > lo:
        slope = (out[hi] - out[hi - 1]) / (t_grid[hi] - t_grid[hi - 1])
    else:
        slope = out[hi] / max(t_grid[hi] - t_mot, 1e-9)
    above = np.arange(hi + 1, t_grid.size)
    f_fl = out[hi] + slope * max(t_fl - t_grid[hi], 0.0) if t_fl > t_grid[hi] else np.nan
    out[above] = out[hi] + slope * (np.minimum(t_grid[above], t_fl) - t_grid[hi])
    if np.isfinite(f_fl):
        out[above[t_grid[above] >= t_fl]] = f_fl
    return out


def _nodes(values: np.ndarray) -> np.ndarray:
    """Sorted unique grid nodes, values closer than 1e-6 of the span merged."""
    v = np.sort(np.asarray(values, float))
    keep = np.r_[True, np.diff(v) > 1e-6 * max(v[-1] - v[0], 1.0)]
    return v[keep]


def grid_map(points: MapPoints, curves: TorqueCurves) -> tuple[np.ndarray, ...]:
    """(speed grid [rad/s], torque grid [N·m], fuel [kg/s] (n, m), full load, motoring on the speed grid).

    A full rectangular grid keeps its nodes; other maps are resampled from the Delaunay interpolant onto
    a GRID_SPEED_STEP_RPM × GRID_TORQUE_STEP_NM grid covering the curves and the stated points, with
    every stated speed and torque added as a node.
    """
    check_map(points, curves)
    if is_full_grid(points):
        sg = np.unique(points.speed_rad_per_s)
        tg = np.unique(points.torque_nm)
        fuel = np.full((sg.size, tg.size), np.nan)
        fuel[np.searchsorted(sg, points.speed_rad_per_s), np.searchsorted(tg, points.torque_nm)] = \
            points.fuel_rate_kg_per_s
    else:
        tri = triangulate(points, curves)
        s_lo = min(tri.speed_rad_per_s.min(), curves.speed_rad_per_s.min())
        s_hi = max(tri.speed_rad_per_s.max(), curves.speed_rad_per_s.max())
        n_s = int(np.ceil((s_hi - s_lo) / (GRID_SPEED_STEP_RPM * units.RPM))) + 1
        t_lo = np.floor(tri.torque_nm.min() / GRID_TORQUE_STEP_NM) * GRID_TORQUE_STEP_NM
        t_hi = (np.ceil(curves.full_load_torque_nm.max() / GRID_TORQUE_STEP_NM) + 1) * GRID_TORQUE_STEP_NM
        # every stated speed, curve speed and stated torque is a node too: the model passes through
        # every stated point exactly, and the full-load curve keeps its corners
        sg = _nodes(np.r_[np.linspace(s_lo, s_hi, n_s), tri.speed_rad_per_s, curves.speed_rad_per_s])
        tg = _nodes(np.r_[np.arange(t_lo, t_hi + 0.5 * GRID_TORQUE_STEP_NM, GRID_TORQUE_STEP_NM),
                          points.torque_nm[(points.torque_nm >= t_lo) & (points.torque_nm <= t_hi)]])
        interp = LinearNDInterpolator(tri.delaunay, tri.fuel_rate_kg_per_s)
        ss, tt = np.meshgrid(sg, tg, indexing="ij")
        fuel = interp(tri.scaled(ss, tt)).reshape(ss.shape)
    full = np.interp(sg, curves.speed_rad_per_s, curves.full_load_torque_nm)
    motoring = np.interp(sg, curves.speed_rad_per_s, curves.motoring_torque_nm)
    for i in range(sg.size):
        fuel[i] = _extend_column(tg, fuel[i], motoring[i], full[i])
    empty = ~np.isfinite(fuel).any(axis=1) | ~(np.isfinite(fuel) & (tg[None, :] > motoring[:, None])).any(axis=1)
    if empty.all():
        raise VehicleError("no stated point above the motoring curve", file=points.table.file)
    have = np.flatnonzero(~empty)
    for j in np.flatnonzero(empty):
        fuel[j] = fuel[have[np.argmin(np.abs(have - j))]]  # beyond the stated speeds: the nearest one
    fuel = np.where(tg[None, :] <= motoring[:, None], 0.0, np.nan_to_num(fuel, nan=0.0))
    return sg, tg.astype(float), np.ascontiguousarray(np.maximum(fuel, 0.0)), full, motoring
