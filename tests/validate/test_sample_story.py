"""The committed sample campaign tells the paper's validation story (end to end, real ingest path).

Paper (doi 10.1177/09544070211026196): the first model (``hybrid-initial``: gear strategy that
downshifts as soon as braking is requested, no downshift fuelling, motoring declutched) over-predicts
the improvement; the improved model has small errors (diesel +1.6 %, hybrid +2.1 %, accumulator
energy +10 %; a reference, not a number to tune to).
"""

from pathlib import Path

import pytest

from hhvalid.pipeline import prepare_campaign
from hhvalid.validate import validate_campaign

SAMPLE = Path(__file__).resolve().parents[2] / "raw_logs" / "sample-je05-midtown"

pytestmark = [pytest.mark.slow,
              pytest.mark.skipif(not (SAMPLE / "campaign.toml").is_file(), reason="sample campaign not shipped")]


@pytest.fixture(scope="module")
def sample(ingest_cache):
    prep = prepare_campaign(SAMPLE, cache_dir=ingest_cache / SAMPLE.name)
    return {v: validate_campaign(prep, variant=v, sensitivity=v == "hybrid-improved").to_json()
            for v in ("hybrid-initial", "hybrid-improved")}


def test_initial_model_over_predicts_the_improvement(sample):
    ini, imp = sample["hybrid-initial"]["improvement"], sample["hybrid-improved"]["improvement"]
    assert ini["model_pct"] > ini["test_pct"]
    assert ini["model_pct"] > imp["model_pct"]
    assert ini["test_pct"] == pytest.approx(imp["test_pct"])  # the test side does not depend on the model


def test_improved_model_has_small_errors(sample):
    j = sample["hybrid-improved"]
    for cfg in ("baseline", "hybrid"):
        c = j["configurations"][cfg]
        assert c["n_cycles"] == 3
        # a quasi-static model against a forward rig: a few per cent (paper: +1.6 % and +2.1 %)
        assert abs(c["error_pct"]) < 3.0, (cfg, c["error_pct"])
        assert c["u_val_pct"] > 0
    assert abs(j["accumulator_energy"]["error_pct"]) < 20.0  # paper: +10 %
    assert 5.5 < j["configurations"]["baseline"]["test_km_per_l"] < 6.6  # paper's test: 6.05 km/l
    assert 6.8 < j["configurations"]["hybrid"]["test_km_per_l"] < 8.2  # paper's test: 7.47 km/l
