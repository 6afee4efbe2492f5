"""``prepare_campaign``: ingest → align → fuel for one campaign folder.

One bad session or file is quarantined with a reason naming the file and field, and the rest of the
campaign still comes through; this raises only when nothing can be reported (no readable manifest, no
fuel sheet, or no session at all).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from hhvalid import paths
from hhvalid.align.cut import cut_session
from hhvalid.contracts import CycleData, PreparedCampaign, Quarantine, SessionData
from hhvalid.cycles import load_cycle
from hhvalid.errors import HhvalidError, IngestError
from hhvalid.fuel.logger import logger_fuel_rate_kg_per_s as logger_rate
from hhvalid.fuel.stage import apply_fuel, logger_chain
from hhvalid.fuelsheet import FuelSheet, read_fuel_sheet
from hhvalid.ingest.cache import check_cache_dir
from hhvalid.ingest.session import ingest_session
from hhvalid.ingest.worker import DEFAULT_TIMEOUT_S
from hhvalid.manifest import Manifest, load_manifest, resolve_path
from hhvalid.model.engine import EngineMap
from hhvalid.vehicle import Vehicle, load_vehicle

if TYPE_CHECKING:
    import numpy as np
    import pandas as pd

Progress = Callable[[str, int, int], None]


def on_the_dyno(vehicle: Vehicle, manifest: Manifest) -> Vehicle:
    """``vehicle`` as the campaign drove it: the dyno's road load and test mass from the manifest, and
    no logger load (the measured fuel is logger-corrected)."""
    d = manifest.dyno
    return vehicle.with_overrides({"road_load.f0_n": d.f0_n, "road_load.f1_n_per_m_per_s": d.f1_n_per_m_per_s,
                                   "road_load.f2_n_per_m2_per_s2": d.f2_n_per_m2_per_s2,
                                   "mass.test_mass_kg": d.test_mass_kg, "auxiliary.logger_power_w": 0.0})


def fuel_cut_reference(vehicle: Vehicle) -> dict[str, Any]:
    """What marks the engine's overrun fuel cuts in a log (:func:`hhvalid.fuel.logger.fuelled_mask`): its
    motoring curve, and one bit of the J1939 actual torque (EEC1, SPN 513: 1 % of the reference torque)."""
    emap = EngineMap.for_vehicle(vehicle)
    return {"motoring_curve": (emap.speed_grid_rad_per_s, emap.motoring_torque_nm),
            "torque_resolution_nm": 0.01 * vehicle.engine.reference_torque_nm}


def logger_reference(vehicle: Vehicle) -> dict[str, Any]:
    """The engine data the logger's fuel share is read with: its fuel map and Willans slope, and its
    fuel cuts (:func:`fuel_cut_reference`)."""
    return {"fuel_map": EngineMap.for_vehicle(vehicle).fuel_rate_kg_per_s,
            "willans_slope": vehicle.engine.willans_slope, **fuel_cut_reference(vehicle)}


def logger_fuel_rate_kg_per_s(frame: pd.DataFrame, power_w: float, manifest: Manifest,
                              vehicle: Vehicle) -> np.ndarray:
    """The logger's fuel rate at each sample of ``frame`` [kg/s], as the fuel stage books it."""
    return logger_rate(frame, power_w, **logger_chain(manifest), **logger_reference(vehicle))


def campaign_vehicle(manifest: Manifest, campaign_dir: Path) -> Vehicle:
    """The campaign's vehicle file, on the dyno (:func:`on_the_dyno`)."""
    return on_the_dyno(load_vehicle(manifest.vehicle, base=campaign_dir), manifest)


def campaign_cycle(manifest: Manifest, campaign_dir: Path) -> Any:

    if manifest.cycle.lower().endswith(".csv"):
        return load_cycle(resolve_path(campaign_dir, manifest.cycle, "cycle"))
    return load_cycle(manifest.cycle)


def _noop(what: str, done: int, total: int) -> None:
    return None


def prepare_with_details(campaign_dir: Path, cache_dir: Path | None, raster_s: float, progress: Progress | None,
             timeout_s: float) -> tuple[PreparedCampaign, dict[str, Any]]:
    """:func:`prepare_campaign` plus the per-session details ``hhvalid check`` prints (files, buses, flags)."""
    campaign_dir = Path(campaign_dir)
    tick = progress or _noop
    manifest = load_manifest(campaign_dir)
    vehicle = campaign_vehicle(manifest, campaign_dir)
    cycle = campaign_cycle(manifest, campaign_dir)
    cache_root = Path(cache_dir) if cache_dir is not None else paths.cache_dir(campaign_dir)
    check_cache_dir(cache_root, campaign_dir)
    quarantine: list[Quarantine] = []
    sessions: dict[str, SessionData] = {}
    info: dict[str, Any] = {}
    n = len(manifest.sessions)
    for i, s in enumerate(manifest.sessions):
        tick(f"ingest {s.id}", i, n + 2)
        try:
            sd, inf = ingest_session(campaign_dir, manifest, i, cache_root=cache_root, raster_s=raster_s,
                                     reference_torque_nm=vehicle.engine.reference_torque_nm, timeout_s=timeout_s)
            sessions[s.id] = sd
            info[s.id] = inf
        except HhvalidError as exc:
            quarantine.append(Quarantine(what=s.id, reason=exc.one_line(), file=exc.file))
            info[s.id] = {"error": exc.one_line()}
    if not sessions:
        raise IngestError("no session could be read: " + "; ".join(q.reason for q in quarantine),
                          file=campaign_dir / "campaign.toml", hint="fix the files named above")
    tick("align", n, n + 2)
    sheet_path = resolve_path(campaign_dir, manifest.fuel_sheet, "fuel_sheet")
    sheet = read_fuel_sheet(sheet_path, manifest, {k: v.start_time_utc for k, v in sessions.items()})
    bad_rows = dict(sheet.problems)
    quarantine.extend(Quarantine(what=w, reason=r, file=str(sheet_path)) for w, r in sheet.problems)
    cycles = _cut_all(manifest, sessions, cycle, sheet, bad_rows, quarantine, info)
    tick("fuel", n + 1, n + 2)
    cycles, fit = apply_fuel(sessions, cycles, sheet, manifest=manifest, **logger_reference(vehicle))
    qkeys = {c.key for c in cycles if c.quarantined}
    quarantine = [q for q in quarantine if q.what not in qkeys]  # the cycle entry below carries the reason
    quarantine.extend(Quarantine(what=c.key, reason=c.quarantined) for c in cycles if c.quarantined)
    prep = PreparedCampaign(campaign_dir=str(campaign_dir), manifest=manifest, vehicle=vehicle,
                            sessions=tuple(sessions.values()), cycles=tuple(cycles), fuel_fit=fit,
                            quarantine=tuple(quarantine), cycle_trace=cycle)
    tick("done", n + 2, n + 2)
    return prep, {"sessions": info, "sheet": sheet}


def _cut_all(manifest: Manifest, sessions: dict[str, SessionData], cycle: Any, sheet: FuelSheet,
             bad_rows: dict[str, str], quarantine: list[Quarantine], info: dict[str, Any]) -> list[CycleData]:
    import dataclasses

    out: list[CycleData] = []
    for s in manifest.sessions:
        if s.id not in sessions:
            continue
        cyc, notes = cut_session(sessions[s.id], template_t_s=cycle.time_s, template_m_per_s=cycle.speed_m_per_s,
                                 n_cycles=s.cycles, warmup=s.warmup, dyno=manifest.dyno,
                                 window_s=manifest.analysis_window_s, sheet_times=sheet.times(s.id),
                                 exclusions={e.cycle: e.reason for e in s.exclude})
        info[s.id]["segmentation"] = {"notes": notes, "cycles": [
            {"index": c.index, "t_start_s": c.t_start_logger_s, "t_end_s": c.t_end_logger_s} for c in cyc]}
        quarantine.extend(Quarantine(what=s.id, reason=nt) for nt in notes if "not found" in nt)
        for c in cyc:
            if c.quarantined is None and c.key in bad_rows:
                c = dataclasses.replace(c, quarantined=f"fuel sheet: {bad_rows[c.key]}")
            out.append(c)
    return out


def prepare_campaign(campaign_dir: str | Path, cache_dir: str | Path | None = None, raster_s: float = 0.1,
                     progress: Progress | None = None, *, timeout_s: float = DEFAULT_TIMEOUT_S) -> PreparedCampaign:
    """Ingest, align and fuel-calibrate a campaign folder (see module docstring)."""
    prep, _ = prepare_with_details(Path(campaign_dir), Path(cache_dir) if cache_dir is not None else None, raster_s,
                       progress, timeout_s)
    return prep


def split_cycles(cycles: Sequence[CycleData]) -> tuple[list[CycleData], list[CycleData]]:
    """(calibration, held-out) cycles: the one split rule of calibration and discovery.

    The last cycle (by index) of every session with at least two cycles is held out; when no session has
    two, the last session's cycle is held out, provided a cycle is left to calibrate on. Both lists run
    session by session (in order of first appearance), by index within a session; every cycle is in
    exactly one of them.
    """
    by_session: dict[str, list[CycleData]] = {}
    for c in cycles:
        by_session.setdefault(c.session_id, []).append(c)
    cal: list[CycleData] = []
    held: list[CycleData] = []
    for mine in by_session.values():
        mine = sorted(mine, key=lambda c: c.index)
        if len(mine) >= 2:
            cal.extend(mine[:-1])
            held.append(mine[-1])
        else:
            cal.extend(mine)
    if not held and len(cal) >= 2:
        held, cal = [cal[-1]], cal[:-1]
    return cal, held
