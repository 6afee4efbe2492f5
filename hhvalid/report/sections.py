"""Report sections built from the prepared campaign (ingest → align → fuel): pure, no I/O.

Each builder takes :class:`~hhvalid.report.results.CampaignResults` and returns a
:class:`~hhvalid.report.render.Section`; one whose stage gave nothing says why.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pandas as pd

from hhvalid import units as u
from hhvalid.contracts import CycleData, PreparedCampaign, SessionData
from hhvalid.model import roadload
from hhvalid.report import figures
from hhvalid.report.energy_flow import NODES, EnergyFlow, cycle_energy_flow, sankey_links
from hhvalid.report.names import key_words, mechanism_name, words
from hhvalid.report.render import Block, Bullets, FigureBlock, Section, TableBlock, Text, table
from hhvalid.report.results import CampaignResults, findings_of, stage_value
from hhvalid.report.sections_validation import error_figure
from hhvalid.report.tables import Column, designed_table, fmt_interval, fmt_num, quantity_table
from hhvalid.report.tables import key as tkey
from hhvalid.report.verdict import summary_sentences
from hhvalid.units import MJ, RPM

Builder = Callable[[CampaignResults], Section]


def prepared(res: CampaignResults) -> PreparedCampaign:
    return res.prepared.value  # type: ignore[no-any-return]


# -- summary ----------------------------------------------------------------------------------------
def summary(res: CampaignResults) -> Section:
    vj = res.validation.value.json if res.validation.ok else None
    dj = findings_of(res.discovery.value) if res.discovery.ok else None
    sentences = summary_sentences(vj, dj)
    blocks: list[Block] = []
    key = key_results(res)
    if key:
        blocks.append(quantity_table("key_results", "Key results", key))
    if vj is not None:
        fig = error_figure(vj, "summary-validation-error")
        if fig is not None:
            blocks.append(fig)
    if res.prepared.ok:
        prep = prepared(res)
        m = prep.manifest
        cycles = [c for c in prep.cycles if c.index > 0]
        blocks.append(quantity_table("campaign", "Campaign", (
            ("campaign", "", m.campaign, None), ("description", "", m.description or "–", None),
            ("test date", "", str(m.test_date or "–"), None), ("vehicle", "", str(m.vehicle), None),
            ("cycle", "", str(m.cycle), None), ("sessions", "count", len(prep.sessions), None),
            ("cycles driven, excluding warm-ups", "count", len(cycles), None),
            ("cycles used", "count", sum(c.usable for c in cycles), None),
            ("cycles quarantined or excluded", "count", sum(not c.usable for c in cycles), None))))
    rows = [{"stage": o.stage, "status": o.status, "s": o.seconds, "reason": o.reason or ""} for o in res.outcomes()]
    blocks.append(designed_table("stages", "Stages", (
        Column("stage", kind="text", get=tkey("stage")), Column("status", kind="text", get=tkey("status")),
        Column("time", "s", get=tkey("s"), u=lambda r: 0.1), Column("reason", kind="text", get=tkey("reason"))),
        rows))
    verdict = " ".join(sentences) or "No stage gave a result to conclude from; each section says why."
    return Section("summary", "Campaign summary", blocks=tuple(blocks), verdict=verdict)


def key_results(res: CampaignResults) -> tuple[tuple[str, str, Any, Any], ...]:
    """The headline numbers as (name, unit, value, uncertainty): fuel economy, improvement, energy."""
    out: list[tuple[str, str, Any, Any]] = []
    if res.validation.ok:
        j = res.validation.value.json
        for conf, c in j.get("configurations", {}).items():
            u_t = c.get("test_km_per_l", 0) * (c.get("u_D_pct") or 0) / 100 or None
            out.append((f"{conf} fuel economy, test", "km/l", c.get("test_km_per_l"), u_t))
            out.append((f"{conf} fuel economy, model", "km/l", c.get("model_km_per_l"), u_t))
            out.append((f"{conf} model error E ± u_val (E = S/D − 1 of the test value; + = model optimistic)", "%",
                        f"{fmt_num(c.get('error_pct'), c.get('u_val_pct'))} ± "
                        f"{fmt_num(c.get('u_val_pct'), c.get('u_val_pct'))}", None))
        imp = j.get("improvement", {})
        if imp:
            out.append(("hybrid improvement, test", "%", imp.get("test_pct"), imp.get("u_val_pct")))
            out.append(("hybrid improvement, model", "%", imp.get("model_pct"), imp.get("u_val_pct")))
        acc = j.get("accumulator_energy", {})
        if acc:
            u = acc.get("test_mj", 0) * (acc.get("u_val_pct") or 0) / 100 or None
            out.append(("accumulator energy per cycle, test", "MJ", acc.get("test_mj"), u))
            out.append(("accumulator energy per cycle, model", "MJ", acc.get("model_mj"), u))
            t_mj, m_mj = acc.get("test_mj"), acc.get("model_mj")
            if isinstance(t_mj, float) and isinstance(m_mj, float) and m_mj:
                out.append(("accumulator energy, model error (S − D)/S of the model value (the paper's)", "%",
                            100.0 * (m_mj - t_mj) / m_mj, acc.get("u_val_pct")))
        out.append(("model variant", "", str(j.get("variant")), None))
    if res.discovery.ok:
        found = findings_of(res.discovery.value)
        acc_f = [mechanism_name(m) for m in found.mechanisms]
        label = f"mechanisms found, from {found.from_variant}" if found.from_variant else "mechanisms found"
        out.append((label, "", ", ".join(acc_f) or "none", None))
    return tuple(out)


# -- data quality -----------------------------------------------------------------------------------
def flag_counts(session: SessionData) -> list[tuple[str, str, int, float]]:
    """(signal, reason, samples flagged, share of the session) for every flag column that fires."""
    flags = session.flags
    n = max(len(flags), 1)
    out = []
    for col in flags.columns:
        k = int(np.asarray(flags[col], bool).sum())
        if k:
            signal, _, reason = str(col).partition(":")
            out.append((signal, reason, k, 100.0 * k / n))
    return out


def flag_reason(reason: str) -> str:
    return {"nan": "NaN", "na": "not available (J1939)"}.get(reason, reason.replace("_", " "))


def signal_name(signal: str) -> str:
    label, unit, _ = key_words(signal)
    return f"{label} [{unit}]" if unit else label


def data_quality(res: CampaignResults) -> Section:
    blocks: list[Block] = []
    verdict = ""
    if res.check.ok:
        chk = res.check.value
        reasons = "; ".join(map(str, chk.get("reasons", [])))
        verdict = ("The campaign is reportable" if chk.get("ok") else f"The campaign is not reportable: {reasons}") \
            + (f", with {len(chk.get('warnings') or [])} warning(s)." if chk.get("warnings") else ".")
        if chk.get("warnings"):
            blocks.append(Bullets("Warnings", tuple(map(str, chk["warnings"]))))
        rep = chk.get("distance_repeatability")
        if isinstance(rep, dict) and rep:
            recs = [{"configuration": k, **(v if isinstance(v, dict) else {"value": v})} for k, v in rep.items()]
            cols = [Column("configuration", kind="text", get=tkey("configuration"))]
            for k in dict.fromkeys(x for r in recs for x in r if x != "configuration"):
                label, unit, f = key_words(k)
                if k == "n":
                    cols.append(Column("cycles", "count", kind="count", get=tkey(k)))
                else:
                    cols.append(Column(f"distance, {label}", unit or "–", get=tkey(k), scale=f))
            blocks.append(designed_table("repeatability", "Distance repeatability across cycles", cols, recs))
    else:
        blocks.append(Text(f"check: {res.check.status}: {res.check.reason}", "warning"))
    if res.prepared.ok:
        rows: list[dict[str, Any]] = []
        offsets: list[dict[str, Any]] = []
        for s in prepared(res).sessions:
            rows.extend({"session": s.session_id, "signal": signal_name(sig), "reason": flag_reason(why), "n": n,
                         "share": sh}
                        for sig, why, n, sh in flag_counts(s))
            co = s.clock_offset
            offsets.append({"session": s.session_id, "configuration": s.configuration, "raster": s.raster_s,
                            "offset": None if co is None else co.offset_s, "u": None if co is None else co.u_s,
                            "method": None if co is None else co.method,
                            "applied": None if co is None else co.applied})
        blocks.append(designed_table("flags", "Quality flags (samples marked, never removed)", (
            Column("session", kind="text", get=tkey("session")), Column("signal", kind="text", get=tkey("signal")),
            Column("reason", kind="text", get=tkey("reason")), Column("samples", "count", kind="count", get=tkey("n")),
            Column("share of the session", "%", get=tkey("share"), sig=2)), rows,
            note="no flag fired" if not rows else ""))
        blocks.append(designed_table("clock", "CAN clock vs logger clock", (
            Column("session", kind="text", get=tkey("session")),
            Column("configuration", kind="text", get=tkey("configuration")),
            Column("raster", "s", get=tkey("raster")), Column("offset", "s", get=tkey("offset"), u=tkey("u")),
            Column("u", "s", get=tkey("u"), sig=2), Column("method", kind="text", get=tkey("method")),
            Column("applied", kind="yes/no", get=tkey("applied"))), offsets))
        n_flag = sum(r["n"] for r in rows)
        verdict = (verdict + " " if verdict else "") + (
            f"{n_flag} samples flagged in {len({r['signal'] for r in rows})} signal(s), none removed."
            if rows else "No quality flag fired.")
    elif not res.check.ok:
        return Section.not_available("quality", "Data quality", res.prepared.status, res.prepared.reason)
    return Section("quality", "Data quality", blocks=tuple(blocks), verdict=verdict)


def quarantine(res: CampaignResults) -> Section:
    _, miss = stage_value(res.prepared, "quarantine", "Quarantined and excluded")
    if miss:
        return miss
    prep = prepared(res)
    rows = [(q.what, "quarantined", q.reason, q.file or "") for q in prep.quarantine]
    seen = {q.what for q in prep.quarantine}
    for c in prep.cycles:
        if c.key in seen:
            continue
        if c.quarantined:
            rows.append((c.key, "quarantined", c.quarantined, ""))
        if c.excluded:
            rows.append((c.key, "excluded by the manifest", c.excluded, ""))
    blocks: tuple[Block, ...] = (table("quarantine", "Sessions and cycles left out, with the reason",
                                       ("what", "status", "reason", "file"), rows),)
    if not rows:
        return Section("quarantine", "Quarantined and excluded",
                       verdict="Every session and cycle passed the checks: nothing was left out.")
    return Section("quarantine", "Quarantined and excluded", blocks=blocks,
                   verdict=f"{len(rows)} session(s) or cycle(s) left out, each with its reason below.")


# -- fuel fit ---------------------------------------------------------------------------------------
FUEL_POINT_COLUMNS = (
    Column("cycle", kind="text", get=tkey("key")),
    Column("∫ CAN fuel rate dt", "g", get=tkey("can_integral_kg"), scale=u.G_PER_KG, sig=4),
    Column("dispensed", "g", get=tkey("dispensed_kg"), scale=u.G_PER_KG, sig=4),
    Column("fitted", "g", get=tkey("fitted_kg"), scale=u.G_PER_KG, sig=4),
    Column("residual", "g", get=tkey("residual_kg"), scale=u.G_PER_KG, sig=2),
    Column("duration", "s", get=tkey("duration_s"), sig=4),
)


def fuel_fit(res: CampaignResults) -> Section:
    _, miss = stage_value(res.prepared, "fuel", "Fuel measurement fit")
    if miss:
        return miss
    fit = prepared(res).fuel_fit
    if fit is None:
        return Section.not_available("fuel", "Fuel measurement fit", "empty", "the fuel stage gave no fit")
    pts = fit.points
    labels = [str(x) for x in (pts["key"] if "key" in pts.columns else pts.index)]
    fig = figures.fuel_fit(pts["can_integral_kg"].to_numpy(), pts["dispensed_kg"].to_numpy(),
                           pts["fitted_kg"].to_numpy(), labels, fit.a, fit.a_ci,
                           "Dispensed fuel vs CAN-integrated fuel, per cycle")
    b_u = fit.b_se * u.G_PER_H_PER_KG_PER_S if fit.b_se else None
    kv = quantity_table("fuel_fit", "Fit", (
        ("gain a", "–", fit.a, fit.a_se), ("gain a, 95 % interval", "–", fmt_interval(*fit.a_ci), None),
        ("offset b", "g/h", fit.b_kg_per_s * u.G_PER_H_PER_KG_PER_S, b_u),
        ("offset b, 95 % interval", "g/h", fmt_interval(fit.b_ci[0] * u.G_PER_H_PER_KG_PER_S, fit.b_ci[1] * u.G_PER_H_PER_KG_PER_S)
         if getattr(fit, "b_ci", None) else "–", None),
        ("offset b kept", "", "yes" if fit.b_kept else "no", None), ("test deciding b", "", str(fit.b_test), None),
        ("points", "count", fit.n, None), ("degrees of freedom", "count", fit.dof, None),
        ("residual standard error", "g", fit.residual_se_kg * u.G_PER_KG, None)))
    records = pts.reset_index().to_dict(orient="records") if "key" not in pts.columns else pts.to_dict(orient="records")
    tbl = designed_table("fuel_points", "Fuel fit points", FUEL_POINT_COLUMNS, records, fold=True)
    verdict = (f"The CAN fuel rate reads {fmt_num(abs(fit.a - 1) * 100, fit.a_se * 100)} % "
               f"{'low' if fit.a > 1 else 'high'} against the dispensed fuel (gain a = {fmt_num(fit.a, fit.a_se)} ± "
               f"{fmt_num(fit.a_se, fit.a_se)}, {fit.n} cycles); residual standard error "
               f"{fmt_num(fit.residual_se_kg * u.G_PER_KG, None, 2)} g per cycle.")
    return Section("fuel", "Fuel measurement fit", blocks=(
        Text("dispensed = a · ∫CAN fuel rate dt + b · T_cycle; the residuals are dispensed − fitted."),
        FigureBlock("fuel-fit", fig), kv, tbl), verdict=verdict)


# -- drive quality ----------------------------------------------------------------------------------
def j2951_columns(cycles: list[CycleData]) -> list[Column]:
    keys: list[str] = []
    for c in cycles:
        keys.extend(k for k in c.j2951 if k not in keys)
    cols = [Column("cycle", kind="text", get=tkey("cycle")),
            Column("configuration", kind="text", get=tkey("configuration")),
            Column("lag", "s", get=tkey("lag"), sig=2)]
    for k in keys:
        stem, unit, f = key_words(k)
        label = stem if stem.isupper() or len(stem) <= 5 else stem
        cols.append(Column(label, unit or "–", get=tkey(f"j:{k}"), scale=f, sig=3))
    cols.append(Column("left out because", kind="text", get=tkey("why")))
    return cols


def j2951_records(cycles: list[CycleData]) -> list[dict[str, Any]]:
    return [{"cycle": c.key, "configuration": c.configuration, "lag": c.lag_s,
             **{f"j:{k}": v for k, v in c.j2951.items()}, "why": c.quarantined or c.excluded or ""}
            for c in cycles]


def j2951_table(id: str, title: str, cycles: list[CycleData]) -> TableBlock:
    return designed_table(id, title, j2951_columns(cycles), j2951_records(cycles), fold=len(cycles) > 6)


def drive_quality(res: CampaignResults) -> Section:
    _, miss = stage_value(res.prepared, "drive", "Speed demand vs measured (SAE J2951)")
    if miss:
        return miss
    prep = prepared(res)
    cycles = [c for c in prep.cycles if c.index > 0]
    blocks: list[Block] = []
    for conf in ("baseline", "hybrid"):
        first = next((c for c in cycles if c.configuration == conf and c.usable), None)
        if first is not None and {"demand_speed_m_per_s", "vehicle_speed_m_per_s"} <= set(first.frame.columns):
            t = np.asarray(first.frame.index, float)
            blocks.append(FigureBlock(f"speed-{conf}", figures.speed_trace(
                t, first.frame["demand_speed_m_per_s"].to_numpy(), first.frame["vehicle_speed_m_per_s"].to_numpy(),
                f"{conf}: {first.key}, speed demand vs measured")))
    blocks.append(j2951_table("j2951", "SAE J2951 drive-quality indices per cycle", cycles))
    n_out = sum(bool(c.quarantined) for c in cycles)
    verdict = (f"{len(cycles) - n_out} of {len(cycles)} cycles were driven inside the speed-trace tolerance"
               + (f"; {n_out} quarantined." if n_out else "."))
    return Section("drive", "Speed demand vs measured (SAE J2951)", blocks=tuple(blocks), verdict=verdict)


# -- operating points -------------------------------------------------------------------------------
def operating_points(res: CampaignResults) -> Section:
    _, miss = stage_value(res.prepared, "operating", "Operating points")
    if miss:
        return miss
    prep = prepared(res)
    blocks: list[Block] = []
    frames = [c.frame for c in prep.usable_cycles()]
    eng = [f for f in frames if {"engine_speed_rad_per_s", "engine_torque_nm"} <= set(f.columns)]
    if eng:
        df = pd.concat([f[["engine_speed_rad_per_s", "engine_torque_nm"]] for f in eng])
        bg = res.maps.get("engine")
        blocks.append(FigureBlock("engine-map", figures.scatter_points(
            df["engine_speed_rad_per_s"].to_numpy() / RPM, df["engine_torque_nm"].to_numpy(), "measured (CAN)",
            "Engine operating points" + (" on the fuel map" if bg else ""), "engine speed [rpm]",
            "engine torque [N·m]", background=bg)))
        if bg is None:
            blocks.append(Text("The engine map is not available from the model; points are shown alone.", "note"))
    pm = [f for f in frames if {"pm_shaft_speed_rad_per_s", "pm_torque_nm"} <= set(f.columns)]
    if pm:
        df = pd.concat([f[["pm_shaft_speed_rad_per_s", "pm_torque_nm"]] for f in pm])
        df = df[df["pm_torque_nm"].abs() > 1.0]  # the DDPM idles at zero torque most of the cycle
        bg = res.maps.get("ddpm")
        blocks.append(FigureBlock("ddpm-map", figures.scatter_points(
            df["pm_shaft_speed_rad_per_s"].to_numpy() / RPM, df["pm_torque_nm"].to_numpy(), "measured",
            "DDPM operating points" + (" on its efficiency map" if bg else ""), "shaft speed [rpm]",
            "shaft torque [N·m] (+ motoring)", background=bg)))
    if not blocks:
        return Section.not_available("operating", "Operating points", "empty",
                                     "no engine or DDPM speed/torque channels in the usable cycles")
    return Section("operating", "Operating points", blocks=tuple(blocks))


# -- energy flow ------------------------------------------------------------------------------------
def configuration_flows(prep: PreparedCampaign) -> dict[str, tuple[EnergyFlow, int]]:
    """Mean energy flow per usable cycle, per configuration."""
    veh = prep.vehicle
    m_eff = float(roadload.equivalent_mass_kg(veh, 0.0))  # declutched: the wheels' and driveline's inertia
    f0, f1, f2 = roadload.coefficients(veh)
    out: dict[str, tuple[EnergyFlow, int]] = {}
    for conf in ("baseline", "hybrid"):
        flows = []
        for c in prep.usable_cycles(conf):  # type: ignore[arg-type]
            fuel = c.measured_fuel_kg if c.measured_fuel_kg is not None else float(np.trapezoid(
                c.frame.get("fuel_rate_kg_per_s", pd.Series(0.0, index=c.frame.index)), c.frame.index))
            # baseline: the PTO is disengaged, so the DDPM channels hold sensor noise, not energy
            frame = c.frame.drop(columns=["pm_torque_nm", "pm_displacement_fraction"], errors="ignore") \
                if conf == "baseline" else c.frame
            flows.append(cycle_energy_flow(
                frame, mass_eff_kg=m_eff, f0_n=f0, f1_n_per_m_per_s=f1, f2_n_per_m2_per_s2=f2, fuel_kg=fuel,
                lhv_j_per_kg=prep.manifest.fuel.lhv_j_per_kg,
                ddpm_displacement_m3_per_rev=veh.ddpm.displacement_m3_per_rev if conf == "hybrid" else None))
        if flows:
            total = flows[0]
            for f in flows[1:]:
                total = total + f
            out[conf] = (total.scaled(1.0 / len(flows)), len(flows))
    return out


def _flow_caption(basis: str) -> str:
    # a baseline session logs no DDPM channels: say so rather than name a basis that is not there
    if basis == "not logged":
        return "Measured; no accumulator energy (the DDPM's torque and flow are not logged)."
    return f"Measured; accumulator energy from {basis}."


def energy_flow(res: CampaignResults) -> Section:
    _, miss = stage_value(res.prepared, "energy", "Energy flow")
    if miss:
        return miss
    flows = configuration_flows(prepared(res))
    if not flows:
        return Section.not_available("energy", "Energy flow", "empty", "no usable cycle")
    blocks: list[Block] = []
    for conf, (flow, n) in flows.items():
        links = [(s, d, v / MJ) for s, d, v in sankey_links(flow)]
        blocks.append(FigureBlock(f"sankey-{conf}", figures.sankey(
            NODES, links, f"{conf}: mean energy flow per cycle ({n} cycles)", "MJ"),
            caption=_flow_caption(flow.accumulator_basis)))
    verdict = ""
    if "hybrid" in flows:
        h = flows["hybrid"][0]
        if h.braking_j > 0:
            verdict = (f"Per hybrid cycle the accumulator takes up {h.accumulator_absorbed_j / MJ:.2f} MJ of "
                       f"{h.braking_j / MJ:.2f} MJ of braking energy ({100 * h.accumulator_absorbed_j / h.braking_j:.0f} %)"
                       f" and gives back {h.accumulator_delivered_j / MJ:.2f} MJ to the driveline.")
    return Section("energy", "Energy flow", blocks=(
        Text("From the logs: fuel × LHV, engine work ∫T·ω (CAN), wheel power from the measured speed on the "
             "dyno road load; the accumulator from the DDPM channels."), *blocks), verdict=verdict)


# -- provenance -------------------------------------------------------------------------------------
def provenance(res: CampaignResults) -> Section:
    p = res.provenance
    rows = [("hhvalid version", "", str(p.get("hhvalid_version", "–")), None),
            ("generated (UTC)", "", str(p.get("generated_utc", "–")), None),
            ("campaign folder", "", str(p.get("campaign_dir", "–")), None)]
    for k, v in (p.get("parameters") or {}).items():
        rows.append((words(k), "", str(v), None))
    blocks: list[Block] = [quantity_table("provenance", "Run", rows)]
    files = p.get("files", [])
    if files:
        blocks.append(files_table("inputs", "Input files", files))
    return Section("provenance", "Provenance", blocks=tuple(blocks))


def files_table(id: str, title: str, files: list[dict[str, Any]]) -> TableBlock:
    return designed_table(id, title, (
        Column("session", kind="text", get=tkey("session")),
        Column("file", kind="text", get=tkey("path"), verbatim=True),
        Column("size", "bytes", kind="count", get=tkey("size")),
        Column("SHA-256", kind="text", get=tkey("sha256"), verbatim=True)), files, fold=len(files) > 12)


def session_files(session: SessionData) -> TableBlock:
    return files_table(f"files-{session.session_id}", "Files",
                       [{"session": session.session_id, "path": f.path, "size": f.size, "sha256": f.sha256}
                        for f in session.files])
