"""Road load decided from the logged dyno coast-downs before the closed-loop rounds (discover/roadload_first.py).

Campaigns: small cached rig campaigns (warm-up + 1–2 cycles per session, 20 Hz) whose sessions end with the
test plan's dyno coast-down (``coast_down=True``); the truth comes from the rig's truth file.
"""

from __future__ import annotations

import pytest

from hhvalid.discover import roadload_first, roadload_id

#: the hidden road load of tests/discover/test_roadload_id.py (the sample's order: 8 % on F0 and F2)
HIDDEN = {"road_load_error": {"f0_scale": 1.08, "f2_scale": 1.08}}
#: two cycles per session: the closed-loop rounds can fit downshift fuelling on cycle fuel (leave one out)
TWO_CYCLES = {"cycles": 2, "rate_hz": 20, "coast_down": True}
#: the coast-down campaigns of test_roadload_id.py (cached there too)
ONE_CYCLE = {"cycles": 1, "rate_hz": 20, "coast_down": True}


def _model(effects: dict | None, seed: int, from_variant: str | None = "hybrid-initial", **kw):
    from hhvalid.discover.runner import CampaignModel
    from hhvalid.pipeline import prepare_campaign
    from hhvalid.rig.testing import cached_campaign

    cdir, truth = cached_campaign(effects=effects, seed=seed, **kw)
    return CampaignModel(prepare_campaign(cdir), from_variant), truth


@pytest.mark.slow
def test_road_load_enters_the_model_before_the_first_closed_loop_round(monkeypatch):
    """From the paper's first model (no downshift fuelling, whose closed-loop fit on cycle fuel would take
    the road load's fuel): the coast-down road load is decided first, the first round already screens
    with it, it is named with the truth inside, and its gain is measured on the held-out coasts."""
    from hhvalid.discover import engine

    model, truth = _model(HIDDEN, 0, **TWO_CYCLES)
    first_round: list[dict] = []
    screen = engine._screen

    def recording(m, mdl, overrides, rng):
        if not first_round:
            first_round.append(dict(overrides))
        return screen(m, mdl, overrides, rng)

    monkeypatch.setattr(engine, "_screen", recording)
    j = engine.discover_campaign(model.prep, from_variant="hybrid-initial").to_json()
    assert set(first_round[0]) == set(roadload_id.PARAMETERS), first_round[0]
    rl = next(f for f in j["findings"] if f["mechanism"] == "road_load_error")
    assert rl["gain"]["metric_key"] == roadload_first.COAST_METRIC
    assert rl["gain"]["after"] < rl["gain"]["before"]
    assert rl["gain"]["loco"]["by"] == "session" and len(rl["gain"]["loco"]["folds"]) >= 2
    for p in rl["parameters"]:
        assert roadload_first.ROUTE in p["ci_method"], p["ci_method"]
        lo, hi = p["ci"]
        assert lo <= truth["vehicle_truth"][p["name"]] <= hi, (p["name"], lo, hi)
        assert p["interval"]["excludes_stated"]


@pytest.mark.slow
def test_clean_coast_down_campaign_rejects_the_road_load_on_the_direct_route():
    """Clean control: the truck's road load is as stated; the direct route decides and rejects it."""
    model, _ = _model(None, 1, **ONE_CYCLE)
    start, accepted, rejected = roadload_first.decide_first(model, model.cycles)
    assert start == {} and accepted is None
    assert rejected is not None and roadload_first.ROUTE in rejected[1], rejected


def test_without_a_coast_down_the_closed_loop_route_is_kept():
    """No dyno coast-down in the sessions: nothing is decided first (the closed-loop rounds decide)."""
    model, _ = _model(HIDDEN, 0)
    assert roadload_first.decide_first(model, model.cycles) == ({}, None, None)


@pytest.mark.slow
def test_the_independent_plants_road_load_is_decided_first_and_its_clean_truck_is_not():
    """The same route on the truck the model has never seen (its own plant and J1939; the vehicle file as
    stated): 8 % hidden is decided first with the truth inside and a held-out coast gain; the clean
    truck's coast-downs reject it."""
    model, truth = _model(HIDDEN, 0, from_variant=None, plant="independent", **ONE_CYCLE)
    start, accepted, rejected = roadload_first.decide_first(model, model.cycles)
    assert rejected is None and accepted is not None, rejected
    assert set(start) == set(roadload_id.PARAMETERS)
    for p, v in start.items():
        assert v == pytest.approx(truth["vehicle_truth"][p], rel=0.02)  # ≈ 2 half-widths of its interval
    _screen, lc = accepted
    assert lc.by == "session" and len(lc.folds) >= 2 and lc.improves
    clean, _ = _model(None, 1, from_variant=None, plant="independent", **ONE_CYCLE)
    start, accepted, rejected = roadload_first.decide_first(clean, clean.cycles)
    assert start == {} and accepted is None and rejected is not None
