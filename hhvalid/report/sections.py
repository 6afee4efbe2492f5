"""Report sections built from the prepared campaign (ingest → align → fuel): pure, no I/O.

Each builder takes :class:`~hhvalid.report.results.CampaignResults` and returns a
:class:`~hhvalid.report.render.Section`; one whose stage gave nothing says why.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pandas as pd

from hhvalid.contracts import CycleData, PreparedCampaign, SessionData
from hhvalid.report import figures
from hhvalid.report.energy_flow import NODES, EnergyFlow, cycle_energy_flow, sankey_links
from hhvalid.report.render import (
    Block,
    FigureBlock,
    KeyValues,
    Section,
    TableBlock,
    Text,
    fmt,
    records_table,
    scalars,
    table,
)
from hhvalid.report.results import CampaignResults
from hhvalid.report.stages import StageOutcome
from hhvalid.units import MJ, RPM

Builder = Callable[[CampaignResults], Section]


def _needs(outcome: StageOutcome, id: str, title: str) -> Section | None:
    """The 'not available' section when ``outcome`` has no value, else None."""
    if outcome.ok:
        return None
    return Section.not_available(id, title, outcome.status, f"{outcome.stage}: {outcome.reason}")


def prepared(res: CampaignResults) -> PreparedCampaign:
    return res.prepared.value  # type: ignore[no-any-return]


# -- summary ----------------------------------------------------------------------------------------
def summary(res: CampaignResults) -> Section:
    rows = [(o.stage, o.status, o.seconds, o.reason or "") for o in res.outcomes()]
    blocks: list[Block] = []
    key = key_results(res)
    if key:
        blocks.append(KeyValues(key, title="Key results"))
    if res.validation.ok and res.validation.value.json.get("configurations"):
        confs = res.validation.value.json["configurations"]
        labels = list(confs)
        test = [confs[c].get("test_km_per_l") for c in labels]
        err = [2.0 * (t or 0.0) * (confs[c].get("u_val_pct") or 0.0) / 100.0 for c, t in zip(labels, test, strict=True)]
        fig = figures.bars_test_model(labels, test, [confs[c].get("model_km_per_l") for c in labels], err,
                                      "Fuel economy, test (±2·u_val) vs model", "km/l")
        fig.update_layout(height=300)
        blocks.append(FigureBlock("summary-economy", fig))
    if res.prepared.ok:
        prep = prepared(res)
        m = prep.manifest
        cycles = [c for c in prep.cycles if c.index > 0]
        blocks.append(KeyValues((
            ("campaign", m.campaign), ("description", m.description), ("test date", m.test_date),
            ("vehicle", m.vehicle), ("cycle", m.cycle), ("sessions", len(prep.sessions)),
            ("cycles driven (excluding warm-ups)", len(cycles)),
            ("cycles used", sum(c.usable for c in cycles)),
            ("quarantined or excluded", sum(not c.usable for c in cycles)),
        ), title="Campaign"))
    blocks.append(table("stages", "Stages", ("stage", "status", "time [s]", "reason"), rows))
    return Section("summary", "Campaign summary", blocks=tuple(blocks))


def key_results(res: CampaignResults) -> tuple[tuple[str, Any], ...]:
    """The headline numbers: test vs model fuel economy and improvement, accumulator energy, findings."""
    out: list[tuple[str, Any]] = []
    if res.validation.ok:
        j = res.validation.value.json
        for conf, c in j.get("configurations", {}).items():
            out.append((f"{conf} fuel economy, test / model [km/l]",
                        f"{fmt(c.get('test_km_per_l'))} / {fmt(c.get('model_km_per_l'))} "
                        f"(E {fmt(c.get('error_pct'), 3)} % ± {fmt(c.get('u_val_pct'), 2)} %)"))
        imp = j.get("improvement", {})
        if imp:
            out.append(("hybrid improvement, test / model [%]",
                        f"{fmt(imp.get('test_pct'), 3)} / {fmt(imp.get('model_pct'), 3)}"))
        acc = j.get("accumulator_energy", {})
        if acc:
            out.append(("accumulator energy per cycle, test / model [MJ]",
                        f"{fmt(acc.get('test_mj'), 3)} / {fmt(acc.get('model_mj'), 3)}"))
        out.append(("model variant", j.get("variant")))
    if res.discovery.ok:
        dj = res.discovery.value.json
        acc_f = [str(f.get("mechanism")) for f in dj.get("findings", [])]
        label = f"mechanisms found (from {dj['from_variant']})" if dj.get("from_variant") else "mechanisms found"
        out.append((label, ", ".join(acc_f) or "none"))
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


def data_quality(res: CampaignResults) -> Section:
    blocks: list[Block] = []
    if res.check.ok:
        chk = res.check.value
        blocks.append(KeyValues((("reportable", bool(chk.get("ok"))),
                                 ("reasons", "; ".join(map(str, chk.get("reasons", []))) or "none"))))
        if chk.get("warnings"):
            blocks.append(table("warnings", "Warnings", ("warning",), [(w,) for w in chk["warnings"]]))
        rep = chk.get("distance_repeatability")
        if isinstance(rep, dict) and rep:
            blocks.append(records_table("repeatability", "Distance repeatability across cycles",
                                        [{"configuration": k, **(v if isinstance(v, dict) else {"value": v})}
                                         for k, v in rep.items()]))

    else:
        blocks.append(Text(f"check: {res.check.status}: {res.check.reason}", "warning"))
    if res.prepared.ok:
        rows: list[tuple[Any, ...]] = []
        offsets: list[tuple[Any, ...]] = []
        for s in prepared(res).sessions:
            rows.extend((s.session_id, *r) for r in flag_counts(s))
            co = s.clock_offset
            offsets.append((s.session_id, s.configuration, s.raster_s,
                            None if co is None else co.offset_s, None if co is None else co.u_s,
                            None if co is None else co.method, None if co is None else co.applied))
        blocks.append(table("flags", "Quality flags (samples marked, never removed)",
                            ("session", "signal", "reason", "samples", "share [%]"), rows,
                            note="no flag fired" if not rows else ""))
        blocks.append(table("clock", "CAN clock vs logger clock",
                            ("session", "configuration", "raster [s]", "offset [s]", "u [s]", "method", "applied"),
                            offsets))
    elif not res.check.ok:
        return Section.not_available("quality", "Data quality", res.prepared.status, res.prepared.reason)
    return Section("quality", "Data quality", blocks=tuple(blocks))


def quarantine(res: CampaignResults) -> Section:
    miss = _needs(res.prepared, "quarantine", "Quarantined and excluded")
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
        blocks = (Text("Every session and cycle passed the checks."),)
    return Section("quarantine", "Quarantined and excluded", blocks=blocks)


# -- fuel fit ---------------------------------------------------------------------------------------
def fuel_fit(res: CampaignResults) -> Section:
    miss = _needs(res.prepared, "fuel", "Fuel measurement fit")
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
    kv = KeyValues((("a (gain)", fit.a), ("a standard error", fit.a_se), ("a 95% CI", fit.a_ci),
                    ("b [kg/s]", fit.b_kg_per_s), ("b 95% CI [kg/s]", fit.b_ci), ("b kept", fit.b_kept),
                    ("test deciding b", fit.b_test), ("points", fit.n), ("degrees of freedom", fit.dof),
                    ("residual standard error [g]", fit.residual_se_kg * 1e3)))
    tbl = table("fuel_points", "Fuel fit points",
                [str(c) for c in pts.columns], pts.itertuples(index=False, name=None))
    return Section("fuel", "Fuel measurement fit", blocks=(
        Text("dispensed = a · ∫CAN fuel rate dt + b · T_cycle; the residuals are dispensed − fitted."),
        kv, FigureBlock("fuel-fit", fig), tbl))


# -- drive quality ----------------------------------------------------------------------------------
def j2951_rows(cycles: list[CycleData]) -> tuple[list[str], list[tuple[Any, ...]]]:
    keys: list[str] = []
    for c in cycles:
        keys.extend(k for k in c.j2951 if k not in keys)
    rows = [(c.key, c.configuration, c.lag_s, *(c.j2951.get(k) for k in keys),
             c.quarantined or c.excluded or "") for c in cycles]
    return ["cycle", "configuration", "lag [s]", *keys, "left out because"], rows


def drive_quality(res: CampaignResults) -> Section:
    miss = _needs(res.prepared, "drive", "Speed demand vs measured (SAE J2951)")
    if miss:
        return miss
    prep = prepared(res)
    cycles = [c for c in prep.cycles if c.index > 0]
    cols, rows = j2951_rows(cycles)
    blocks: list[Block] = [table("j2951", "SAE J2951 drive-quality indices per cycle", cols, rows)]
    for conf in ("baseline", "hybrid"):
        first = next((c for c in cycles if c.configuration == conf and c.usable), None)
        if first is not None and {"demand_speed_m_per_s", "vehicle_speed_m_per_s"} <= set(first.frame.columns):
            t = np.asarray(first.frame.index, float)
            blocks.append(FigureBlock(f"speed-{conf}", figures.speed_trace(
                t, first.frame["demand_speed_m_per_s"].to_numpy(), first.frame["vehicle_speed_m_per_s"].to_numpy(),
                f"{conf}: {first.key}, speed demand vs measured")))
    return Section("drive", "Speed demand vs measured (SAE J2951)", blocks=tuple(blocks))


# -- operating points -------------------------------------------------------------------------------
def operating_points(res: CampaignResults) -> Section:
    miss = _needs(res.prepared, "operating", "Operating points")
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
    rl = veh.road_load
    m_eff = veh.mass.test_mass_kg + (veh.mass.wheel_inertia_kg_m2 + veh.mass.driveline_inertia_kg_m2) \
        / veh.driveline.wheel_radius_m**2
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
                frame, mass_eff_kg=m_eff, f0_n=rl.f0_n * rl.f0_scale, f1_n_per_m_per_s=rl.f1_n_per_m_per_s,
                f2_n_per_m2_per_s2=rl.f2_n_per_m2_per_s2 * rl.f2_scale, fuel_kg=fuel,
                lhv_j_per_kg=prep.manifest.fuel.lhv_j_per_kg,
                ddpm_displacement_m3_per_rev=veh.ddpm.displacement_m3_per_rev if conf == "hybrid" else None))
        if flows:
            total = flows[0]
            for f in flows[1:]:
                total = total + f
            out[conf] = (total.scaled(1.0 / len(flows)), len(flows))
    return out


def energy_flow(res: CampaignResults) -> Section:
    miss = _needs(res.prepared, "energy", "Energy flow")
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
            caption=f"Measured; accumulator energy from {flow.accumulator_basis}."))
    return Section("energy", "Energy flow", blocks=(
        Text("From the logs: fuel × LHV, engine work ∫T·ω (CAN), wheel power from the measured speed on the "
             "dyno road load; the accumulator from the DDPM channels."), *blocks))


# -- provenance -------------------------------------------------------------------------------------
def provenance(res: CampaignResults) -> Section:
    p = res.provenance
    blocks: list[Block] = [KeyValues(scalars({k: v for k, v in p.items() if k != "files"}))]
    files = p.get("files", [])
    if files:
        blocks.append(records_table("inputs", "Input files", files, first=("path", "size", "sha256")))
    return Section("provenance", "Provenance", blocks=tuple(blocks))


def session_files(session: SessionData) -> TableBlock:
    return table(f"files-{session.session_id}", "Files", ("path", "size [bytes]", "SHA-256"),
                 [(f.path, f.size, f.sha256) for f in session.files])
