"""Variant presets (``hhvalid/data/variants.toml``): baseline, hybrid-initial, hybrid-improved, ..."""

from __future__ import annotations

import tomllib
from functools import lru_cache
from importlib import resources
from typing import Any

from hhvalid.errors import VehicleError
from hhvalid.vehicle import Vehicle


@lru_cache(maxsize=1)
def _presets() -> dict[str, dict[str, Any]]:
    text = (resources.files("hhvalid") / "data" / "variants.toml").read_text(encoding="utf-8")
    return tomllib.loads(text)


def variant_names() -> list[str]:
    return list(_presets())


def variant_description(name: str) -> str:
    return str(_presets()[name].get("description", ""))


def can_launch_hydraulically(vehicle: Vehicle) -> bool:
    """Stop-start needs a DDPM that may drive the wheels with the engine declutched (and stopped)."""
    return vehicle.ddpm.enabled and not vehicle.controller.clutched_motoring


def apply_variant(vehicle: Vehicle, name: str, stop_start: bool = False) -> Vehicle:
    """The vehicle with the preset ``name`` applied (and stop-start switched on when asked)."""
    presets = _presets()
    if name not in presets:
        raise VehicleError(f"unknown variant {name!r}", field="variant",
                           hint=f"known: {', '.join(presets)}")
    veh = vehicle.with_overrides(dict(presets[name].get("overrides", {})))
    if stop_start:
        if not can_launch_hydraulically(veh):
            raise VehicleError(f"variant {name!r} cannot launch hydraulically, so stop-start is not available",
                               field="stop_start",
                               hint="use a variant with the DDPM enabled and declutched motoring "
                                    "(e.g. hybrid-optimised or hybrid-initial)")
        veh = veh.with_overrides({"engine.stop_start": True})
    return veh
