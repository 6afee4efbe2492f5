"""A clean rig cycle and the quasi-static model agree: the model's errors against the rig are small and
honest (the rig has its own driver, shift transients, clutch slip and engine inertia)."""

from __future__ import annotations

import numpy as np
import pytest

from hhvalid.cycles import load_cycle
from hhvalid.model.simulate import simulate
from hhvalid.model.variants import apply_variant
from hhvalid.rig import plant, session
from hhvalid.rig.truck import build_truck
from hhvalid.vehicle import load_vehicle


@pytest.mark.parametrize("configuration, variant", [("baseline", "baseline"), ("hybrid", "hybrid-improved")])
def test_clean_rig_cycle_and_model_agree_on_fuel(configuration, variant):
    veh = apply_variant(load_vehicle("paper-truck"), variant)
    truck = build_truck(veh, configuration, logger_power_w=0.0)  # the model carries no logger either
    run = session.run_session(truck, load_cycle("je05-midtown"), 1, 0.005, np.random.default_rng(1))
    c = session.cycle_truth(run, veh.engine.fuel_density_kg_per_m3)[1]
    sel = (run.time_s >= c["t_start_s"]) & (run.time_s <= c["t_end_s"])
    t = run.time_s[sel][::20] - c["t_start_s"]            # the rig's roller speed at 10 Hz
    v = run.states[sel, plant.O_V][::20]
    res = simulate(veh, t, v, initial_pressure_pa=c["pressure_start_pa"] if configuration == "hybrid" else None)
    s = res.summary
    # the paper's improved model was within 1.6 % (diesel) and 2.1 % (hybrid) of its truck; a few
    # percent is what a quasi-static model owes a forward-facing truck
    assert s["fuel_kg"] == pytest.approx(c["fuel_kg"], rel=0.04)
    assert abs(s["n_downshifts"] - c["n_downshifts"]) <= 2   # same shift map on the same speed
    if configuration == "hybrid":
        # the rig loses regeneration while a braking downshift is in neutral; the paper's model was 10 % high
        assert s["acc_delivered_j"] == pytest.approx(c["acc_delivered_j"], rel=0.2)
        assert c["acc_delivered_j"] > 0.8e6
