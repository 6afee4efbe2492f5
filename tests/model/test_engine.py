"""Engine map: the shipped default against the Willans model it was built from, and CSV errors."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from hhvalid.errors import VehicleError
from hhvalid.model.engine import RPM, EngineMap, fuel_rate_scalar, interp1, interp2_fuel

LHV = 43.0e6  # physics.md §4.4 (IPCC 2006)


@pytest.fixture(scope="module")
def emap(truck) -> EngineMap:  # noqa: ANN001
    return EngineMap.for_vehicle(truck)


def test_grids_in_si(emap: EngineMap) -> None:
    assert emap.fuel_grid_kg_per_s.shape == (emap.speed_grid_rad_per_s.size, emap.torque_grid_nm.size)
    assert emap.speed_grid_rad_per_s[0] == pytest.approx(600 * RPM)
    assert emap.speed_grid_rad_per_s[-1] == pytest.approx(3500 * RPM)
    # rated point of the assumed full-load curve: 388 N·m at 3200 rpm = 130 kW
    assert float(emap.max_torque_nm(3200 * RPM)) * 3200 * RPM / 1e3 == pytest.approx(130.0, abs=0.5)
    assert (emap.motoring_torque_nm < 0).all()


def test_fuel_cut_below_motoring(emap: EngineMap) -> None:
    w = np.array([800, 1500, 2500]) * RPM
    t_mot = emap.motoring_torque_nm_at(w)
    assert np.all(emap.fuel_rate_kg_per_s(w, t_mot - 1.0) == 0.0)
    assert np.all(emap.fuel_rate_kg_per_s(w, t_mot) == 0.0)
    assert np.all(emap.fuel_rate_kg_per_s(w, t_mot + 0.5) > 0.0)
    assert np.all(emap.fuel_rate_kg_per_s(w, t_mot + 20.0) > 0.0)


def _scalar(emap: EngineMap, w: float, t: float) -> float:
    return fuel_rate_scalar(w, t, emap.speed_grid_rad_per_s, emap.torque_grid_nm, emap.fuel_grid_kg_per_s,
                            emap.motoring_torque_nm)


def test_fuel_cut_on_the_motoring_curve(emap: EngineMap) -> None:
    sg, tg, fg = emap.speed_grid_rad_per_s, emap.torque_grid_nm, emap.fuel_grid_kg_per_s
    speeds = np.linspace(650, 3450, 57) * RPM  # on and between the grid's 100 rpm rows
    plain = []
    for w in speeds:
        t_mot = interp1(w, sg, emap.motoring_torque_nm)  # the curve as the compiled core evaluates it
        # the plain bilinear cell across the cut edge fuels the engine in overrun (the error corrected here)
        plain.append(interp2_fuel(w, t_mot, sg, tg, fg))
        assert _scalar(emap, w, t_mot) == 0.0
        assert _scalar(emap, w, t_mot - 5.0) == 0.0
        assert _scalar(emap, w, t_mot + 0.2) > 0.0
        # continuous where the straddling cell ends, and plain bilinear above it
        top = float(tg[np.searchsorted(tg, t_mot)])
        assert _scalar(emap, w, top - 1e-9) == pytest.approx(interp2_fuel(w, top, sg, tg, fg), rel=1e-6)
        assert _scalar(emap, w, top + 3.0) == interp2_fuel(w, top + 3.0, sg, tg, fg)
    assert max(plain) > 1e-5  # the plain cell fuels overrun by up to tens of mg/s: worth correcting


def test_fuel_near_the_cut_is_the_willans_line(emap: EngineMap, map_slope, map_friction) -> None:  # noqa: ANN001
    # the default map is Willans (make_default_map.py): fuel = (T·ω + P0)/(e·H), 0 at T = −P0/ω, which is
    # its motoring curve; at the curve's own speeds (800, 1000, 1200 rpm) the cut cell must follow that line
    for rpm in (800.0, 1000.0, 1200.0):
        w = rpm * RPM
        p0 = float(map_friction(rpm)) * 3.0e-3 * w / (4 * math.pi)
        e = float(map_slope(rpm))
        for t in (-p0 / w + 0.5, -p0 / w + 2.0, -10.0 - 1e-6):
            # tolerance: the CSV rounds the motoring torque to 0.01 N·m and the fuel rate to 1e-6 g/s
            tol = 0.005 * w / (e * LHV) + 0.5e-9
            assert _scalar(emap, w, t) == pytest.approx((t * w + p0) / (e * LHV), abs=tol)


def test_idle_fuel_is_willans_friction(emap: EngineMap, map_slope, map_friction) -> None:  # noqa: ANN001
    # physics.md §4.3: at T = 0 the Willans model gives P0/(e·H) with P0 = p_me0·V_d·ω/(4π);
    # the default map uses p_me0 = 0.68 bar + 0.06 bar·(n/1000)², e = 0.41 at idle, V_d = 3.0 l
    # (make_default_map.py)
    w = 700 * RPM
    p0 = float(map_friction(700.0)) * 3.0e-3 * w / (4 * math.pi)
    assert float(emap.fuel_rate_kg_per_s(w, 0.0)) == pytest.approx(p0 / (float(map_slope(700.0)) * LHV), rel=0.01)
    # ≈0.31 L/h bare engine: below physics.md §4.3's 0.6-1.2 L/h, which includes accessories; the
    # VECTO generic 3.0 l map (bench/bench_engine_map.py) burns 266 g/h at zero torque and 800 rpm
    assert float(emap.fuel_rate_kg_per_s(w, 0.0)) * 3600 / 0.832 == pytest.approx(0.31, abs=0.03)


def test_bsfc_shape_matches_physics(emap: EngineMap) -> None:
    # physics.md §4.2: best 205-215 g/kWh at 1400-2000 rpm and 60-85 % load; ~250 at 30 %; 300-400+ below 15 %
    w = np.array([1400, 1600, 2000]) * RPM
    full = emap.max_torque_nm(w)
    best = emap.bsfc_g_per_kwh(w, 0.75 * full)
    assert np.all((best > 205) & (best < 222))
    # "about 250 at 30 %" is a round figure; the VECTO generic 3 l map (bench_engine_map.py) is near 210 there
    at30 = emap.bsfc_g_per_kwh(w, 0.3 * full)
    assert np.all((at30 > 215) & (at30 < 265)) and np.all(at30 > best)
    assert np.all(emap.bsfc_g_per_kwh(w, 0.1 * full) > 280)
    assert 0.38 < emap.best_efficiency(LHV) < 0.41


def test_numba_and_numpy_agree(emap: EngineMap) -> None:
    rng = np.random.default_rng(3)
    w = rng.uniform(60, 380, 200)
    t = rng.uniform(-90, 460, 200)
    t[:50] = emap.motoring_torque_nm_at(w[:50]) + rng.uniform(-3.0, 12.0, 50)  # around the fuel cut
    jit = np.array([_scalar(emap, a, b) for a, b in zip(w, t)])
    vec = emap.fuel_rate_kg_per_s(w, t)
    np.testing.assert_allclose(jit, vec, rtol=1e-9, atol=1e-15)
    bilinear = np.array([interp2_fuel(a, b, emap.speed_grid_rad_per_s, emap.torque_grid_nm, emap.fuel_grid_kg_per_s)
                         for a, b in zip(w, t)])
    # away from the cut cell the cut-aware rate is the plain bilinear one
    far = t - emap.motoring_torque_nm_at(w) > 10.0
    np.testing.assert_allclose(jit[far], bilinear[far], rtol=1e-12, atol=1e-15)
    assert interp1(1000 * RPM, emap.speed_grid_rad_per_s, emap.full_load_torque_nm) == pytest.approx(270.0)


def _write_map(folder: Path, rows: str, fullload: str | None = "engine_speed_rpm,full_load_torque_nm,motoring_torque_nm\n"
               "1000,300,-30\n2000,300,-40\n") -> Path:
    p = folder / "m.fuelmap.csv"
    p.write_text(rows, encoding="utf-8")
    if fullload is not None:
        (folder / "m.fullload.csv").write_text(fullload, encoding="utf-8")
    return p


def test_csv_round_trip(tmp_path: Path) -> None:
    rows = "# comment\nengine_speed_rpm,torque_nm,fuel_rate_g_per_s\n" + "".join(
        f"{n},{t},{(t * n * RPM + 3000) / (0.42 * LHV) * 1e3 if t >= -30 else 0}\n"
        for n in (1000, 2000) for t in (-50, 0, 100, 300))
    m = EngineMap.from_csv(_write_map(tmp_path, rows))
    # linear in torque at a grid speed → exact; 150 N·m at 1000 rpm
    assert float(m.fuel_rate_kg_per_s(1000 * RPM, 150.0)) == pytest.approx((150 * 1000 * RPM + 3000) / (0.42 * LHV))


@pytest.mark.parametrize(("rows", "match"), [
    ("engine_speed_rpm,torque_nm\n1000,0\n", "fuel_rate_g_per_s"),
    ("engine_speed_rpm,torque_nm,fuel_rate_g_per_s\n1000,0,1\n1000,100,2\n2000,0,1\n", "rectangular"),
    ("engine_speed_rpm,torque_nm,fuel_rate_g_per_s\n1000,0,1\n1000,100,abc\n2000,0,1\n2000,100,2\n",
     "non-numeric"),
])
def test_csv_errors_name_the_problem(tmp_path: Path, rows: str, match: str) -> None:
    p = _write_map(tmp_path, rows)
    with pytest.raises(VehicleError, match=match) as exc:
        EngineMap.from_csv(p)
    assert "m.fuelmap.csv" in str(exc.value)


def test_missing_fullload_file(tmp_path: Path) -> None:
    rows = "engine_speed_rpm,torque_nm,fuel_rate_g_per_s\n1000,0,1\n1000,100,2\n2000,0,1\n2000,100,2\n"
    with pytest.raises(VehicleError, match="fullload"):
        EngineMap.from_csv(_write_map(tmp_path, rows, None))


def test_vehicle_with_its_own_map_file(tmp_path: Path, truck) -> None:  # noqa: ANN001
    import shutil

    from hhvalid.model.engine import builtin_map_path, fullload_path_for
    from hhvalid.vehicle import load_vehicle, save_vehicle

    src = builtin_map_path("generic-3l-130kw")
    shutil.copy(src, tmp_path / "mine.fuelmap.csv")
    shutil.copy(fullload_path_for(src), tmp_path / "mine.fullload.csv")
    veh = truck.with_overrides({"engine.map_file": "mine.fuelmap.csv"}).model_copy(update={"base_dir": str(tmp_path)})
    save_vehicle(veh, tmp_path / "truck.toml")
    loaded = load_vehicle(tmp_path / "truck.toml")
    m = EngineMap.for_vehicle(loaded)
    assert Path(m.source).name == "mine.fuelmap.csv"
    np.testing.assert_array_equal(m.fuel_grid_kg_per_s, EngineMap.for_vehicle(truck).fuel_grid_kg_per_s)
    with pytest.raises(VehicleError, match="unknown built-in engine map"):
        EngineMap.for_vehicle(truck.with_overrides({"engine.map_file": "builtin:nope"}))
