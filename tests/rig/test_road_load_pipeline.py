"""A road-load error hidden in a rig campaign, seen through the real ingest path: the manifest states the
nominal dyno, ``prep.vehicle`` carries it unscaled, and the model with ``road_load.f0_scale``/``f2_scale``
set to the rig's truth pays the same extra fuel per cycle as the rig's truck did."""

from __future__ import annotations

import numpy as np
import pytest

from hhvalid.pipeline import prepare_campaign
from hhvalid.validate.simulation import cycle_vehicle, simulate_cycle

EFFECT = {"road_load_error": {}}  # the rig's documented default: F0 and F2 × 1.10


@pytest.fixture(scope="module")
def preps(rig_campaign, ingest_cache):
    out = {}
    for name, eff in (("clean", None), ("road_load", EFFECT)):
        folder, truth = rig_campaign(eff)
        out[name] = (prepare_campaign(folder, cache_dir=ingest_cache / folder.name), truth)
    return out


def _true_fuel_kg(truth: dict, session: str, index: int) -> float:
    c = next(c for c in truth["sessions"][session]["cycles"] if c["index"] == index)
    return c["fuel_kg"] - c["logger_fuel_kg"]  # the pipeline's measured fuel is logger-corrected


def test_the_effect_is_hidden_from_the_pipeline(preps):
    prep, truth = preps["road_load"]
    clean, _ = preps["clean"]
    rl = prep.vehicle.road_load
    assert (rl.f0_n, rl.f2_n_per_m2_per_s2) == (clean.vehicle.road_load.f0_n,
                                                 clean.vehicle.road_load.f2_n_per_m2_per_s2)
    assert (rl.f0_n, rl.f2_n_per_m2_per_s2) == (prep.manifest.dyno.f0_n, prep.manifest.dyno.f2_n_per_m2_per_s2)
    assert (rl.f0_scale, rl.f2_scale) == (1.0, 1.0)
    assert truth["vehicle_truth"]["road_load.f0_scale"] == pytest.approx(1.10)
    assert truth["vehicle_truth"]["road_load.f2_scale"] == pytest.approx(1.10)


def test_model_with_the_true_scales_pays_the_rigs_extra_fuel(preps):
    prep, truth = preps["road_load"]
    _, truth0 = preps["clean"]
    scales = {p: truth["vehicle_truth"][p] for p in ("road_load.f0_scale", "road_load.f2_scale")}
    d_rig, d_model = [], []
    for c in prep.usable_cycles():
        veh = cycle_vehicle(prep, c.configuration)
        nominal = simulate_cycle(veh, c).summary.fuel_kg
        scaled = simulate_cycle(veh.with_overrides(scales), c).summary.fuel_kg
        d_model.append(scaled - nominal)
        d_rig.append(_true_fuel_kg(truth, c.session_id, c.index) - _true_fuel_kg(truth0, c.session_id, c.index))
    d_rig_g, d_model_g = 1e3 * np.array(d_rig), 1e3 * np.array(d_model)
    assert len(d_rig_g) >= 4
    # ≈ 8.5 g a cycle: ΔE_wheel ≈ 181 kJ over JE05 midtown through η_driveline · Willans · LHV, less
    # the ≈ 15 % a larger road load saves in friction braking (tests/rig/test_model_agreement.py)
    assert np.all((d_rig_g > 7.0) & (d_rig_g < 10.0)), d_rig_g
    # per cycle the model's gear choice flips on an acceleration or two when the load changes (≤ 1 g);
    # on the mean of the cycles the two agree within 8 %
    assert np.all(np.abs(d_model_g - d_rig_g) < 1.5), (d_model_g, d_rig_g)
    assert d_model_g.mean() == pytest.approx(d_rig_g.mean(), rel=0.08)
