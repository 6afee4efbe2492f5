"""``hhvalid calibrate``: fit parameters, write ``calibration.json`` and ``calibrated-vehicle.toml``."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from hhvalid import paths
from hhvalid.calibrate.campaign import calibrate_campaign
from hhvalid.errors import HhvalidError
from hhvalid.validate.commands import jsonable, prepared, user_vehicle, write_result
from hhvalid.vehicle import Vehicle, save_vehicle


def parse_params(specs: list[str]) -> dict[str, tuple[float, float] | None]:
    """``["NAME", "NAME=lo:hi", ...]`` → {name: bounds or None (the default bounds)}."""
    out: dict[str, tuple[float, float] | None] = {}
    for s in specs:
        name, eq, rng = s.partition("=")
        name = name.strip()
        if not name:
            raise HhvalidError(f"empty parameter name in {s!r}", field="--param", hint="write NAME or NAME=lo:hi")
        if not eq:
            out[name] = None
            continue
        parts = rng.split(":")
        try:
            lo, hi = (float(x) for x in parts)
        except ValueError:
            raise HhvalidError(f"bounds {rng!r} of {name} are not lo:hi numbers", field="--param",
                               hint="e.g. --param engine.downshift_fuel_g=0:3") from None
        out[name] = (lo, hi)
    return out


def calibrate_command(campaign_dir: str | Path, params: list[str] | None = None, variant: str = "hybrid-improved",
                      vehicle: str | Path | Vehicle | None = None,
                      reports_root: str | Path | None = None) -> dict[str, Any]:
    """Calibrate ``params`` (default set when empty) on ``campaign_dir``; returns calibration.json."""

    prep = prepared(campaign_dir, reports_root)
    veh = user_vehicle(vehicle)
    parsed = parse_params(list(params or []))
    for name in parsed:
        prep.vehicle.get(name)  # an unknown name fails here, naming it
    res = calibrate_campaign(prep, parsed or None, variant=variant, vehicle=veh)
    out_dir = paths.campaign_reports_dir(campaign_dir, reports_root)
    vpath = out_dir / "calibrated-vehicle.toml"
    paths.assert_not_under_raw(vpath)
    save_vehicle(res.vehicle, vpath)
    result = jsonable({**res.to_json(), "vehicle_file": str(vpath)})
    write_result(campaign_dir, reports_root, "calibration.json", result)
    return result  # type: ignore[no-any-return]
