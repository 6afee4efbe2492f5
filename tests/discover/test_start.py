"""Where discovery starts: the vehicle file as stated unless a variant preset is asked for."""

from __future__ import annotations

import inspect

from hhvalid.discover.runner import CampaignModel, variant_overrides
from hhvalid.validate.simulation import campaign_vehicle


def test_default_start_is_the_vehicle_file_as_stated(clean_prep):
    prep, _ = clean_prep
    model = CampaignModel(prep)
    stated = campaign_vehicle(prep)
    hyb = model.base["hybrid"]
    for p in ("driveline.gear_strategy", "engine.downshift_fuel_g", "controller.clutched_motoring"):
        assert hyb.get(p) == stated.get(p), p
    assert model.variant_keys == frozenset()
    assert not model.base["baseline"].ddpm.enabled  # baseline cycles: PTO disengaged, whatever the start


def test_a_named_variant_applies_its_preset(clean_prep):
    prep, _ = clean_prep
    model = CampaignModel(prep, "hybrid-initial")
    preset = variant_overrides("hybrid-initial")
    assert preset["driveline.gear_strategy"] == "initial"  # hhvalid/data/variants.toml
    for k, v in preset.items():
        assert model.base["hybrid"].get(k) == v, k
    assert model.variant_keys == frozenset(preset)


def test_entry_points_default_to_the_vehicle_file():
    from hhvalid import cli
    from hhvalid.discover.commands import discover_command
    from hhvalid.discover.engine import discover_campaign

    for fn in (cli.discover, discover_command, discover_campaign):
        assert inspect.signature(fn).parameters["from_variant"].default is None, fn
