"""Signature tests: does the residual carry a mechanism's fingerprint, beyond what a placebo gives?

Each screen returns a :class:`Screen`: the test statistic, its p-value (the larger of the placebo's
and the Newey–West one, so both must reject), where it was evaluated, the linearised amplitude with
its 95 % interval, whether the amplitude has the physical sign, and evidence arrays for the report.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from hhvalid.discover import stats
from hhvalid.discover.runner import (
    MOVING_AVERAGE_S,
    CampaignModel,
    channel_residual,
    moving_average,
)
from hhvalid.discover.screen import (
    GEAR_GUARD_S,
    MIN_SHIFT_S,
    N_PLACEBO,
    SEA_LEAD_S,
    SEA_POST_S,
    SEA_PRE_S,
    SPEED_BIN_M_PER_S,
    Screen,
    convert,
    untestable,
)
from hhvalid.discover.traces import (
    STANDSTILL_M_PER_S,
    CycleTrace,
)
from hhvalid.stats.hac import hac_ols

if TYPE_CHECKING:  # the mechanisms call these screens through their hooks: the type only
    from hhvalid.discover.mechanisms.base import Mechanism

# -- event: downshift fuelling ---------------------------------------------------------------------

def _strata(tr: CycleTrace) -> np.ndarray:
    eg = tr.engaged_gear
    g = np.round(np.nan_to_num(eg if eg is not None else np.zeros(tr.time_s.size))).astype(int)
    vb = np.floor(tr.speed() / SPEED_BIN_M_PER_S).astype(int)
    return vb * 100 + np.clip(g, 0, 99)


def screen_downshift(m: Mechanism, traces: Sequence[CycleTrace], rng: np.random.Generator,
                     n_placebo: int = N_PLACEBO) -> Screen:
    """SEA of the fuel-rate residual around logged downshifts, placebo matched on speed band × gear."""
    residuals, events, draws, keys = [], [], [], []
    for tr in traces:
        ev = tr.measured_downshifts()
        r = tr.fuel_residual()
        if ev.size == 0:
            continue
        guard = np.zeros(r.size, bool)
        half = int(round(GEAR_GUARD_S / tr.dt_s))
        for j in tr.gear_changes():
            guard[max(j - half, 0):j + half + 1] = True
        eligible = (~guard) & (tr.speed() > STANDSTILL_M_PER_S)
        # the sample *before* the shift carries the gear the event is matched on
        strata = _strata(tr)
        ev_strata = strata.copy()
        ev_strata[ev] = strata[np.maximum(ev - 1, 0)]
        d = (stats.matched_placebo_draws(ev, ev_strata, eligible, n_placebo, rng) if n_placebo
             else np.empty((0, ev.size), int))
        residuals.append(r)
        events.append(ev)
        draws.append(d)
        keys.append(tr.key)
    if not events:
        return untestable(m, "no logged downshifts")
    dt = traces[0].dt_s
    sea = stats.superposed_epoch(residuals, events, dt, SEA_PRE_S, SEA_POST_S,
                                 placebo_events=draws if n_placebo else None,
                                 seed=int(rng.integers(1 << 31)), lead_s=SEA_LEAD_S)
    if sea.n_events < 5:
        return untestable(m, f"only {sea.n_events} downshifts with a full window")
    # Newey–West check on the per-event excesses (events are near-independent once 6 s apart)
    kern = [stats.excess_kernel(r, dt, SEA_PRE_S, SEA_POST_S, SEA_LEAD_S) for r in residuals]
    a = np.concatenate([k[e] for k, e in zip(kern, events)])
    a = a[np.isfinite(a)]
    hac = hac_ols(a, np.ones((a.size, 1)))
    p = float(max(sea.p_value, hac.p[0])) if n_placebo else float(hac.p[0])
    name = m.parameters[0]
    g = 1000.0  # kg → g per shift
    sign_ok = bool(sea.excess * m.sign > 0) if m.sign else True
    return Screen(m.id, "SEA excess fuel per downshift [kg]", sea.excess, p,
                  f"{m.where}, {sea.n_events} events, response −{SEA_LEAD_S:g}…+{SEA_POST_S:g} s",
                  amplitude={name: sea.excess * g}, amplitude_ci={name: (sea.excess_ci[0] * g, sea.excess_ci[1] * g)},
                  sign_ok=sign_ok, n=sea.n_events, p_placebo=sea.p_value, p_hac=float(hac.p[0]),
                  evidence={"kind": "sea", "lags_s": sea.lags_s.tolist(), "mean_kg_per_s": sea.mean.tolist(),
                            "placebo_lo_kg_per_s": sea.placebo_band[0].tolist(),
                            "placebo_hi_kg_per_s": sea.placebo_band[1].tolist(),
                            "n_placebo": int(sea.placebo_excess.size)},
                  cycle_keys=keys)


# -- continuous: sensitivity regressors --------------------------------------------------------------

def standstill_pm_idle(tr: CycleTrace) -> np.ndarray:
    """Standstill with the DDPM idle (where the accumulator's sag is its own: heat loss, leakage)."""
    still = tr.standstill()
    if "pm_displacement_fraction" in tr.meas:
        still = still & (np.abs(np.nan_to_num(tr.meas["pm_displacement_fraction"])) < 0.05)
    return still


def steady(mask: np.ndarray, guard: int) -> np.ndarray:
    """``mask`` without the samples within ``guard`` samples of any sample outside it."""
    if guard <= 0:
        return mask
    near_out = np.convolve((~mask).astype(float), np.ones(2 * guard + 1), mode="same") > 0.5
    return mask & ~near_out


#: a mechanism's parameters whose split the runs may not separate (``Mechanism.common_scale``: F0 ∝ 1 and
#: F2 ∝ v² over a low-speed urban cycle's steady cruise are nearly collinear). Unless the split regression
#: separates them (VIF ≤ ``COMMON_SCALE_VIF`` and each coefficient significant), one common scale is tested
#: and fitted — the part of the error both share, which is what the fuel sees.
COMMON_SCALE_VIF = 5.0
COMMON_SCALE_ALPHA = 0.05


def _split_fit(y: np.ndarray, x: np.ndarray, groups: np.ndarray) -> dict[str, Any]:
    """Evidence of the per-parameter regression and whether it separates the parameters."""
    # regression through the origin: the uncentred correlation of the sensitivities sets the VIF
    norm = np.linalg.norm(x, axis=0)
    r = float(x[:, 0] @ x[:, 1] / (norm[0] * norm[1])) if np.all(norm > 0) else 1.0
    vif = float(1.0 / max(1.0 - r * r, 1e-12))
    fit = hac_ols(y, x, groups=groups)
    ok = bool(np.isfinite(vif) and vif <= COMMON_SCALE_VIF and np.all(fit.p < COMMON_SCALE_ALPHA))
    return {"separable": ok, "vif": vif, "beta": fit.beta.tolist(), "se": fit.se.tolist(),
            "p": fit.p.tolist(),
            "verdict": ("separated by these runs" if ok else
                        "not separable with these runs: one common scale of the parameters is fitted")}


MIN_WINDOW_S = 10.0  # standstill windows shorter than this carry no dwell-time information


def within_windows(r: np.ndarray, x: np.ndarray, mask: np.ndarray, min_len: int
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Residual and regressors referenced to the first sample of each condition window.

    The sag *during* a standstill is the signature (dwell-time dependence); a pressure level carried
    in from the driving before it belongs to other mechanisms and is removed by the reference.
    """
    r2, x2, m2 = np.zeros_like(r), np.zeros_like(x), np.zeros_like(mask)
    edges = np.flatnonzero(np.diff(np.r_[0, mask.astype(np.int8), 0]))
    for a, b in zip(edges[::2], edges[1::2]):
        if b - a < min_len:
            continue
        r2[a:b] = r[a:b] - r[a]
        x2[a:b] = x[a:b] - x[a]
        m2[a + 1:b] = True
    return r2, x2, m2


#: the held-out metric of the standstill sag (heat loss, leakage): measured where the mechanism acts (the
#: observable its physics moves), not a cycle-wide short-window RMS that transients dominate and level
#: effects barely move
STANDSTILL_SAG_METRIC = "standstill_pressure_sag_rms_pa (DDPM idle, from each stop's start)"


def where_metric(m: Mechanism, tr: CycleTrace, vehicle: Any) -> float:
    """RMS of the mechanism's channel residual inside the operating condition where it acts (from the
    logs only, so the samples are the same before and after a fix); NaN with too few samples."""
    r = channel_residual(tr, m.channel)
    if r is None:
        return float("nan")
    mask = m.metric_mask(tr, vehicle)
    if mask is None:
        return float("nan")
    mask = mask & np.isfinite(r)
    if m.windowed:
        r, _, mask = within_windows(np.nan_to_num(r), r[:, None], mask, int(round(MIN_WINDOW_S / tr.dt_s)))
    if mask.sum() < 10:
        return float("nan")
    return float(np.sqrt(np.mean(r[mask] ** 2)))


def _sim_channel(tr: CycleTrace, channel: str) -> np.ndarray:
    key = {"fuel": "fuel_rate_kg_per_s", "pressure": "hp_pressure_pa", "pm_torque": "pm_torque_nm"}[channel]
    x = tr.sim[key]
    if channel == "fuel":
        x = moving_average(x, max(int(round(MOVING_AVERAGE_S / tr.dt_s)), 1))
    return x


def within_condition_placebo(masks: Sequence[tuple[np.ndarray, np.ndarray, np.ndarray]],
                              comb: Sequence[np.ndarray], rng: np.random.Generator) -> tuple[float, np.ndarray]:
    """Placebo inside the condition: each cycle's in-window samples (windows in time order) as one series,
    the regressor rotated over it by at least the longest window, so a window's regressor lands on
    another window's residual — never on the zeros outside the windows, where it could not fail."""
    ys, xs, longest = [], [], 1
    for (r, _, mk), cb in zip(masks, comb):
        ys.append(r[mk])
        xs.append(cb[mk])
        edges = np.flatnonzero(np.diff(np.r_[0, mk.astype(np.int8), 0]))
        if edges.size:
            longest = max(longest, int(np.max(edges[1::2] - edges[::2])))
    return stats.circular_shift_placebo(ys, xs, N_PLACEBO, longest, rng)


def sensitivity(model: CampaignModel, m: Mechanism, overrides: dict[str, Any], cycles: Sequence[Any]
                ) -> list[tuple[CycleTrace, list[np.ndarray]]]:
    """Per cycle: the base trace and, per parameter, ``ŝ(θ + step) − ŝ(θ)`` on the mechanism's channel."""
    out = []
    for c in cycles:
        base = model.trace(c, overrides)
        phis = []
        veh = model.vehicle_for(c, overrides)
        for p, s, lg in zip(m.parameters, m.step, m.log):
            v = float(veh.get(p))
            pert = model.trace(c, {**overrides, p: v * s if lg else v + s})
            phis.append(_sim_channel(pert, m.channel) - _sim_channel(base, m.channel))
        out.append((base, phis))
    return out


def screen_continuous(m: Mechanism, model: CampaignModel, overrides: dict[str, Any], cycles: Sequence[Any],
                      rng: np.random.Generator) -> Screen:
    """Regress the channel residual on the model's sensitivity inside the mechanism's condition."""
    sens = sensitivity(model, m, overrides, cycles)
    ys, xs, gs, masks, keys = [], [], [], [], []
    design: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for g, (tr, phis) in enumerate(sens):
        r = channel_residual(tr, m.channel)
        if r is None:
            continue
        veh = model.vehicle_for(model.cycles[[c.key for c in model.cycles].index(tr.key)], overrides)
        mask = m.where_mask(tr, veh, phis[0]) & np.isfinite(r)
        x = m.regressors(np.column_stack(phis), tr, veh)
        if m.windowed:
            r, x, mask = within_windows(r, x, mask, int(round(MIN_WINDOW_S / tr.dt_s)))
        mask &= np.all(np.isfinite(x), axis=1) & (np.abs(x).sum(axis=1) > 0)
        if mask.sum() < 20:
            continue
        ys.append(r[mask])
        xs.append(x[mask])
        gs.append(np.full(int(mask.sum()), g))
        masks.append((r, x, mask))
        keys.append(tr.key)
        design[tr.key] = (r[mask], x[mask])
    if not ys:
        return untestable(m, "the model does not respond to the parameter where the mechanism shows")
    y, x, groups = np.concatenate(ys), np.vstack(xs), np.concatenate(gs)
    split: dict[str, Any] = {}
    common = False
    if m.common_scale:
        split = _split_fit(y, x, groups)
        common = not split["separable"]
    if common:  # one shared change: the sum of the sensitivities is the regressor of a common step
        x = x.sum(axis=1, keepdims=True)
        masks = [(r, xm.sum(axis=1, keepdims=True), mk) for r, xm, mk in masks]
        design = {k: (yy, xx.sum(axis=1, keepdims=True)) for k, (yy, xx) in design.items()}
    fit = hac_ols(y, x, groups=groups)
    if not np.all(np.isfinite(fit.beta)):
        return untestable(m, "sensitivity regression is singular")
    p_hac = fit.wald_p()
    # placebo on the fitted combination of regressors, rotated within each cycle
    comb = [xm @ fit.beta for _, xm, _ in masks]
    if m.windowed:
        t_obs, t_pl = within_condition_placebo(masks, comb, rng)
    else:
        t_obs, t_pl = stats.circular_shift_placebo(
            [r for r, _, _ in masks], [np.where(mk, cb, 0.0) for (_, _, mk), cb in zip(masks, comb)],
            N_PLACEBO, max(int(round(MIN_SHIFT_S / sens[0][0].dt_s)), 1), rng, masks=[mk for _, _, mk in masks])
    p_pl = float((1 + np.sum(np.abs(t_pl) >= abs(t_obs))) / (1 + t_pl.size))
    if not m.placebo:
        p_pl = float("nan")
    amp, amp_ci, start = {}, {}, {}
    ci = fit.ci()
    veh0 = model.vehicle_for(model.cycles[[c.key for c in model.cycles].index(keys[0])], overrides)
    for i, (p, s, lg) in enumerate(zip(m.parameters, m.step, m.log)):
        i = 0 if common else i
        v0 = float(veh0.get(p))
        start[p] = v0
        amp[p] = convert(fit.beta[i], v0, s, lg)
        lo, hi = sorted((convert(ci[i, 0], v0, s, lg), convert(ci[i, 1], v0, s, lg)))
        amp_ci[p] = (lo, hi)
    sign_ok = True
    if m.sign:
        sign_ok = all(np.sign(a) == m.sign for a in amp.values())
    return Screen(m.id, f"t of the sensitivity regression ({'Wald χ²' if x.shape[1] > 1 else 'HAC'})",
                  float(t_obs), float(np.nanmax([p_pl, p_hac])), f"{m.where}, {int(y.size)} samples",
                  amplitude=amp, amplitude_ci=amp_ci, sign_ok=sign_ok, n=int(y.size), p_placebo=p_pl,
                  p_hac=p_hac, regressors=[np.where(mk, cb, 0.0) for (_, _, mk), cb in zip(masks, comb)],
                  residuals=[np.where(mk, rr, np.nan) for rr, _, mk in masks],
                  cycle_keys=keys, design=design, start=start, common=common,
                  evidence={"kind": "regression", "beta": fit.beta.tolist(), "se": fit.se.tolist(),
                            "t_placebo_q": np.quantile(t_pl, [0.025, 0.5, 0.975]).tolist(), "t": float(t_obs),
                            **({"split": split} if split else {})})


# -- structural: direct signatures -------------------------------------------------------------------

def alternative(m: Mechanism, model: CampaignModel, overrides: dict[str, Any]) -> dict[str, Any]:
    name = m.parameters[0]
    return {name: m.alternative_value(model.value(name, overrides))}


def screen_structural(m: Mechanism, model: CampaignModel, overrides: dict[str, Any], cycles: Sequence[Any]
                      ) -> Screen:
    """Agreement of the direct signature with the logs: alternative setting vs current setting."""
    alt = alternative(m, model, overrides)
    ys, gs, keys = [], [], []
    ep_means: list[np.ndarray] = []
    ep_groups: list[np.ndarray] = []
    differs = False
    for g, c in enumerate(cycles):
        base, other = model.trace(c, overrides), model.trace(c, {**overrides, **alt})
        part = m.agreement(model, c, base, other, overrides)
        if part is None:
            continue
        d, diff, episodes = part
        differs |= diff
        if episodes is not None:
            ep_means.append(episodes)
            ep_groups.append(np.full(episodes.size, g))
        ys.append(d)
        gs.append(np.full(d.size, g))
        keys.append(c.key)
    if not ys:
        return untestable(m, "the logs lack the signals of its direct signature")
    if not differs:
        return untestable(m, f"{alt} does not change the model on these cycles")
    y = np.concatenate(ys)
    fit = hac_ols(y, np.ones((y.size, 1)), groups=np.concatenate(gs))
    stat = float(fit.beta[0])
    name = m.parameters[0]
    p, sign_ok = float(fit.p[0]), stat > 0
    evidence: dict[str, Any] = {"kind": "agreement", "mean": stat, "se": float(fit.se[0])}
    if ep_means:
        e = np.concatenate(ep_means)
        if e.size < MIN_EPISODES:
            return untestable(m, f"only {e.size} episodes where the two settings disagree")
        ep = hac_ols(e, np.ones((e.size, 1)), groups=np.concatenate(ep_groups))
        p, sign_ok = float(ep.p[0]), sign_ok and float(ep.beta[0]) > 0
        evidence.update({"episodes": int(e.size), "episode_mean": float(ep.beta[0]),
                         "episode_se": float(ep.se[0]), "p_episodes": p, "p_moving_time": float(fit.p[0])})
    return Screen(m.id, "gain in agreement with the logs [share of moving time]", stat, p,
                  m.where, sign_ok=sign_ok, n=int(y.size), p_hac=p,
                  note="structural: judged by its direct signature and the held-out gain (no placebo)",
                  amplitude={name: alt[name]}, cycle_keys=keys, alternative=alt, evidence=evidence)


#: a structural switch with per-episode signatures (clutched motoring) is tested on the episodes where the
#: two settings' models disagree (the only samples that carry information about the choice): per episode
#: the mean of agree(alternative) − agree(current) with the logs, Newey–West over the episodes. Over all
#: moving time the same signature is diluted by the ~98 % of samples where both settings agree.
MIN_EPISODES = 5


def episode_means(d: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Mean of ``d`` over each contiguous run of ``mask``."""
    edges = np.flatnonzero(np.diff(np.r_[0, mask.astype(np.int8), 0]))
    return np.array([float(np.mean(d[a:b])) for a, b in zip(edges[::2], edges[1::2])])


def screen(m: Mechanism, model: CampaignModel, overrides: dict[str, Any], cycles: Sequence[Any],
           rng: np.random.Generator) -> Screen:
    """The signature test of mechanism ``m`` on ``cycles`` under the model with ``overrides``."""
    if not cycles:
        return untestable(m, f"needs {', '.join(m.needs) or 'cycles'} of {'/'.join(m.configurations)}")
    return m.screen(model, overrides, cycles, rng)
