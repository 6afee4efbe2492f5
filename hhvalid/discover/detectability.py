"""Detectability: the smallest amplitude of each mechanism that discovery finds with ≥ 80 % power.

For a campaign *design* (sessions, cycles after the warm-up, logging rate, drive cycle, CAN format),
rig campaigns are synthesised with one hidden effect at each amplitude of a grid and for several
seeds, run through the real pipeline (``prepare_campaign`` → ``discover_campaign``), and the share
of seeds in which the mechanism is named (model mechanisms: in ``findings``; measurement-chain ones:
``significant`` in ``measurement``) is the power. Structural mechanisms have no amplitude: their grid
is ``[None]`` (the switch itself). This takes many campaigns; it is a bench and a command option, not
a test.
"""

from __future__ import annotations

import shutil
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from hhvalid.discover.engine import discover_campaign
from hhvalid.discover.result import DiscoveryResult
from hhvalid.errors import HhvalidError
from hhvalid.pipeline import prepare_campaign
from hhvalid.rig import synth_campaign

POWER = 0.8

#: the rig effect parameter that a scalar amplitude sets, per mechanism
EFFECT_PARAMETER: dict[str, tuple[str, ...]] = {
    "downshift_fuelling": ("fuel_g",),
    "idle_fuel_offset": ("power_w",),
    "accumulator_heat_loss": ("tau_s",),
    "road_load_error": ("f0_scale", "f2_scale"),
    "pto_torque_limit": ("scale",),
    "precharge_loss": ("fraction",),
    "pump_leakage": ("k",),
    "can_time_offset": ("offset_s",),
    "can_fuel_gain": ("gain",),
    "logger_power": ("delta_w",),
    "gear_strategy": (),
    "clutched_motoring": (),
}

#: a default grid, weakest first (for heat loss a *shorter* τ is a stronger effect)
DEFAULT_AMPLITUDES: dict[str, list[Any]] = {
    "downshift_fuelling": [0.1, 0.2, 0.4, 0.8],
    "idle_fuel_offset": [250.0, 500.0, 1000.0, 2000.0],
    "accumulator_heat_loss": [300.0, 150.0, 60.0, 30.0],
    "road_load_error": [1.02, 1.05, 1.10, 1.20],
    "pto_torque_limit": [0.9, 0.8, 0.6, 0.4],
    "precharge_loss": [0.03, 0.06, 0.12, 0.25],
    "pump_leakage": [1.5, 2.0, 5.0, 10.0],
    "can_time_offset": [0.05, 0.1, 0.2, 0.4],
    "logger_power": [25.0, 50.0, 100.0, 200.0],
    "gear_strategy": [None],
    "clutched_motoring": [None],
}

#: rig design keys that :func:`hhvalid.rig.synth_campaign` accepts
DESIGN_KEYS = ("sessions", "cycles", "rate_hz", "cycle", "can_format", "step_s")


def design_of(prep: Any) -> dict[str, Any]:
    """The design of a prepared campaign: its session configurations, cycles per session and cycle.

    The logging rate of the raw files is not part of the prepared data; the rig's 100 Hz is used.
    """
    m = prep.manifest
    return {"sessions": tuple(s.configuration for s in m.sessions), "cycles": max(s.cycles for s in m.sessions),
            "rate_hz": 100, "cycle": m.cycle}


def effect_for(mechanism: str, amplitude: Any) -> dict[str, dict[str, Any]]:
    """The rig effect dict for one mechanism at one amplitude (a scalar, a parameter dict or None)."""
    if isinstance(amplitude, dict):
        return {mechanism: dict(amplitude)}
    names = EFFECT_PARAMETER.get(mechanism)
    if names is None:

        raise HhvalidError(f"unknown mechanism {mechanism!r}", field="amplitudes",
                           hint=f"known: {', '.join(EFFECT_PARAMETER)}")
    if amplitude is None or not names:
        return {mechanism: {}}
    return {mechanism: {n: float(amplitude) for n in names}}


def detected(result: DiscoveryResult, mechanism: str) -> bool:
    """Is ``mechanism`` named: an accepted finding, or a significant measurement-chain entry?"""
    if any(f.mechanism == mechanism for f in result.findings):
        return True
    return any(e.id == mechanism and e.significant for e in result.measurement)


def run_once(design: dict[str, Any], effects: dict[str, dict[str, Any]], seed: int,
             from_variant: str | None = None) -> DiscoveryResult:
    """Synthesise one rig campaign of ``design`` with ``effects``, discover on it, return the result."""

    tmp = Path(tempfile.mkdtemp(prefix="hhvalid-detect-"))
    try:
        cdir = synth_campaign(tmp / "campaign", seed=seed, effects=effects, truth_path=tmp / "truth.json",
                              **{k: v for k, v in design.items() if k in DESIGN_KEYS})
        prep = prepare_campaign(cdir, cache_dir=tmp / "cache")
        return discover_campaign(prep, from_variant=from_variant)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def detectability_table(design: dict[str, Any], amplitudes: dict[str, list[Any]], seeds: Sequence[int],
                        from_variant: str | None = None, progress: Callable[[str], None] | None = None,
                        runner: Callable[..., DiscoveryResult] | None = None) -> list[dict[str, Any]]:
    """Power per mechanism and amplitude, and the smallest amplitude detected with ≥ 80 % power.

    ``amplitudes`` maps mechanism → grid (weakest first); ``seeds`` are the rig seeds per point.
    Returns one row per mechanism: ``mechanism``, ``grid`` [{amplitude, power, n}], ``min_detectable``
    (None when no amplitude reaches the power) and ``power_required``.
    """
    say = progress or (lambda _m: None)
    run = runner or run_once
    rows = []
    for mech, grid in amplitudes.items():
        points = []
        for amp in grid:
            hits = 0
            for s in seeds:
                say(f"{mech} @ {amp}: seed {s}")
                hits += detected(run(design, effect_for(mech, amp), s, from_variant), mech)
            points.append({"amplitude": amp, "power": hits / max(len(seeds), 1), "n": len(seeds)})
        smallest = next((p["amplitude"] for p in points if p["power"] >= POWER), None)
        rows.append({"mechanism": mech, "parameter": list(EFFECT_PARAMETER.get(mech, ())), "grid": points,
                     "min_detectable": smallest, "power_required": POWER,
                     "reached": any(p["power"] >= POWER for p in points)})
    return rows
