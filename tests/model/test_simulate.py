"""The assembled model: contracts, conservation, limits, charge-sustaining, variants, trace misses."""

from __future__ import annotations

import numpy as np
import pytest

from hhvalid.errors import HhvalidError, VehicleError
from hhvalid.model import (
    apply_variant,
    pressure_limits_pa,
    simulate,
    simulate_charge_sustaining,
    stored_energy_j,
)
from hhvalid.model.engine import EngineMap
from hhvalid.model.roadload import equivalent_mass_kg, road_load_force_n

SERIES_COLUMNS = ("vehicle_speed_m_per_s", "gear", "engine_speed_rad_per_s", "engine_torque_nm", "engine_on",
                  "clutch_engaged", "fuel_rate_kg_per_s", "hp_pressure_pa", "gas_temp_k", "pm_torque_nm",
                  "pm_shaft_speed_rad_per_s", "pm_displacement_fraction", "mode", "friction_brake_force_n",
                  "trace_miss_n", "downshift")
SUMMARY_KEYS = ("distance_m", "duration_s", "fuel_kg", "fuel_l", "km_per_l", "acc_delivered_j", "acc_absorbed_j",
                "stored_energy_start_j", "stored_energy_end_j", "n_downshifts", "final_pressure_pa", "trace_miss")


def _left(series, col: str) -> float:  # noqa: ANN001
    dt = np.diff(series.index.to_numpy())
    return float(np.sum(series[col].to_numpy()[:-1] * dt))


def test_contract_and_totals(truck, midtown) -> None:  # noqa: ANN001
    t, v = midtown
    res = simulate(apply_variant(truck, "hybrid-improved"), t, v)
    assert set(SUMMARY_KEYS) <= set(res.summary.to_json())
    assert set(SERIES_COLUMNS) <= set(res.series.columns)
    assert res.series.index.name == "time_s" and len(res.series) == t.size
    assert res.summary.distance_m == pytest.approx(np.trapezoid(v, t))
    assert _left(res.series, "fuel_rate_kg_per_s") == pytest.approx(res.summary.fuel_kg, rel=1e-9)
    assert res.summary.fuel_l == pytest.approx(res.summary.fuel_kg / 0.832)
    assert set(res.series["mode"].unique()) <= {0, 1, 2}
    regen = res.series["mode"] == 1
    assert (res.series.loc[regen, "pm_torque_nm"] <= 0).all()
    assert (res.series.loc[res.series["mode"] == 2, "pm_displacement_fraction"] >= 0).all()


def test_lossless_regeneration_equals_stored_energy_change(truck, make_ramp) -> None:  # noqa: ANN001
    veh = apply_variant(truck, "hybrid-improved").with_overrides({
        "ddpm.loss_scale": 0.0, "ddpm.leakage_scale": 0.0, "ddpm.pto_efficiency": 1.0, "ddpm.lp_pressure_pa": 0.0,
        "accumulator.tau_s": 1e-3})  # τ → 0: isothermal, so the stored energy is a function of p alone
    t, v = make_ramp(v_max=12.0, accel=0.8, cruise_s=5.0, stop_s=5.0)
    v = v[t < 35.0]
    t = t[t < 35.0]  # accelerate and brake only: regeneration, no motoring after it
    res = simulate(veh, t, v, initial_pressure_pa=230e5)
    s = res.summary
    shaft = res.series["pm_torque_nm"] * res.series["pm_shaft_speed_rad_per_s"]
    shaft_j = float(np.sum(shaft.to_numpy()[:-1] * np.diff(t)))
    delta = s.stored_energy_end_j - s.stored_energy_start_j
    assert s.acc_absorbed_j > 1e5
    # losses off: shaft work into the pump = hydraulic energy = stored energy change (1 %: explicit step)
    assert -shaft_j == pytest.approx(s.acc_absorbed_j - s.acc_delivered_j, rel=1e-6)
    assert delta == pytest.approx(s.acc_absorbed_j - s.acc_delivered_j, rel=0.01)


@pytest.mark.parametrize("variant", ["baseline", "hybrid-improved"])
def test_fuel_energy_covers_wheel_energy(truck, midtown, variant: str) -> None:  # noqa: ANN001
    t, v = midtown
    veh = apply_variant(truck, variant)
    res = simulate(veh, t, v, initial_pressure_pa=300e5)
    dt, vm = np.diff(t), 0.5 * (v[:-1] + v[1:])
    force = road_load_force_n(vm, veh.road_load.f0_n, 0.0, veh.road_load.f2_n_per_m2_per_s2) + \
        equivalent_mass_kg(veh, 0.0) * np.diff(v) / dt
    wheel_pos = float(np.sum(np.maximum(force * vm, 0.0) * dt))
    s = res.summary
    recovered = s.acc_delivered_j + max(s.stored_energy_start_j - s.stored_energy_end_j, 0.0)
    best = EngineMap.for_vehicle(veh).best_efficiency(veh.engine.lhv_j_per_kg)
    assert s.fuel_kg * veh.engine.lhv_j_per_kg >= (wheel_pos - recovered) / best


@pytest.mark.parametrize("variant", ["hybrid-improved", "hybrid-optimised", "swashplate"])
def test_pressure_limits_and_no_motoring_below_p_min(truck, midtown, variant: str) -> None:  # noqa: ANN001
    t, v = midtown
    veh = apply_variant(truck, variant)
    p_min, p_max = pressure_limits_pa(veh)
    res = simulate_charge_sustaining(veh, t, v)
    p = res.series["hp_pressure_pa"]
    assert p.max() <= p_max * (1 + 1e-4)
    # only leakage (physical, at standstill) may take the pressure a little below p_min
    assert p.min() >= p_min - 1e5
    motoring = res.series["mode"] == 2
    assert motoring.any() and (p[motoring] >= p_min * (1 - 1e-6)).all()


def test_charge_sustaining(truck, midtown) -> None:  # noqa: ANN001
    t, v = midtown
    res = simulate_charge_sustaining(apply_variant(truck, "hybrid-improved"), t, v)
    cs = res.summary.charge_sustaining
    assert cs.method == "secant" and cs.converged and cs.runs <= 9
    s = res.summary
    assert abs(s.stored_energy_end_j - s.stored_energy_start_j) <= 2e-3 * s.acc_delivered_j
    assert s.initial_pressure_pa == pytest.approx(cs.initial_pressure_pa)


def test_charge_sustaining_fallback_is_reported(truck) -> None:  # noqa: ANN001
    # a trace that only brakes (one stop from 40 km/h) cannot end where it started: equivalent-fuel correction
    t = np.arange(0.0, 60.0, 0.1)
    v = np.clip(11.0 - 0.5 * t, 0.0, None)
    res = simulate_charge_sustaining(apply_variant(truck, "hybrid-improved"), t, v)
    cs = res.summary.charge_sustaining
    assert cs.method == "equivalent_fuel" and not cs.converged
    # the best run (smallest imbalance) is kept and corrected by the fuel-equivalent of its imbalance
    e = truck.engine
    assert abs(cs.delta_stored_energy_j) > 2e-3 * max(res.summary.acc_delivered_j, 1e5)
    assert cs.fuel_correction_kg == pytest.approx(-cs.delta_stored_energy_j / (0.9 * e.willans_slope * e.lhv_j_per_kg))
    assert res.summary.fuel_kg == pytest.approx(res.summary.fuel_kg_uncorrected + cs.fuel_correction_kg)


@pytest.fixture(scope="module")
def economy(truck, midtown) -> dict[str, float]:  # noqa: ANN001
    t, v = midtown
    out = {}
    for name, ss in (("baseline", False), ("hybrid-initial", False), ("hybrid-improved", False),
                     ("hybrid-optimised", False), ("hybrid-optimised", True), ("swashplate", False)):
        res = simulate_charge_sustaining(apply_variant(truck, name, stop_start=ss), t, v, with_series=False)
        out[name + ("+ss" if ss else "")] = res.summary.km_per_l
    return out


def test_variants_order(economy: dict[str, float]) -> None:
    assert economy["hybrid-optimised"] >= economy["hybrid-improved"] > economy["baseline"]
    assert economy["hybrid-optimised+ss"] > economy["hybrid-optimised"]
    gain = {k: economy[k] / economy["baseline"] - 1 for k in economy}
    assert 0 < gain["swashplate"] < gain["hybrid-improved"]
    # the paper: a swashplate unit would cut the gain by about 30-75 %
    assert 0.3 <= 1 - gain["swashplate"] / gain["hybrid-improved"] <= 0.75


def test_tuned_to_the_papers_modelled_baseline(economy: dict[str, float]) -> None:
    # paper (doi 10.1177/09544070211026196): modelled baseline 6.14 km/l on JE05 midtown; here the stand-in cycle
    assert economy["baseline"] == pytest.approx(6.14, rel=0.03)
    # modelled improved hybrid +24.3 %; the stand-in gives a smaller gain (see the model notes): 15-30 %
    assert 0.15 < economy["hybrid-improved"] / economy["baseline"] - 1 < 0.30


def test_trace_miss_is_flagged_not_hidden(truck, make_ramp) -> None:  # noqa: ANN001
    # 2.5 m/s² to 90 km/h is beyond a 130 kW, 6.6 t truck
    t = np.arange(0.0, 40.0, 0.1)
    v = np.minimum(2.5 * t, 25.0)
    res = simulate(apply_variant(truck, "baseline"), t, v)
    miss = res.summary.trace_miss
    assert miss.n_samples > 10 and miss.max_shortfall_n > 1000 and miss.duration_s > 1.0
    assert miss.episodes and miss.times_s[0] < 10.0
    flagged = res.series["trace_miss_n"] > 0
    emap = EngineMap.for_vehicle(truck)
    at_full = emap.max_torque_nm(res.series.loc[flagged, "engine_speed_rad_per_s"])
    assert np.allclose(res.series.loc[flagged, "engine_torque_nm"], at_full, rtol=1e-6, atol=1e-6)
    ok = simulate(apply_variant(truck, "baseline"), *make_ramp()).summary.trace_miss
    assert ok.n_samples == 0


def test_input_errors(truck) -> None:  # noqa: ANN001
    with pytest.raises(HhvalidError, match="time_s"):
        simulate(truck, [0.0, 1.0, 1.0, 2.0], [0.0, 1.0, 1.0, 0.0])
    with pytest.raises(HhvalidError, match="negative speed"):
        simulate(truck, [0.0, 1.0, 2.0], [0.0, -1.0, 0.0])
    with pytest.raises(HhvalidError, match="equal length"):
        simulate(truck, [0.0, 1.0, 2.0], [0.0, 1.0])


def test_apply_variant(truck) -> None:  # noqa: ANN001
    assert not apply_variant(truck, "baseline").ddpm.enabled
    assert apply_variant(truck, "hybrid-improved") == truck
    opt = apply_variant(truck, "hybrid-optimised", stop_start=True)
    assert opt.engine.stop_start and opt.ddpm.displacement_m3_per_rev == pytest.approx(96e-6)
    assert opt.accumulator.precharge_pa == 250e5 and opt.accumulator.p_max_pa == 420e5
    assert apply_variant(truck, "hybrid-initial").driveline.gear_strategy == "initial"
    assert apply_variant(truck, "swashplate").ddpm.kind == "swashplate"
    with pytest.raises(VehicleError, match="cannot launch hydraulically"):
        apply_variant(truck, "hybrid-improved", stop_start=True)
    with pytest.raises(VehicleError, match="cannot launch hydraulically"):
        apply_variant(truck, "baseline", stop_start=True)
    with pytest.raises(VehicleError, match="unknown variant"):
        apply_variant(truck, "hybrid-max")


def test_stored_energy_export(truck) -> None:  # noqa: ANN001
    p_min, p_max = pressure_limits_pa(truck)
    e = stored_energy_j(truck, np.array([p_min, p_max]))
    assert 0 < e[0] < e[1]


def test_pto_position(truck, midtown) -> None:  # noqa: ANN001
    t, v = midtown
    inp = simulate(apply_variant(truck, "hybrid-improved"), t, v, initial_pressure_pa=300e5).series
    out_veh = apply_variant(truck, "hybrid-improved").with_overrides({"ddpm.pto_position": "gearbox_output"})
    out = simulate(out_veh, t, v, initial_pressure_pa=300e5)
    s = out.series
    # on the gearbox input the DDPM cannot fill wheel torque while the box is in neutral; on the output it can
    assert not ((inp["mode"] != 0) & inp["shifting"]).any()
    assert ((s.mode != 0) & s.shifting).sum() > 10
    # on the output side it turns at propshaft speed, independent of the gear
    v_mid = 0.5 * (v[:-1] + v[1:])  # interval values (see hhvalid.model.simulate)
    expected = v_mid / truck.driveline.wheel_radius_m * truck.driveline.final_drive_ratio
    moving = v_mid > 1.0
    np.testing.assert_allclose(s.pm_shaft_speed_rad_per_s.to_numpy()[:-1][moving], expected[moving], rtol=1e-9)
    assert out.summary.acc_absorbed_j > 0.5e6


def test_grade_and_initial_gas_temperature(truck, make_ramp, map_slope) -> None:  # noqa: ANN001
    t = np.arange(0.0, 60.0, 0.1)
    v = np.full(t.size, 12.0)  # steady 43 km/h
    veh = apply_variant(truck, "baseline")
    flat = simulate(veh, t, v).summary.fuel_kg
    uphill = simulate(veh, t, v, grade_rad=np.full(t.size, np.arctan(0.02))).summary.fuel_kg
    # 2 % grade: m·g·h of extra work; in total no better than the map's best efficiency, at the margin
    # the Willans slope e(n) at the engine's speed through the driveline (0.97 × 0.97), within 5 %
    # (e falls at high load)
    lift_j = veh.mass.test_mass_kg * 9.80665 * 12.0 * (t[-1] - t[0]) * np.sin(np.arctan(0.02))
    road_j = float(road_load_force_n(12.0, veh.road_load.f0_n, 0.0, veh.road_load.f2_n_per_m2_per_s2)) * 12.0 * 60.0
    best = EngineMap.for_vehicle(veh).best_efficiency(veh.engine.lhv_j_per_kg)
    assert uphill * veh.engine.lhv_j_per_kg >= (road_j + lift_j) / best
    extra_j = (uphill - flat) * veh.engine.lhv_j_per_kg
    rpm = float(simulate(veh, t, v).series["engine_speed_rad_per_s"].iloc[-1]) * 60.0 / (2.0 * np.pi)
    assert extra_j == pytest.approx(lift_j / (float(map_slope(rpm)) * 0.97 * 0.97), rel=0.05)
    hyb = apply_variant(truck, "hybrid-improved")
    t = np.arange(0.0, 120.0, 0.1)
    stand = simulate(hyb.with_overrides({"ddpm.leakage_scale": 0.0}), t, np.zeros(t.size), initial_pressure_pa=300e5,
                     initial_gas_temp_k=340.0).series
    # at rest (no leakage: constant gas volume) a warm charge cools towards the wall as exp(−t/τ)
    expected = 303.15 + (340.0 - 303.15) * np.exp(-(t[-1] - t[0]) / hyb.accumulator.tau_s)
    assert stand["gas_temp_k"].iloc[0] == 340.0
    assert stand["gas_temp_k"].iloc[-1] == pytest.approx(expected, abs=0.05)
    assert stand["hp_pressure_pa"].iloc[-1] < stand["hp_pressure_pa"].iloc[0] - 5e5
    t, v = make_ramp()
    with pytest.raises(HhvalidError, match="initial_gas_temp_k"):
        simulate(hyb, t, v, initial_gas_temp_k=20.0)


def test_every_shipped_value_names_its_source(truck) -> None:  # noqa: ANN001
    from hhvalid.vehicle import parameter_names

    assert [p for p in parameter_names(truck) if not truck.vehicle.sources.get(p)] == []
    tuned = [p for p, src in truck.vehicle.sources.items() if "chosen to match the paper's result" in src]
    assert tuned  # the tuned values say so
