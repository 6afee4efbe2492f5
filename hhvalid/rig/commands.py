"""The rig behind ``hhvalid synth``: parse effect specs, build the campaign, summarise it."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from hhvalid.rig.campaign import synth_campaign
from hhvalid.rig.effects import EffectError


def _value(text: str) -> Any:
    low = text.strip().lower()
    if low in ("true", "false"):
        return low == "true"
    try:
        return float(text)
    except ValueError:
        return text.strip()


def parse_effect(spec: str) -> tuple[str, dict[str, Any]]:
    """``"ID"`` or ``"ID:param=value,param=value"`` → (id, params)."""
    eid, _, rest = spec.partition(":")
    eid = eid.strip()
    if not eid:
        raise EffectError(f"empty effect in {spec!r}", field="--effect", hint="write ID or ID:param=value,...")
    params: dict[str, Any] = {}
    for item in filter(None, (s.strip() for s in rest.split(","))):
        name, eq, val = item.partition("=")
        if not eq or not name.strip():
            raise EffectError(f"bad parameter {item!r} in {spec!r}", field="--effect",
                              hint="write ID:param=value,param=value")
        params[name.strip()] = _value(val)
    return eid, params


def synth_command(out_dir: str | Path, seed: int = 0, effects: list[str] | None = None, rate_hz: float = 100,
                  can_format: str = "blf", sessions: tuple[str, ...] | list[str] = ("baseline", "hybrid"),
                  cycles: int = 2, cycle: str = "je05-midtown", truth: str | Path | None = None,
                  plant: str = "shared", vehicle: str | None = None, pto_position: str | None = None,
                  clutch_switch: bool = True, coast_down: bool = False) -> dict[str, Any]:
    """Build a rig campaign; returns a JSON-able summary (folder, truth file, files, per-cycle truth).

    ``plant``: "shared" (default) or "independent" (another truck, its own physics and J1939 bus);
    ``coast_down``: each session ends with the dyno coast-down (:mod:`hhvalid.rig.coastdown`)."""

    parsed: dict[str, dict[str, Any]] = {}
    for spec in effects or []:
        eid, params = parse_effect(spec)
        if eid in parsed:
            raise EffectError(f"effect {eid!r} given twice", field="--effect", hint="give each effect once")
        parsed[eid] = params
    out = Path(out_dir)
    truth_path = Path(truth) if truth else out.parent / (out.name + ".truth.json")
    campaign = synth_campaign(out, seed=seed, effects=parsed, rate_hz=rate_hz, can_format=can_format,
                              sessions=tuple(sessions), cycles=cycles, cycle=cycle, truth_path=truth_path,
                              plant=plant, vehicle=vehicle, pto_position=pto_position, clutch_switch=clutch_switch,
                              coast_down=coast_down)
    t = json.loads(truth_path.read_text(encoding="utf-8"))
    return {
        "campaign_dir": str(campaign), "truth": str(truth_path), "plant": plant,
        "files": sorted(p.name for p in campaign.iterdir()),
        "effects": t["effects"],
        "sessions": {sid: [{"cycle": c["index"], "km_per_l": c["km_per_l"], "fuel_kg": c["fuel_kg"],
                            "distance_m": c["distance_m"]} for c in s["cycles"]]
                     for sid, s in t["sessions"].items()},
    }
