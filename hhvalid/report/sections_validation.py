"""Validation sections: the paper's Table 6/7 shapes, E ± 2·u_val, test vs model traces, cooling.

Read from ``validation.json``'s documented keys (README "Results", docs/architecture.md); a key that is
missing leaves its cell as an en dash, never a failure of the section.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

import numpy as np
import pandas as pd

from hhvalid.report import figures
from hhvalid.report.render import Block, FigureBlock, Section, Text
from hhvalid.report.results import CampaignResults, stage_value
from hhvalid.report.tables import Column, designed_table, finite, fmt_interval, fmt_num, key, pct_of
from hhvalid.report.verdict import economy_sentence, improvement_sentence, signed
from hhvalid.stats.comparison import K_COVERAGE
from hhvalid.units import BAR, MJ, ZERO_CELSIUS_K, G


def _rss(*xs: Any) -> float | None:
    v = [float(x) for x in xs if finite(x)]
    return math.sqrt(sum(x * x for x in v)) if v else None


def of_model_pct(test: Any, model: Any) -> float | None:
    """The paper's error: (S − D)/S, in % of the model value (validate's ``error_pct`` is of the test value)."""
    return 100.0 * (float(model) - float(test)) / float(model) if finite(test) and finite(model) and model else None


#: how validate's errors are defined, and how the paper's are (doi 10.1177/09544070211026196, Tables 6 and 7)
ERROR_DEFINITION = (
    "E = 100·(S/D − 1), % of the test value, S the model's and D the test's value: positive when the model's "
    "fuel economy (or accumulator energy) is above the test's, i.e. the model is optimistic, the paper's sign. "
    "The paper quotes its errors of the model value, 100·(S − D)/S (its accumulator row: (1.435 − 1.292)/1.435 "
    "= 10 %; its fuel-economy rows state 1.6 % and 2.1 %, from its rounded 6.14 against 6.05 km/l diesel "
    "and 7.63 against 7.47 km/l hybrid 1.5 % and 2.1 %), shown beside E.")

CONFIG_COLUMNS = (
    Column("configuration", kind="text", get=key("configuration")),
    Column("cycles", "count", kind="count", get=key("n_cycles")),
    Column("test", "km/l", get=key("test_km_per_l"), u=pct_of(key("test_km_per_l"), key("u_D_pct"))),
    Column("model", "km/l", get=key("model_km_per_l"), u=pct_of(key("model_km_per_l"), key("u_input_pct"))),
    Column("error E = S/D − 1, of the test value", "%", get=key("error_pct"), u=key("u_val_pct")),
    Column("error (S − D)/S, of the model value (the paper's)", "%",
           get=lambda r: of_model_pct(r.get("test_km_per_l"), r.get("model_km_per_l")), u=key("u_val_pct")),
    Column("u_val", "%", get=key("u_val_pct"), u=key("u_val_pct")),
    Column("u_D (test)", "%", get=key("u_D_pct"), u=key("u_D_pct")),
    Column("u_input", "%", get=key("u_input_pct"), u=key("u_input_pct")),
    Column("u_num", "%", get=key("u_num_pct"), u=key("u_num_pct")),
    Column("resolved (|E| > 2·u_val)", kind="yes/no", get=key("resolved")),
)

CYCLE_COLUMNS = (
    Column("cycle", kind="text", get=key("key")),
    Column("distance", "km", get=key("distance_m"), scale=1e-3, sig=4),
    Column("test fuel", "g", get=key("test_fuel_kg"), scale=1.0 / G,
           u=pct_of(key("test_fuel_kg"), key("u_D_pct"))),
    Column("model fuel", "g", get=key("model_fuel_kg"), scale=1.0 / G,
           u=pct_of(key("model_fuel_kg"), key("u_input_pct"))),
    Column("test", "km/l", get=key("test_km_per_l"), u=pct_of(key("test_km_per_l"), key("u_D_pct"))),
    Column("model", "km/l", get=key("model_km_per_l"), u=pct_of(key("model_km_per_l"), key("u_input_pct"))),
    Column("error E", "%", get=key("error_pct"), u=key("u_val_pct")),
    Column("u_val", "%", get=key("u_val_pct"), u=key("u_val_pct")),
    Column("downshifts, test", "count", kind="count", get=key("test_downshifts")),
    Column("downshifts, model", "count", kind="count", get=key("model_downshifts")),
)


def _configs(j: Mapping[str, Any]) -> list[dict[str, Any]]:
    confs = j.get("configurations") or {}
    return [{"configuration": k, **v} for k, v in confs.items() if isinstance(v, Mapping)]


def error_figure(j: Mapping[str, Any], id: str = "validation-error") -> FigureBlock | None:
    labels, e, u, groups = [], [], [], []
    for c in _configs(j):
        labels.append(f"{c['configuration']} (campaign)")
        e.append(c.get("error_pct"))
        u.append(c.get("u_val_pct"))
        groups.append("campaign: E ± 2·u<sub>val</sub>")
        for cy in c.get("cycles") or []:
            labels.append(str(cy.get("key")))
            e.append(cy.get("error_pct"))
            u.append(cy.get("u_val_pct"))
            groups.append("cycle: E ± 2·u<sub>val</sub>")
    if not labels:
        return None
    return FigureBlock(id, figures.error_chart(
        labels, e, u, groups, "Fuel economy: model error with its validation interval"),
        caption="E = 100·(S/D − 1), model against test in % of the test value (positive: the model is optimistic), with ±2·u_val (ASME V&V 20). An interval that spans the zero "
                "line is an error the test cannot resolve.")


def _interval(v: Any, u: Any) -> tuple[Any, Any, Any]:
    if finite(v) and finite(u):
        return v, v - K_COVERAGE * u, v + K_COVERAGE * u
    return v, None, None


def intervals_figure(j: Mapping[str, Any]) -> FigureBlock | None:
    panels = []
    imp = j.get("improvement")
    if isinstance(imp, Mapping) and finite(imp.get("test_pct")):
        ci = imp.get("test_ci_pct") if isinstance(imp.get("test_ci_pct"), list) else None
        t = (imp["test_pct"], *(ci if ci else _interval(imp["test_pct"], imp.get("u_D_pct"))[1:]))
        m = _interval(imp.get("model_pct"), _rss(imp.get("u_input_pct"), imp.get("u_num_pct")))
        panels.append({"title": "Hybrid improvement", "x_title": "improvement in fuel economy [%]",
                       "y_title": "campaign", "rows": [("all hybrid cycles", *t, *m)]})
    rows = []
    for c in _configs(j):
        for cy in c.get("cycles") or []:
            a = cy.get("accumulator")
            if isinstance(a, Mapping) and finite(a.get("test_delivered_j")):
                t = _interval(a["test_delivered_j"] / MJ, (a.get("u_D_j") or 0.0) / MJ)
                um = _rss(a.get("u_input_j"), a.get("u_num_j"))
                m = _interval((a.get("model_delivered_j") or math.nan) / MJ, None if um is None else um / MJ)
                rows.append((str(cy.get("key")), *t, *m))
    if rows:
        panels.append({"title": "Accumulator energy delivered per cycle",
                       "x_title": "energy delivered [MJ]", "y_title": "cycle", "rows": rows})
    if not panels:
        return None
    return FigureBlock("validation-intervals", figures.test_model_intervals(
        panels, "Improvement and accumulator energy: test vs model"),
        caption="Test with its 95 % interval (u_D), model with ±2 × its input and numerical uncertainty.")


def table7(j: Mapping[str, Any]) -> Block | None:
    rows = []
    imp = j.get("improvement")
    if isinstance(imp, Mapping):
        u = imp.get("u_val_pct")
        rows.append(("hybrid improvement [%] (error S − D and u_val in points)", imp.get("test_pct"),
                     imp.get("model_pct"), imp.get("error_points"), u, u))
    acc = j.get("accumulator_energy")
    if isinstance(acc, Mapping):
        u = acc.get("u_val_pct")
        rows.append(("accumulator energy delivered per cycle [MJ] (error and u_val in %)", acc.get("test_mj"),
                     acc.get("model_mj"), acc.get("error_pct"), u, pct_of(key("t"), key("u"))(
                         {"t": acc.get("test_mj"), "u": u})))
        ab = acc.get("absorbed")
        if isinstance(ab, Mapping):
            rows.append(("accumulator energy absorbed per cycle [MJ] (error in %)", ab.get("test_mj"),
                         ab.get("model_mj"), ab.get("error_pct"), None, pct_of(key("t"), key("u"))(
                             {"t": ab.get("test_mj"), "u": u})))
    if not rows:
        return None
    # u: u_val in the error's unit; ua: the same uncertainty in the quantity's own unit (sets its digits)
    recs = [{"q": q, "t": t, "m": m, "e": e, "u": u, "ua": ua,
             "em": None if q.startswith("hybrid improvement") else of_model_pct(t, m)}
            for q, t, m, e, u, ua in rows]
    cols = (Column("quantity", kind="text", get=key("q")),
            Column("test", get=key("t"), u=key("ua")),
            Column("model", get=key("m"), u=key("ua")),
            Column("error E (points; % of the test value)", get=key("e"), u=key("u")),
            Column("error (S − D)/S, % of the model value (the paper's)", get=key("em"), u=key("u")),
            Column("u_val", get=key("u"), u=key("u")))
    t = designed_table("table7", "Improvement and accumulator energy (the paper's Table 7 shape)", cols, recs,
                       note="The improvement's error is model − test in percentage points (the paper: 24.3 − 23.5 "
                            "= 0.8 points, the model over-predicts the improvement); the energies' as in Table 6. "
                            + ERROR_DEFINITION)
    return dataclasses.replace(t, row_units=True)


def validation_tables(res: CampaignResults) -> Section:
    title = "Validation: test vs model (ASME V&V 20)"
    val, miss = stage_value(res.validation, "validation", title)
    if miss:
        return miss
    assert val is not None
    j = val.json
    configs = _configs(j)
    verdict = " ".join(s for s in (economy_sentence(j.get("configurations") or {}, str(j.get("variant", "?"))),
                                   improvement_sentence(j.get("improvement") or {})) if s)
    blocks: list[Block] = []
    if configs:
        blocks.append(designed_table("fuel_economy", "Fuel economy (the paper's Table 6 shape)", CONFIG_COLUMNS,
                                     configs, note="u_val combines u_D (test), u_input and u_num in quadrature. "
                                     + ERROR_DEFINITION))
    fig = error_figure(j)
    if fig:
        blocks.append(fig)
    t7 = table7(j)
    if t7:
        blocks.append(t7)
    fig = intervals_figure(j)
    if fig:
        blocks.append(fig)
    cycles = [cy for c in configs for cy in (c.get("cycles") or []) if isinstance(cy, Mapping)]
    if cycles:
        blocks.append(designed_table("cycles", "Per cycle", CYCLE_COLUMNS, cycles, fold=True))
    blocks.append(Text("The full validation result, key by key, is in the raw-data appendix.",
                       "note"))
    return Section("validation", title, blocks=tuple(blocks), verdict=verdict)


# -- traces -----------------------------------------------------------------------------------------
def _trace_frames(traces: Any) -> dict[str, pd.DataFrame]:
    if traces is None:
        return {}
    if isinstance(traces, Mapping):
        return {str(k): v for k, v in traces.items() if isinstance(v, pd.DataFrame)}
    if isinstance(traces, pd.DataFrame) and "key" in traces.columns:
        return {str(k): g.drop(columns="key") for k, g in traces.groupby("key")}
    return {}


#: (title, y label, scale, test column, model column)
TRACE_PLOTS = (
    ("Cumulative fuel", "cumulative fuel [g]", 1.0 / G, "test_fuel_kg", "model_fuel_kg"),
    ("Accumulator pressure", "HP pressure [bar]", 1.0 / BAR, "test_hp_pressure_pa", "model_hp_pressure_pa"),
    ("Gear", "gear [–]", 1.0, "test_gear", "model_gear"),
)


def validation_traces(res: CampaignResults) -> Section:
    title = "Test vs model over the cycle"
    val, miss = stage_value(res.validation, "traces", title)
    if miss:
        return miss
    assert val is not None
    frames = _trace_frames(val.traces)
    if not frames:
        return Section.not_available("traces", title, "empty", "validate gave no time traces")
    blocks: list[Block] = []
    ends = []
    for k, f in frames.items():
        t = np.asarray(f["time_s"] if "time_s" in f.columns else f.index, float)
        for name, ylab, s, tc, mc in TRACE_PLOTS:
            if tc in f.columns and mc in f.columns:
                blocks.append(FigureBlock(f"{k}-{tc}", figures.overlay(
                    [("test", t, f[tc].to_numpy() * s, figures.TEST_COLOUR),
                     ("model", t, f[mc].to_numpy() * s, figures.MODEL_COLOUR)],
                    f"{k}: {name.lower()}", "time [s]", ylab)))
        if {"test_fuel_kg", "model_fuel_kg"} <= set(f.columns) and len(f):
            ends.append((k, float(f["model_fuel_kg"].iloc[-1] - f["test_fuel_kg"].iloc[-1]) / G))
    if not blocks:
        return Section.not_available("traces", title, "empty",
                                     f"validate's traces have none of the columns {[p[3] for p in TRACE_PLOTS]}")
    verdict = ""
    if ends:
        worst = max(ends, key=lambda x: abs(x[1]))
        verdict = (f"Cumulative fuel, model minus test at the end of the cycle: {signed(worst[1])} g at worst "
                   f"({worst[0]}), over {len(ends)} cycles.")
    return Section("traces", title, blocks=tuple(blocks), verdict=verdict)


# -- cooling ----------------------------------------------------------------------------------------
def _window_curves(c: Mapping[str, Any]) -> list[dict[str, Any]]:
    """Each window referred to its own start: Δp measured, fitted (the session's τ) and model [bar]."""
    meta = {(s.get("session"), round(float(w.get("t_start_s", math.nan)), 3)): (s, w)
            for s in c.get("sessions") or [] for w in s.get("windows") or [] if isinstance(w, Mapping)}
    model_tau = c.get("model_tau_s")
    out = []
    for w in c.get("windows") or []:
        if not (isinstance(w, Mapping) and w.get("time_s") and w.get("test_pa")):
            continue
        t = np.asarray(w["time_s"], float)
        t = t - t[0]
        p = np.asarray(w["test_pa"], float)
        d = {"time_s": t, "test_bar": (p - p[0]) / BAR, "fit_bar": None, "model_bar": None}
        s, ww = meta.get((w.get("session"), round(float(w.get("t_start_s", math.nan)), 3)), ({}, {}))
        tau = s.get("tau_s")
        p_inf, p0 = ww.get("p_inf_bar"), ww.get("p_start_bar")
        span = float(t[-1]) if t.size else 0.0
        if finite(tau) and finite(ww.get("sag_fit_bar")) and span > 0:
            # the fit's relaxation toward P∞ with the session's τ, scaled to the fit's own end-of-window sag
            shape = (1.0 - np.exp(-t / tau)) / (1.0 - math.exp(-span / tau))
            d["fit_bar"] = -float(ww["sag_fit_bar"]) * shape
            if w.get("model_pa") is not None:
                m = np.asarray(w["model_pa"], float)
                d["model_bar"] = (m - m[0]) / BAR
            elif finite(model_tau) and finite(p_inf) and finite(p0):
                # the same relaxation at the model's τ (the model has no other cooling parameter)
                k = float(ww["sag_fit_bar"]) / (1.0 - math.exp(-span / tau))
                d["model_bar"] = -k * (1.0 - np.exp(-t / float(model_tau)))
        out.append(d)
    return out


def celsius(k: Any) -> float | None:
    return float(k) - ZERO_CELSIUS_K if finite(k) else None


WINDOW_COLUMNS = (
    Column("session", kind="text", get=key("session")),
    Column("start", "s", get=key("t_start_s"), sig=4),
    Column("end", "s", get=key("t_end_s"), sig=4),
    Column("pressure at start", "bar", get=key("p_start_bar"), sig=4),
    Column("sag, test", "bar", get=key("sag_test_bar"), u=key("rms_residual_bar")),
    Column("sag, fitted", "bar", get=key("sag_fit_bar"), u=key("rms_residual_bar")),
    Column("P∞", "bar", get=key("p_inf_bar"), sig=4),
    Column("gas temperature at start", "°C", get=lambda r: celsius(r.get("gas_temp_start_k")), sig=3),
)


def cooling(res: CampaignResults) -> Section:
    title = "Accumulator cooling"
    val, miss = stage_value(res.validation, "cooling", title)
    if miss:
        return miss
    assert val is not None
    c = val.json.get("cooling")
    if not isinstance(c, Mapping):
        return Section.not_available("cooling", title, "empty", "validation.json has no 'cooling'")
    sessions = [s for s in c.get("sessions") or [] if isinstance(s, Mapping)]
    tau, ci, model_tau = c.get("tau_s"), c.get("tau_ci_s"), c.get("model_tau_s")
    verdict = ""
    if finite(tau) and isinstance(ci, list) and len(ci) == 2:
        inside = finite(model_tau) and ci[0] <= model_tau <= ci[1]
        verdict = (f"The gas cools toward the wall with τ = {fmt_num(tau, (ci[1] - ci[0]) / 4)} s (95 % interval "
                   f"{fmt_interval(ci[0], ci[1])} s)"
                   + (f"; the model's {fmt_num(model_tau)} s is {'inside' if inside else 'outside'} it." if
                      finite(model_tau) else "."))
    blocks: list[Block] = []
    curves = _window_curves(c)
    if curves:
        blocks.append(FigureBlock("cooling-windows", figures.cooling_windows(
            curves, "Pressure sag at standstill, each window from its own start"),
            caption=f"{len(curves)} standstill-after-charge windows. Fitted: the session's gas-temperature fit "
                    "(its end-of-window sag, relaxing with the session's τ); model: the same relaxation at the "
                    "model's τ."))
    if sessions:
        labels = [str(s.get("session")) for s in sessions]
        blocks.append(FigureBlock("cooling-tau", figures.interval_points(
            labels + (["pooled"] if finite(tau) else []),
            [s.get("tau_s") for s in sessions] + ([tau] if finite(tau) else []),
            [tuple(s["tau_ci_s"]) if isinstance(s.get("tau_ci_s"), list) else None for s in sessions]
            + ([tuple(ci)] if finite(tau) and isinstance(ci, list) else []),
            "Thermal time constant τ per session", "τ [s]",
            reference=model_tau if finite(model_tau) else None, reference_name="model τ")))
        blocks.append(designed_table("cooling_sessions", "τ per session", (
            Column("session", kind="text", get=key("session")),
            Column("τ", "s", get=key("tau_s"), u=lambda r: (r["tau_ci_s"][1] - r["tau_ci_s"][0]) / 4
                   if isinstance(r.get("tau_ci_s"), list) else None),
            Column("95 % interval of τ", "s", kind="interval", get=key("tau_ci_s")),
            Column("windows", "count", kind="count", get=key("n_windows")),
            Column("wall temperature", "°C", get=lambda r: celsius(r.get("wall_temp_k"))),
            Column("RMS residual", "bar", get=key("rms_residual_bar"), sig=2)), sessions))
        # a window's sags carry the digits of its session's fit residual
        windows = [dict(w, session=s.get("session"), rms_residual_bar=s.get("rms_residual_bar")) for s in sessions for w in (s.get("windows") or [])
                   if isinstance(w, Mapping)]
        if windows:
            blocks.append(designed_table("cooling_windows", "Standstill-after-charge windows", WINDOW_COLUMNS,
                                         windows, fold=True))
    pre = c.get("precharge")
    pre_rows = pre if isinstance(pre, list) else [pre] if isinstance(pre, Mapping) else []
    if pre_rows:
        blocks.append(designed_table("precharge", "Pre-charge from the p–V of charging events", (
            Column("session", kind="text", get=key("session")),
            Column("estimate", "bar", get=key("estimate_bar"), u=lambda r: (r["ci_bar"][1] - r["ci_bar"][0]) / 4
                   if isinstance(r.get("ci_bar"), list) else None),
            Column("95 % interval", "bar", kind="interval", get=key("ci_bar")),
            Column("stated", "bar", get=key("stated_bar"), sig=4),
            Column("events", "count", kind="count", get=key("n_events")),
            Column("differs from stated", kind="yes/no", get=key("differs"))), pre_rows))
    return Section("cooling", title, blocks=tuple(blocks), verdict=verdict)
