"""Fitting mechanisms with calibrate's machinery, and their held-out gain.

Held-out protocol: leave one *session* out when the mechanism's cycles span two or more sessions (the
cycles of a session share the truck's state and the day), else leave one cycle out (every cycle is
simulated from its own measured start pressure on its own measured speed; samples are never split).
A mechanism's parameters are fitted on the other folds and its metric is measured on the left-out one
where the mechanism acts (its ``held_out_metric``, :mod:`hhvalid.discover.mechanisms`; event and structural
mechanisms: their own direct metric): ``gain = 1 − metric_after / metric_before``, with the cycle fuel
error and the pressure RMS recorded as guards. Structural switches have nothing to fit: each cycle is
its own fold.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from hhvalid.calibrate.fit import FitResult, fit_parameters
from hhvalid.contracts import CycleData
from hhvalid.discover.runner import CampaignModel, channel_metric, channel_residual
from hhvalid.discover.signatures import MIN_WINDOW_S, sensitivity, within_windows
from hhvalid.discover.traces import make_trace
from hhvalid.validate.cooling import fit_session_tau, pooled_tau

if TYPE_CHECKING:  # the mechanisms call these fits through their hooks: the type only
    from hhvalid.discover.mechanisms.base import Mechanism

FIT_STEP_S = 1.0  # residual samples fed to least squares (the 2 s fuel mean is not thinner than this)


@dataclass(frozen=True)
class Fold:
    held_out: str
    before: float
    after: float
    estimate: dict[str, Any]
    #: guard observable → (before, after) on the held-out cycles
    guards: dict[str, tuple[float, float]] = field(default_factory=dict)

    @property
    def gain(self) -> float:
        return 1.0 - self.after / self.before if self.before > 0 else float("nan")


#: the held-out gain a fix must show where it acts: ≥ 1 % on average and on ≥ 2/3 of the folds
MIN_GAIN = 0.01
MIN_SHARE_IMPROVED = 2.0 / 3.0


@dataclass(frozen=True)
class Loco:
    metric: str
    folds: tuple[Fold, ...]
    notes: tuple[str, ...] = ()
    values: dict[str, Any] = field(default_factory=dict)
    by: str = "cycle"  # held-out unit: "session" or "cycle"
    #: held-out units whose training cycles gave no estimate (no evidence of the mechanism in them)
    skipped: tuple[str, ...] = ()

    @property
    def gains(self) -> np.ndarray:
        return np.array([f.gain for f in self.folds], dtype=float)

    @property
    def mean_gain(self) -> float:
        g = self.gains
        return float(np.nanmean(g)) if g.size else float("nan")

    @property
    def share_improved(self) -> float:
        g = self.gains
        return float(np.mean(g > 0)) if g.size else 0.0

    @property
    def improves(self) -> bool:
        """The held-out gain rule (:data:`MIN_GAIN` on average, :data:`MIN_SHARE_IMPROVED` of the folds)."""
        return self.mean_gain >= MIN_GAIN and self.share_improved >= MIN_SHARE_IMPROVED - 1e-9

    def stability(self, reference: dict[str, float]) -> tuple[bool, float]:
        """Fold estimates share the sign of the change and scatter < half its size (CV < 0.5)."""
        worst = 0.0
        for name, ref in reference.items():
            vals = np.array([float(f.estimate[name]) for f in self.folds if name in f.estimate])
            if vals.size < 2:
                return False, float("inf")
            d = vals - float(self.values.get(f"{name}:start", 0.0))
            dref = ref - float(self.values.get(f"{name}:start", 0.0))
            if dref == 0 or np.any(np.sign(d) != np.sign(dref)):
                return False, float("inf")
            worst = max(worst, float(np.std(d, ddof=1) / abs(np.mean(d))))
        return worst < 0.5, worst


def _masks(model: CampaignModel, mechs: Sequence[Mechanism], overrides: dict[str, Any],
           cycles: Sequence[CycleData]) -> dict[tuple[str, str], tuple[np.ndarray, bool]]:
    """Per (cycle, channel): the union of the mechanisms' conditions and whether it is windowed."""
    out: dict[tuple[str, str], tuple[np.ndarray, bool]] = {}
    for m in mechs:
        rel = {c.key for c in model.relevant_for(m)}
        cyc = [c for c in cycles if c.key in rel]
        for c, (tr, phis) in zip(cyc, sensitivity(model, m, overrides, cyc)):
            mk = m.where_mask(tr, model.vehicle_for(c, overrides), phis[0])
            key = (c.key, m.channel)
            prev = out.get(key)
            out[key] = (mk | prev[0], prev[1] and m.windowed) if prev else (mk, m.windowed)
    return out


def _block(tr: Any, channel: str, mask: np.ndarray, windowed: bool) -> np.ndarray | None:
    """The channel residual inside the mechanisms' condition every FIT_STEP_S, divided by √n so the
    block weighs as one RMS value (windowed: referenced to each window's first sample)."""
    r = channel_residual(tr, channel)
    if r is None:
        return None
    r = np.nan_to_num(r)
    m = mask.copy()
    if windowed:
        r, _, m = within_windows(r, r[:, None], m, int(round(MIN_WINDOW_S / tr.dt_s)))
    step = max(int(round(FIT_STEP_S / tr.dt_s)), 1)
    e = r[m][::step]
    return e / np.sqrt(max(e.size, 1)) if e.size else None


def fit_mechanisms(model: CampaignModel, mechs: Sequence[Mechanism], overrides: dict[str, Any],
                   cycles: Sequence[CycleData], max_nfev: int = 30) -> FitResult | None:
    """Fit the parameters of ``mechs`` on ``cycles`` with calibrate's ``fit_parameters``.

    The residual is each mechanism's channel *inside its condition* (the samples its signature test
    uses), one block per cycle and channel, scaled by its RMS under the start values so cycles and
    channels weigh alike.
    """
    veh0 = {}
    for cfg, v in model.base.items():
        ov = model.for_configuration(cfg, overrides)
        veh0[cfg] = v.with_overrides(ov) if ov else v
    ref = veh0.get("hybrid", next(iter(veh0.values())))
    params: dict[str, tuple[float, float]] = {}
    for m in mechs:
        for p, (lo, hi) in zip(m.parameters, m.bounds(ref)):
            params[p] = (lo, hi)
    if not params or not cycles:
        return None
    masks = _masks(model, mechs, overrides, cycles)
    scales: dict[tuple[str, str], float] = {}
    for c in cycles:
        tr = model.trace(c, overrides)
        for (key, ch), (mk, win) in masks.items():
            if key == c.key:
                blk = _block(tr, ch, mk, win)
                if blk is not None:
                    scales[(key, ch)] = 1.0 / max(float(np.sqrt(np.sum(blk**2))), 1e-30)
    if not scales:
        return None
    fit_cycles = [c for c in cycles if any(k == c.key for k, _ in scales)]

    def residual_fn(cycle: CycleData, sim: Any, prep: Any) -> list[np.ndarray]:
        tr = make_trace(cycle, sim, model.measured(cycle))
        out = []
        for (key, ch), (mk, win) in masks.items():
            if key == cycle.key and (key, ch) in scales:
                blk = _block(tr, ch, mk, win)
                if blk is not None:
                    out.append(blk * scales[(key, ch)])
        return out

    x0 = {p: float(np.clip(float(ref.get(p)), *params[p])) for p in params}
    return fit_parameters(model.prep, fit_cycles, params, veh0, residual_fn, x0=x0, max_nfev=max_nfev)


def estimate(model: CampaignModel, m: Mechanism, overrides: dict[str, Any], cycles: Sequence[CycleData],
             max_nfev: int = 15) -> dict[str, float] | None:
    """Parameter values of ``m`` fitted on ``cycles`` (the mechanism's ``estimate`` hook).

    By default a direct estimator takes its signature's own estimate; event mechanisms use the
    dispensed-fuel balance per event (:func:`event_estimate`): least squares on the whole trace would
    spread the per-event fuel over the model's *own* events, which differ in number and timing from the
    truck's; the others are fitted by trace least squares (:func:`fit_mechanisms`).
    """
    return m.estimate(model, overrides, cycles, max_nfev=max_nfev)


def _differs(a: Any, b: Any) -> bool:
    return any(not np.array_equal(a.sim[k], b.sim[k]) for k in ("gear", "fuel_rate_kg_per_s", "mode")
               if k in a.sim and k in b.sim)


def _clip(m: Mechanism, model: CampaignModel, overrides: dict[str, Any], name: str, value: float) -> float:
    """Keep a linearised estimate inside the mechanism's physical bounds (around the model's value)."""
    ref = model.base.get("hybrid") or next(iter(model.base.values()))
    lo, hi = m.bounds(ref)[m.parameters.index(name)]
    return float(np.clip(value, lo, hi))


def cooling_tau(model: CampaignModel, overrides: dict[str, Any], cycles: Sequence[CycleData]
                ) -> tuple[float, tuple[float, float]]:
    """Thermal time constant from the logged standstill sags (validate's cooling fit, one τ per cycle,
    pooled in log space): the gas law gives P∞, the model's leakage is accounted for."""
    fits = []
    for c in cycles:
        if "hp_pressure_pa" not in c.frame.columns:
            continue
        veh = model.vehicle_for(c, overrides)
        # the fit reads only the logged pressure and the accumulator (not its τ, which it fits) and DDPM
        # sections, so rounds and folds that change other parameters reuse it
        key = (c.key, veh.accumulator.model_dump_json(exclude={"tau_s"}), veh.ddpm.model_dump_json())
        if key not in model.cooling_fits:
            model.cooling_fits[key] = fit_session_tau(c.key, c.frame, veh)
        f = model.cooling_fits[key]
        if f is not None:
            fits.append(f)
    return pooled_tau(fits) if fits else (float("nan"), (float("nan"), float("nan")))


def event_balance(model: CampaignModel, m: Mechanism, overrides: dict[str, Any], cycles: Sequence[CycleData]
                  ) -> dict[str, list[float]]:
    """Per cycle: the per-downshift fuel that closes the cycle's fuel balance (dispensed, logger-
    corrected D against the model), ``v + (D − S)/n_model_downshifts`` [g].

    The superposed epochs *locate* the extra fuel at the downshifts; its *amount* comes from the
    dispensed fuel, because a CAN fuel rate held over its 100 ms message period misstates short pulses.
    """
    out: dict[str, list[float]] = {p: [] for p in m.parameters}
    for c in cycles:
        if c.measured_fuel_kg is None:
            continue
        tr = model.trace(c, overrides)
        run = tr.sim_summary
        n = float(run.n_downshifts if run is not None and run.n_downshifts
                  else np.sum(np.diff(np.round(tr.sim["gear"])) < 0))
        s_kg = float(run.fuel_kg if run is not None else np.nansum(tr.sim["fuel_rate_kg_per_s"]) * tr.dt_s)
        if n < 5:
            continue
        for p in m.parameters:
            v = float(model.value(p, overrides, c.configuration))
            out[p].append(v + 1000.0 * (float(c.measured_fuel_kg) - s_kg) / n)
    return out


def event_estimate(model: CampaignModel, m: Mechanism, overrides: dict[str, Any],
                    cycles: Sequence[CycleData]) -> dict[str, float] | None:
    """Mean over cycles of :func:`event_balance`, iterated twice (the model's shifts move with it)."""
    cur = dict(overrides)
    for _ in range(2):
        per = event_balance(model, m, cur, cycles)
        if not all(per[p] for p in m.parameters):
            return None
        cur = {**cur, **{p: max(float(np.mean(per[p])), 0.0) for p in m.parameters}}
    return {p: cur[p] for p in m.parameters}


def fold_groups(cycles: Sequence[CycleData]) -> tuple[str, list[list[CycleData]]]:
    """Held-out folds: whole sessions when the cycles span two or more (cycles of one session share the
    truck's state and the day's conditions), else single cycles (one session: each cycle starts from its
    own measured state, the best split it has)."""
    by_session: dict[str, list[CycleData]] = {}
    for c in cycles:
        by_session.setdefault(c.session_id, []).append(c)
    if len(by_session) >= 2:
        return "session", list(by_session.values())
    return "cycle", [[c] for c in cycles]


#: the observables a fix must not make worse on the held-out cycles, whatever its own metric
GUARD_CHANNELS = ("cumulative_fuel", "pressure")


def metric_of(model: CampaignModel, m: Mechanism, key: str, cycle: CycleData, overrides: dict[str, Any],
              vehicle: Any) -> float:
    """A held-out metric: ``where:<id>`` where the mechanism acts (its ``where_metric`` hook), else a channel's."""
    tr = model.trace(cycle, overrides)
    if key.startswith("where:"):
        return m.where_metric(model, tr, cycle, overrides, vehicle)
    return channel_metric(tr, key, vehicle)


def _mean(vals: Sequence[float]) -> float:
    v = [x for x in vals if np.isfinite(x)]
    return float(np.mean(v)) if v else float("nan")


def metric_key(m: Mechanism) -> str:
    return m.metric_key


def loco(model: CampaignModel, m: Mechanism, overrides: dict[str, Any], cycles: Sequence[CycleData],
         alternative: dict[str, Any] | None = None, screen: Any = None) -> Loco:
    """Held-out gain of mechanism ``m`` where it acts, over session folds (:func:`fold_groups`).

    Continuous mechanisms screened by a sensitivity regression are fitted on the training cycles by
    one Gauss–Newton step of that regression (the same residual, condition and regressors); the
    held-out cycles are then simulated with the nonlinear model at the fitted value. Each fold also
    records the guard observables (cycle fuel error, pressure RMS) before and after.
    """
    key = metric_key(m)
    folds = []
    start = {p: model.value(p, overrides) for p in m.parameters}
    values: dict[str, Any] = {f"{p}:start": v for p, v in start.items() if isinstance(v, (int, float))}
    if m.kind == "structural":
        assert alternative is not None
        for c in cycles:
            base, alt = model.trace(c, overrides), model.trace(c, {**overrides, **alternative})
            if not _differs(base, alt):
                continue  # e.g. the baseline preset already has the alternative gear strategy
            veh = model.vehicle_for(c, overrides)
            folds.append(Fold(c.key, channel_metric(base, key, veh), channel_metric(alt, key, veh),
                              dict(alternative), _guards(model, [c], overrides, {**overrides, **alternative})))
        return Loco(key, tuple(folds), values=values, by="cycle")
    by, groups = fold_groups(cycles)
    if len(groups) < 2:
        return Loco(key, (), ("fewer than two cycles: no held-out cycle",), values, by=by)
    skipped = []
    for held in groups:
        hk = {c.key for c in held}
        train = [x for x in cycles if x.key not in hk]
        if screen is not None and getattr(screen, "design", None) and (not m.direct_estimator
                                                                       or getattr(screen, "common", False)):
            # a common road-load scale keeps the screen's split decision in every fold: re-deciding on
            # three cycles would let a fold split F0/F2 the full runs cannot separate
            d = screen.linearised_change(m, [x.key for x in train])
            est = None if d is None else {p: _clip(m, model, overrides, p, screen.start[p] + d[p]) for p in d}
        else:
            est = estimate(model, m, overrides, train)
        if est is None:
            skipped.append(held[0].session_id if by == "session" else held[0].key)
            continue
        after_ov = {**overrides, **est}
        pairs = m.held_out_pairs(model, overrides, est, held)
        if pairs is not None:  # an estimate against an estimate (the pre-charge from the held-out p–V)
            before, after = _mean([x[0] for x in pairs]), _mean([x[1] for x in pairs])
        else:
            vehs = [model.vehicle_for(c, overrides) for c in held]
            before = _mean([metric_of(model, m, key, c, overrides, v) for c, v in zip(held, vehs)])
            after = _mean([metric_of(model, m, key, c, after_ov, v) for c, v in zip(held, vehs)])
        label = held[0].session_id if by == "session" else held[0].key
        folds.append(Fold(label, before, after, est, _guards(model, held, overrides, after_ov)))
    return Loco(key, tuple(folds), values=values, by=by, skipped=tuple(skipped))


def _guards(model: CampaignModel, held: Sequence[CycleData], before: dict[str, Any], after: dict[str, Any]
            ) -> dict[str, tuple[float, float]]:
    out = {}
    for ch in GUARD_CHANNELS:
        b = _mean([channel_metric(model.trace(c, before), ch) for c in held])
        a = _mean([channel_metric(model.trace(c, after), ch) for c in held])
        if np.isfinite(b) and np.isfinite(a):
            out[ch] = (b, a)
    return out
