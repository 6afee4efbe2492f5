"""The continuous shift schedule and shift lines (hhvalid.model.gearbox, the core loop)."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

import numpy as np
import pytest

from hhvalid.errors import VehicleError
from hhvalid.model import apply_variant, gearbox, simulate
from hhvalid.units import RPM

SUPPLIER = Path(str(resources.files("hhvalid") / "data" / "engine" / "supplier"))


def _run(vehicle, t, v):  # noqa: ANN001, ANN202
    return simulate(apply_variant(vehicle, "hybrid-improved"), t, v)


def test_initial_preset_is_values_of_the_schedule(truck, midtown) -> None:  # noqa: ANN001
    """gear_strategy = "initial" and the realistic strategy given the preset's values run identically."""
    t, v = midtown
    d, e = truck.driveline, truck.engine
    preset = _run(truck.with_overrides({"driveline.gear_strategy": "initial"}), t, v)
    values = _run(truck.with_overrides({
        "driveline.braking_downshift_engine_speed_rad_per_s": e.max_speed_rad_per_s,
        "driveline.coasting_downshift_engine_speed_rad_per_s": e.max_speed_rad_per_s,
        "driveline.braking_downshift_to_engine_speed_rad_per_s": d.upshift_engine_speed_rad_per_s,
        "driveline.lowest_braking_gear": 1}), t, v)
    assert preset.summary.fuel_kg == values.summary.fuel_kg
    np.testing.assert_array_equal(preset.series["gear"].to_numpy(), values.series["gear"].to_numpy())
    # and the preset is not the realistic schedule (the control: the comparison can fail)
    real = _run(truck, t, v)
    assert not np.array_equal(real.series["gear"].to_numpy(), preset.series["gear"].to_numpy())


def test_lowest_braking_gear_holds_the_gear(truck, midtown) -> None:  # noqa: ANN001
    t, v = midtown
    low = _run(truck.with_overrides({"driveline.lowest_braking_gear": 3}), t, v).series
    base = _run(truck, t, v).series
    launch = truck.driveline.launch_speed_m_per_s
    braking_base = (base["friction_brake_force_n"] > 0) | (base["mode"] == 1)
    # the stated schedule goes below 3rd while braking above launch speed; with the limit it does not
    assert (base["gear"][braking_base & (base["vehicle_speed_m_per_s"] > launch)] < 3).any()
    # (the box may still be in 1st/2nd from driving: only downshifts made while braking are held)
    was = low["gear"].shift(1).fillna(1).to_numpy()
    braking_low = ((low["friction_brake_force_n"] > 0) | (low["mode"] == 1)).to_numpy()
    # the interval's mean speed decides the launch (1st with the clutch slipping): both ends above it
    v_low = np.minimum(low["vehicle_speed_m_per_s"].to_numpy(), low["vehicle_speed_m_per_s"].shift(-1).to_numpy())
    down_while_braking = (low["gear"].to_numpy() < was) & braking_low & (v_low > launch)
    assert (low["gear"].to_numpy()[down_while_braking] >= 3).all()
    assert _run(truck, t, v).summary.n_downshifts > low["downshift"].sum()


def test_coasting_and_braking_downshift_speeds_apart() -> None:
    omega = np.array([300.0, 180.0, 110.0, 80.0])  # input speed in gears 1..4 [rad/s]
    up, down = np.full(4, 188.5), np.full(4, 104.7)
    args = (up, down, 83.8, 120.0, 0.0, 1, 366.5, 1.0)
    # 4th at 80 rad/s: braking (threshold 83.8) goes down to 3rd (110 ≥ 83.8); coasting (120) goes to 2nd
    assert gearbox.select_gear_schedule(4, 10.0, True, False, omega, *args) == 3
    assert gearbox.select_gear_schedule(4, 10.0, True, True, omega, *args) == 2


def test_flat_shift_lines_equal_the_fixed_speeds(truck, midtown, tmp_path) -> None:  # noqa: ANN001
    d = truck.driveline
    p = tmp_path / "flat.vgbs"
    down, up = d.downshift_engine_speed_rad_per_s / RPM, d.upshift_engine_speed_rad_per_s / RPM
    p.write_text(f"engine torque [Nm], downshift rpm [1/min], upshift rpm [1/min]\n-200,{down!r},{up!r}\n"
                 f"600,{down!r},{up!r}\n")
    t, v = midtown
    lines = _run(truck.with_overrides({"driveline.shift_lines_file": str(p)}), t, v)
    fixed = _run(truck, t, v)
    np.testing.assert_array_equal(lines.series["gear"].to_numpy(), fixed.series["gear"].to_numpy())
    # rpm → rad/s → rpm round trip is exact to a few ulp, so the fuel is equal to round-off
    assert lines.summary.fuel_kg == pytest.approx(fixed.summary.fuel_kg, rel=1e-12)


def _upshift_speeds_rpm(vehicle, t, v):  # noqa: ANN001, ANN202
    """Input speed in the old gear [rpm] and engine torque [N·m] just before each upshift."""
    s = _run(vehicle, t, v).series
    g = s["gear"].to_numpy()
    up = np.flatnonzero(np.diff(g) > 0) + 1
    w = s["vehicle_speed_m_per_s"].to_numpy()[up] / vehicle.driveline.wheel_radius_m
    return w * gearbox.total_ratios(vehicle)[g[up - 1] - 1] / RPM, s["engine_torque_nm"].to_numpy()[up - 1]


def test_rising_shift_lines_move_loaded_upshifts_up(truck, make_ramp) -> None:  # noqa: ANN001
    t, v = make_ramp(v_max=20.0, accel=0.3, cruise_s=10.0, stop_s=5.0)
    veh = truck.with_overrides({"driveline.shift_lines_file": str(SUPPLIER / "generic-3l-130kw.vgbs")})
    w_lines, t_lines = _upshift_speeds_rpm(veh, t, v)
    w_fixed, _ = _upshift_speeds_rpm(truck, t, v)
    # the shipped lines are flat at 1800 rpm up to 150 N·m and rise to 2100 rpm at 300 N·m: upshifts
    # under light load stay at the fixed speed (±1 step of 0.1 s), the loaded one moves up the line
    light, loaded = t_lines < 140.0, t_lines > 200.0
    assert light.any() and loaded.any()
    assert np.all(np.abs(w_lines[light] - 1800.0) < 15.0)
    assert np.all(w_lines[loaded] > 1900.0) and np.all(w_fixed < 1815.0)


def test_bad_shift_lines_name_the_row(tmp_path) -> None:  # noqa: ANN001
    head = "engine torque [Nm], downshift rpm [1/min], upshift rpm [1/min]\n"
    p = tmp_path / "fold.vgbs"
    p.write_text(head + "0,1000,1800\n300,1100,2000\n200,1050,1900\n")
    with pytest.raises(VehicleError, match=r"fold\.vgbs.*line 4: torque not above.*crosses itself"):
        gearbox.read_shift_lines(p)
    p = tmp_path / "cross.csv"
    p.write_text("engine_torque_nm,downshift_engine_speed_rpm,upshift_engine_speed_rpm\n0,1000,1800\n300,2100,2000\n")
    with pytest.raises(VehicleError, match=r"cross\.csv.*line 3: the down-shift speed is not below"):
        gearbox.read_shift_lines(p)
    lines = gearbox.read_shift_lines(SUPPLIER / "generic-3l-130kw.vgbs")  # the shipped lines are valid
    assert lines.upshift_rad_per_s[0] == pytest.approx(1800 * RPM)
