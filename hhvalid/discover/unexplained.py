"""Residual structure that no catalogue mechanism explains, and where it concentrates.

For each residual metric (fuel rate, accumulator pressure) and each operating condition read from the
logs (gear shifts, standstill, braking, engine on/off, pressure level, speed band, coolant temperature,
time in the cycle), the mean residual inside the condition is compared with zero using Newey–West
standard errors (panel: cycles are separate series). A condition is reported when

- its Holm-adjusted p-value (across all metric × condition pairs) is below ``alpha``, and
- it concentrates the residual: its share of the squared residual exceeds its share of the time by
  ``min_concentration`` (1.5×), and its mean is at least ``min_size`` of the metric's overall RMS, and
- it holds at least ``min_time_share`` (2 %) of the time: a band squeezed between tied quantiles (the
  pressure resting at its lower limit puts two thirds' thresholds 1 bar apart) or a few stray samples
  is not a condition an engineer can act on, and
- its 95 % interval's near edge lies farther from zero than the **model-form allowance** of that metric
  in that condition family: the largest |mean residual| the same scan finds on clean campaigns of both
  rig plants (``[discovery_unexplained]`` of ``hhvalid/data/model_form_allowance.toml``, measured with
  ``bench/bench_model_form.py --part discovery``; :mod:`hhvalid.discover.model_form`). The closed-loop
  pressure of a truck the model has never seen is off by ~10 bar in its warm-up third (its controller
  is not the model's) on every clean seed; that is model form, not an unexplained load. A family the
  clean campaigns did not measure takes the metric's largest allowance.

The size is the mean residual inside the condition, in SI (kg/s, Pa). Its 95 % interval is the union of
the Newey–West one and a Student-t one clustered by **episode** (each contiguous stretch of the condition,
stretches closer than ``EPISODE_GAP_S`` merged; t with episodes − 1 degrees of freedom): a slowly drifting
closed-loop pressure residual inside a condition the cycle visits eight times is eight observations, not
thousands, and a per-sample HAC with a lag shorter than the drift understates it. The p-value stays the
Newey–West one (the clustered one is for the interval's width, where the allowance is judged).

Quantile bands are named by their thresholds (``coolant temperature > 90 °C``) and grouped into families
by their third (``coolant temperature: upper third``), which the allowance is keyed on. A load that a
thermostatic switch turns on near the top of the coolant's range and off well below it (a viscous fan:
on at 91 °C, off at 86 °C) is neither a temperature band nor a top tenth: with its hysteresis the fan
runs at every temperature between the two, but only on the way down from the top. The ``switched``
family follows the logged coolant temperature through a hysteresis relay, on from where it reaches its
99th percentile until it falls back to its median (``coolant temperature switched: on ≥ 91 °C, off ≤
88 °C``). The relay is kept to the coolant, whose switches (fans, shutters) load the engine, and is
scanned on the fuel rate only (``SWITCHED_METRICS``), where such a load acts; the accumulator pressure's
own hysteresis is the controller the model already has.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from functools import partial
from typing import Any

import numpy as np
import statsmodels.api as sm
from scipy import stats

from hhvalid.allowance import unexplained_allowance
from hhvalid.discover.records import Unexplained
from hhvalid.discover.stats import holm
from hhvalid.discover.traces import CycleTrace
from hhvalid.stats.hac import hac_ols

ConditionFn = Callable[[CycleTrace], "np.ndarray | None"]

SPEED_BANDS_M_PER_S = ((0.1, 15 / 3.6), (15 / 3.6, 30 / 3.6), (30 / 3.6, 50 / 3.6), (50 / 3.6, 1e3))


def _near(idx: np.ndarray, n: int, half_width: int) -> np.ndarray:
    m = np.zeros(n, bool)
    for j in idx:
        m[max(j - half_width, 0):min(j + half_width + 1, n)] = True
    return m


def _band(signal: str, lo: float, hi: float, tr: CycleTrace) -> np.ndarray | None:
    if signal not in tr.meas:
        return None
    x = tr.meas[signal]
    return (x >= lo) & (x < hi)


def _band_above(signal: str, lo: float, tr: CycleTrace) -> np.ndarray | None:
    if signal not in tr.meas:
        return None
    return tr.meas[signal] > lo


def _third(k: int, tr: CycleTrace) -> np.ndarray:
    return (np.arange(tr.time_s.size) * 3 // max(tr.time_s.size, 1)) == k


Z95 = 1.959964  # two-sided 95 % normal quantile (the size interval)
EPISODE_GAP_S = 10.0  # stretches of a condition closer than this are one episode (a shift's ±2 s windows
#                       a few seconds apart, a relay flickering at one quantisation step are one event)
RELAY_ON_QUANTILE = 0.99   # the switched family's on level: the top of the signal's logged range
RELAY_OFF_QUANTILE = 0.5   # and its off level: the median (a switch's hysteresis spans a few kelvin)
SWITCHED_FAMILY = "coolant temperature: switched"
SWITCHED_METRICS = ("fuel_rate_kg_per_s",)  # an engine load switched by the coolant shows in the fuel


def _switched(signal: str, on: float, off: float, tr: CycleTrace) -> np.ndarray | None:
    """A hysteresis relay on the logged ``signal``: on from a sample at or above ``on`` until one at or
    below ``off``; off at the start of each cycle (its state before the log is unknown)."""
    if signal not in tr.meas:
        return None
    x = np.asarray(tr.meas[signal], float)
    event = np.where(x >= on, 1, np.where(x <= off, 0, -1))  # −1: between the levels, the state holds
    idx = np.arange(x.size)
    last = np.maximum.accumulate(np.where(event >= 0, idx, -1))
    return (last >= 0) & (event[np.maximum(last, 0)] == 1)


def episodes(mask: np.ndarray, gap_samples: int) -> np.ndarray:
    """Episode label of every sample of ``mask`` (−1 outside): contiguous stretches, those separated by
    fewer than ``gap_samples`` samples merged."""
    lab = np.full(mask.size, -1)
    idx = np.flatnonzero(mask)
    if idx.size:
        lab[idx] = np.concatenate([[0], np.cumsum(np.diff(idx) > gap_samples)])
    return lab


def _episode_se(y: np.ndarray, episode: np.ndarray) -> tuple[float, int]:
    """Cluster-robust standard error of the mean of ``y`` with episodes as clusters (CR1), and their count."""
    g = int(np.unique(episode).size)
    if g < 2:
        return float("inf"), g
    fit = sm.OLS(y, np.ones((y.size, 1))).fit(cov_type="cluster", cov_kwds={"groups": episode})
    return float(fit.bse[0]), g


def family_key(metric: str, family: str) -> str:
    """The allowance key of a metric in a condition family."""
    return f"{metric} | {family}"


def conditions(traces: Sequence[CycleTrace], idle_rad_per_s: float) -> dict[str, tuple[str, ConditionFn]]:
    """Named condition masks with their family; quantile bands use thresholds pooled over all traces."""
    conds: dict[str, ConditionFn] = {
        "gear shift (±2 s)": lambda tr: _near(tr.gear_changes(), tr.time_s.size, int(round(2 / tr.dt_s)))
        if "gear" in tr.meas else None,
        "standstill": lambda tr: tr.standstill(),
        "braking": lambda tr: tr.braking(),
        "engine on": lambda tr: tr.engine_on(idle_rad_per_s) if "engine_speed_rad_per_s" in tr.meas else None,
        "engine off": lambda tr: ~tr.engine_on(idle_rad_per_s) if "engine_speed_rad_per_s" in tr.meas else None,
    }
    for lo, hi in SPEED_BANDS_M_PER_S:
        label = f"speed {lo * 3.6:.0f}–{hi * 3.6:.0f} km/h" if hi < 100 else f"speed > {lo * 3.6:.0f} km/h"
        conds[label] = partial(_band, "vehicle_speed_m_per_s", lo, hi)
    out = {k: (k, fn) for k, fn in conds.items()}
    for sig, name, unit_fmt in (("hp_pressure_pa", "pressure", lambda x: f"{x / 1e5:.0f} bar"),
                                ("coolant_temp_k", "coolant temperature", lambda x: f"{x - 273.15:.0f} °C")):
        arrs = [tr.meas[sig] for tr in traces if sig in tr.meas]
        vals = np.concatenate(arrs) if arrs else np.empty(0)
        vals = vals[np.isfinite(vals)]
        if vals.size < 30 or np.ptp(vals) <= 0:
            continue
        q1, q2, q9 = np.quantile(vals, [1 / 3, 2 / 3, 0.9])
        for lo, hi, tag, third in ((-np.inf, q1, f"< {unit_fmt(q1)}", "lower"),
                                   (q1, q2, f"{unit_fmt(q1)}–{unit_fmt(q2)}", "middle"),
                                   (q2, np.inf, f"> {unit_fmt(q2)}", "upper")):
            out[f"{name} {tag}"] = (f"{name}: {third} third", partial(_band, sig, lo, hi))
        # a load that switches on near the top of a signal's range (a fan above its switch temperature)
        # is diluted over a third; the top tenth, strictly above its threshold (ties at a thermostat's
        # set point stay out), isolates it
        if q9 > q2:
            out[f"{name} > {unit_fmt(q9)} (top tenth)"] = (f"{name}: top tenth", partial(_band_above, sig, q9))
        if sig == "coolant_temp_k":
            on, off = np.quantile(vals, [RELAY_ON_QUANTILE, RELAY_OFF_QUANTILE])
            if on > off:
                out[f"{name} switched: on ≥ {unit_fmt(on)}, off ≤ {unit_fmt(off)}"] = (
                    SWITCHED_FAMILY, partial(_switched, sig, on, off))
    for k, tag in enumerate(("first", "middle", "last")):
        label = f"time: {tag} third of the cycle"
        out[label] = (label, partial(_third, k))
    return out


def _metrics(tr: CycleTrace) -> dict[str, np.ndarray | None]:
    return {"fuel_rate_kg_per_s": tr.fuel_residual(), "hp_pressure_pa": tr.pressure_residual()}


def condition_rows(traces: Sequence[CycleTrace], idle_rad_per_s: float) -> list[dict[str, Any]]:
    """Every metric × condition pair: the mean residual inside the condition, its Newey–West standard
    error and unadjusted p-value, its episode-clustered standard error with the episodes' count, its
    share of the squared residual and of the time, the metric's RMS."""
    conds = conditions(traces, idle_rad_per_s)
    rows: list[dict[str, Any]] = []
    for metric in ("fuel_rate_kg_per_s", "hp_pressure_pa"):
        per: list[tuple[CycleTrace, np.ndarray]] = []
        for tr in traces:
            res = _metrics(tr)[metric]
            if res is not None:
                per.append((tr, res))
        if not per:
            continue
        allr = np.concatenate([r for _, r in per])
        allr = allr[np.isfinite(allr)]
        if allr.size < 30:
            continue
        rms = float(np.sqrt(np.mean(allr**2)))
        ss_total = float(np.sum(allr**2))
        for name, (family, fn) in conds.items():
            if family == SWITCHED_FAMILY and metric not in SWITCHED_METRICS:
                continue
            ys, gs, es = [], [], []
            n_ep = 0
            for g, (tr, r) in enumerate(per):
                m = fn(tr)
                if m is None:
                    continue
                sel = np.asarray(m, bool) & np.isfinite(r)
                ep = episodes(sel, int(round(EPISODE_GAP_S / tr.dt_s)))
                ys.append(r[sel])
                gs.append(np.full(int(sel.sum()), g))
                es.append(ep[sel] + n_ep)
                n_ep += int(ep.max()) + 1 if sel.any() else 0
            if not ys:
                continue
            y = np.concatenate(ys)
            if y.size < 30 or y.size > 0.95 * allr.size:
                continue
            fit = hac_ols(y, np.ones((y.size, 1)), groups=np.concatenate(gs))
            se_ep, n_episodes = _episode_se(y, np.concatenate(es))
            share = float(np.sum(y**2) / ss_total) if ss_total > 0 else 0.0
            time_share = y.size / allr.size
            rows.append({"metric": metric, "condition": name, "family": family, "size": float(fit.beta[0]),
                         "se": float(fit.se[0]), "p": float(fit.p[0]), "se_episodes": se_ep,
                         "n_episodes": n_episodes, "share_of_squared_residual": share,
                         "time_share": float(time_share), "rms": rms})
    return rows


def half_width(row: dict[str, Any]) -> float:
    """Half-width of a row's 95 % size interval: the wider of the Newey–West and the episode-clustered
    Student-t one (module docstring)."""
    n_ep = int(row["n_episodes"])
    t = float(stats.t.ppf(0.975, n_ep - 1)) if n_ep >= 2 else float("inf")
    return max(Z95 * float(row["se"]), t * float(row["se_episodes"]))


def allowance_of(metric: str, family: str, table: dict[str, float]) -> float:
    """The model-form allowance of ``metric`` in ``family``: the measured one, else the metric's largest."""
    key = family_key(metric, family)
    if key in table:
        return float(table[key])
    same = [v for k, v in table.items() if k.startswith(f"{metric} | ")]
    return float(max(same)) if same else 0.0


def scan(traces: Sequence[CycleTrace], idle_rad_per_s: float, alpha: float = 0.01,
         min_concentration: float = 1.5, min_size: float = 0.1, min_time_share: float = 0.02,
         allowance: dict[str, float] | None = None) -> list[Unexplained]:
    """Conditions where the residual concentrates beyond the model-form allowance (module docstring);
    ``allowance`` ({:func:`family_key`: |size|}) defaults to the measured one in the data file."""
    rows = condition_rows(traces, idle_rad_per_s)
    if not rows:
        return []
    table = unexplained_allowance() if allowance is None else allowance
    adj = holm([r["p"] for r in rows])
    out: list[Unexplained] = []
    for row, pa in zip(rows, adj):
        conc = row["share_of_squared_residual"] / max(row["time_share"], 1e-12)
        allowed = allowance_of(row["metric"], row["family"], table)
        hw = half_width(row)
        near_edge = abs(row["size"]) - hw
        if (pa < alpha and conc >= min_concentration and abs(row["size"]) >= min_size * row["rms"]
                and row["time_share"] >= min_time_share and near_edge > allowed):
            out.append(Unexplained(metric=row["metric"], condition=row["condition"], family=row["family"],
                                   size=row["size"], size_ci=(row["size"] - hw, row["size"] + hw),
                                   allowance=allowed, p_value_holm=float(pa), concentration=float(conc),
                                   time_share=row["time_share"],
                                   statement=f"unexplained residual, concentrated in {row['condition']}"))
    out.sort(key=lambda u: -u.concentration)
    return out
