"""Signature tests: does the residual carry a mechanism's fingerprint, beyond what a placebo gives?

Each screen returns a :class:`Screen`: the test statistic, its p-value (the larger of the placebo's
and the Newey–West one, so both must reject), where it was evaluated, the linearised amplitude with
its 95 % interval, whether the amplitude has the physical sign, and evidence arrays for the report.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from hhvalid.discover import stats
from hhvalid.discover.catalogue import Mechanism
from hhvalid.discover.direct import screen_precharge, screen_torque_plateau
from hhvalid.discover.runner import (
    METRIC_NAMES,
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
    motoring_declutched_measured,
    motoring_declutched_simulated,
)
from hhvalid.model.ddpm import coefficients_for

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
    hac = stats.hac_ols(a, np.ones((a.size, 1)))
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

def where_mask(m: Mechanism, tr: CycleTrace, vehicle: Any, phi: np.ndarray) -> np.ndarray:
    """The operating condition (from the logs) in which mechanism ``m`` is tested."""
    idle = float(vehicle.engine.idle_speed_rad_per_s)
    still = tr.standstill()
    if m.id == "idle_fuel_offset":
        # settled idle only: the CAN fuel rate lags the engine by its reporting delay and hold (a few
        # tenths of a second), so the first samples of a stop still read the overrun's fuel cut
        return steady(still & tr.engine_on(idle), int(round(IDLE_SETTLE_S / tr.dt_s)))
    if m.id == "road_load_error":
        return steady(tr.cruise(), int(round(STEADY_GUARD_S / tr.dt_s)))
    if m.id in ("accumulator_heat_loss", "pump_leakage"):
        if "pm_displacement_fraction" in tr.meas:
            still = still & (np.abs(np.nan_to_num(tr.meas["pm_displacement_fraction"])) < 0.05)
        return still
    if m.id == "precharge_loss":
        p0 = float(vehicle.accumulator.precharge_pa)
        return np.nan_to_num(tr.meas.get("hp_pressure_pa", np.zeros(tr.time_s.size))) > 1.05 * p0
    if m.id == "pto_torque_limit":
        return np.abs(phi) > 1.0  # [N·m]: where lowering the limit changes the model's torque
    return np.ones(tr.time_s.size, bool)


#: road load is tested in *steady* cruise: a cruise sample this close to a non-cruise one still carries
#: the transient's fuel misplaced in time — the CAN rate's ECU delay and smoothing (≤ 0.6 s), half the
#: 2 s residual mean and half the 1 s speed-difference stencil. On the rig's clean JE05-midtown
#: campaign (seed 0) all cruise samples give F0 × 1.11 (p ≈ 5e-19), steady ones F0 × 1.01 (p = 0.7);
#: with F0, F2 × 1.10 hidden, all cruise samples give F0 × 1.20, steady ones F0 × 1.10, F2 × 1.11.
STEADY_GUARD_S = 2.5
#: [s] guard around each standstill for the idle-load signature (see :func:`where_mask`)
IDLE_SETTLE_S = 1.0


def steady(mask: np.ndarray, guard: int) -> np.ndarray:
    """``mask`` without the samples within ``guard`` samples of any sample outside it."""
    if guard <= 0:
        return mask
    near_out = np.convolve((~mask).astype(float), np.ones(2 * guard + 1), mode="same") > 0.5
    return mask & ~near_out


#: parameters whose split the runs may not separate: F0 (∝ 1) and F2 (∝ v²) over a low-speed urban
#: cycle's steady cruise are nearly collinear. Unless the split regression separates them (VIF ≤
#: ``COMMON_SCALE_VIF`` and each coefficient significant), one common scale of the road load is tested
#: and fitted — the part of the error both share, which is what the fuel sees.
COMMON_SCALE = ("road_load_error",)
COMMON_SCALE_VIF = 5.0
COMMON_SCALE_ALPHA = 0.05


def _split_fit(y: np.ndarray, x: np.ndarray, groups: np.ndarray) -> dict[str, Any]:
    """Evidence of the per-parameter regression and whether it separates the parameters."""
    # regression through the origin: the uncentred correlation of the sensitivities sets the VIF
    norm = np.linalg.norm(x, axis=0)
    r = float(x[:, 0] @ x[:, 1] / (norm[0] * norm[1])) if np.all(norm > 0) else 1.0
    vif = float(1.0 / max(1.0 - r * r, 1e-12))
    fit = stats.hac_ols(y, x, groups=groups)
    ok = bool(np.isfinite(vif) and vif <= COMMON_SCALE_VIF and np.all(fit.p < COMMON_SCALE_ALPHA))
    return {"separable": ok, "vif": vif, "beta": fit.beta.tolist(), "se": fit.se.tolist(),
            "p": fit.p.tolist(),
            "verdict": ("separated by these runs" if ok else
                        "not separable with these runs: one common scale of the parameters is fitted")}


WINDOWED = ("accumulator_heat_loss", "pump_leakage")
#: a regressor ∝ 1 over the whole drive has no null region for a circular shift to land in: its
#: shifted copies still carry the effect, so only the Newey–West Wald test (and the held-out gain) decide
NO_PLACEBO = ("road_load_error",)
MIN_WINDOW_S = 10.0  # standstill windows shorter than this carry no dwell-time information


GAS_STIFFNESS_EXPONENT = 1.7  # dp/dV of the gas ∝ p^(1 + 1/γ), γ ≈ 1.4 for a quick sag (docs/physics.md §1)


def _leak_level_factor(tr: CycleTrace, vehicle: Any) -> np.ndarray:
    """Rescale the model's leakage sensitivity to the *logged* pressure level.

    Leakage flow ∝ Δp^n and the sag it causes ∝ flow · dp/dV; where the model's pressure level is
    off (a mis-modelled regeneration before the standstill), its sag per unit leakage would be too,
    so the regressor is evaluated at the logged level: × (p_logged/p_model)^(n + 1.7).
    """
    n = float(coefficients_for(vehicle)[8])
    pm, ps = tr.meas.get("hp_pressure_pa"), tr.sim.get("hp_pressure_pa")
    if pm is None or ps is None:
        return np.ones(tr.time_s.size)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where((ps > 1e5) & np.isfinite(pm), pm / ps, 1.0)
    return np.clip(ratio, 0.2, 5.0) ** (n + GAS_STIFFNESS_EXPONENT)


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


#: held-out metrics measured where each continuous mechanism acts (the observable its physics moves), not a
#: cycle-wide short-window RMS that transients dominate and level effects barely move
WHERE_METRICS = {
    "idle_fuel_offset": "standstill_fuel_rate_rms_kg_per_s (settled idle, 2 s mean)",
    "road_load_error": "cruise_fuel_rate_rms_kg_per_s (steady cruise, 2 s mean)",
    "accumulator_heat_loss": "standstill_pressure_sag_rms_pa (DDPM idle, from each stop's start)",
    "pump_leakage": "standstill_pressure_sag_rms_pa (DDPM idle, from each stop's start)",
    "pto_torque_limit": "pm_torque_flat_top_rms_nm (logged |T| within 3 % of its ceiling against the model's "
                        "limit ÷ PTO ratio)",
}
PLATEAU_SHARE = 0.97  # a logged torque within 3 % of its 99.5 % level sits on the flat top


def metric_name(key: str) -> str:
    """The definition of a held-out metric key (a channel, or ``where:<mechanism>``)."""
    return WHERE_METRICS[key[len("where:"):]] if key.startswith("where:") else METRIC_NAMES[key]


def flat_top_mask(tr: CycleTrace) -> np.ndarray | None:
    """Samples where the logged |T| sits within 3 % of its 99.5 % level (None: too little DDPM activity)."""
    a = np.abs(np.nan_to_num(tr.meas["pm_torque_nm"]))
    active = a > 5.0
    if active.sum() < 20:
        return None
    return a >= PLATEAU_SHARE * float(np.quantile(a[active], 0.995))


def flat_top_limit_metric(tr: CycleTrace, limit_nm: float, pto_ratio: float) -> float:
    """RMS of (logged |T| − the model's limit at the unit's shaft) on the logged flat top [N·m].

    Where the truck's torque sits on its ceiling it was at its limit; the model's limit predicts that
    ceiling whether or not the model's own controller demands as much (a truck that asks less than the
    model would leave a closed-loop torque residual blind to the limit)."""
    if "pm_torque_nm" not in tr.meas:
        return float("nan")
    mask = flat_top_mask(tr)
    if mask is None or mask.sum() < 10:
        return float("nan")
    a = np.abs(np.nan_to_num(tr.meas["pm_torque_nm"]))[mask]
    return float(np.sqrt(np.mean((a - limit_nm / pto_ratio) ** 2)))


def where_metric(m: Mechanism, tr: CycleTrace, vehicle: Any) -> float:
    """RMS of the mechanism's channel residual inside the operating condition where it acts (from the
    logs only, so the samples are the same before and after a fix); NaN with too few samples."""
    r = channel_residual(tr, m.channel)
    if r is None:
        return float("nan")
    if m.id == "pto_torque_limit":
        top = flat_top_mask(tr)
        if top is None:
            return float("nan")
        mask = top
    else:
        mask = where_mask(m, tr, vehicle, np.zeros(tr.time_s.size))
    mask = mask & np.isfinite(r)
    if m.id in WINDOWED:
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
        mask = where_mask(m, tr, veh, phis[0]) & np.isfinite(r)
        x = np.column_stack(phis)
        if m.id == "pump_leakage":
            x = x * _leak_level_factor(tr, veh)[:, None]
        if m.id in WINDOWED:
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
    if m.id in COMMON_SCALE:
        split = _split_fit(y, x, groups)
        common = not split["separable"]
    if common:  # one shared change: the sum of the sensitivities is the regressor of a common step
        x = x.sum(axis=1, keepdims=True)
        masks = [(r, xm.sum(axis=1, keepdims=True), mk) for r, xm, mk in masks]
        design = {k: (yy, xx.sum(axis=1, keepdims=True)) for k, (yy, xx) in design.items()}
    fit = stats.hac_ols(y, x, groups=groups)
    if not np.all(np.isfinite(fit.beta)):
        return untestable(m, "sensitivity regression is singular")
    p_hac = fit.wald_p()
    # placebo on the fitted combination of regressors, rotated within each cycle
    comb = [xm @ fit.beta for _, xm, _ in masks]
    if m.id in WINDOWED:
        t_obs, t_pl = within_condition_placebo(masks, comb, rng)
    else:
        t_obs, t_pl = stats.circular_shift_placebo(
            [r for r, _, _ in masks], [np.where(mk, cb, 0.0) for (_, _, mk), cb in zip(masks, comb)],
            N_PLACEBO, max(int(round(MIN_SHIFT_S / sens[0][0].dt_s)), 1), rng, masks=[mk for _, _, mk in masks])
    p_pl = float((1 + np.sum(np.abs(t_pl) >= abs(t_obs))) / (1 + t_pl.size))
    if m.id in NO_PLACEBO:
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
    cur = model.value(name, overrides)
    if m.id == "gear_strategy":
        return {name: "realistic" if cur == "initial" else "initial"}
    return {name: not bool(cur)}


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
        if m.id == "gear_strategy":
            if base.engaged_gear is None:
                continue
            gm = np.round(base.engaged_gear)  # NaN (unknown) agrees with neither setting
            moving = (base.speed() > STANDSTILL_M_PER_S) & np.isfinite(gm)
            d = ((np.round(other.sim["gear"]) == gm).astype(float) - (np.round(base.sim["gear"]) == gm))[moving]
            differs |= bool(np.any(np.round(other.sim["gear"]) != np.round(base.sim["gear"])))
        else:
            logged = motoring_declutched_measured(base, model.vehicle_for(c, overrides).driveline)
            if logged is None:
                continue
            meas, known = logged
            mb, mo = motoring_declutched_simulated(base), motoring_declutched_simulated(other)
            differs |= bool(np.any(mb != mo))
            moving = (base.speed() > STANDSTILL_M_PER_S) & known
            e = _episode_means((mo == meas).astype(float) - (mb == meas), moving & (mb != mo))
            ep_means.append(e)
            ep_groups.append(np.full(e.size, g))
            d = ((mo == meas).astype(float) - (mb == meas))[moving]
        ys.append(d)
        gs.append(np.full(d.size, g))
        keys.append(c.key)
    if not ys:
        return untestable(m, "the logs lack the signals of its direct signature")
    if not differs:
        return untestable(m, f"{alt} does not change the model on these cycles")
    y = np.concatenate(ys)
    fit = stats.hac_ols(y, np.ones((y.size, 1)), groups=np.concatenate(gs))
    stat = float(fit.beta[0])
    name = m.parameters[0]
    p, sign_ok = float(fit.p[0]), stat > 0
    evidence: dict[str, Any] = {"kind": "agreement", "mean": stat, "se": float(fit.se[0])}
    if ep_means:
        e = np.concatenate(ep_means)
        if e.size < MIN_EPISODES:
            return untestable(m, f"only {e.size} episodes where the two settings disagree")
        ep = stats.hac_ols(e, np.ones((e.size, 1)), groups=np.concatenate(ep_groups))
        p, sign_ok = float(ep.p[0]), sign_ok and float(ep.beta[0]) > 0
        evidence.update({"episodes": int(e.size), "episode_mean": float(ep.beta[0]),
                         "episode_se": float(ep.se[0]), "p_episodes": p, "p_moving_time": float(fit.p[0])})
    return Screen(m.id, "gain in agreement with the logs [share of moving time]", stat, p,
                  m.where, sign_ok=sign_ok, n=int(y.size), p_hac=p,
                  note="structural: judged by its direct signature and the held-out gain (no placebo)",
                  amplitude={name: alt[name]}, cycle_keys=keys, alternative=alt, evidence=evidence)


#: clutched motoring is tested on the episodes where the two settings' models disagree (the only samples
#: that carry information about the choice): per episode the mean of agree(alternative) − agree(current)
#: with the logged motoring-while-declutched, Newey–West over the episodes. Over all moving time the
#: same signature is diluted by the ~98 % of samples where both settings agree with the logs.
MIN_EPISODES = 5


def _episode_means(d: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Mean of ``d`` over each contiguous run of ``mask``."""
    edges = np.flatnonzero(np.diff(np.r_[0, mask.astype(np.int8), 0]))
    return np.array([float(np.mean(d[a:b])) for a, b in zip(edges[::2], edges[1::2])])


def screen(m: Mechanism, model: CampaignModel, overrides: dict[str, Any], cycles: Sequence[Any],
           rng: np.random.Generator) -> Screen:
    """The signature test of mechanism ``m`` on ``cycles`` under the model with ``overrides``."""
    if not cycles:
        return untestable(m, f"needs {', '.join(m.needs) or 'cycles'} of {'/'.join(m.configurations)}")
    if m.kind == "event":
        return screen_downshift(m, model.traces(overrides, cycles), rng)
    if m.kind == "structural":
        return screen_structural(m, model, overrides, cycles)
    if m.id == "precharge_loss":
        return screen_precharge(m, model, overrides, cycles)
    if m.id == "pto_torque_limit":
        return screen_torque_plateau(m, model, overrides, cycles)
    return screen_continuous(m, model, overrides, cycles, rng)
