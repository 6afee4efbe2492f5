"""The accumulator identified from its logged inputs (hhvalid.discover.accumulator_id)."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from hhvalid.discover import accumulator_id as aid
from hhvalid.discover.acceptance import allowance
from hhvalid.discover.mechanisms.pump_leakage import VALVE_CLOSE_ROUTE
from hhvalid.model.accumulator import simulate_gas
from hhvalid.model.ddpm import coefficients_for
from hhvalid.vehicle import load_vehicle

RATE_HZ = 10.0


def _drive_cycle_frame(vehicle, precharge_pa: float, tau_s: float, leakage_scale: float, seed: int,
                       initial_temp_k: float) -> pd.DataFrame:
    """A logged frame whose pressure is the model's accumulator under a known flow and known parameters.

    The flow: braking (charging) and launch (discharging) events of 4–10 s at random strokes and
    shaft speeds, with standstill between them, as a city cycle's regeneration pattern; the pressure
    carries 0.2 bar white sensor noise (a 0.1 %-of-span 400 bar transducer).
    """
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, 1200.0, 1.0 / RATE_HZ)
    x = np.zeros(t.size)
    w = np.zeros(t.size)
    disp = vehicle.ddpm.displacement_m3_per_rev
    c = coefficients_for(vehicle)
    leak_per_s = leakage_scale * c[7] * (250.0e5 - vehicle.ddpm.lp_pressure_pa) ** c[8]  # near 250 bar
    start, charge_m3 = 20.0, 0.0
    while start < t[-1] - 60.0:
        # a braking event adds 1–3 l; the launch after it returns that, less what leaked meanwhile,
        # so the cycle stays inside the accumulator's range (a charge-sustaining city cycle)
        for sign in (-1.0, 1.0):
            length, speed = rng.uniform(4.0, 10.0), rng.uniform(80.0, 200.0)
            gap = rng.uniform(10.0, 30.0)
            vol = rng.uniform(1.0e-3, 3.0e-3) if sign < 0 else max(charge_m3 - leak_per_s * (length + gap), 0.0)
            charge_m3 = vol
            sel = (t >= start) & (t < start + length)
            x[sel] = sign * min(vol / (length * disp * speed / (2.0 * math.pi)), 1.0)
            w[sel] = speed
            start += length + gap
    veh = vehicle.with_overrides({aid.PRECHARGE: precharge_pa, aid.TAU: tau_s})
    q = -x * vehicle.ddpm.displacement_m3_per_rev * w / (2.0 * math.pi)
    p0 = 250.0e5
    # the leakage at the trace's own pressure: three fixed-point passes converge it far below the
    # sensor noise (the law is linear in Δp and the leak moves the pressure by a few bar)
    p = p0 * np.ones(t.size)
    for _ in range(3):
        leak = leakage_scale * c[7] * np.clip(p - vehicle.ddpm.lp_pressure_pa, 0.0, None) ** c[8]
        p, _, _ = simulate_gas(veh, t, q - leak, p0, initial_temp_k)
    p_log = p + rng.normal(0.0, 0.2e5, t.size)
    return pd.DataFrame({"hp_pressure_pa": p_log, "pm_displacement_fraction": x, "pm_shaft_speed_rad_per_s": w,
                         "lp_pressure_pa": np.full(t.size, vehicle.ddpm.lp_pressure_pa)}, index=pd.Index(t))


def test_round_trip_gives_back_the_known_precharge_tau_and_leakage():
    veh = load_vehicle("paper-truck")
    truth = {aid.PRECHARGE: 0.9 * veh.accumulator.precharge_pa, aid.TAU: 80.0, aid.LEAKAGE: 10.0}
    frames = [(f"hybrid-1#{i}", _drive_cycle_frame(veh, truth[aid.PRECHARGE], truth[aid.TAU], truth[aid.LEAKAGE],
                                                   seed=i, initial_temp_k=veh.accumulator.wall_temp_k + 5.0 * i))
              for i in (1, 2)]
    res = aid.identify(frames, veh)
    for name, value in truth.items():
        lo, hi = res.ci[name]
        assert lo <= value <= hi, (name, value, res.values[name], (lo, hi))
        # an informative interval, not an unbounded one: within a factor 1.5 (log ±0.4) of the truth
        assert hi / lo < 2.25, (name, (lo, hi))
    assert res.n_events >= 10  # the pooled p–V start had charging events to regress
    # the stated values are excluded: the fit tells the mechanisms from the start model
    for name in (aid.PRECHARGE, aid.TAU, aid.LEAKAGE):
        assert res.excludes(name, res.stated[name]), name
    # the nested model with the leakage held at the stated scale fits worse and moves τ off the truth
    held = aid.identify(frames, veh, fixed={aid.LEAKAGE: res.stated[aid.LEAKAGE]})
    assert aid.LEAKAGE not in held.values and held.fit.cost > 2.0 * res.fit.cost


def test_a_cycle_without_the_flow_channels_is_a_clear_error():
    veh = load_vehicle("paper-truck")
    frame = pd.DataFrame({"hp_pressure_pa": np.full(50, 250e5)}, index=pd.Index(np.arange(50) / RATE_HZ))
    with pytest.raises(Exception, match="no cycle logs"):
        aid.identify([("hybrid-1#1", frame)], veh)


def _identify_campaign(effects: dict, seed: int, plant: str = "independent", **kw):
    from hhvalid.discover.runner import start_vehicle
    from hhvalid.pipeline import prepare_campaign
    from hhvalid.rig.testing import cached_campaign

    # the shared plant is the rig's default: leaving it unnamed reuses the other discovery tests' campaign
    cdir, truth = cached_campaign(effects=effects, seed=seed, **({} if plant == "shared" else {"plant": plant}), **kw)
    prep = prepare_campaign(cdir)
    veh = start_vehicle(prep, "hybrid", None)
    cycles = [(c.key, c.frame) for c in prep.usable_cycles() if c.configuration == "hybrid"]
    return aid.identify(cycles, veh), truth


def _log_dev(res, name: str) -> float:
    """How far the interval's near edge lies from the stated value, in log units (0 when it covers it)."""
    lo, hi = res.ci[name]
    s = res.stated[name]
    return max(math.log(lo / s), math.log(s / hi), 0.0)


def test_independent_plant_leakage_is_identified_from_logged_inputs():
    # a truck the model has never seen, its pump leaking 20 × its own nominal law behind the isolation
    # valve its vehicle file states (hhvalid.rig.independent): the leakage-scale interval lies above the
    # stated one by more than the model-form allowance; the pre-charge interval keeps the true value (the
    # leak is not blamed on the gas). τ is a nuisance here (the replay integrates the logged flow, whose
    # raster error τ absorbs); discovery reports τ from the standstill sags (tests below)
    res, truth = _identify_campaign({"pump_leakage": {"k": 20.0}}, seed=0, cycles=1)
    assert truth["vehicle_truth"][aid.LEAKAGE] == 20.0
    assert res.ci[aid.LEAKAGE][0] > res.stated[aid.LEAKAGE]
    assert _log_dev(res, aid.LEAKAGE) > allowance(aid.LEAKAGE)[0], res.ci[aid.LEAKAGE]
    lo, hi = res.ci[aid.PRECHARGE]
    assert lo <= truth["vehicle_truth"][aid.PRECHARGE] <= hi, res.ci[aid.PRECHARGE]


def test_independent_plant_clean_control_blames_nothing():
    # clean truck, seed 7 (outside the seeds 0–6 the allowance was measured on, so it is a fresh draw): no
    # accumulator parameter's interval lies beyond the stated value by more than its model-form allowance
    res, _ = _identify_campaign({}, seed=7)
    assert _log_dev(res, aid.PRECHARGE) <= allowance(aid.PRECHARGE)[0], res.ci[aid.PRECHARGE]
    # τ as discovery reports it: the standstill sags' cooling fit, its interval widened by the allowance
    tau, (lo, hi), stated = _cooling_tau_campaign({}, seed=7)
    assert lo * math.exp(-allowance(aid.TAU)[0]) <= stated <= hi * math.exp(allowance(aid.TAU)[0]), (tau, lo, hi)
    # behind the stated isolation valve the leak is read at the valve closes, not from the replay (whose
    # leak is confounded with the stirred cooling after strokes: module docstring); that one blames nothing
    vl = _valve_leak_campaign({}, seed=7)
    assert vl.ci[0] <= vl.stated * math.exp(allowance(aid.LEAKAGE, VALVE_CLOSE_ROUTE)[0]), (vl.scale, vl.ci)


def _cooling_tau_campaign(effects: dict, seed: int, plant: str = "independent"):
    """(τ, its 95 % interval, the stated τ) of the campaign's hybrid cycles from validate's cooling fit of
    the standstill sags, pooled over cycles (what discovery reports for accumulator_heat_loss)."""
    from hhvalid.discover.runner import start_vehicle
    from hhvalid.pipeline import prepare_campaign
    from hhvalid.rig.testing import cached_campaign
    from hhvalid.validate.cooling import fit_session_tau, pooled_tau

    cdir, _ = cached_campaign(effects=effects, seed=seed, **({} if plant == "shared" else {"plant": plant}))
    prep = prepare_campaign(cdir)
    veh = start_vehicle(prep, "hybrid", None)
    fits = [fit_session_tau(c.key, c.frame, veh) for c in prep.usable_cycles() if c.configuration == "hybrid"]
    tau, ci = pooled_tau([f for f in fits if f is not None])
    return tau, ci, float(veh.accumulator.tau_s)


@pytest.mark.parametrize("plant", ["independent", "shared"])
def test_heat_loss_is_read_from_the_standstill_sags_on_both_plants(plant):
    # the gas cooling with τ = 50 s (an accumulator without foam) on seed 0 of each plant: the reported
    # interval (statistical, widened by τ's model-form allowance) covers the true τ and excludes the stated
    # one; on the independent plant the single τ reads short (its wall's hA grows with ΔT^⅓), which the
    # allowance measured on clean campaigns carries
    tau, (lo, hi), stated = _cooling_tau_campaign({"accumulator_heat_loss": {"tau_s": 50.0}}, seed=0, plant=plant)
    a = allowance(aid.TAU)[0]
    assert lo * math.exp(-a) <= 50.0 <= hi * math.exp(a), (tau, lo, hi)
    assert hi * math.exp(a) < stated, (tau, lo, hi)


def _valve_leak_campaign(effects: dict, seed: int, **kw):
    from hhvalid.discover.runner import start_vehicle
    from hhvalid.discover.valve_leak import valve_leak
    from hhvalid.pipeline import prepare_campaign
    from hhvalid.rig.testing import cached_campaign

    cdir, _ = cached_campaign(effects=effects, seed=seed, plant="independent", **kw)
    prep = prepare_campaign(cdir)
    veh = start_vehicle(prep, "hybrid", None)
    return valve_leak([(c.key, c.frame) for c in prep.usable_cycles() if c.configuration == "hybrid"], veh)


def test_existing_plant_precharge_loss_is_identified_with_an_interval_that_covers_it():
    # the project's own rig (shares the model's gas law), nitrogen 12 % low: the pre-charge interval from
    # the logged inputs covers the truth and lies below the stated value beyond the model-form allowance
    res, truth = _identify_campaign({"precharge_loss": {"fraction": 0.12}}, seed=0, plant="shared")
    true_pa = truth["vehicle_truth"][aid.PRECHARGE]
    lo, hi = res.ci[aid.PRECHARGE]
    assert lo <= true_pa <= hi, (true_pa, res.ci[aid.PRECHARGE])
    assert math.log(res.stated[aid.PRECHARGE] / hi) > allowance(aid.PRECHARGE)[0]
    for name in (aid.TAU, aid.LEAKAGE):
        assert _log_dev(res, name) == 0.0, (name, res.ci[name])
