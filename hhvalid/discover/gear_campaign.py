"""The shift schedule of a campaign: :mod:`hhvalid.discover.gear_id` over prepared cycles and a discovery model.

:func:`identify_cycles` reads each cycle's logged gear, roller speed and brake switch with its stated
vehicle (ratios, wheel radius, idle, shift time, road load and mass) and identifies the schedule;
:func:`held_out_agreement` and :func:`session_folds` check a fitted schedule through the model: the share of
moving time the model's gear equals the logged engaged gear on cycles (sessions) held out of the fit.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from hhvalid.discover.gear_id import (
    RAMP_DOWN_SHARE,
    BrakingEpisode,
    ScheduleId,
    ShiftEvent,
    braking_episodes,
    fitted_overrides,
    gear_agreement,
    identify_schedule,
    shifts_of,
    wheel_force_n,
)
from hhvalid.drivesignals import usable_bool
from hhvalid.model.gearbox import shift_schedule, total_ratios


def _column(frame: Any, name: str) -> np.ndarray | None:
    return frame[name].to_numpy(float) if name in frame else None


def cycle_observations(cycle: Any, vehicle: Any, ramp_down_share: float = RAMP_DOWN_SHARE
                       ) -> tuple[list[ShiftEvent], list[BrakingEpisode]]:
    """Shifts and braking stops of a :class:`~hhvalid.contracts.CycleData` under its stated ``vehicle``
    (ratios, wheel radius, idle and shift time, road load and mass); none without a logged gear."""
    f = cycle.frame
    g, v = _column(f, "gear"), _column(f, "vehicle_speed_m_per_s")
    if g is None or v is None:
        return [], []
    t = f.index.to_numpy(float)
    d, rl = vehicle.driveline, vehicle.road_load
    m_eff = vehicle.mass.test_mass_kg + (vehicle.mass.wheel_inertia_kg_m2 + vehicle.mass.driveline_inertia_kg_m2) / (
        d.wheel_radius_m**2)
    force = wheel_force_n(t, np.nan_to_num(v), m_eff, rl.f0_n * rl.f0_scale, rl.f1_n_per_m_per_s,
                          rl.f2_n_per_m2_per_s2 * rl.f2_scale)
    brake = _column(f, "brake")
    events = shifts_of(cycle.key, t, g, v, total_ratios(vehicle), d.wheel_radius_m,
                       vehicle.engine.idle_speed_rad_per_s, force, shift_time_s=d.shift_time_s, brake=brake,
                       ramp_down_share=ramp_down_share)
    br = usable_bool(brake) if brake is not None else None
    braking = br.filled(False) if br is not None else np.nan_to_num(force) < 0.0
    stops = [e for e in braking_episodes(cycle.key, t, g, v, d.launch_speed_m_per_s, braking)
             if _ends_in_stop(e, t, v, braking, d.launch_speed_m_per_s)]
    return events, stops


def _ends_in_stop(ep: BrakingEpisode, t: np.ndarray, v: np.ndarray, braking: np.ndarray, launch: float) -> bool:
    """The braking run continued below the launch speed: the truck braked to (near) a stop in it."""
    i = int(np.searchsorted(t, ep.t_start_s))
    while i < v.size and v[i] >= launch and braking[i]:
        i += 1
    return bool(i < v.size and braking[i] and v[i] < launch)


def identify_cycles(cycles: Sequence[Any], vehicle_for: Callable[[Any], Any],
                    ramp_down_share: float = RAMP_DOWN_SHARE, stated_from: Sequence[Any] | None = None
                    ) -> ScheduleId:
    """The schedule over ``cycles``; ``vehicle_for(cycle)`` is its stated vehicle. The truck's AMT is one
    for all sessions, so every cycle's shifts count; the stated schedule judged is the start model's on
    the configuration under test (a from-variant preset applies to hybrid cycles only): the first
    non-baseline cycle's, presets applied, else the first cycle's (of ``stated_from`` when given: the
    cycles whose model the fit is to correct)."""
    if not cycles:
        raise ValueError("no cycles to identify the shift schedule from")
    events: list[ShiftEvent] = []
    stops: list[BrakingEpisode] = []
    for c in cycles:
        e, s = cycle_observations(c, vehicle_for(c), ramp_down_share)
        events += e
        stops += s
    ref = list(stated_from or cycles)
    veh = vehicle_for(next((c for c in ref if getattr(c, "configuration", "") != "baseline"), ref[0]))
    return identify_schedule(events, stops, shift_schedule(veh), float(veh.engine.max_speed_rad_per_s))


@dataclass(frozen=True)
class Fold:
    """One held-out check: schedule fitted without ``held``, agreement on ``held`` before → after."""

    held: tuple[str, ...]
    before: float
    after: float
    overrides: dict[str, Any]

    @property
    def gain(self) -> float:
        return self.after - self.before


def trace_agreement(traces: Sequence[Any]) -> float:
    """Share of moving time in the logged gear over :class:`~hhvalid.discover.traces.CycleTrace` s."""
    agree = total = 0.0
    for tr in traces:
        if "gear" not in tr.meas or "gear" not in tr.sim:
            continue
        a, n = gear_agreement(tr.time_s, tr.meas["gear"], tr.sim["gear"], tr.speed())
        agree, total = agree + a, total + n
    return agree / total if total > 0 else float("nan")


def held_out_agreement(model: Any, fit_cycles: Sequence[Any], held_cycles: Sequence[Any],
                       overrides: dict[str, Any] | None = None, allowance: dict[str, float] | None = None
                       ) -> Fold:
    """Fit the schedule on ``fit_cycles`` of a discovery model (``model.vehicle_for``, ``model.trace``:
    :class:`hhvalid.discover.runner.CampaignModel`) and compare the gear agreement on ``held_cycles``
    under the start model (with ``overrides``) and with the fitted schedule on top. With ``allowance``
    only the parameters :func:`rejected` beyond it take their fitted values (none: the fold is 0 gain)."""
    base = dict(overrides or {})
    sid = identify_cycles(fit_cycles, lambda c: model.vehicle_for(c, base), stated_from=held_cycles)
    ref = next((c for c in held_cycles if getattr(c, "configuration", "") != "baseline"), held_cycles[0])
    fitted = {**base, **(sid.overrides() if allowance is None else
                         fitted_overrides(sid, model.vehicle_for(ref, base), allowance))}
    before = trace_agreement([model.trace(c, base) for c in held_cycles])
    after = trace_agreement([model.trace(c, fitted) for c in held_cycles])
    return Fold(tuple(c.key for c in held_cycles), before, after, {k: v for k, v in fitted.items() if k not in base})


def session_folds(model: Any, cycles: Sequence[Any], overrides: dict[str, Any] | None = None,
                  allowance: dict[str, float] | None = None) -> list[Fold]:
    """Leave one session out: the schedule fitted on the other sessions, checked on the one left out."""
    sessions = list(dict.fromkeys(c.session_id for c in cycles))
    return [held_out_agreement(model, [c for c in cycles if c.session_id != s],
                               [c for c in cycles if c.session_id == s], overrides, allowance)
            for s in sessions if len(sessions) > 1]
