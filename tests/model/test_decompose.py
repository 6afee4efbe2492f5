"""The decomposition of a run (hhvalid.model.decompose) closes on the run's own totals."""

import numpy as np
import pytest

from hhvalid.model import accumulator, apply_variant, simulate, simulate_charge_sustaining
from hhvalid.model.decompose import (
    PHASES,
    accumulator_energy,
    braking_energies_j,
    braking_start_pressures_pa,
    decompose,
    phase_labels,
    stop_end_pressures_pa,
)


def stop_go(n_stops: int = 3, v_max: float = 9.0, accel: float = 0.8, cruise_s: float = 12.0,
            stop_s: float = 20.0, step_s: float = 0.1) -> tuple[np.ndarray, np.ndarray]:
    """Stand, then n × (accelerate, cruise, brake to a stop, stand): a short urban trace [s, m/s]."""
    ramp = v_max / accel
    period = 2 * ramp + cruise_s + stop_s
    t = np.arange(0.0, stop_s + n_stops * period + step_s / 2, step_s)
    tau = np.mod(t - stop_s, period)
    v = np.where(tau < ramp, tau * accel, v_max)
    v = np.where(tau > ramp + cruise_s, np.clip(v_max - (tau - ramp - cruise_s) * accel, 0.0, None), v)
    v = np.where(t < stop_s, 0.0, v)
    return t, np.round(v, 9)


@pytest.fixture(scope="module")
def runs(truck):
    t, v = stop_go()
    out = {}
    for name, variant, ss in (("baseline", "baseline", False), ("optimised", "hybrid-optimised", False),
                              ("ss", "hybrid-optimised", True)):
        veh = apply_variant(truck, variant, stop_start=ss)
        p0 = None
        if veh.ddpm.enabled:
            lo, hi = accumulator.pressure_limits_pa(veh)
            p0 = lo + 0.6 * (hi - lo)
        out[name] = (veh, simulate(veh, t, v, initial_pressure_pa=p0))
    return out


def test_phase_labels_follow_the_trace(runs):
    veh, res = runs["baseline"]
    lab = phase_labels(veh, res.series)
    t = res.series.index.to_numpy()[:-1]
    names = np.array(PHASES)[lab]
    assert (names[t < 19.9] == "standstill").all()
    # the first launch (0.8 m/s² from rest to 9 m/s over 11.25 s) and its cruise, braking, stop
    assert set(names[(t > 20.5) & (t < 30.0)]) <= {"launch", "shift"}
    assert "launch" in set(names[(t > 20.5) & (t < 30.0)])
    assert set(names[(t > 33.0) & (t < 43.0)]) <= {"cruise", "shift"}
    assert set(names[(t > 44.0) & (t < 54.0)]) <= {"braking", "shift"}
    assert (names[(t > 55.0) & (t < 74.0)] == "standstill").all()


@pytest.mark.parametrize("name", ["baseline", "optimised", "ss"])
def test_phases_sum_to_the_cycle_fuel(runs, name):
    veh, res = runs[name]
    d = decompose(veh, res.series, res.summary)
    # the series' left-rectangle integral is the summary's own sum: only summation order differs
    assert d["fuel_kg"] == pytest.approx(res.summary.fuel_kg, rel=1e-12)
    assert abs(d["fuel_closure_kg"]) < 1e-12
    assert all(x >= 0 for x in d["fuel_by_phase_kg"].values())


def test_fuel_closure_with_the_charge_sustaining_correction(truck):
    t, v = stop_go(n_stops=2)
    veh = apply_variant(truck, "hybrid-optimised")
    res = simulate_charge_sustaining(veh, t, v)
    d = decompose(veh, res.series, res.summary)
    assert d["fuel_kg"] + d["charge_correction_kg"] == pytest.approx(res.summary.fuel_kg, rel=1e-12)


@pytest.mark.parametrize("name", ["optimised", "ss"])
def test_accumulator_energy_closes(runs, name):
    veh, res = runs[name]
    a = accumulator_energy(veh, res.series)
    # the port energies are the core's own counters, recomputed from the series
    assert a["in_j"] == pytest.approx(res.summary.acc_absorbed_j, rel=1e-9)
    assert a["out_j"] == pytest.approx(res.summary.acc_delivered_j, rel=1e-9)
    assert a["in_j"] > 1e4 and a["out_j"] > 1e4
    # in − out = leakage + Δp·(oil into the gas); the oil volume comes from the (p, T) state through the
    # equation of state, independently of the counters: what is left is the EOS inversion's round-off
    assert abs(a["closure_j"]) < 1e-6 * (a["in_j"] + a["out_j"])
    assert a["leakage_j"] > 0
    assert a["thermal_loss_j"] == pytest.approx(a["gas_work_j"] - a["stored_change_j"], rel=1e-12)


def test_accumulator_closure_detects_a_wrong_leakage_model(runs):
    veh, res = runs["optimised"]
    wrong = veh.with_overrides({"ddpm.leakage_scale": 3.0 * veh.ddpm.leakage_scale})
    a = accumulator_energy(wrong, res.series)
    assert abs(a["closure_j"]) > 1e-3 * a["in_j"]


def test_friction_braking_reasons_add_up(runs):
    for name in ("baseline", "optimised", "ss"):
        veh, res = runs[name]
        fb = decompose(veh, res.series)["friction_braking"]
        assert fb["total_j"] == pytest.approx(res.summary.friction_brake_energy_j, rel=1e-9)
        parts = fb["slow_j"] + fb["shift_j"] + fb["full_j"] + fb["torque_limit_j"]
        assert parts == pytest.approx(fb["total_j"], rel=1e-12, abs=1e-9)
    # the hybrid regenerates what the baseline brakes by friction
    assert runs["optimised"][1].summary.friction_brake_energy_j < runs["baseline"][1].summary.friction_brake_energy_j


def test_stop_and_braking_pressures(runs):
    veh, res = runs["optimised"]
    ends = stop_end_pressures_pa(res.series)
    starts = braking_start_pressures_pa(veh, res.series)
    assert len(ends) == 2            # three stops after the first standstill; the last one ends the trace
    assert len(starts) == 3          # every stop is reached by braking
    p_min, p_max = accumulator.pressure_limits_pa(veh)
    assert all(p_min * 0.99 <= p <= p_max * 1.01 for p in ends + starts)
    # a stop ends with what the braking before it stored: above where that braking began
    assert all(e > s for s, e in zip(starts, ends))


def test_engine_off_only_with_stop_start(runs):
    off = {n: decompose(*runs[n][:1], runs[n][1].series)["engine_off"] for n in runs}
    assert off["baseline"]["off_standstill_s"] == 0 and off["optimised"]["off_moving_s"] == 0
    assert off["ss"]["off_standstill_s"] > 0.5 * off["ss"]["standstill_s"]
    assert off["ss"]["off_moving_s"] > 0 and off["ss"]["off_distance_m"] > 0


def test_braking_energies_per_stop(runs):
    base_veh, base = runs["baseline"]
    veh, res = runs["optimised"]
    ev, ev_base = braking_energies_j(veh, res.series), braking_energies_j(base_veh, base.series)
    assert len(ev) == len(ev_base) == 3
    for b, b0 in zip(ev, ev_base):
        # the same trace asks the same braking energy of both trucks (the mass is the same)
        assert b["wheel_j"] == pytest.approx(b0["wheel_j"], rel=1e-12)
        # 0.5·m·v² at 9 m/s for 6.6 t is 267 kJ; road load and rotating inertia take some and add some
        assert 150e3 < b["wheel_j"] < 350e3
        # what the wheels give up goes to the DDPM (less its and the driveline's losses), the friction
        # brakes and the engine's drag: never more than asked
        assert b["absorbed_j"] + b["friction_j"] < b["wheel_j"]
        assert b["absorbed_j"] > 0.3 * b["wheel_j"]
        assert b0["absorbed_j"] == 0.0
