"""Report sections built from the JSON results of validate, calibrate and discover (and sweep).

The keys read here are the documented ones (docs/architecture.md and README "Results"); anything else a
stage adds is still shown, flattened, in a generic table, so a richer result never breaks the report.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import pandas as pd

from hhvalid.report import figures
from hhvalid.report.render import Block, FigureBlock, KeyValues, Section, Text, records_table, scalars, table
from hhvalid.report.results import CampaignResults, StageValue
from hhvalid.report.stages import StageOutcome
from hhvalid.units import BAR


def _value(outcome: StageOutcome, id: str, title: str) -> tuple[StageValue | None, Section | None]:
    if outcome.ok:
        return outcome.value, None
    return None, Section.not_available(id, title, outcome.status, f"{outcome.stage}: {outcome.reason}")


# -- validation -------------------------------------------------------------------------------------
def validation_tables(res: CampaignResults) -> Section:
    title = "Validation: test vs model (ASME V&V 20)"
    val, miss = _value(res.validation, "validation", title)
    if miss:
        return miss
    assert val is not None
    j = val.json
    blocks: list[Block] = [Text(f"Model variant: {j.get('variant', '?')}. E = S − D; u_val combines the fuel "
                                "fit, the stated input uncertainties and the numerics.")]
    confs: Mapping[str, Any] = j.get("configurations", {})
    rows = []
    for conf, c in confs.items():
        rows.append((conf, c.get("test_km_per_l"), c.get("model_km_per_l"), c.get("error_pct"),
                     c.get("u_val_pct"), _resolved(c.get("error_pct"), c.get("u_val_pct"))))
    if rows:
        blocks.append(table("fuel_economy", "Fuel economy", ("configuration", "test [km/l]", "model [km/l]",
                                                             "E [%]", "u_val [%]", "|E| > 2·u_val"), rows))
        blocks.append(FigureBlock("fuel-economy", figures.bars_test_model(
            [r[0] for r in rows], [r[1] for r in rows], [r[2] for r in rows],
            [_times(r[1], r[4]) for r in rows], "Fuel economy, test (±2·u_val) vs model", "km/l")))
    for key, label in (("improvement", "Hybrid improvement"), ("accumulator_energy", "Accumulator energy")):
        if isinstance(j.get(key), dict):
            blocks.append(KeyValues(scalars(j[key]), title=label))
    for conf, c in confs.items():
        if c.get("cycles"):
            blocks.append(records_table(f"cycles_{conf}", f"{conf}: per cycle", c["cycles"],
                                        first=("key", "cycle", "test_km_per_l", "model_km_per_l", "error_pct")))
    known = {"schema_version", "variant", "configurations", "improvement", "accumulator_energy", "cooling"}
    rest = {k: v for k, v in j.items() if k not in known}
    if rest:
        blocks.append(KeyValues(scalars(rest), title="Other results"))
    return Section("validation", title, blocks=tuple(blocks))


def _resolved(e: Any, u: Any) -> bool | None:
    if isinstance(e, int | float) and isinstance(u, int | float) and np.isfinite(e) and np.isfinite(u):
        return bool(abs(e) > 2.0 * u)
    return None


def _times(km_per_l: Any, u_pct: Any) -> float:
    if isinstance(km_per_l, int | float) and isinstance(u_pct, int | float):
        return 2.0 * float(km_per_l) * float(u_pct) / 100.0
    return 0.0


def _trace_frames(traces: Any) -> dict[str, pd.DataFrame]:
    """The validation traces as {cycle key: frame}; accepts a mapping or a long frame with a 'key' column."""
    if traces is None:
        return {}
    if isinstance(traces, Mapping):
        return {str(k): v for k, v in traces.items() if isinstance(v, pd.DataFrame)}
    if isinstance(traces, pd.DataFrame) and "key" in traces.columns:
        return {str(k): g.drop(columns="key") for k, g in traces.groupby("key")}
    return {}


#: (title, y label, scale, test column, model column)
TRACE_PLOTS = (
    ("Cumulative fuel", "fuel [g]", 1e3, "test_fuel_kg", "model_fuel_kg"),
    ("Accumulator pressure", "HP pressure [bar]", 1.0 / BAR, "test_hp_pressure_pa", "model_hp_pressure_pa"),
    ("Gear", "gear", 1.0, "test_gear", "model_gear"),
)


def validation_traces(res: CampaignResults) -> Section:
    title = "Test vs model over the cycle"
    val, miss = _value(res.validation, "traces", title)
    if miss:
        return miss
    assert val is not None
    frames = _trace_frames(val.traces)
    if not frames:
        return Section.not_available("traces", title, "empty", "validate gave no time traces")
    blocks: list[Block] = []
    for key, f in frames.items():
        t = np.asarray(f["time_s"] if "time_s" in f.columns else f.index, float)
        for name, ylab, k, tc, mc in TRACE_PLOTS:
            if tc in f.columns and mc in f.columns:
                blocks.append(FigureBlock(f"{key}-{tc}", figures.overlay(
                    [("test", t, f[tc].to_numpy() * k, figures.TEST_COLOUR),
                     ("model", t, f[mc].to_numpy() * k, figures.MODEL_COLOUR)],
                    f"{key}: {name.lower()}", "time [s]", ylab)))
    if not blocks:
        return Section.not_available("traces", title, "empty",
                                     f"validate's traces have none of the columns {[p[3] for p in TRACE_PLOTS]}")
    return Section("traces", title, blocks=tuple(blocks))


def cooling(res: CampaignResults) -> Section:
    title = "Accumulator cooling"
    val, miss = _value(res.validation, "cooling", title)
    if miss:
        return miss
    assert val is not None
    c = val.json.get("cooling")
    if not isinstance(c, dict):
        return Section.not_available("cooling", title, "empty", "validation.json has no 'cooling'")
    blocks: list[Block] = [KeyValues(scalars(c, skip=("sessions", "windows", "precharge")),
                                     title="Pooled over hybrid sessions")]
    sessions = c.get("sessions") or []
    if sessions:
        blocks.append(records_table("cooling_sessions", "Per session", sessions,
                                    first=("session", "tau_s", "tau_ci_s", "n_windows")))
        windows = [dict(w, session=s.get("session")) for s in sessions for w in (s.get("windows") or [])
                   if isinstance(w, dict)]
        if windows:
            blocks.append(records_table("cooling_windows", "Standstill-after-charge windows", windows,
                                        first=("session", "t_start_s", "t_end_s", "p_start_bar", "sag_test_bar",
                                               "sag_fit_bar")))
    traces = [w for w in (c.get("windows") or []) if isinstance(w, dict) and "time_s" in w and "test_pa" in w]
    if traces:
        blocks.append(FigureBlock("cooling-sags", figures.sags(traces, "Pressure sag at standstill, every window")))
    if isinstance(c.get("precharge"), dict):
        blocks.append(KeyValues(scalars(c["precharge"]), title="Pre-charge check (p–V of charging events)"))
    return Section("cooling", title, blocks=tuple(blocks))


# -- discovery --------------------------------------------------------------------------------------
def findings(res: CampaignResults) -> Section:
    title = "Findings: what the model gets wrong, and the gain of each fix"
    dis, miss = _value(res.discovery, "findings", title)
    if miss:
        return miss
    assert dis is not None
    j = dis.json
    blocks: list[Block] = [Text(f"Starting from {j.get('from_variant', 'the model')}; a mechanism is accepted "
                                "only if it improves held-out cycles, has the physical sign, beats its "
                                "placebo and survives the multiple-testing correction.")]
    acc = j.get("findings", [])
    if acc:
        blocks.append(records_table("findings", "Accepted mechanisms", acc,
                                    first=("mechanism", "parameter.name", "parameter.value", "parameter.ci")))
    else:
        blocks.append(Text("No mechanism was accepted."))
    if j.get("calibration_cycles") or j.get("held_out_cycles"):
        blocks.append(KeyValues((("fitted on", ", ".join(map(str, j.get("calibration_cycles", [])))),
                                 ("held out", ", ".join(map(str, j.get("held_out_cycles", [])))))))
    blocks.extend(_gain_blocks(j.get("gain")))
    accepted = {str(f.get("mechanism")) for f in acc}
    blocks.extend(evidence_blocks(j.get("evidence"), accepted))
    if j.get("rejected"):
        blocks.append(records_table("rejected", "Rejected candidates", j["rejected"],
                                    first=("mechanism", "candidate", "why")))
    if j.get("unexplained"):
        blocks.append(records_table("unexplained", "Unexplained residual", j["unexplained"],
                                    first=("statement", "metric", "condition", "size")))
    if j.get("detectability"):
        det = j["detectability"]
        rows = det if isinstance(det, list) else [{"mechanism": k, **(v if isinstance(v, dict) else {"value": v})}
                                                  for k, v in det.items()]
        blocks.append(records_table("detectability", "Detectability (≥ 80% power)", rows))
    return Section("findings", title, blocks=tuple(blocks))


def _gain_blocks(gain: Any) -> list[Block]:
    """Held-out error before → after the accepted mechanisms, per metric."""
    if not isinstance(gain, dict) or not isinstance(gain.get("metrics"), dict):
        return []
    rows = []
    for metric, v in gain["metrics"].items():
        before, after = v.get("before"), v.get("after")
        change = (100.0 * (after - before) / before if isinstance(before, int | float) and before
                  and isinstance(after, int | float) else None)
        rows.append((metric, before, after, change))
    return [table("gain", "Held-out error before → after the extended model",
                  ("metric", "before", "after", "change [%]"), rows,
                  note="held-out cycles: " + ", ".join(map(str, gain.get("held_out", []))))]


_FLOW_UNIT = (("_kg_per_s", 1e3, "g/s"), ("_pa", 1.0 / BAR, "bar"), ("_nm", 1.0, "N·m"))


def evidence_blocks(evidence: Any, accepted: set[str]) -> list[Block]:
    """Each screened mechanism's signature: epoch plots for event mechanisms, a table for the rest."""
    if not isinstance(evidence, dict):
        return []
    blocks: list[Block] = []
    rows = []
    for mech, ev in evidence.items():
        if not isinstance(ev, dict):
            continue
        tag = "accepted" if mech in accepted else "not accepted"
        mean_key = next((k for k in ev if k.startswith("mean_")), None)
        if ev.get("kind") == "sea" and mean_key and "lags_s" in ev:
            suffix = mean_key[len("mean"):]
            k, unit = next(((k, u) for sfx, k, u in _FLOW_UNIT if suffix.endswith(sfx)), (1.0, suffix.strip("_")))
            lo, hi = ev.get(f"placebo_lo{suffix}"), ev.get(f"placebo_hi{suffix}")
            blocks.append(FigureBlock(f"evidence-{mech}", figures.epoch_band(
                np.asarray(ev["lags_s"], float), np.asarray(ev[mean_key], float) * k,
                None if lo is None else np.asarray(lo, float) * k, None if hi is None else np.asarray(hi, float) * k,
                f"{mech} ({tag}): superposed-epoch residual vs placebo ({ev.get('n_placebo', '?')} draws)",
                f"residual [{unit}]")))
        else:
            rows.append((mech, tag, ev.get("kind"), ev.get("t", ev.get("mean")), ev.get("se"),
                         ev.get("t_placebo_q"), ev.get("beta")))
    if rows:
        blocks.append(table("signatures", "Signature statistics of the other candidates",
                            ("mechanism", "status", "kind", "statistic (t or mean)", "se", "placebo quantiles of t",
                             "coefficients"), rows))
    return blocks


def measurement_chain(res: CampaignResults) -> Section:
    title = "Measurement chain"
    dis, miss = _value(res.discovery, "measurement", title)
    if miss:
        return miss
    assert dis is not None
    rows = dis.json.get("measurement", [])
    if not rows:
        return Section.not_available("measurement", title, "empty", "discover reported no measurement results")
    return Section("measurement", title, blocks=(
        Text("CAN clock offset, CAN fuel gain/offset and logger power: estimate vs stated value."),
        records_table("measurement", "Measurement-chain results", rows,
                      first=("id", "estimate", "stated", "ci", "significant"))))


# -- calibration ------------------------------------------------------------------------------------
def calibration(res: CampaignResults) -> Section:
    title = "Calibration"
    cal, miss = _value(res.calibration, "calibration", title)
    if miss:
        return miss
    assert cal is not None
    j = cal.json
    blocks: list[Block] = [KeyValues(scalars(j, skip=("parameters", "cycles", "split", "gain", "holdout", "fit",
                                                      "notes")))]
    params = j.get("parameters", [])
    if isinstance(params, dict):
        params = [{"name": k, **(v if isinstance(v, dict) else {"value": v})} for k, v in params.items()]
    if params:
        blocks.append(records_table("parameters", "Fitted parameters", params,
                                    first=("name", "value", "ci", "lo", "hi", "initial")))
    split = j.get("split")
    if isinstance(split, dict):
        blocks.append(KeyValues(tuple((k, ", ".join(map(str, v)) if isinstance(v, list) else v)
                                      for k, v in split.items()), title="Calibration / validation split"))
    holdout = j.get("holdout")
    if isinstance(holdout, dict):
        blocks.append(KeyValues(scalars(holdout), title="Held-out cycles before → after calibration"))
    for key in ("gain", "cycles"):
        v = j.get(key)
        if isinstance(v, list) and v:
            blocks.append(records_table(f"cal_{key}", key.capitalize(), v))
        elif isinstance(v, dict):
            blocks.append(KeyValues(scalars(v), title=key.capitalize()))
    blocks.extend(Text(str(n), "note") for n in (j.get("notes") or []))
    return Section("calibration", title, blocks=tuple(blocks))


# -- sweep ------------------------------------------------------------------------------------------
def sweep(res: CampaignResults) -> Section | None:
    """The Figure 7 sweep, where one was run into reports/<campaign>/sweep/."""
    if res.sweep is None:
        return None
    title = "Figure 7 sweep"
    sw, miss = _value(res.sweep, "sweep", title)
    if miss:
        return miss
    assert sw is not None
    rows = sw.json.get("rows") or []
    blocks: list[Block] = [KeyValues(scalars(sw.json, skip=("rows",)))]
    df = sw.raw if isinstance(sw.raw, pd.DataFrame) else pd.DataFrame(rows)
    ok = df[df["error"].fillna("").eq("")] if "error" in df.columns else df
    if len(ok) and {"fuel_saving_pct", "precharge_bar", "volume_l", "displacement_cc"} <= set(ok.columns):
        from hhvalid.report.sweep_page import sweep_figure

        best = ok.loc[ok["fuel_saving_pct"].idxmax()]
        blocks.append(KeyValues(tuple((k, best[k]) for k in ("precharge_bar", "volume_l", "displacement_cc",
                                                                "fuel_saving_pct")), title="Best configuration"))
        fig = sweep_figure(ok)
        fig.update_layout(template=figures.TEMPLATE)
        blocks.append(FigureBlock("sweep", fig))
    blocks.append(records_table("sweep", "Sweep results", rows))
    return Section("sweep", title, blocks=tuple(blocks))
