"""DDPM leakage behind an isolation valve: the replay's valve rule, the valve-close estimate and its
truth on the independent plant, and clean controls of both plants (hhvalid.discover.valve_leak)."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from hhvalid import harness
from hhvalid.discover import accumulator_id as aid
from hhvalid.discover.acceptance import allowance
from hhvalid.discover.mechanisms.pump_leakage import VALVE_CLOSE_ROUTE
from hhvalid.discover.runner import start_vehicle
from hhvalid.discover.valve_leak import close_step_rms_pa, close_windows, valve_leak
from hhvalid.model.accumulator import simulate_gas
from hhvalid.model.ddpm import coefficients_for
from hhvalid.pipeline import prepare_campaign
from hhvalid.rig.testing import cached_campaign
from hhvalid.vehicle import load_vehicle

DELAY = "ddpm.isolation_valve_close_delay_s"
RATE_HZ = 10.0


def _valved_frame(vehicle, scale: float, seed: int) -> pd.DataFrame:
    """Charging strokes (4–8 s) with stops between them, the unit behind a 4 s isolation valve: the
    pressure is the model's accumulator under the stroke flow and the model's leak at ``scale`` while the
    valve is open, with 0.15 bar white sensor noise (the rig's HP transducer)."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, 1500.0, 1.0 / RATE_HZ)
    x = np.zeros(t.size)
    w = np.full(t.size, 150.0)
    start, sign = 20.0, -1.0
    while start < t[-1] - 40.0:
        length = rng.uniform(4.0, 8.0)
        x[(t >= start) & (t < start + length)] = sign * rng.uniform(0.2, 0.5)
        start += length + rng.uniform(15.0, 30.0)
        sign = -sign  # charge, then discharge: the pressure stays in the accumulator's range
    veh = vehicle.with_overrides({DELAY: 4.0})
    q = -x * vehicle.ddpm.displacement_m3_per_rev * w / (2.0 * math.pi)
    frame = pd.DataFrame({"pm_displacement_fraction": x, "pm_shaft_speed_rad_per_s": w}, index=pd.Index(t))
    inp = aid.logged_inputs("c", frame.assign(hp_pressure_pa=250e5), veh)
    assert inp is not None
    c = coefficients_for(veh)
    p = np.full(t.size, 250e5)
    for _ in range(3):  # the leak at the trace's own pressure (a few bar at most: converged far below noise)
        leak = np.where(inp.leak_active, scale * c[7] * np.clip(p - veh.ddpm.lp_pressure_pa, 0, None) ** c[8], 0)
        p, _, _ = simulate_gas(veh, t, q - leak, 250e5)
    return frame.assign(hp_pressure_pa=p + rng.normal(0.0, 0.15e5, t.size))


def test_replay_leaks_only_where_the_stated_valve_is_open():
    veh = load_vehicle("paper-truck")
    t = np.arange(0.0, 30.0, 0.5)
    x = np.where((t >= 5.0) & (t < 7.0), 0.4, 0.0)
    frame = pd.DataFrame({"hp_pressure_pa": np.full(t.size, 250e5), "pm_displacement_fraction": x,
                          "pm_shaft_speed_rad_per_s": np.full(t.size, 150.0)}, index=pd.Index(t))
    bare = aid.logged_inputs("c", frame, veh)
    valved = aid.logged_inputs("c", frame, veh.with_overrides({DELAY: 4.0}))
    assert bare is not None and valved is not None
    assert bare.leak_active.all()  # a bare Digital Displacement unit leaks through its poppets all along
    # behind the valve: from the first stroke (5 s) to 4 s after the last stroking sample (6.5 s)
    assert np.array_equal(np.flatnonzero(valved.leak_active), np.flatnonzero((t >= 5.0) & (t <= 10.5)))
    assert np.array_equal(aid.leakage_flow(valved, veh, 1.0) > 0, valved.leak_active)


@pytest.mark.parametrize("scale", [1.0, 30.0])
def test_valve_close_estimate_reads_a_known_leak(scale):
    # the model's own accumulator and leak law (no model form): the interval covers the scale it was made
    # with, and only the 30-fold leak is told from the stated one
    veh = load_vehicle("paper-truck").with_overrides({DELAY: 4.0})
    frames = [(f"c{i}", _valved_frame(veh, scale, seed=i)) for i in range(3)]
    res = valve_leak(frames, veh)
    assert res is not None and res.n_windows >= 40
    assert res.ci[0] <= scale <= res.ci[1], (res.scale, res.ci)
    assert res.excludes(res.stated) == (scale > 1.0)
    # the held-out metric falls at the true scale against the stated one where the leak is large
    rms_stated = close_step_rms_pa("c0", frames[0][1], veh)
    rms_true = close_step_rms_pa("c0", frames[0][1], veh.with_overrides({"ddpm.leakage_scale": scale}))
    assert (rms_true < 0.5 * rms_stated) == (scale > 1.0)


@pytest.mark.parametrize("scale", [1.0, 30.0])
def test_a_gas_that_relaxes_within_a_window_is_fitted_with_the_leak(scale):
    # τ = 80 s: the gas's cooling bends the pressure visibly over a 40 s window, the way a stopping leak
    # does; the shared relaxation times are fitted with the scale, so the interval still covers the scale
    # the frames were made with, and one of the two rates is the gas's (at constant volume the pressure
    # relaxes with the temperature, at the model's τ). Within 30 %: beside it the other slope is free,
    # near-linear (τ at its 5000 s bound) or at the fast bound, and trades with it (measured 101 s and 84 s)
    veh = load_vehicle("paper-truck").with_overrides({DELAY: 4.0, "accumulator.tau_s": 80.0})
    frames = [(f"c{i}", _valved_frame(veh, scale, seed=i)) for i in range(3)]
    res = valve_leak(frames, veh)
    assert res is not None
    assert res.ci[0] <= scale <= res.ci[1], (res.scale, res.ci)
    assert min(abs(np.log(t / 80.0)) for t in (res.tau_fast_s, res.tau_eff_s)) < np.log(1.3), res


def test_close_step_windows_do_not_depend_on_the_scale_under_test():
    # the held-out loop asks one cycle at many scales: its windows (level, cooling and φ) are the same at
    # every scale, and what the estimators read of the vehicle leaves out the scale and other sections
    from hhvalid.discover import valve_leak as vl

    veh = load_vehicle("paper-truck").with_overrides({DELAY: 4.0})
    frame = _valved_frame(veh, 10.0, seed=0)
    parts = vl.close_step_parts("c", frame, veh)
    for s in (1.0, 5.0, 10.0):
        assert vl.rms_along_pa(parts, s) == close_step_rms_pa("c", frame, veh.with_overrides({vl.LEAKAGE: s}))
    assert vl.reads_key(veh.with_overrides({vl.LEAKAGE: 5.0, "road_load.f0_scale": 1.1})) == vl.reads_key(veh)
    assert vl.reads_key(veh.with_overrides({"accumulator.tau_s": 80.0})) != vl.reads_key(veh)


def test_discovery_reuses_the_close_step_estimate_across_other_overrides():
    # the pooled estimate is computed once per cycles and gas: another mechanism's override and the scale
    # under test are served from the campaign model, with the stated scale the one under test
    from hhvalid.discover.mechanisms.pump_leakage import valve_close_estimate
    from hhvalid.discover.runner import CampaignModel

    cdir, _ = cached_campaign(effects={}, seed=0, plant="independent")
    model = CampaignModel(prepare_campaign(cdir))
    first = valve_close_estimate(model, {}, model.cycles)
    other = valve_close_estimate(model, {"road_load.f0_scale": 1.1, "ddpm.leakage_scale": 5.0}, model.cycles)
    assert first is not None and other is not None and len(model.valve_fits) == 1
    assert (other.scale, other.ci, other.stated) == (first.scale, first.ci, 5.0)
    hot = valve_close_estimate(model, {"accumulator.tau_s": 80.0}, model.cycles)
    assert hot is not None and len(model.valve_fits) == 2 and hot.scale != first.scale


def test_no_valve_no_close_windows():
    veh = load_vehicle("paper-truck")
    frame = _valved_frame(veh.with_overrides({DELAY: 4.0}), 1.0, seed=0)
    assert close_windows("c", frame, veh) == []
    assert valve_leak([("c", frame)], veh) is None


def _campaign(effects: dict, seed: int, plant: str = "independent"):
    cdir, truth = cached_campaign(effects=effects, seed=seed, **({} if plant == "shared" else {"plant": plant}))
    prep = prepare_campaign(cdir)
    veh = start_vehicle(prep, "hybrid", None)
    cycles = [(c.key, c.frame) for c in prep.usable_cycles() if c.configuration == "hybrid"]
    return veh, cycles, truth


def test_independent_truck_states_its_valve_and_its_leak_is_read_at_the_closes():
    # pump leakage 30 × the plant's nominal law (mid-range of PHYSICAL_RANGES' 8–60), seed 0
    veh, cycles, truth = _campaign({"pump_leakage": {"k": 30.0}}, seed=0)
    assert veh.ddpm.isolation_valve_close_delay_s == 4.0  # stated data in the campaign's vehicle file
    res = valve_leak(cycles, veh)
    assert res is not None
    # the truth in the model's law where the estimate reads it: both laws at the logged operating points
    # of its own close windows, with its weights (not the hidden k itself); the open-idle time's mean and
    # the whole open time's (strokes included, the plant's speed term higher) bracket it
    s_idle = harness.model_leakage_scale_at_closes(truth, veh, res)
    s_open = harness.model_leakage_scale(truth, veh, "open")
    assert s_idle is not None and s_open is not None and s_idle < s_open < 30.0
    # the window weights follow the projection of each window's level and two cooling slopes, so the
    # weighted truth leans to the long windows: 24.4 against the plain open-idle mean's 23.4
    assert s_idle == pytest.approx(harness.model_leakage_scale(truth, veh, "idle"), rel=0.05)
    # found beyond the stated scale and the model-form allowance (the gate discovery applies) ...
    assert math.log(res.ci[0] / res.stated) > allowance(aid.LEAKAGE, VALVE_CLOSE_ROUTE)[0], res.ci
    # ... and within 30 % of that truth: the plant's gas is not one τ and its leak not the model's law;
    # measured here 23.6 [21.6, 25.6] for 24.4 (the statistical interval, white sensor noise, ±9 %), so a
    # 30 % miss is a broken estimator, not that noise
    assert abs(math.log(res.scale / s_idle)) < math.log(1.3), (res.scale, s_idle)


def test_a_leak_near_the_detectable_limit_is_read_at_the_closes():
    # pump leakage 10 × the plant's nominal law (near the low end of PHYSICAL_RANGES' 8–60), seed 1: the
    # statistical interval covers the truth where the estimate reads it and the reported one (widened by
    # the model-form allowance) still lies above the stated scale
    veh, cycles, truth = _campaign({"pump_leakage": {"k": 10.0}}, seed=1)
    res = valve_leak(cycles, veh)
    assert res is not None
    s_idle = harness.model_leakage_scale_at_closes(truth, veh, res)
    assert s_idle is not None and res.ci[0] <= s_idle <= res.ci[1], (res.scale, res.ci, s_idle)
    assert math.log(res.ci[0] / res.stated) > allowance(aid.LEAKAGE, VALVE_CLOSE_ROUTE)[0], res.ci


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_clean_independent_truck_blames_no_leak(seed):
    # clean control: the valve-close interval holds the stated scale once widened by the allowance
    veh, cycles, _ = _campaign({}, seed=seed)
    res = valve_leak(cycles, veh)
    assert res is not None and res.n_windows >= 20
    assert res.ci[0] <= res.stated * math.exp(allowance(aid.LEAKAGE, VALVE_CLOSE_ROUTE)[0]), (res.scale, res.ci)


def test_clean_shared_truck_has_no_valve_and_keeps_its_rule():
    # the existing plant states no valve: no close estimate; its replay keeps the always-on rule
    veh, cycles, _ = _campaign({}, seed=0, plant="shared")
    assert veh.ddpm.isolation_valve_close_delay_s is None
    assert valve_leak(cycles, veh) is None
    inp = aid.logged_inputs(*cycles[0], veh)
    assert inp is not None and inp.leak_active.all()
