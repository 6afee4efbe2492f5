"""The fuel per downshift's model-form allowance: measured by model_form.clean_deviations with the estimator
discovery gates on (downshift_id.identify on the calibration cycles), and the gate it feeds on both rig plants.

Campaigns are the detection harness's (warm-up + 2 cycles + dyno coast-down, the cases the allowance in
hhvalid/data/model_form_allowance.toml was measured on), built once under the harness cache."""

from __future__ import annotations

import pytest

from hhvalid import harness
from hhvalid.discover import downshift_id as did
from hhvalid.discover.acceptance import allowance, judge_interval
from hhvalid.discover.model_form import clean_deviations
from hhvalid.discover.runner import CampaignModel
from hhvalid.pipeline import prepare_campaign, split_cycles

KW = {"cycles": 2, "coast_down": True}
#: the study's missed amplitude (issue 12's power study: independent/seed2, 0.349 g over the stated value),
#: rounded: the smaller one of the physical range 0.3–1.5 g (harness.PHYSICAL_RANGES)
EXTRA_G = 0.35


@pytest.fixture(autouse=True)
def _outputs_in_tmp(tmp_path, monkeypatch):
    monkeypatch.setenv("HHVALID_CACHE", str(tmp_path / "cache"))


def _gated(plant: str, seed: int, effects: dict):
    folder, truth = harness.campaign(harness.Case(plant, seed, effects, KW))
    prep = prepare_campaign(folder)
    model = CampaignModel(prep, None)
    cal, _held = split_cycles(model.cycles)
    ident = did.identify(model, cal, {})
    stated = float(model.value(did.PARAMETER, {}))
    return prep, ident, stated, float(harness.model_vehicle_truth(truth)[did.PARAMETER])


def test_the_shipped_downshift_allowance_is_measured_not_the_fallback():
    a, source = allowance(did.PARAMETER)
    assert "model_form_allowance.toml" in source
    # measured over the 14 clean campaigns (seeds 0–6, both plants): the largest |estimate − stated| is the
    # shared plant's, 0.077 g (seed 4); the fallback was 0.23 g from a one-sided window excess
    assert 0.0 < a < 0.1


@pytest.mark.slow
def test_the_clean_deviation_is_the_gated_estimate_and_within_the_allowance():
    prep, ident, stated, _true = _gated("independent", 0, {})
    dev = clean_deviations(prep)["parameters"][did.PARAMETER]
    assert dev == pytest.approx(abs(ident.fuel_g - stated), rel=1e-9)
    assert dev <= allowance(did.PARAMETER)[0]


@pytest.mark.slow
@pytest.mark.parametrize("plant", harness.PLANTS)
def test_clean_control_the_reported_interval_holds_the_stated_fuel(plant):
    _prep, ident, stated, true_g = _gated(plant, 7, {})
    v = judge_interval(did.PARAMETER, ident.ci_g, stated)
    assert true_g == stated and v.margin <= 0.0, (ident, v)


@pytest.mark.slow
@pytest.mark.parametrize("plant", harness.PLANTS)
def test_a_hidden_downshift_fuel_is_excluded_from_the_stated_and_its_truth_inside(plant):
    _prep, ident, stated, true_g = _gated(plant, 2, {"downshift_fuelling": {"fuel_g": EXTRA_G}})
    v = judge_interval(did.PARAMETER, ident.ci_g, stated)
    assert true_g == pytest.approx(stated + EXTRA_G)
    assert v.margin > 0.0, (ident, v)
    assert v.ci[0] <= true_g <= v.ci[1], (ident, v)
