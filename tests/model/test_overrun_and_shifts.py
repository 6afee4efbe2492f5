"""The engine in overrun and through AMT shifts, and the DDPM while the gearbox is in neutral.

Reference physics (as the forward rig, hhvalid/rig/plant.py): braking or coasting in gear the injectors
are shut and the engine drags at its motoring torque; in a shift window (ramp-down 25 %, neutral 55 %,
ramp-up 20 % of its length) the engine is in fuel cut while clutched in overrun and while it falls
freely to a lower speed, and carries only its loads while holding a speed; the DDPM on the gearbox
input cannot reach the wheels in neutral, so the friction brakes take the braking.
"""

from __future__ import annotations

import numpy as np
import pytest

from hhvalid.model import apply_variant, simulate
from hhvalid.model.engine import EngineMap
from hhvalid.model.gearbox import total_ratios
from hhvalid.model.roadload import coefficients, equivalent_mass_kg, road_load_force_n


def _intervals(veh, t, v):  # noqa: ANN001, ANN202
    """Interval speed, acceleration and static wheel force (hhvalid.model.simulate's conventions)."""
    dt = np.diff(t)
    v_mid = 0.5 * (v[:-1] + v[1:])
    acc = np.diff(v) / dt
    f0, f1, f2 = coefficients(veh)
    f_static = road_load_force_n(v_mid, f0, f1, f2, 0.0, veh.mass.test_mass_kg) + equivalent_mass_kg(veh, 0.0) * acc
    return dt, v_mid, acc, f_static


def _windows(s):  # noqa: ANN001, ANN202
    """(first, last) step of each shift window in the series (interval rows)."""
    sh = s["shifting"].to_numpy()[:-1].astype(np.int8)
    edges = np.diff(np.r_[0, sh, 0])
    return list(zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1))


def test_fuel_cut_in_overrun_in_gear(truck, midtown) -> None:  # noqa: ANN001
    t, v = midtown
    veh = apply_variant(truck, "baseline")
    s = simulate(veh, t, v).series.iloc[:-1]
    _, _, _, f_static = _intervals(veh, t, v)
    w = s["engine_speed_rad_per_s"].to_numpy()
    overrun = ((f_static < 0) & s["clutch_engaged"].to_numpy() & ~s["shifting"].to_numpy()
               & (w > 1.01 * veh.engine.idle_speed_rad_per_s))
    assert overrun.sum() > 500  # 10 Hz steps: a large share of the midtown cycle
    assert np.all(s["fuel_rate_kg_per_s"].to_numpy()[overrun] == 0.0)
    # braking harder than the engine drags: it sits on its motoring curve (and the brakes take the rest)
    hard = overrun & (s["friction_brake_force_n"].to_numpy() > 0)
    assert hard.sum() > 100
    t_mot = EngineMap.for_vehicle(veh).motoring_torque_nm_at(w[hard])
    np.testing.assert_allclose(s["engine_torque_nm"].to_numpy()[hard], t_mot, rtol=1e-9)
    # and where the driver asks for traction the engine is fuelled
    drive = (f_static > 500) & s["clutch_engaged"].to_numpy() & ~s["shifting"].to_numpy()
    assert np.all(s["fuel_rate_kg_per_s"].to_numpy()[drive] > 0)


def test_regeneration_takes_what_the_engine_drag_leaves(truck, midtown) -> None:  # noqa: ANN001
    t, v = midtown
    veh = apply_variant(truck, "hybrid-improved")
    s = simulate(veh, t, v, initial_pressure_pa=250e5).series.iloc[:-1]
    _, _, acc, f_static = _intervals(veh, t, v)
    d, e, pm = veh.driveline, veh.engine, veh.ddpm
    gear = s["gear"].to_numpy()
    i_tot = total_ratios(veh)[gear - 1]
    w = s["engine_speed_rad_per_s"].to_numpy()
    regen = ((s["mode"].to_numpy() == 1) & s["clutch_engaged"].to_numpy() & ~s["shifting"].to_numpy()
             & (s["hp_pressure_pa"].to_numpy() < veh.accumulator.p_max_pa - 10e5))
    assert regen.sum() > 100
    # injectors shut while regenerating in gear: the engine drags at its motoring torque
    assert np.all(s["fuel_rate_kg_per_s"].to_numpy()[regen] == 0.0)
    t_mot = EngineMap.for_vehicle(veh).motoring_torque_nm_at(w[regen])
    np.testing.assert_allclose(s["engine_torque_nm"].to_numpy()[regen], t_mot, rtol=1e-9)
    # the DDPM absorbs the braking demand at the gearbox input less that drag (and the engine's loads,
    # carried by the wheels in overrun), through the PTO's efficiency
    f_w = f_static + e.inertia_kg_m2 * i_tot**2 / d.wheel_radius_m**2 * acc
    t_in = f_w * d.wheel_radius_m * d.gearbox_efficiency * d.final_drive_efficiency / i_tot
    drag_in = t_mot - veh.auxiliary.power_w / w[regen]
    expected_pm = (t_in[regen] - drag_in) * pm.pto_efficiency / pm.pto_ratio
    pm_torque = s["pm_torque_nm"].to_numpy()[regen]
    free = (np.abs(expected_pm) < pm.pto_torque_limit_nm / pm.pto_ratio) & (np.abs(s["pm_displacement_fraction"]
                                                                                  .to_numpy()[regen]) < 0.999)
    assert free.sum() > 50
    np.testing.assert_allclose(pm_torque[free], expected_pm[free], rtol=1e-6)


def test_braking_downshift_is_fuelled_only_in_neutral(truck, midtown) -> None:  # noqa: ANN001
    t, v = midtown
    # no ECU downshift fuel and no rev-match pool: what is left is the engine itself through the window
    veh = apply_variant(truck, "baseline").with_overrides({"engine.downshift_fuel_g": 0.0,
                                                           "engine.rev_match_fuel": False})
    s = simulate(veh, t, v).series.iloc[:-1]
    dt, _, _, f_static = _intervals(veh, t, v)
    h = float(dt[0])
    emap = EngineMap.for_vehicle(veh)
    idle = veh.engine.idle_speed_rad_per_s
    length = veh.driveline.shift_time_s  # baseline: no DDPM shift assist
    fuel, w = s["fuel_rate_kg_per_s"].to_numpy(), s["engine_speed_rad_per_s"].to_numpy()
    down = s["downshift"].to_numpy()
    checked = 0
    for a, b in _windows(s):
        if not down[a] or not np.all(f_static[a:b + 1] < 0) or np.any(w[a:b + 1] <= 1.05 * idle):
            continue
        # neutral overlap of each step with [0.25, 0.80]·length: the engine holds the new gear's speed on its loads
        start = (np.arange(a, b + 1) - a) * h
        neutral = np.clip(np.minimum(start + h, 0.8 * length) - np.maximum(start, 0.25 * length), 0.0, None)
        hold = emap.fuel_rate_kg_per_s(w[a:b + 1], veh.auxiliary.power_w / w[a:b + 1])
        assert np.sum(fuel[a:b + 1] * h) == pytest.approx(np.sum(neutral * hold), rel=1e-9)
        assert np.sum(neutral) == pytest.approx(0.55 * length)
        checked += 1
    assert checked >= 5


def test_upshift_is_in_fuel_cut_while_the_engine_falls(truck, midtown) -> None:  # noqa: ANN001
    t, v = midtown
    veh = apply_variant(truck, "baseline")
    s = simulate(veh, t, v).series.iloc[:-1]
    dt, v_mid, _, f_static = _intervals(veh, t, v)
    h = float(dt[0])
    emap = EngineMap.for_vehicle(veh)
    ratios = total_ratios(veh)
    length, r = veh.driveline.shift_time_s, veh.driveline.wheel_radius_m
    fuel, gear = s["fuel_rate_kg_per_s"].to_numpy(), s["gear"].to_numpy()
    load_w = veh.auxiliary.power_w
    checked = 0
    for a, b in _windows(s):
        if a == 0 or gear[a] != gear[a - 1] + 1 or not np.all(f_static[a:b + 1] > 0):
            continue
        w_from = v_mid[a] / r * ratios[gear[a - 1] - 1]
        w_to = v_mid[a:b + 1] / r * ratios[gear[a] - 1]
        # free fall of the engine under its drag, J·Δω/(|T_mot| + P_load/ω): longer than the neutral phase here
        drag = -emap.motoring_torque_nm_at(0.5 * (w_from + w_to[0])) + load_w / w_to[0]
        if veh.engine.inertia_kg_m2 * (w_from - w_to[0]) / drag < 0.55 * length:
            continue
        start = (np.arange(a, b + 1) - a) * h
        ramp_down = np.clip(np.minimum(start + h, 0.25 * length) - start, 0.0, None)
        neutral = np.clip(np.minimum(start + h, 0.8 * length) - np.maximum(start, 0.25 * length), 0.0, None)
        ramp_up = h - ramp_down - neutral
        # clutched ramps carry the loads at the old / new gear's speed (the traction is caught up after the
        # shift); the neutral phase burns nothing
        expected = np.sum(ramp_down * emap.fuel_rate_kg_per_s(w_from, load_w / w_from)
                          + ramp_up * emap.fuel_rate_kg_per_s(w_to, load_w / w_to))
        assert np.sum(fuel[a:b + 1] * h) == pytest.approx(expected, rel=1e-9)
        checked += 1
    assert checked >= 5


@pytest.mark.parametrize("position", ["gearbox_input", "gearbox_output"])
def test_no_regeneration_in_neutral_on_the_gearbox_input(truck, midtown, position: str) -> None:  # noqa: ANN001
    t, v = midtown
    veh = apply_variant(truck, "hybrid-improved").with_overrides({"ddpm.pto_position": position})
    res = simulate(veh, t, v, initial_pressure_pa=250e5)
    s = res.series.iloc[:-1]
    _, v_mid, _, f_static = _intervals(veh, t, v)
    braking_shift = s["shifting"].to_numpy() & (f_static < -500) & (v_mid > 3.0)
    assert braking_shift.sum() > 20
    q = s["pm_flow_m3_per_s"].to_numpy()[braking_shift]
    fb = s["friction_brake_force_n"].to_numpy()[braking_shift]
    demand = -f_static[braking_shift]
    if position == "gearbox_input":
        # disconnected from the wheels in neutral: no flow, the friction brakes take all the braking
        # except the idling DDPM's own drag (a few N·m at the input, well under 5 % of these demands)
        assert np.all(q == 0.0)
        assert np.all(fb <= demand * (1 + 1e-9)) and np.all(fb >= 0.95 * demand)
    else:
        # on the output side the gear change does not interrupt the wheels: it regenerates through it
        # (up to its PTO torque limit, which at propshaft speed leaves part of hard braking to the brakes)
        assert np.mean(q > 0) > 0.8
        assert np.sum(fb) < 0.7 * np.sum(demand)
