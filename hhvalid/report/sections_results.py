"""Findings, measurement chain, calibration and sweep sections, from ``findings.json``/``calibration.json``.

One card per accepted mechanism (story, evidence plot, parameter with interval and units, held-out before
→ after in engineering units), a compact list of the rejected ones, and designed tables for the rest.
The keys read are the documented ones (README "Results", docs/architecture.md); everything else a stage
adds goes to the raw-data appendix (:mod:`hhvalid.report.appendix`), never into a reader's table.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import pandas as pd

from hhvalid.discover.records import Finding, FindingGain, Rejected
from hhvalid.report import figures
from hhvalid.report.names import humanize, key_words, mechanism_name, metric_label, parameter_label, words
from hhvalid.report.render import Block, Bullets, Card, Cards, FigureBlock, Section, TableBlock, Text
from hhvalid.report.results import CampaignResults, findings_of, stage_value
from hhvalid.report.stages import StageOutcome
from hhvalid.report.sweep_page import sweep_figure
from hhvalid.report.tables import (
    Column,
    as_mapping,
    designed_table,
    finite,
    fmt_interval,
    fmt_num,
    key,
    quantity_table,
    three_sig_u,
)
from hhvalid.report.verdict import findings_sentences, gain_phrase, parameter_phrase

_FLOW_UNIT = (("_kg_per_s", 1e3, "g/s"), ("_pa", 1e-5, "bar"), ("_nm", 1.0, "N·m"))


def _ci_u(ci: Any) -> float | None:
    if isinstance(ci, list | tuple) and len(ci) == 2 and all(finite(x) for x in ci):
        return abs(float(ci[1]) - float(ci[0])) / 4.0  # a 95 % interval spans ~4 standard uncertainties
    return None


def _sea_figure(mech: str, ev: Mapping[str, Any], title: str) -> FigureBlock | None:
    mean_key = next((k for k in ev if k.startswith("mean_")), None)
    if ev.get("kind") != "sea" or not mean_key or "lags_s" not in ev:
        return None
    suffix = mean_key[len("mean"):]
    k, unit = next(((k, u) for sfx, k, u in _FLOW_UNIT if suffix.endswith(sfx)), (1.0, suffix.strip("_")))
    lo, hi = ev.get(f"placebo_lo{suffix}"), ev.get(f"placebo_hi{suffix}")
    return FigureBlock(f"evidence-{mech}", figures.epoch_band(
        np.asarray(ev["lags_s"], float), np.asarray(ev[mean_key], float) * k,
        None if lo is None else np.asarray(lo, float) * k, None if hi is None else np.asarray(hi, float) * k,
        title, f"residual, test − model [{unit}]"),
        caption=f"Superposed-epoch mean residual around the events, against the band of "
                f"{ev.get('n_placebo', '?')} placebo draws at random times.")


def evidence_blocks(evidence: Any, accepted: set[str]) -> list[Block]:
    """Each screened mechanism's signature: the epoch plot where it has one, a folded table for the rest."""
    if not isinstance(evidence, Mapping):
        return []
    blocks: list[Block] = []
    rows = []
    for mech, ev in evidence.items():
        if not isinstance(ev, Mapping):
            continue
        tag = "accepted" if mech in accepted else "not accepted"
        fig = _sea_figure(mech, ev, f"{mechanism_name(mech)} ({tag}): residual around the events")
        if fig is not None:
            blocks.append(fig)
            continue
        q = ev.get("t_placebo_q")
        rows.append({"mechanism": mechanism_name(mech), "status": tag, "kind": words(str(ev.get("kind", ""))),
                     "t": ev.get("t"), "mean": ev.get("mean"), "se": ev.get("se"),
                     "q": [q[0], q[-1]] if isinstance(q, list) and len(q) >= 2 else None})
    if rows:
        blocks.append(designed_table("signatures", "Signature statistics of the other candidates", (
            Column("mechanism", kind="text", get=key("mechanism")),
            Column("status", kind="text", get=key("status")),
            Column("signature", kind="text", get=key("kind")),
            Column("t statistic", "–", get=key("t")),
            Column("placebo 2.5 % to 97.5 % of t", "–", kind="interval", get=key("q")),
            Column("agreement gain", "% of moving time", get=key("mean"), scale=100.0, u=key("se"))),
            rows, fold=True))
    return blocks


def _fold_figure(mech: str, gain: FindingGain) -> FigureBlock | None:
    folds = gain.loco.folds
    if not folds:
        return None
    label, unit, k = metric_label(gain.metric)
    b = [f.before * k if finite(f.before) else None for f in folds]
    a = [f.after * k if finite(f.after) else None for f in folds]
    return FigureBlock(f"folds-{mech}", figures.before_after(
        [f.held_out for f in folds], b, a, f"{mechanism_name(mech)}: held-out {label}, per fold",
        f"held-out error [{unit or '–'}]"),
        caption="Leave one cycle out: each bar pair is a cycle the mechanism was not fitted on.")


def _word(v: Any) -> str:
    return ("yes" if v else "no") if isinstance(v, bool) else str(v)


def _facts(mech: str, f: Finding) -> TableBlock:
    rows: list[tuple[str, str, Any, Any]] = []
    for p in f.parameters:
        label, unit, k = parameter_label(p.name)
        v = p.value
        if isinstance(v, bool | str):
            rows.append((label, "", f"{_word(p.from_value)} → {_word(v)}", None))
        elif finite(v):
            u = _ci_u(p.ci)
            rows.append((label, unit, float(v) * k, None if u is None else u * k))
            if u is not None and p.ci is not None:
                rows.append((f"{label}, 95 % interval", unit, fmt_interval(p.ci[0] * k, p.ci[1] * k), None))
            iv = p.interval
            if iv is not None and all(finite(x) for x in iv.statistical):
                # the reported interval above is this one widened by the model-form allowance: say how
                lo, hi = iv.statistical
                rows.append((f"{label}, statistical 95 % interval", unit, fmt_interval(lo * k, hi * k), None))
                a = (f"× / ÷ {math.exp(iv.allowance):.3g}" if iv.scale == "log" else
                     f"± {fmt_num(iv.allowance * k)} {unit}".rstrip())
                rows.append((f"{label}, model-form allowance (clean campaigns)", "", a, None))
            if finite(p.from_value):
                rows.append((f"{label}, before", unit, float(p.from_value) * k, None if u is None else u * k))
    g = f.gain
    label, unit, k = metric_label(g.metric)
    if finite(g.before) and finite(g.after):
        ref = three_sig_u(g.before * k, g.after * k)
        rows.append((f"held-out {label}, without", unit, g.before * k, ref))
        rows.append((f"held-out {label}, with", unit, g.after * k, ref))
    if finite(g.loco.share_improved):
        rows.append(("held-out folds improved", "%", 100.0 * g.loco.share_improved, None))
    if finite(g.loco.mean_gain):
        rows.append(("mean held-out gain", "%", 100.0 * g.loco.mean_gain, None))
    if finite(f.evidence.p_value):
        rows.append(("p-value of the signature", "–", f.evidence.p_value, None))
    return quantity_table(f"finding-{mech}", "Numbers", rows)


def finding_cards(acc: Sequence[Finding], evidence: Mapping[str, Any]) -> Cards:
    cards = []
    for f in acc:
        mech = f.mechanism
        name = mechanism_name(mech)
        g = f.gain
        said = gain_phrase(g.metric, g.before, g.after)
        sentences = [s for s in (
            f"What the model gets wrong: {f.story}." if f.story else "",
            f"Where it shows: {humanize(f.evidence.where)}." if f.evidence.where else "",
            f"The fix: {parameter_phrase(f.parameter)}.",
            f"Held out: {said}." if said else "") if s]
        sea = as_mapping(evidence.get(mech))
        fig = _sea_figure(mech, sea, f"{name}: residual around the events") if sea else None
        fig = fig or _fold_figure(mech, g)
        cards.append(Card(f"{name[:1].upper()}{name[1:]} ({words(f.kind)})", tuple(sentences),
                          _facts(mech, f), fig))
    return Cards(tuple(cards))


def _amplitude(r: Rejected) -> str:
    parts = []
    for name, v in r.amplitude.items():
        label, unit, k = parameter_label(name)
        if finite(v):
            u = _ci_u(r.amplitude_ci.get(name))
            parts.append(f"{label} {fmt_num(v * k, None if u is None else u * k)} {unit}".rstrip())
    return "; ".join(parts)


def findings(res: CampaignResults) -> Section:
    return _findings(res.discovery, "findings", "Findings: what the model gets wrong, and the gain of each fix")


def findings_next(res: CampaignResults) -> Section | None:
    """The paper's second step: discovery again from the validated variant, i.e. what the paper's improved
    model still lacks (named, fitted, with the held-out errors of the model it extends). Its tables and
    figures carry the prefix ``next-`` so that both steps stand on one page."""
    if res.discovery_next is None:
        return None
    start = findings_of(res.discovery_next.value).from_variant if res.discovery_next.ok else None
    title = f"Findings from the validated model{f' ({start})' if start else ''}: what it still lacks"
    sec = _findings(res.discovery_next, "findings-next", title)
    return dataclasses.replace(sec, blocks=tuple(_prefixed(b, "next-") for b in sec.blocks))


def _prefixed(block: Any, prefix: str) -> Any:
    """``block`` with its table and figure ids prefixed (one page holds both discovery steps)."""
    if isinstance(block, TableBlock | FigureBlock):
        return dataclasses.replace(block, id=prefix + block.id)
    if isinstance(block, Cards):
        return Cards(tuple(dataclasses.replace(
            c, facts=_prefixed(c.facts, prefix) if c.facts is not None else None,
            figure=_prefixed(c.figure, prefix) if c.figure is not None else None) for c in block.cards))
    return block


def _findings(outcome: StageOutcome, sid: str, title: str) -> Section:
    dis, miss = stage_value(outcome, sid, title)
    if miss:
        return miss
    assert dis is not None
    j = findings_of(dis)
    acc = j.findings
    evidence = j.evidence
    blocks: list[Block] = []
    if acc:
        blocks.append(finding_cards(acc, evidence))
    if j.gain.metrics:
        rows = []
        for metric, v in j.gain.metrics.items():
            label, unit, k = metric_label(metric)
            b, a = v.before, v.after
            rows.append({"m": f"{label} [{unit}]" if unit else f"{label} [–]",
                         "b": b * k if finite(b) else None, "a": a * k if finite(a) else None,
                         "c": 100.0 * (a - b) / b if finite(a) and finite(b) and b else None})
        t = designed_table("gain", "Held-out error, the starting model → the extended model", (
            Column("metric", kind="text", get=key("m")),
            Column("before", get=key("b"), u=lambda r: three_sig_u(r["b"], r["a"])),
            Column("after", get=key("a"), u=lambda r: three_sig_u(r["b"], r["a"])),
            Column("change", "%", get=key("c"), u=lambda r: 0.1)), rows,
            note="held-out cycles: " + ", ".join(j.gain.held_out))
        blocks.append(dataclasses.replace(t, row_units=True))
    rej = j.rejected
    if rej:
        blocks.append(Bullets("Rejected candidates", tuple(
            f"{mechanism_name(r.mechanism)}: {humanize(r.why or 'no reason given')}" for r in rej)))
        blocks.append(designed_table("rejected", "Rejected candidates, their statistics", (
            Column("mechanism", kind="text", get=key("mechanism")),
            Column("p-value", "–", get=key("p_value"), sig=2),
            Column("p-value against placebo", "–", get=key("p_placebo"), sig=2),
            Column("size of the signature", kind="text", get=key("size")),
            Column("where", kind="text", get=key("where"))),
            [{"mechanism": mechanism_name(r.mechanism), "p_value": r.p_value, "p_placebo": r.p_placebo,
              "size": _amplitude(r), "where": r.where} for r in rej], fold=True))
    blocks.extend(b for b in evidence_blocks(evidence, set(j.mechanisms))
                  if not (isinstance(b, FigureBlock) and any(b.id == f"evidence-{f.mechanism}" for f in acc)))
    if j.unexplained:
        blocks.append(Bullets("Unexplained residual", tuple(
            humanize(u.statement or f"{u.metric} where {u.condition}: {fmt_num(u.size)}") for u in j.unexplained)))
    cal, held = j.calibration_cycles, j.held_out_cycles
    if cal or held:
        blocks.append(Text(f"Fitted on {', '.join(map(str, cal))}; held out {', '.join(map(str, held))}. "
                           "A mechanism is accepted only if it improves held-out cycles, has the physical sign, "
                           "beats its placebo and survives the multiple-testing correction.", "note"))
    said = findings_sentences(j)  # the cards give each fix; the section opens with the causes and the total
    return Section(sid, title, blocks=tuple(blocks), verdict=" ".join(s for s in said
                                                                             if not s.startswith("Each fix")))


# -- measurement chain ------------------------------------------------------------------------------
MEASUREMENT_NAMES = {"can_time_offset": "CAN clock offset", "can_fuel_gain": "CAN fuel-rate gain",
                     "logger_power": "datalogger power"}


def measurement_chain(res: CampaignResults) -> Section:
    title = "Measurement chain"
    dis, miss = stage_value(res.discovery, "measurement", title)
    if miss:
        return miss
    assert dis is not None
    rows = findings_of(dis).measurement
    if not rows:
        return Section.not_available("measurement", title, "empty", "discover reported no measurement results")
    recs = []
    for r in rows:
        unit = r.unit or "–"
        name = MEASUREMENT_NAMES.get(r.id, words(r.id))
        recs.append({**r.to_json(), "name": f"{name} [{unit}]"})
    sig = [r["name"].split(" [")[0] for r in recs if r.get("significant")]
    verdict = ("Every measurement-chain estimate agrees with its stated value." if not sig else
               "Differs from its stated value: " + ", ".join(sig) + ".")
    t = designed_table("measurement", "Estimated against stated", (
        Column("quantity", kind="text", get=key("name")),
        Column("estimate", get=key("estimate"), u=lambda r: _ci_u(r.get("ci"))),
        Column("95 % interval", kind="interval", get=key("ci")),
        Column("stated", get=key("stated"), sig=4),
        Column("differs from stated", kind="yes/no", get=key("significant")),
        Column("note", kind="text", get=key("note"))), recs)
    return Section("measurement", title, blocks=(dataclasses.replace(t, row_units=True),), verdict=verdict)


# -- calibration ------------------------------------------------------------------------------------
def _scaled_pair(x: Any, k: float) -> list[float] | None:
    if isinstance(x, list | tuple) and len(x) == 2 and all(finite(v) for v in x):
        return [float(x[0]) * k, float(x[1]) * k]
    return None


def calibration(res: CampaignResults) -> Section:
    title = "Calibration"
    cal, miss = stage_value(res.calibration, "calibration", title)
    if miss:
        return miss
    assert cal is not None
    j = cal.json
    params = j.get("parameters", [])
    if isinstance(params, Mapping):
        params = [{"name": k, **(v if isinstance(v, Mapping) else {"value": v})} for k, v in params.items()]
    recs = []
    for p in params:
        label, unit, k = parameter_label(str(p.get("name", "?")))
        recs.append({"name": f"{label} [{unit or '–'}]", "value": p.get("value") * k if finite(p.get("value"))
                     else p.get("value"), "ci": _scaled_pair(p.get("ci"), k), "stated": p.get("stated") * k
                     if finite(p.get("stated")) else None,
                     "bounds": _scaled_pair(p.get("bounds") or [p.get("lo"), p.get("hi")], k),
                     "at_bound": p.get("at_bound"), "identifiable": p.get("identifiable"),
                     "how": "measured: dyno coast-down" if p.get("source") == "measured" else "fitted to the cycles"})
    blocks: list[Block] = []
    if recs:
        t = designed_table("parameters", "Calibrated parameters", (
            Column("parameter", kind="text", get=key("name")),
            Column("how", kind="text", get=key("how")),
            Column("value", get=key("value"), u=lambda r: _ci_u(r.get("ci"))),
            Column("95 % interval", kind="interval", get=key("ci")),
            Column("stated", get=key("stated")),
            Column("bounds", kind="interval", get=key("bounds")),
            Column("at a bound", kind="yes/no", get=key("at_bound")),
            Column("identifiable", kind="yes/no", get=key("identifiable"))), recs)
        blocks.append(dataclasses.replace(t, row_units=True))
    verdict = str(j.get("calibration_level_text") or "")
    ho = j.get("holdout")
    if isinstance(ho, Mapping) and isinstance(ho.get("before"), Mapping) and isinstance(ho.get("after"), Mapping):
        b, a = ho["before"], ho["after"]
        if finite(b.get("fuel_rms_error_pct")) and finite(a.get("fuel_rms_error_pct")):
            verdict = (f"Calibrated on {len((j.get('split') or {}).get('calibration', []))} cycles, the held-out fuel "
                       f"error (RMS) goes from {fmt_num(b['fuel_rms_error_pct'], 0.01)} % to "
                       f"{fmt_num(a['fuel_rms_error_pct'], 0.01)} %: "
                       f"{'improved' if ho.get('improved') else 'not improved, so the stated values stand'}.")
        per = b.get("fuel_error_pct") if isinstance(b.get("fuel_error_pct"), Mapping) else {}
        rows = [{"cycle": c, "b": v, "a": (a.get("fuel_error_pct") or {}).get(c)} for c, v in per.items()]
        if rows:
            blocks.append(designed_table("holdout", "Held-out cycles, fuel error before → after calibration", (
                Column("cycle", kind="text", get=key("cycle")),
                Column("before", "%", get=key("b"), u=lambda r: 0.01),
                Column("after", "%", get=key("a"), u=lambda r: 0.01)), rows))
    split = j.get("split")
    if isinstance(split, Mapping):
        blocks.append(Text("; ".join(f"{words(k)}: {', '.join(map(str, v)) if isinstance(v, list) else v}"
                                     for k, v in split.items()) + ".", "note"))
    blocks.extend(Text(humanize(str(n)), "note") for n in (j.get("notes") or []))
    return Section("calibration", title, blocks=tuple(blocks), verdict=verdict)


# -- sweep ------------------------------------------------------------------------------------------
def sweep(res: CampaignResults) -> Section | None:
    """The Figure 7 sweep, where one was run into reports/<campaign>/sweep/."""
    if res.sweep is None:
        return None
    title = "Figure 7 sweep"
    sw, miss = stage_value(res.sweep, "sweep", title)
    if miss:
        return miss
    assert sw is not None
    rows = sw.json.get("rows") or []
    df = sw.raw if isinstance(sw.raw, pd.DataFrame) else pd.DataFrame(rows)
    ok = df[df["error"].fillna("").eq("")] if "error" in df.columns else df
    blocks: list[Block] = []
    verdict = f"{len(df)} configurations simulated."
    if len(ok) and {"fuel_saving_pct", "precharge_bar", "volume_l", "displacement_cc"} <= set(ok.columns):

        best = ok.loc[ok["fuel_saving_pct"].idxmax()]
        verdict = (f"Best of {len(df)} configurations: {fmt_num(best['fuel_saving_pct'], 0.01)} % fuel saving at "
                   f"{fmt_num(best['precharge_bar'])} bar pre-charge, {fmt_num(best['volume_l'])} l, "
                   f"{fmt_num(best['displacement_cc'])} cc.")
        fig = sweep_figure(ok)
        fig.update_layout(template=figures.TEMPLATE)
        blocks.append(FigureBlock("sweep", fig))
    cols = []
    for c in df.columns:
        label, unit, k = key_words(str(c))
        unit = {"l": "l", "cc": "cc"}.get(str(c).rsplit("_", 1)[-1], unit)
        if str(c).endswith(("_l", "_cc")):
            label = words(str(c).rsplit("_", 1)[0])
        numeric = pd.api.types.is_numeric_dtype(df[c])
        cols.append(Column(label, unit or ("–" if numeric else ""), get=key(str(c)), scale=k if numeric else 1.0,
                           kind="number" if numeric else "text"))
    blocks.append(designed_table("sweep", "Sweep results", cols, df.to_dict(orient="records"), fold=True))
    return Section("sweep", title, blocks=tuple(blocks), verdict=verdict)
