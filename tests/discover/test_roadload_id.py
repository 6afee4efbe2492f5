"""Road load from the logged coasts of rig campaigns, through discovery's model (hhvalid.discover.roadload_id;
the coast physics is tested on synthetic coasts in tests/validate/test_coastdown.py)."""

from __future__ import annotations

import pytest

from hhvalid.discover import roadload_id as rid
from hhvalid.validate.coastdown import MIN_WINDOWS


@pytest.mark.slow
def test_independent_plant_without_coasts_says_so_instead_of_guessing():
    """The rig's JE05 cycles hold no declutched coast longer than an AMT shift neutral (≤ 0.7 s): the
    identification must report that F0/F2 are not identified, never a number from shift neutrals."""
    from hhvalid.discover.runner import CampaignModel
    from hhvalid.pipeline import prepare_campaign
    from hhvalid.rig.testing import cached_campaign

    cdir, _truth = cached_campaign(effects={"road_load_error": {}}, seed=0, plant="independent")
    model = CampaignModel(prepare_campaign(cdir))
    res = rid.identify_campaign(model, model.cycles)
    assert not res.usable and res.n_windows < MIN_WINDOWS and "declutched coast" in res.note


COAST_DOWN = {"cycles": 1, "rate_hz": 20, "coast_down": True}
#: the sample's hidden road load (scripts/make_sample_campaign.py): 8 % above F0 and F2 as stated
HIDDEN = {"road_load_error": {"f0_scale": 1.08, "f2_scale": 1.08}}


def _identify(effects: dict | None, seed: int, plant: str):
    from hhvalid.discover.runner import CampaignModel
    from hhvalid.pipeline import prepare_campaign
    from hhvalid.rig.testing import cached_campaign

    cdir, _truth = cached_campaign(effects=effects, seed=seed, plant=plant, **COAST_DOWN)
    model = CampaignModel(prepare_campaign(cdir))
    return rid.identify_campaign(model, model.cycles)


@pytest.mark.slow
@pytest.mark.parametrize("plant", ["shared", "independent"])
def test_the_dyno_coast_down_identifies_a_hidden_road_load_beyond_the_allowance(plant):
    """Round trip: 8 % hidden on F0 and F2; the coast-downs after the cycles give both scales back
    inside their intervals, and the intervals clear the model-form allowance (the gate's judge)."""
    from hhvalid.discover.acceptance import judge_interval

    res = _identify(HIDDEN, seed=0, plant=plant)
    assert res.usable and res.n_coast_downs == 2 and res.n_windows >= MIN_WINDOWS
    for p, ci, truth in ((rid.PARAMETERS[0], res.f0_ci, 1.08), (rid.PARAMETERS[1], res.f2_ci, 1.08)):
        assert ci[0] <= truth <= ci[1], (p, ci)
        verdict = judge_interval(p, ci, 1.0)
        assert verdict.excludes, (p, ci, verdict.margin, verdict.allowance)
    assert "dyno coast-down" in res.ci_method and "dyno coast-down" in res.source


@pytest.mark.slow
@pytest.mark.parametrize("plant", ["shared", "independent"])
def test_clean_coast_down_campaign_contains_the_stated_road_load(plant):
    """Clean control: coast-downs on a truck as stated; both intervals hold 1 and nothing is named."""
    from hhvalid.discover.acceptance import judge_interval

    res = _identify(None, seed=1, plant=plant)
    assert res.usable and res.n_coast_downs == 2
    for p, ci in ((rid.PARAMETERS[0], res.f0_ci), (rid.PARAMETERS[1], res.f2_ci)):
        assert ci[0] <= 1.0 <= ci[1], (p, ci)
        assert not judge_interval(p, ci, 1.0).excludes


@pytest.mark.slow
def test_the_coast_down_is_found_without_a_clutch_switch():
    """The independent truck's clutch switch "not available": neutral (current gear 0) alone opens it."""
    from hhvalid.discover.runner import CampaignModel
    from hhvalid.pipeline import prepare_campaign
    from hhvalid.rig.testing import cached_campaign

    cdir, _truth = cached_campaign(effects=HIDDEN, seed=0, plant="independent", clutch_switch=False, **COAST_DOWN)
    model = CampaignModel(prepare_campaign(cdir))
    res = rid.identify_campaign(model, model.cycles)
    assert res.usable and res.n_coast_downs == 2
    assert res.f0_ci[0] <= 1.08 <= res.f0_ci[1] and res.f2_ci[0] <= 1.08 <= res.f2_ci[1]


@pytest.mark.slow
def test_an_output_pto_idling_through_the_coast_down_is_not_road_load():
    """On the gearbox output the idling DDPM turns with the wheels; its drag (≈ 5 % of F0 on the hybrid
    session's coast-down) is taken out through its logged torque × shaft speed, so a clean truck stays clean."""
    from hhvalid.discover.runner import CampaignModel
    from hhvalid.pipeline import prepare_campaign
    from hhvalid.rig.testing import cached_campaign

    cdir, _truth = cached_campaign(seed=1, plant="independent", pto_position="gearbox_output", **COAST_DOWN)
    model = CampaignModel(prepare_campaign(cdir))
    hybrid = [c for c in model.cycles if c.configuration == "hybrid"]
    res = rid.identify_campaign(model, hybrid)
    assert res.usable and res.n_coast_downs == 1
    assert res.f0_ci[0] <= 1.0 <= res.f0_ci[1] and res.f2_ci[0] <= 1.0 <= res.f2_ci[1]
