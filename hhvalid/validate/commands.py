"""``hhvalid validate``: prepare a campaign, validate it, write ``reports/<campaign>/validation.json``."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from hhvalid import paths
from hhvalid.jsonutil import jsonable
from hhvalid.pipeline import prepare_campaign
from hhvalid.validate.campaign import validate_campaign
from hhvalid.vehicle import Vehicle, load_vehicle


def user_vehicle(vehicle: str | Path | Vehicle | None) -> Vehicle | None:
    """A ``--vehicle`` value: a built-in id or a vehicle TOML path (relative to the working directory)."""
    if vehicle is None or isinstance(vehicle, Vehicle):
        return vehicle
    return load_vehicle(vehicle, base=Path.cwd())


def prepared(campaign_dir: str | Path, reports_root: str | Path | None) -> Any:

    return prepare_campaign(campaign_dir, cache_dir=paths.cache_dir(campaign_dir, reports_root))


def write_result(campaign_dir: str | Path, reports_root: str | Path | None, name: str, result: dict) -> Path:
    """Write ``reports/<campaign>/<name>`` atomically (never under raw_logs/)."""
    out = paths.campaign_reports_dir(campaign_dir, reports_root) / name
    paths.assert_not_under_raw(out)
    paths.atomic_write_text(out, json.dumps(result, indent=2, allow_nan=False))
    return out


def validate_command(campaign_dir: str | Path, variant: str = "hybrid-improved",
                     vehicle: str | Path | Vehicle | None = None,
                     reports_root: str | Path | None = None) -> dict[str, Any]:
    """Validate ``campaign_dir`` against ``variant``; returns what it writes to validation.json."""

    prep = prepared(campaign_dir, reports_root)
    res = validate_campaign(prep, variant=variant, vehicle=user_vehicle(vehicle))
    result = jsonable(res.to_json())
    write_result(campaign_dir, reports_root, "validation.json", result)
    return result  # type: ignore[no-any-return]
