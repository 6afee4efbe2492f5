"""The shift schedule identified from the logged gear (hhvalid.discover.gear_id, gear_campaign): pure functions on synthetic
traces, a round trip through the model with known schedules, both rig plants with ``gear_strategy`` hidden
(the truck runs the ``initial`` braking rule) and their clean controls.

Plant truths (read from the plants' code, not used by the identifier): both plants' ``initial`` braking
rule shifts down as soon as the lower gear's input speed is below the stated up-shift speed (shared plant:
the model's binary map, hhvalid/rig/plant.py; independent: loop.py ``_target_gear``); ``realistic`` below the
stated braking down-shift speed. Clean controls use seeds 3 and 4, which the allowance
(``ALLOWANCE_RAD_PER_S``, measured on seeds 0–2) did not see.
"""

from __future__ import annotations

import numpy as np
import pytest

from hhvalid import harness
from hhvalid.cycles import load_cycle
from hhvalid.discover import gear_campaign as GC
from hhvalid.discover import gear_id as G
from hhvalid.discover.runner import CampaignModel
from hhvalid.model import apply_variant, simulate
from hhvalid.model.gearbox import shift_schedule, total_ratios
from hhvalid.pipeline import prepare_campaign
from hhvalid.vehicle import load_vehicle

HIDDEN = {"gear_strategy": {"strategy": "initial"}}


# -- pure functions ---------------------------------------------------------------------------------

def _ramp_trace():
    """A 3 → 0 → 2 downshift while braking at 1 m/s² and a 1 → 2 upshift while accelerating, 10 Hz."""
    t = np.arange(0.0, 20.0, 0.1)
    v = np.where(t < 10.0, 10.0 - 1.0 * t, 0.5 * (t - 10.0))
    v = np.maximum(v, 0.0) + 0.0
    gear = np.full(t.size, 3.0)
    gear[(t >= 5.0) & (t < 5.5)] = 0.0  # neutral onset at 5.0 s
    gear[t >= 5.5] = 2.0
    gear[t >= 9.5] = 1.0  # a direct 2 → 1 at 0.5 m/s, just before the stop at 10 s
    gear[t >= 14.0] = 2.0  # direct change while accelerating at 0.5 m/s²
    return t, v, gear


def test_shift_back_dated_by_ramp_down_and_half_a_step():
    t, v, gear = _ramp_trace()
    ratios = np.array([20.0, 12.0, 8.0])
    force = G.wheel_force_n(t, v, 1000.0, 0.0, 0.0, 0.0)
    brake = np.where(t < 10.0, 1.0, 0.0)
    ev = G.shifts_of("c", t, gear, v, ratios, 0.5, 10.0, force, shift_time_s=0.8, brake=brake)
    down = [e for e in ev if not e.up]
    up = [e for e in ev if e.up]
    assert [(e.gear_from, e.gear_to) for e in down] == [(3, 2), (2, 1)]
    # onset 5.0 s − 0.25·0.8 s ramp-down − 0.05 s half step = 4.75 s; v there 5.25 m/s
    assert down[0].time_s == pytest.approx(4.75)
    assert down[0].speed_from_rad_per_s == pytest.approx(5.25 * 8.0 / 0.5)
    assert down[0].speed_to_rad_per_s == pytest.approx(5.25 * 12.0 / 0.5)
    assert down[0].context == "braking"
    assert [(e.gear_from, e.gear_to, e.context) for e in up] == [(1, 2, "driving")]


def test_contexts_without_brake_switch_and_declutched_shift():
    t, v, gear = _ramp_trace()
    ratios = np.array([20.0, 12.0, 8.0])
    force = G.wheel_force_n(t, v, 1000.0, 0.0, 0.0, 0.0)
    # a brake switch never available is no signal: a decelerating shift is then "braking"
    ev = G.shifts_of("c", t, gear, v, ratios, 0.5, 10.0, force, shift_time_s=0.8, brake=np.full(t.size, np.nan))
    assert [e.context for e in ev if not e.up] == ["braking", "braking"]
    # switch logged and off: the engine's drag decelerates the truck, a coasting downshift
    ev = G.shifts_of("c", t, gear, v, ratios, 0.5, 10.0, force, shift_time_s=0.8, brake=np.zeros(t.size))
    assert [e.context for e in ev if not e.up] == ["coasting", "coasting"]
    # the pedal pressed after the back-dated decision but before the neutral: what the braking rule reacted to
    ev = G.shifts_of("c", t, gear, v, ratios, 0.5, 10.0, force, shift_time_s=0.8, brake=(t >= 4.9).astype(float))
    assert [e.context for e in ev if not e.up][0] == "braking"
    # an old-gear speed below idle cannot be clutched in: a pre-selection, counted but not used
    ev = G.shifts_of("c", t, gear, v, ratios, 0.5, 100.0, force, shift_time_s=0.8)
    assert all(e.declutched for e in ev if not e.up)


def test_cluster_mean_student_t_over_clusters():
    x = [100.0, 102.0, 104.0, 106.0]
    c = ["a", "a", "b", "b"]
    e = G.cluster_mean(x, c)
    # cluster sums of deviations: −4, +4; CR1 var = 2/1·32/16 = 4; t(1) 97.5 % = 12.706
    assert e.value == pytest.approx(103.0)
    assert e.ci[1] - e.value == pytest.approx(12.706 * 2.0, rel=1e-3)
    assert not G.cluster_mean(x, ["a"] * 4).identified  # one cluster: no between-cluster spread
    assert not G.cluster_mean(x[:2], c[:2]).identified
    wider = G.cluster_mean(x, c, u_shared=5.0)
    assert wider.ci[1] - wider.value == pytest.approx(np.hypot(12.706 * 2.0, 1.96 * 5.0), rel=1e-3)


def _event(w_from: float, w_to: float, cluster: str = "a") -> G.ShiftEvent:
    return G.ShiftEvent(cluster, 0.0, False, "braking", 3, 2, w_from, w_to, 5.0, -1.0)


def test_braking_form_is_the_tighter_one():
    # a threshold at 90 rad/s over gear steps of 1.3–1.7: old-gear speeds tight, new-gear speeds spread
    thr = [_event(90.0 + d, (90.0 + d) * s) for d, s in ((0, 1.3), (1, 1.5), (-1, 1.7), (0.5, 1.6))]
    assert G.braking_form(thr) == "threshold"
    tgt = [_event(s_to / s, s_to) for s_to, s in ((190.0, 1.3), (191.0, 1.5), (189.0, 1.7), (190.5, 1.6))]
    assert G.braking_form(tgt) == "target"
    assert G.braking_form(thr[:2]) is None


def test_gear_agreement_bridges_the_neutral():
    t = np.arange(0.0, 10.0, 1.0)
    v = np.full(t.size, 5.0)
    logged = np.array([2, 2, 0, 3, 3, 3, 3, 3, 3, 3], float)
    model = np.array([2, 3, 3, 3, 3, 3, 3, 3, 3, 2], float)
    agree, moving = G.gear_agreement(t, logged, model, v)
    # the neutral at 2 s reads as gear 2 (the gear before it): disagreements at 1, 2 and 9 s
    assert moving == pytest.approx(10.0) and agree == pytest.approx(7.0)


# -- round trip through the model ---------------------------------------------------------------------

def _model_cycles(vehicle, scales=(0.94, 1.0, 1.06)):
    """The model's own gear on je05-midtown at a few speed scales (one cluster each), on a 0.1 s raster
    (the discovery raster: the 1 Hz cycle's speed falls ~0.9 m/s per step while braking)."""
    cyc = load_cycle("je05-midtown")
    t = np.arange(0.0, float(cyc.time_s[-1]), 0.1)
    out = []
    for k, s in enumerate(scales):
        v = np.interp(t, cyc.time_s, cyc.speed_m_per_s) * s
        res = simulate(vehicle, t, v)
        out.append((f"scale{k}", res.series.index.to_numpy(float), res.series["gear"].to_numpy(float),
                    res.series["vehicle_speed_m_per_s"].to_numpy(float)))
    return out


def _identify_model(vehicle):
    d, rl = vehicle.driveline, vehicle.road_load
    m_eff = vehicle.mass.test_mass_kg + vehicle.mass.wheel_inertia_kg_m2 / d.wheel_radius_m**2
    events = []
    for key, t, g, v in _model_cycles(vehicle):
        f = G.wheel_force_n(t, v, m_eff, rl.f0_n, rl.f1_n_per_m_per_s, rl.f2_n_per_m2_per_s2)
        # the model's gear changes at the decision itself: no ramp-down to back-date
        events += G.shifts_of(key, t, g, v, total_ratios(vehicle), d.wheel_radius_m,
                              vehicle.engine.idle_speed_rad_per_s, f, shift_time_s=d.shift_time_s,
                              ramp_down_share=0.0)
    return G.identify_schedule(events, [], shift_schedule(vehicle), vehicle.engine.max_speed_rad_per_s)


def test_round_trip_threshold_schedule():
    veh = apply_variant(load_vehicle("paper-truck"), "baseline").with_overrides({
        G.PARAM_UP: 175.0, G.PARAM_BRAKE: 95.0})
    sid = _identify_model(veh)
    assert sid.form == "threshold"
    for p, true in ((G.PARAM_UP, 175.0), (G.PARAM_BRAKE, 95.0)):
        e = sid.estimates[p]
        assert e.identified and e.ci[0] <= true <= e.ci[1], (p, e)


def test_round_trip_target_schedule():
    veh = apply_variant(load_vehicle("paper-truck"), "baseline").with_overrides({
        G.PARAM_UP: 180.0, G.PARAM_BRAKE: 400.0, G.PARAM_BRAKE_TO: 165.0})
    sid = _identify_model(veh)
    assert sid.form == "target"
    e = sid.estimates[G.PARAM_BRAKE_TO]
    assert e.identified and e.ci[0] <= 165.0 <= e.ci[1], e
    assert sid.values()[G.PARAM_BRAKE] == veh.engine.max_speed_rad_per_s  # the target rule: any speed


# -- the rig plants -------------------------------------------------------------------------------------

def _identified(plant: str, seed: int, effects: dict, tmp_cache):
    folder, _truth = harness.campaign(harness.Case(plant, seed, effects))
    prep = prepare_campaign(folder, cache_dir=tmp_cache / folder.name)
    model = CampaignModel(prep, None)
    return model, GC.identify_cycles(model.cycles, lambda c: model.vehicle_for(c, {}))


@pytest.fixture(scope="module")
def tmp_cache(tmp_path_factory):
    return tmp_path_factory.mktemp("gear-id-ingest")


@pytest.mark.parametrize("plant,seed", [("independent", 0), ("independent", 1), ("shared", 0)])
def test_hidden_initial_rule_identified(plant, seed, tmp_cache):
    model, sid = _identified(plant, seed, HIDDEN, tmp_cache)
    stated = model.vehicle_for(model.cycles[0], {}).driveline
    assert sid.form == "target"
    # the plants' initial rule: down once the lower gear is below the stated up-shift speed
    e = sid.estimates[G.PARAM_BRAKE_TO]
    assert e.ci[0] <= stated.upshift_engine_speed_rad_per_s <= e.ci[1], e
    assert G.PARAM_BRAKE in G.rejected(sid, G.ALLOWANCE_RAD_PER_S)
    folds = GC.session_folds(model, model.cycles, allowance=G.ALLOWANCE_RAD_PER_S)
    assert len(folds) == 2 and all(f.gain > 0 for f in folds), [(f.held, f.before, f.after) for f in folds]


@pytest.mark.parametrize("plant,seed", [("independent", 3), ("independent", 4), ("shared", 3)])
def test_clean_control_rejects_nothing(plant, seed, tmp_cache):
    model, sid = _identified(plant, seed, {}, tmp_cache)
    stated = model.vehicle_for(model.cycles[0], {}).driveline
    assert sid.form == "threshold"
    e = sid.estimates[G.PARAM_BRAKE]
    assert e.ci[0] <= stated.braking_downshift_engine_speed_rad_per_s <= e.ci[1], e
    assert G.rejected(sid, G.ALLOWANCE_RAD_PER_S) == []
    assert sid.lowest_braking_gear == 1


# -- what the model is extended with ------------------------------------------------------------------

def _braking_shifts(w_from, w_to, n_clusters=3):
    """Braking downshifts 3 → 2 (speeds as given) and driving upshifts at the stated 188.5 rad/s."""
    ev = []
    for k in range(n_clusters):
        for i, (a, b) in enumerate(zip(w_from, w_to)):
            d = 0.3 * ((i + k) % 3 - 1)  # a small shift-to-shift scatter
            ev.append(G.ShiftEvent(f"c{k}", 10.0 * i, False, "braking", 3, 2, a + d, b + d, 4.0, -0.8))
            ev.append(G.ShiftEvent(f"c{k}", 10.0 * i + 5, True, "driving", 1, 2, 188.5 + d, 110.0, 3.0, 0.5))
    return ev


@pytest.fixture(scope="module")
def truck():
    return load_vehicle("paper-truck")  # stated: up 188.5, braking threshold 83.8 rad/s, realistic


def test_stated_schedule_held_extends_nothing(truck):
    sid = G.identify_schedule(_braking_shifts([83.8, 84.0, 83.6], [130.0, 140.0, 150.0]), [],
                              shift_schedule(truck), truck.engine.max_speed_rad_per_s)
    assert sid.form == "threshold" and G.rejected(sid) == []
    assert G.fitted_overrides(sid, truck) == {}


def test_a_preset_the_shifts_do_not_reject_is_said_as_the_preset(truck):
    # the initial rule: new-gear speeds at the stated up-shift speed, old-gear speeds spread over gear steps
    sid = G.identify_schedule(_braking_shifts([110.0, 125.0, 140.0], [188.0, 188.5, 189.0]), [],
                              shift_schedule(truck), truck.engine.max_speed_rad_per_s)
    assert sid.form == "target" and G.PARAM_BRAKE in G.rejected(sid)
    assert G.fitted_overrides(sid, truck) == {"driveline.gear_strategy": "initial"}


def test_a_schedule_no_preset_explains_is_fitted(truck):
    # a braking threshold at 110 rad/s: neither the stated 83.8 nor the initial target explains it
    sid = G.identify_schedule(_braking_shifts([110.0, 110.2, 109.8], [160.0, 170.0, 180.0]), [],
                              shift_schedule(truck), truck.engine.max_speed_rad_per_s)
    ov = G.fitted_overrides(sid, truck)
    assert ov["driveline.gear_strategy"] == "realistic"  # the values as given, no preset over them
    assert ov[G.PARAM_BRAKE] == pytest.approx(110.0, abs=0.5)
    assert ov[G.PARAM_BRAKE_TO] is None and ov[G.PARAM_UP] == truck.driveline.upshift_engine_speed_rad_per_s
    veh = truck.with_overrides(ov)  # a valid vehicle whose schedule is the fitted one
    assert shift_schedule(veh).braking_downshift_rad_per_s == pytest.approx(110.0, abs=0.5)


def test_the_mechanism_names_the_hidden_rule_and_not_the_clean_one(tmp_cache):
    from hhvalid.discover.mechanisms import CATALOGUE

    m = CATALOGUE["gear_strategy"]
    for effects, named in ((HIDDEN, True), ({}, False)):
        model, _sid = _identified("independent", 0, effects, tmp_cache)
        s = m.screen(model, {}, model.relevant_for(m), np.random.default_rng(0))
        assert (s.p_value < 0.05 and s.sign_ok) is named, (s.p_value, s.evidence.get("folds"))
        if named:
            assert s.alternative == {"driveline.gear_strategy": "initial"}
            assert all(f["gain"] > 0 for f in s.evidence["folds"])


def test_the_papers_first_model_is_corrected_on_the_independent_truck(tmp_cache):
    # from hybrid-initial (the preset on the hybrid cycles only) the clean truck's shifts reject the initial
    # braking target; each hybrid cycle held out is judged with the schedule fitted on the baseline session
    from hhvalid.discover.mechanisms import CATALOGUE

    m = CATALOGUE["gear_strategy"]
    folder, _truth = harness.campaign(harness.Case("independent", 0, {}))
    model = CampaignModel(prepare_campaign(folder, cache_dir=tmp_cache / folder.name), "hybrid-initial")
    s = m.screen(model, {}, model.relevant_for(m), np.random.default_rng(0))
    assert s.p_value < 0.05 and s.sign_ok, (s.p_value, s.evidence.get("folds"))
    assert s.alternative == {"driveline.gear_strategy": "realistic"}
    assert all(f["gain"] > 0 and not set(f["held_out"]) & {"baseline-1#1", "baseline-1#2"}
               for f in s.evidence["folds"])
