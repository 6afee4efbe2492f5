"""Shift schedule identified from the logged engaged gear, apart from the closed-loop model.

The AMT's schedule is a subsystem with logged inputs (roller speed, brake switch, the road-load-corrected
wheel force) and a logged output (ETC2 current gear, SPN 523, which reads 0 through every shift). Each
logged shift between forward gears (:func:`hhvalid.drivesignals.shift_events`: neutral bridged, stops and
coasts apart) is one observation of the rule that made it:

* its **decision time**: the neutral onset (or the first sample of the new gear) less half a raster step
  and the torque ramp-down that precedes the neutral (``RAMP_DOWN_SHARE`` of the stated shift time, the
  shift window of :mod:`hhvalid.model.gearbox`; 0 for a trace that changes at the decision itself, as
  the model's own gear);
* its **context** at that time: *braking* (brake switch on, up to the neutral onset), *coasting* (switch off, wheel force
  F = m_eff·a + F_road(v) below zero: the engine's drag decelerates the truck), else *driving*. Without
  a usable brake switch every F < 0 shift counts as braking (coasting is then not identified);
* the gearbox **input speed** in the old and in the new gear at that time (roller speed × total ratio /
  wheel radius: the speed the schedule acts on). A shift whose old-gear speed is below the engine's
  idle speed happened declutched (a gear pre-selected while the engine idles apart) and is no schedule
  decision; it is counted, not used.

Per schedule parameter the estimate is the mean over its shifts: driving upshifts → up-shift speed,
driving downshifts → down-shift speed, coasting and braking downshifts → their down-shift speeds. A
braking downshift rule is either a *threshold* (shift when the current gear's speed falls below T, as
the stated ``realistic`` schedule) or a *target* (shift as soon as the lower gear's speed is at or below
S, as the ``initial`` preset): the form whose speeds scatter less across the braking downshifts (in
log, so ratios of any gear step compare) is the one the logs show; under the target form S is the mean
new-gear speed and the threshold is the governor speed (any speed). The lowest braking gear is the
lowest gear engaged clutched-in while braking above the launch speed.

Intervals: Student t over clusters (cycles; a cycle's shifts share its driver and state), the CR1
cluster-robust variance of a mean (as :func:`hhvalid.discover.idle_id.combine`), 95 %. The raster's
timing error and the shift-to-shift scatter of a load-dependent schedule are in the between-cluster
spread. A parameter with fewer than ``MIN_EVENTS`` shifts or ``MIN_CLUSTERS`` cycles is not identified
(it keeps its stated value).

The stated schedule is judged by the statistic its own form predicts: a stated threshold T by the mean
old-gear speed at braking downshifts, a stated target S by the mean new-gear speed; a value is rejected
when its interval misses it by more than the model-form allowance measured on clean campaigns
(:data:`ALLOWANCE_RAD_PER_S`). The model is extended by :func:`fitted_overrides`: a ``gear_strategy``
preset the shifts do not reject, said as the preset, else the rejected values fitted. The fitted schedule
is checked through the model by the share of moving time the model's gear equals the logged engaged
gear (:func:`gear_agreement`), on sessions held out of the fit (:mod:`hhvalid.discover.gear_campaign`).
"""

from __future__ import annotations

from collections.abc import Collection, Sequence
from dataclasses import dataclass, field, replace
from typing import Any, Literal

import numpy as np
from scipy import stats

from hhvalid.drivesignals import STANDSTILL_M_PER_S, engaged_gear, shift_events, usable_bool
from hhvalid.model.gearbox import ShiftSchedule, shift_schedule
from hhvalid.roadload import road_load_force_n

Context = Literal["driving", "coasting", "braking"]
Form = Literal["threshold", "target"]

#: share of the shift time the torque ramps down before the neutral (the AMT window of
#: hhvalid/model/gearbox.py: ramp-down 25 %, neutral 55 %, ramp-up 20 %)
RAMP_DOWN_SHARE = 0.25
#: u of that share: it is the model's assumption, not a property measured on the logged AMT; ±0.10
#: (rectangular, u = 0.10/√3) spans ramp-downs from 15 to 35 % of the shift. One error shared by every
#: shift of a campaign: it enters each mean as |mean dω/dt| · u(lead), in quadrature with the t interval
RAMP_DOWN_U_SHARE = 0.10 / np.sqrt(3.0)
#: [s] half-width of the centred difference for the acceleration: the roller speed's noise would
#: dominate a sample-to-sample slope (as :meth:`hhvalid.discover.traces.CycleTrace.accel`)
ACCEL_HALF_S = 0.5
#: a parameter needs this many shifts, in at least this many cycles, for a mean with a t interval
MIN_EVENTS = 3
MIN_CLUSTERS = 2
LEVEL = 0.95

PARAM_UP = "driveline.upshift_engine_speed_rad_per_s"
PARAM_DOWN = "driveline.downshift_engine_speed_rad_per_s"
PARAM_COAST = "driveline.coasting_downshift_engine_speed_rad_per_s"
PARAM_BRAKE = "driveline.braking_downshift_engine_speed_rad_per_s"
PARAM_BRAKE_TO = "driveline.braking_downshift_to_engine_speed_rad_per_s"
PARAM_LOWEST = "driveline.lowest_braking_gear"
SPEED_PARAMETERS = (PARAM_UP, PARAM_DOWN, PARAM_COAST, PARAM_BRAKE, PARAM_BRAKE_TO)
#: the braking down-shift rule's values: fitted together (a threshold or a target, its coasting speed, the
#: lowest gear), since the form decides what each of them means
BRAKING_RULE = (PARAM_BRAKE, PARAM_BRAKE_TO, PARAM_COAST, PARAM_LOWEST)
#: [rad/s] model-form allowance per stated value: the largest |estimate − stated| on rig campaigns whose
#: truck runs the stated rule (bench/bench_gear_id.py --allowance: clean campaigns of both plants from the
#: vehicle file as stated, and for a stated braking target the gear_strategy-hidden ones from
#: hybrid-initial; seeds 0, 1, 2). A stated value is rejected when the interval misses it by more.
#: Coasting down-shifts occurred on neither plant: no allowance measured (0).
ALLOWANCE_RAD_PER_S: dict[str, float] = {
    PARAM_UP: 30.9,        # 30.81: independent plant, load-dependent up-shift (0.80–1.15 × stated)
    PARAM_DOWN: 26.1,      # 26.06: independent plant, load-dependent driving down-shift
    PARAM_BRAKE: 1.2,      # 1.12: independent plant
    PARAM_BRAKE_TO: 2.4,   # 2.31: independent plant, gear_strategy hidden, from hybrid-initial
}
CI_METHOD = ("mean engine speed over the logged shifts of each kind, decision time back-dated by the torque "
             "ramp-down; Student t over cycles (CR1 cluster-robust), 95 % (gear_id)")


@dataclass(frozen=True)
class ShiftEvent:
    """One logged shift between forward gears at its decision time."""

    cluster: str
    time_s: float
    up: bool
    context: Context
    gear_from: int
    gear_to: int
    speed_from_rad_per_s: float   # gearbox input speed in the old gear [rad/s]
    speed_to_rad_per_s: float     # in the new gear [rad/s]
    speed_m_per_s: float = 0.0    # roller speed at the decision
    accel_m_per_s2: float = 0.0   # roller acceleration at the decision (how fast the speeds move)
    lead_u_s: float = 0.0         # standard uncertainty of the back-dating [s]
    declutched: bool = False      # old-gear speed below idle: a pre-selection, not a schedule decision


@dataclass(frozen=True)
class BrakingEpisode:
    """One run of braking above the launch speed: the lowest gear engaged clutched-in during it."""

    cluster: str
    t_start_s: float
    lowest_gear: int


@dataclass(frozen=True)
class Estimate:
    """A schedule parameter: mean over its shifts, 95 % interval, shifts and cycles it rests on."""

    value: float
    ci: tuple[float, float]
    n_events: int
    n_clusters: int
    note: str = ""

    @property
    def identified(self) -> bool:
        return bool(np.isfinite(self.value) and np.all(np.isfinite(self.ci)))

    def to_json(self) -> dict[str, Any]:
        return {"value": self.value, "ci": list(self.ci), "n_events": self.n_events,
                "n_clusters": self.n_clusters, "note": self.note}


def not_identified(note: str, n_events: int = 0, n_clusters: int = 0) -> Estimate:
    return Estimate(float("nan"), (float("nan"), float("nan")), n_events, n_clusters, note)


def accel_m_per_s2(time_s: np.ndarray, speed_m_per_s: np.ndarray) -> np.ndarray:
    """Centred-difference acceleration over ±``ACCEL_HALF_S`` (NaN at the ends)."""
    t = np.asarray(time_s, float)
    v = np.asarray(speed_m_per_s, float)
    dt = float(np.median(np.diff(t))) if t.size > 1 else 1.0
    k = max(int(round(ACCEL_HALF_S / dt)), 1)
    a = np.full(v.size, np.nan)
    if v.size > 2 * k:
        a[k:-k] = (v[2 * k:] - v[:-2 * k]) / (t[2 * k:] - t[:-2 * k])
    return a


def wheel_force_n(time_s: np.ndarray, speed_m_per_s: np.ndarray, equivalent_mass_kg: float, f0_n: float,
                  f1_n_per_m_per_s: float, f2_n_per_m2_per_s2: float) -> np.ndarray:
    """Road-load-corrected wheel force F = m_eff·a + F_road(v) [N] (NaN where a is not defined)."""
    v = np.asarray(speed_m_per_s, float)
    a = accel_m_per_s2(time_s, v)
    return equivalent_mass_kg * a + road_load_force_n(np.maximum(v, 0.0), f0_n, f1_n_per_m_per_s, f2_n_per_m2_per_s2)


def _context(i: int, onset: int, brake: np.ma.MaskedArray | None, force_n: np.ndarray) -> Context:
    """The shift's context at decision sample ``i``; the brake switch counts up to the neutral ``onset``:
    a pedal pressed then is what a braking rule reacts to, and the back-dated decision time is uncertain
    by more than the switch's step (a press that triggers the shift reads on a sample after it)."""
    if brake is not None:
        seg = brake[i:max(onset, i + 1)]
        if bool(np.any(seg.filled(False))):
            return "braking"
    if np.isfinite(force_n[i]) and force_n[i] < 0.0:
        return "coasting" if brake is not None and not np.ma.getmaskarray(brake)[i] else "braking"
    return "driving"


def shifts_of(cluster: str, time_s: Any, gear: Any, speed_m_per_s: Any, total_ratio: Sequence[float] | np.ndarray,
              wheel_radius_m: float, idle_speed_rad_per_s: float, force_n: Any, *, shift_time_s: float,
              brake: Any = None, ramp_down_share: float = RAMP_DOWN_SHARE) -> list[ShiftEvent]:
    """The logged shifts of one cycle (module docstring). ``gear``: the current gear as logged (0 through
    a shift); ``total_ratio``: gearbox × final drive per gear; ``force_n``: :func:`wheel_force_n`;
    ``brake``: the brake switch (None or never available: contexts from the force alone)."""
    t = np.asarray(time_s, float)
    v = np.asarray(speed_m_per_s, float)
    g = np.asarray(gear, float)
    f = np.asarray(force_n, float)
    acc = accel_m_per_s2(t, v)
    if not (t.shape == v.shape == g.shape == f.shape):
        raise ValueError(f"time_s, gear, speed and force differ in length ({t.size}, {g.size}, {v.size}, {f.size})")
    ratios = np.asarray(total_ratio, float)
    br = usable_bool(brake) if brake is not None else None
    dt = float(np.median(np.diff(t))) if t.size > 1 else 0.0
    ev = shift_events(t, g, v)
    out: list[ShiftEvent] = []
    for up, idx, pairs in ((True, ev.upshift_index, ev.upshift_gears), (False, ev.downshift_index, ev.downshift_gears)):
        for i, (a, b) in zip(idx, pairs):
            a, b = int(a), int(b)
            if not (1 <= a <= ratios.size and 1 <= b <= ratios.size):
                continue
            # the neutral (or the new gear) shows after the ramp-down, somewhere in the raster step before i
            td = t[i] - ramp_down_share * shift_time_s - 0.5 * dt
            j = int(np.clip(np.searchsorted(t, td, side="right") - 1, 0, t.size - 1))
            vd = float(np.interp(td, t, v))
            w_from, w_to = vd * ratios[a - 1] / wheel_radius_m, vd * ratios[b - 1] / wheel_radius_m
            out.append(ShiftEvent(cluster, float(td), up, _context(j, int(i), br, f), a, b, w_from, w_to, vd,
                                  float(np.nan_to_num(acc[j])), RAMP_DOWN_U_SHARE * shift_time_s,
                                  declutched=bool(w_from < idle_speed_rad_per_s)))
    out.sort(key=lambda e: e.time_s)
    return out


def braking_episodes(cluster: str, time_s: Any, gear: Any, speed_m_per_s: Any, launch_speed_m_per_s: float,
                     braking: np.ndarray) -> list[BrakingEpisode]:
    """Runs of ``braking`` above the launch speed, each with the lowest engaged gear (neutral bridged)."""
    t = np.asarray(time_s, float)
    v = np.asarray(speed_m_per_s, float)
    eg = engaged_gear(gear, t, v)
    on = np.asarray(braking, bool) & (v >= launch_speed_m_per_s) & np.isfinite(eg) & (eg >= 1)
    edges = np.flatnonzero(np.diff(np.r_[0, on.astype(np.int8), 0]))
    return [BrakingEpisode(cluster, float(t[a]), int(np.min(eg[a:b]))) for a, b in zip(edges[::2], edges[1::2])]


def cluster_mean(values: Sequence[float] | np.ndarray, clusters: Sequence[str], level: float = LEVEL,
                 u_shared: float = 0.0) -> Estimate:
    """Mean of per-shift values with a Student t interval over clusters (CR1 variance of a mean), a
    shared standard uncertainty ``u_shared`` in quadrature (normal quantile)."""
    x = np.asarray(values, float)
    c = np.asarray(clusters, dtype=object)
    ok = np.isfinite(x)
    x, c = x[ok], c[ok]
    groups = sorted(set(c.tolist()))
    if x.size < MIN_EVENTS or len(groups) < MIN_CLUSTERS:
        return not_identified(f"{x.size} shift(s) in {len(groups)} cycle(s): need ≥ {MIN_EVENTS} in ≥ "
                              f"{MIN_CLUSTERS}", x.size, len(groups))
    mean = float(np.mean(x))
    g = len(groups)
    sums = np.array([np.sum(x[c == k] - mean) for k in groups])
    var = float(g / (g - 1) * np.sum(sums**2) / x.size**2)
    half_t = float(stats.t.ppf(0.5 + level / 2, g - 1)) * np.sqrt(var)
    half = float(np.hypot(half_t, float(stats.norm.ppf(0.5 + level / 2)) * u_shared))
    return Estimate(mean, (mean - half, mean + half), int(x.size), g)


def braking_form(events: Sequence[ShiftEvent]) -> Form | None:
    """The braking downshift rule the logs show (module docstring); None with fewer than MIN_EVENTS."""
    br = [e for e in events if e.context == "braking" and not e.up and not e.declutched]
    if len(br) < MIN_EVENTS:
        return None
    s_from = float(np.std(np.log([e.speed_from_rad_per_s for e in br])))
    s_to = float(np.std(np.log([e.speed_to_rad_per_s for e in br])))
    return "threshold" if s_from <= s_to else "target"


@dataclass(frozen=True)
class Check:
    """A stated schedule value against the statistic its form predicts (module docstring)."""

    parameter: str
    statistic: str
    stated: float
    estimate: Estimate

    @property
    def deviation(self) -> float:
        return self.estimate.value - self.stated

    @property
    def gap(self) -> float:
        """How far the interval lies from the stated value (0 when it covers it; NaN unidentified)."""
        if not self.estimate.identified:
            return float("nan")
        lo, hi = self.estimate.ci
        return float(max(lo - self.stated, self.stated - hi, 0.0))

    def p_value(self, allowance: float = 0.0) -> float:
        """Two-sided p of |deviation| beyond ``allowance`` on the interval's own scale (t, clusters − 1
        degrees of freedom): below 1 − LEVEL exactly when :meth:`excludes` holds; NaN unidentified."""
        e = self.estimate
        if not e.identified:
            return float("nan")
        se = 0.5 * (e.ci[1] - e.ci[0]) / float(stats.t.ppf(0.5 + LEVEL / 2, e.n_clusters - 1))
        t = (abs(self.deviation) - allowance) / se if se > 0 else np.inf
        return float(2.0 * stats.t.sf(t, e.n_clusters - 1)) if t > 0 else 1.0

    def excludes(self, allowance: float = 0.0) -> bool:
        """The interval lies beyond the stated value by more than ``allowance`` (same unit)."""
        lo, hi = self.estimate.ci
        return bool(self.estimate.identified and (lo > self.stated + allowance or hi < self.stated - allowance))

    def to_json(self) -> dict[str, Any]:
        return {"parameter": self.parameter, "statistic": self.statistic, "stated": self.stated,
                "deviation": self.deviation, "gap": self.gap, **self.estimate.to_json()}


@dataclass(frozen=True)
class ScheduleId:
    """The schedule the logs show: per-kind estimates, the braking rule's form, the lowest braking gear."""

    estimates: dict[str, Estimate]
    form: Form | None
    lowest_braking_gear: int | None
    lowest_gear_counts: dict[int, int]
    stated: ShiftSchedule
    governor_rad_per_s: float
    events: list[ShiftEvent] = field(default_factory=list)

    @property
    def n_declutched(self) -> int:
        return sum(e.declutched for e in self.events)

    def values(self) -> dict[str, float | int | None]:
        """The fitted schedule as vehicle parameters; what the logs do not identify keeps the stated
        (preset-applied) value. Under the target form the braking threshold is the governor (any speed)."""
        est = {k: e.value for k, e in self.estimates.items() if e.identified}
        out = self.stated_values()
        out[PARAM_UP] = est.get(PARAM_UP, out[PARAM_UP])
        out[PARAM_DOWN] = est.get(PARAM_DOWN, out[PARAM_DOWN])
        if self.form == "threshold" and PARAM_BRAKE in est:
            out[PARAM_BRAKE], out[PARAM_BRAKE_TO] = est[PARAM_BRAKE], None
            out[PARAM_COAST] = est.get(PARAM_COAST, est[PARAM_BRAKE])
        elif self.form == "target" and PARAM_BRAKE_TO in est:
            out[PARAM_BRAKE], out[PARAM_BRAKE_TO] = self.governor_rad_per_s, est[PARAM_BRAKE_TO]
            out[PARAM_COAST] = est.get(PARAM_COAST, self.governor_rad_per_s)
        elif PARAM_COAST in est:
            out[PARAM_COAST] = est[PARAM_COAST]
        if self.lowest_braking_gear is not None:
            out[PARAM_LOWEST] = self.lowest_braking_gear
        return out

    def overrides(self, parameters: Collection[str] | None = None) -> dict[str, Any]:
        """Vehicle overrides that make the model run the fitted schedule (the ``realistic`` setting means
        "the schedule's values as given", so no preset replaces them). With ``parameters`` only those take
        their fitted value, the rest the stated one; the braking rule (:data:`BRAKING_RULE`: threshold or
        target, coasting speed, lowest gear) moves as one."""
        fitted = self.values()
        if parameters is not None:
            keep = set(parameters)
            if keep & set(BRAKING_RULE):
                keep |= set(BRAKING_RULE)
            stated = self.stated_values()
            fitted = {k: (v if k in keep else stated[k]) for k, v in fitted.items()}
        return {"driveline.gear_strategy": "realistic", **fitted}

    def stated_values(self) -> dict[str, float | int | None]:
        s = self.stated
        return {PARAM_UP: s.upshift_rad_per_s, PARAM_DOWN: s.downshift_rad_per_s,
                PARAM_BRAKE: s.braking_downshift_rad_per_s, PARAM_COAST: s.coasting_downshift_rad_per_s,
                PARAM_BRAKE_TO: s.braking_to_rad_per_s or None, PARAM_LOWEST: s.lowest_braking_gear}

    def checks(self) -> list[Check]:
        """The stated schedule judged by what each of its values predicts for the logged shifts."""
        s, e = self.stated, self.estimates
        out = [Check(PARAM_UP, "engine speed at driving upshifts", s.upshift_rad_per_s, e[PARAM_UP]),
               Check(PARAM_DOWN, "engine speed at driving downshifts", s.downshift_rad_per_s, e[PARAM_DOWN])]
        if s.braking_to_rad_per_s > 0:  # a stated target: the new gear's speed at braking/coasting downshifts
            out.append(Check(PARAM_BRAKE_TO, "new-gear engine speed at braking downshifts", s.braking_to_rad_per_s,
                             e["braking_to_statistic"]))
        else:
            out.append(Check(PARAM_BRAKE, "engine speed at braking downshifts", s.braking_downshift_rad_per_s,
                             e[PARAM_BRAKE]))
            out.append(Check(PARAM_COAST, "engine speed at coasting downshifts", s.coasting_downshift_rad_per_s,
                             e[PARAM_COAST]))
        return out

    def to_json(self) -> dict[str, Any]:
        return {"form": self.form, "lowest_braking_gear": self.lowest_braking_gear,
                "lowest_gear_counts": {str(k): v for k, v in sorted(self.lowest_gear_counts.items())},
                "estimates": {k: v.to_json() for k, v in self.estimates.items()},
                "values": self.values(), "checks": [c.to_json() for c in self.checks()],
                "n_shifts": len(self.events), "n_declutched": self.n_declutched, "method": CI_METHOD}


def identify_schedule(events: Sequence[ShiftEvent], episodes: Sequence[BrakingEpisode], stated: ShiftSchedule,
                      governor_rad_per_s: float) -> ScheduleId:
    """The schedule from the shifts and braking stops of a set of cycles (module docstring)."""
    use = [e for e in events if not e.declutched]

    def pick(up: bool, context: Context, to: bool = False) -> Estimate:
        sel = [e for e in use if e.up == up and e.context == context]
        w = np.array([e.speed_to_rad_per_s if to else e.speed_from_rad_per_s for e in sel])
        # dω/dt = ω·a/v in a fixed gear: how far a wrong back-dating moves each speed
        rate = [wi * e.accel_m_per_s2 / e.speed_m_per_s * e.lead_u_s for wi, e in zip(w, sel) if e.speed_m_per_s > 0]
        u = abs(float(np.mean(rate))) if rate else 0.0
        return cluster_mean(w, [e.cluster for e in sel], u_shared=u)

    form = braking_form(use)
    to_stat = pick(False, "braking", to=True)
    est = {PARAM_UP: pick(True, "driving"), PARAM_DOWN: pick(False, "driving"), PARAM_COAST: pick(False, "coasting"),
           PARAM_BRAKE: pick(False, "braking"),
           PARAM_BRAKE_TO: to_stat if form == "target" else not_identified("the braking rule is a threshold"),
           "braking_to_statistic": to_stat}
    counts: dict[int, int] = {}
    for ep in episodes:
        counts[ep.lowest_gear] = counts.get(ep.lowest_gear, 0) + 1
    lowest = min(counts) if sum(counts.values()) >= MIN_EVENTS else None
    return ScheduleId(est, form, lowest, counts, stated, float(governor_rad_per_s), list(events))


# -- the engaged-gear agreement and what the model is extended with ---------------------------------

def gear_agreement(time_s: Any, logged_gear: Any, model_gear: Any, speed_m_per_s: Any) -> tuple[float, float]:
    """(moving seconds with the model's gear equal to the logged engaged gear, moving seconds with a known
    engaged gear): the AMT's neutral through each shift is bridged by the gear before it."""
    t = np.asarray(time_s, float)
    v = np.asarray(speed_m_per_s, float)
    eg = engaged_gear(logged_gear, t, v)
    mg = np.round(np.asarray(model_gear, float))
    dt = np.diff(t, append=t[-1] + (t[-1] - t[-2] if t.size > 1 else 0.0))
    moving = np.isfinite(v) & (v > STANDSTILL_M_PER_S) & np.isfinite(eg) & (eg >= 1)
    return float(np.sum(dt[moving & (mg == eg)])), float(np.sum(dt[moving]))


def _agreement(time_s: Any, logged_gear: Any, gear_before: Any, gear_after: Any, speed_m_per_s: Any
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    t = np.asarray(time_s, float)
    v = np.asarray(speed_m_per_s, float)
    eg = engaged_gear(logged_gear, t, v)
    moving = np.isfinite(v) & (v > STANDSTILL_M_PER_S) & np.isfinite(eg) & (eg >= 1)
    ga, gb = np.round(np.asarray(gear_after, float)), np.round(np.asarray(gear_before, float))
    return (ga == eg).astype(float) - (gb == eg), moving, ga != gb


def agreement_change(time_s: Any, logged_gear: Any, gear_before: Any, gear_after: Any, speed_m_per_s: Any
                     ) -> np.ndarray:
    """Per moving sample with a known engaged gear: agree(after) − agree(before) with the logged engaged
    gear (−1, 0 or +1); its mean is the gain in the share of moving time in the logged gear."""
    d, moving, _ = _agreement(time_s, logged_gear, gear_before, gear_after, speed_m_per_s)
    return d[moving]


def rejected(sid: ScheduleId, allowance: dict[str, float] | None = None) -> list[str]:
    """Parameters whose stated value the logged shifts exclude by more than ``allowance`` (rad/s)."""
    allow = allowance or {}
    return [c.parameter for c in sid.checks() if c.excludes(allow.get(c.parameter, 0.0))]


PRESETS = ("realistic", "initial")


def consistent_preset(sid: ScheduleId, vehicle: Any, allowance: dict[str, float] | None = None) -> str | None:
    """The ``gear_strategy`` preset whose schedule the logged shifts do not reject (each of its values
    inside its interval ± the allowance), the vehicle's own first; None when neither explains them."""
    own = vehicle.driveline.gear_strategy
    for preset in sorted(PRESETS, key=lambda p: p != own):
        sched = shift_schedule(vehicle.with_overrides({"driveline.gear_strategy": preset}))
        if not rejected(replace(sid, stated=sched), allowance):
            return preset
    return None


def fitted_overrides(sid: ScheduleId, vehicle: Any, allowance: dict[str, float] | None = None) -> dict[str, Any]:
    """What the model needs to run the schedule the logs show ({} when its own is not rejected): a preset
    that the logs do not reject, said as the preset; else the rejected values fitted (their braking rule
    as one) on top of the stated ones."""
    bad = rejected(sid, allowance)
    if not bad:
        return {}
    preset = consistent_preset(sid, vehicle, allowance)
    if preset is not None:
        return {"driveline.gear_strategy": preset}
    return sid.overrides(bad)
