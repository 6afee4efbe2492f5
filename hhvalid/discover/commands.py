"""``hhvalid discover``: prepare a campaign, run discovery, write ``reports/<campaign>/findings.json``."""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

from hhvalid import paths
from hhvalid.discover.detectability import DEFAULT_AMPLITUDES, design_of, detectability_table
from hhvalid.discover.engine import discover_campaign
from hhvalid.discover.runner import start_label
from hhvalid.errors import HhvalidError
from hhvalid.pipeline import prepare_campaign
from hhvalid.vehicle import load_vehicle

FINDINGS_NAME = "findings.json"


def _vehicle(vehicle: Any) -> Any:
    if vehicle is None or not isinstance(vehicle, (str, Path)):
        return vehicle

    return load_vehicle(vehicle, base=Path.cwd())


def discover_command(campaign_dir: str | Path, from_variant: str | None = None, vehicle: Any = None,
                     detectability: bool = False, reports_root: str | Path | None = None,
                     progress: Callable[[str], None] | None = None, seeds: int = 5) -> dict[str, Any]:
    """Discovery on one campaign folder; returns the ``findings.json`` content after writing it.

    ``vehicle`` is a :class:`~hhvalid.vehicle.Vehicle`, a vehicle file path or None (the campaign's);
    ``from_variant`` None starts from that vehicle file as stated, a variant name from its preset.
    With ``detectability`` the campaign's design (sessions, cycles, logging rate) is re-synthesised
    on the rig over an amplitude grid and seeds (:mod:`hhvalid.discover.detectability`); this takes
    many campaigns and is slow.
    """

    campaign_dir = Path(campaign_dir)
    if not campaign_dir.is_dir():
        raise HhvalidError("campaign folder not found", file=campaign_dir, hint="give raw_logs/<campaign>")
    out_dir = paths.campaign_reports_dir(campaign_dir, reports_root)
    paths.assert_not_under_raw(out_dir)
    say = progress or (lambda _m: None)
    say(f"preparing {campaign_dir.name}")
    prep = prepare_campaign(campaign_dir)
    say(f"discovering from {start_label(from_variant)}")
    result = discover_campaign(prep, from_variant=from_variant, vehicle=_vehicle(vehicle),
                               progress=say)
    if detectability:
        say("detectability: synthesising rig campaigns of this design")
        result = dataclasses.replace(result, detectability=detectability_table(
            design_of(prep), DEFAULT_AMPLITUDES, seeds=list(range(seeds)), progress=say))
    data = result.to_json()
    paths.atomic_write_text(out_dir / FINDINGS_NAME, json.dumps(data, indent=2, ensure_ascii=False))
    return data
