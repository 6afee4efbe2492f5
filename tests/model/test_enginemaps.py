"""Engine maps as suppliers and VECTO give them (hhvalid.enginemaps, EngineMap.from_files).

The maps are the project's own (hhvalid/data/engine/supplier/, MIT, written by make_supplier_maps.py
from the Willans model of make_default_map.py: the same engine as the built-in gridded map).
"""

from __future__ import annotations

import shutil
from importlib import resources
from pathlib import Path

import numpy as np
import pytest

from hhvalid import enginemaps
from hhvalid.cycles import load_cycle
from hhvalid.errors import VehicleError
from hhvalid.model import apply_variant, simulate
from hhvalid.model.engine import EngineMap
from hhvalid.units import RPM
from hhvalid.vehicle import load_vehicle

SUPPLIER = Path(str(resources.files("hhvalid") / "data" / "engine" / "supplier"))
NAME = "generic-3l-130kw"


def _vehicle_toml(folder: Path, engine_lines: str) -> Path:
    """The paper truck's file with its [engine] map lines replaced (written into ``folder``)."""
    src = Path(str(resources.files("hhvalid") / "data" / "vehicles" / "paper-truck.toml")).read_text()
    text = src.replace('map_file = "builtin:generic-3l-130kw"', engine_lines)
    assert text != src
    p = folder / "truck.toml"
    p.write_text(text)
    return p


@pytest.fixture(scope="module")
def vecto_truck(tmp_path_factory):  # noqa: ANN001, ANN201
    """The truck with only engine_file = the .veng: map, curves, idle, inertia, displacement from it."""
    folder = tmp_path_factory.mktemp("vecto")
    for f in SUPPLIER.iterdir():
        shutil.copy(f, folder / f.name)
    text = _vehicle_toml(folder, f'engine_file = "{NAME}.veng"').read_text()
    for key in ("displacement_m3", "idle_speed_rad_per_s", "inertia_kg_m2"):
        text = "\n".join(line for line in text.splitlines() if not line.startswith(key + " ="))
    (folder / "truck.toml").write_text(text)
    return load_vehicle(str(folder / "truck.toml"))


@pytest.fixture(scope="module")
def csv_truck(truck):  # noqa: ANN001, ANN201
    return truck.with_overrides({"engine.map_file": str(SUPPLIER / f"{NAME}.scattered.csv"),
                                 "engine.full_load_file": str(SUPPLIER / f"{NAME}.vfld")})


def test_veng_fills_the_engine_fields(vecto_truck) -> None:  # noqa: ANN001
    e = vecto_truck.engine
    assert e.idle_speed_rad_per_s == pytest.approx(700.0 * RPM)   # .veng IdlingSpeed 700
    assert e.inertia_kg_m2 == pytest.approx(0.35)                  # .veng Inertia
    assert e.displacement_m3 == pytest.approx(3.0e-3)              # .veng Displacement "3000" ccm
    assert e.map_file.endswith(".vmap") and e.full_load_file.endswith(".vfld")


def test_resampled_map_passes_through_the_stated_points(csv_truck) -> None:  # noqa: ANN001
    emap = EngineMap.for_vehicle(csv_truck)
    pts = enginemaps.read_map_points(SUPPLIER / f"{NAME}.scattered.csv")
    s, t, f = pts.speed_rad_per_s, pts.torque_nm, pts.fuel_rate_kg_per_s
    fuelled = t > emap.motoring_torque_nm_at(s) + 1e-6
    # every stated speed and torque is a grid node, so the model evaluates a stated point as stated
    # (to float round-off; atol 1e-12 kg/s = 4e-6 g/h, far below the file's 0.001 g/h, for the motoring
    # rows whose torque is rounded to 0.01 N·m above the curve)
    np.testing.assert_allclose(emap.fuel_rate_kg_per_s(s[fuelled], t[fuelled]), f[fuelled], rtol=1e-12,
                               atol=1e-12)
    assert emap.stated is not None and emap.inside_stated_points(s, t).all()


def test_outside_rules_cut_clamp_and_willans_line(tmp_path) -> None:  # noqa: ANN001
    """Points only up to 60 % load of an exactly affine (Willans) map: above them the line is extended
    to full load (exact for an affine map), above full load the fuel is held, below motoring it is 0."""
    curves = SUPPLIER / f"{NAME}.vfld"
    c = enginemaps.read_torque_curves(curves)
    rows = ["engine_speed_rpm,torque_nm,fuel_g_per_h"]
    for n in (800.0, 1500.0, 2200.0, 3000.0):
        t_fl = float(np.interp(n * RPM, c.speed_rad_per_s, c.full_load_torque_nm))
        t_mot = float(np.interp(n * RPM, c.speed_rad_per_s, c.motoring_torque_nm))
        for frac in (0.0, 0.2, 0.4, 0.6):
            t = frac * t_fl
            rows.append(f"{n},{t},{(t - t_mot) * n * 0.6}")  # fuel ∝ (T − T_mot) at fixed speed
    p = tmp_path / "m.csv"
    p.write_text("\n".join(rows) + "\n")
    emap = EngineMap.from_files(p, curves)
    w = 1500.0 * RPM
    t_fl = float(emap.max_torque_nm(w))
    t_mot = float(emap.motoring_torque_nm_at(w))
    exact = (0.9 * t_fl - t_mot) * 1500.0 * 0.6 / 3.6e6
    assert not emap.inside_stated_points(w, 0.9 * t_fl)
    assert float(emap.fuel_rate_kg_per_s(w, 0.9 * t_fl)) == pytest.approx(exact, rel=1e-9)
    at_fl = float(emap.fuel_rate_kg_per_s(w, t_fl))
    assert float(emap.fuel_rate_kg_per_s(w, t_fl + 40.0)) == pytest.approx(at_fl, rel=1e-12)
    assert float(emap.fuel_rate_kg_per_s(w, t_mot - 1.0)) == 0.0
    assert float(emap.fuel_rate_kg_per_s(w, t_mot)) == 0.0


@pytest.mark.parametrize("variant", ["baseline", "hybrid-improved"])
def test_vecto_and_csv_and_grid_agree_over_wltc_3b(truck, vecto_truck, csv_truck, variant) -> None:  # noqa: ANN001
    cyc = load_cycle("wltc-3b-no-xh")
    runs = {name: simulate(apply_variant(v, variant), cyc.time_s, cyc.speed_m_per_s)
            for name, v in (("grid", truck), ("vecto", vecto_truck), ("csv", csv_truck))}
    fuel = {k: r.summary.fuel_kg for k, r in runs.items()}
    # the criterion: the VECTO files and the scattered g/h CSV state the same map
    assert fuel["vecto"] == pytest.approx(fuel["csv"], rel=5e-3)
    # against the gridded built-in map: the interpolation difference is the mean absolute difference of
    # the two maps over this cycle's own fuelled operating points (from the maps, not the simulation).
    # Both runs drive the same operating points (same curves and shift schedule; checked), so the cycle
    # fuel cannot differ by more than that (triangle inequality)
    g, t = runs["grid"].series.iloc[:-1], runs["csv"].series.iloc[:-1]
    np.testing.assert_array_equal(g["gear"].to_numpy(), t["gear"].to_numpy())
    np.testing.assert_allclose(g["engine_speed_rad_per_s"].to_numpy(), t["engine_speed_rad_per_s"].to_numpy())
    dt = np.diff(runs["grid"].series.index.to_numpy())
    on = g["engine_on"].to_numpy() & ~g["shifting"].to_numpy()
    w, tq = g["engine_speed_rad_per_s"].to_numpy()[on], g["engine_torque_nm"].to_numpy()[on]
    a, b = EngineMap.for_vehicle(truck), EngineMap.for_vehicle(csv_truck)
    interp_diff = float(np.sum(np.abs(b.fuel_rate_kg_per_s(w, tq) - a.fuel_rate_kg_per_s(w, tq)) * dt[on])
                        / fuel["grid"])
    # a triangulation of 13 speed lines × 8 load levels stays within 1 % of the fine grid on average:
    # the Willans map is affine in torque, its only curvature the T·ω term over one cell
    assert interp_diff < 0.01
    assert abs(fuel["csv"] / fuel["grid"] - 1.0) <= interp_diff


def _bad(tmp_path: Path, name: str, text: str) -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


HEADER = "engine_speed_rpm,torque_nm,fuel_g_per_h\n"


def test_bad_maps_name_file_and_line(tmp_path) -> None:  # noqa: ANN001
    with pytest.raises(VehicleError, match=r"neg\.csv.*line 3: negative fuel"):
        enginemaps.read_map_points(_bad(tmp_path, "neg.csv", HEADER + "800,0,300\n800,50,-1\n"))
    with pytest.raises(VehicleError, match=r"hole\.csv.*line 4: empty or non-numeric"):
        enginemaps.read_map_points(_bad(tmp_path, "hole.csv", HEADER + "800,0,300\n800,50,900\n800,100,\n"))
    with pytest.raises(VehicleError, match="states no unit"):
        enginemaps.read_map_points(_bad(tmp_path, "nounit.csv", "engine_speed,torque_nm,fuel_g_per_h\n800,0,1\n"))
    with pytest.raises(VehicleError, match="stated twice"):
        enginemaps.read_map_points(_bad(tmp_path, "dup.csv", HEADER + "800,0,300\n800,0,310\n"))
    curves = enginemaps.read_torque_curves(SUPPLIER / f"{NAME}.vfld")
    falls = _bad(tmp_path, "falls.csv", HEADER + "800,0,300\n800,50,900\n800,100,800\n1500,0,600\n1500,100,2000\n")
    with pytest.raises(VehicleError, match=r"falls\.csv.*line 4: fuel falls with torque at 800 rpm"):
        enginemaps.grid_map(enginemaps.read_map_points(falls), curves)
    grid = HEADER + "".join(f"{n},{t},{300 + 10 * t + n / 10}\n" for n in (800, 1200, 1600) for t in (0, 50, 100))
    holed = grid.replace("1200,50,", "#1200,50,")
    with pytest.raises(VehicleError, match=r"no point at \(1200 rpm, 50 N·m\): a hole"):
        enginemaps.grid_map(enginemaps.read_map_points(_bad(tmp_path, "g.csv", holed)), curves)
    # the same grid without the hole is a valid map (the control)
    enginemaps.grid_map(enginemaps.read_map_points(_bad(tmp_path, "ok.csv", grid)), curves)


def test_bad_curves_name_file_and_line(tmp_path) -> None:  # noqa: ANN001
    head = "engine speed [1/min], full load torque [Nm], motoring torque [Nm]\n"
    with pytest.raises(VehicleError, match=r"c\.vfld.*line 3: full-load torque is not above the motoring"):
        enginemaps.read_torque_curves(_bad(tmp_path, "c.vfld", head + "800,150,-20\n1200,-30,-25\n"))
    with pytest.raises(VehicleError, match="line 3: engine speed not above"):
        enginemaps.read_torque_curves(_bad(tmp_path, "d.vfld", head + "800,150,-20\n800,300,-25\n"))
    with pytest.raises(VehicleError, match="motoring torque must be negative"):
        enginemaps.read_torque_curves(_bad(tmp_path, "e.vfld", head + "800,150,20\n1200,300,-25\n"))


def test_vmap_header_read_by_position_when_names_differ(tmp_path) -> None:  # noqa: ANN001
    """VECTO reads a .vmap by column position when its header names are not its own."""
    p = _bad(tmp_path, "x.vmap", "n,T,FC\n800,0,300\n800,100,2000\n")
    pts = enginemaps.read_map_points(p)
    assert pts.speed_rad_per_s[0] == pytest.approx(800 * RPM)
    assert pts.fuel_rate_kg_per_s[1] == pytest.approx(2000e-3 / 3600)  # g/h → kg/s


def test_existing_vehicle_files_load_unchanged() -> None:
    """Backwards compatible: every shipped vehicle file loads, its map through the project's own format."""
    from hhvalid.vehicle import builtin_vehicle_ids

    for vid in builtin_vehicle_ids():
        v = load_vehicle(vid)
        assert v.engine.full_load_file is None and v.driveline.lowest_braking_gear == 1
        assert EngineMap.for_vehicle(v).stated is None
