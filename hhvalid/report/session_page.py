"""One page per session: files, clock offset, flags, its cycles with J2951, and its traces."""

from __future__ import annotations

from typing import Any

import numpy as np

from hhvalid import __version__
from hhvalid.contracts import SessionData
from hhvalid.report import figures
from hhvalid.report.names import humanize
from hhvalid.report.render import Block, FigureBlock, Page, Section, Text
from hhvalid.report.results import CampaignResults
from hhvalid.report.sections import flag_counts, flag_reason, j2951_table, session_files, signal_name
from hhvalid.report.tables import Column, designed_table, key, quantity_table
from hhvalid.units import BAR, KMH, RPM

#: (column, label, scale to the axis unit)
SESSION_TRACES = (
    ("hp_pressure_pa", "HP pressure [bar]", 1.0 / BAR),
    ("engine_speed_rad_per_s", "engine speed [rpm]", 1.0 / RPM),
    ("fuel_rate_kg_per_s", "fuel rate [g/s]", 1e3),
    ("pm_torque_nm", "DDPM torque [N·m]", 1.0),
    ("gear", "gear [–]", 1.0),
)


def session_page(res: CampaignResults, session: SessionData) -> tuple[Page, str]:
    sid = session.session_id
    prep = res.prepared.value
    cycles = [c for c in prep.cycles if c.session_id == sid]
    co = session.clock_offset
    info = quantity_table(f"session-{sid}", "Session", (
        ("configuration", "", str(session.configuration), None), ("raster", "s", session.raster_s, None),
        ("start (UTC)", "", str(session.start_time_utc or "–"), None),
        ("CAN clock offset", "s", None if co is None else co.offset_s, None if co is None else co.u_s),
        ("offset uncertainty", "s", None if co is None else co.u_s, None),
        ("offset method", "", "–" if co is None else humanize(co.method), None),
        ("samples", "count", len(session.frame), None), ("notes", "", "; ".join(session.notes) or "none", None)))
    counts = flag_counts(session)
    flags = [{"signal": signal_name(sig), "reason": flag_reason(why), "n": n, "share": sh}
             for sig, why, n, sh in counts]
    quality: list[Block] = [info, session_files(session), designed_table(f"flags-{sid}", "Quality flags", (
        Column("signal", kind="text", get=key("signal")), Column("reason", kind="text", get=key("reason")),
        Column("samples", "count", kind="count", get=key("n")),
        Column("share of the session", "%", get=key("share"), sig=2)), flags,
        note="no flag fired" if not flags else "")]
    recs = [{"cycle": c.key, "start": c.t_start_logger_s, "end": c.t_end_logger_s, "dispensed": c.dispensed_fuel_kg,
             "logger": c.logger_fuel_kg, "measured": c.measured_fuel_kg, "power": c.logger_power_w,
             "q": c.quarantined or "", "x": c.excluded or ""} for c in cycles]
    cyc: list[Block] = [
        designed_table(f"cycles-{sid}", "Cycles (index 0 is the warm-up)", (
            Column("cycle", kind="text", get=key("cycle")), Column("start", "s", get=key("start"), sig=4),
            Column("end", "s", get=key("end"), sig=4), Column("dispensed fuel", "g", get=key("dispensed"), scale=1e3),
            Column("logger's share", "g", get=key("logger"), scale=1e3),
            Column("measured fuel", "g", get=key("measured"), scale=1e3),
            Column("logger power", "W", get=key("power")), Column("quarantined", kind="text", get=key("q")),
            Column("excluded", kind="text", get=key("x"))), recs),
        j2951_table(f"j2951-{sid}", "SAE J2951 indices", cycles)]
    usable = sum(c.usable for c in cycles if c.index > 0)
    verdict = (f"{session.configuration.capitalize()} session: {len(cycles)} cycles including the warm-up, "
               f"{usable} used; {sum(c[2] for c in counts)} samples flagged.")
    sections = [Section("session", "Session", blocks=tuple(quality), verdict=verdict),
                Section("cycles", "Cycles", blocks=tuple(cyc)),
                Section("traces", "Traces", blocks=tuple(_trace_blocks(session, cycles)))]
    page = Page(title=f"{res.campaign_id} · session {sid}", subtitle=f"{session.configuration} session",
                sections=tuple(sections), links=(("campaign report", "index.html"), ("all campaigns", "../index.html")),
                footer=f"hhvalid {__version__} · {res.provenance.get('generated_utc', '')}")
    return page, sid


def _trace_blocks(session: SessionData, cycles: list[Any]) -> list[Block]:
    f = session.frame
    t = np.asarray(f.index, float)
    blocks: list[Block] = []
    if {"demand_speed_m_per_s", "vehicle_speed_m_per_s"} <= set(f.columns):
        blocks.append(FigureBlock(f"speed-{session.session_id}", figures.speed_trace(
            t, f["demand_speed_m_per_s"].to_numpy(), f["vehicle_speed_m_per_s"].to_numpy(),
            "Whole session: speed demand vs measured"),
            caption="Cycle boundaries: " + ", ".join(f"{c.index}: {c.t_start_logger_s:.0f}–{c.t_end_logger_s:.0f} s"
                                                     for c in cycles)))
        if "wheel_speed_can_m_per_s" in f.columns:
            blocks.append(FigureBlock(f"canspeed-{session.session_id}", figures.overlay(
                [("roller", t, f["vehicle_speed_m_per_s"].to_numpy() / KMH, figures.TEST_COLOUR),
                 ("CAN wheel speed (offset applied)", t, f["wheel_speed_can_m_per_s"].to_numpy() / KMH,
                  figures.MODEL_COLOUR)], "Roller vs CAN wheel speed", "time [s]", "speed [km/h]")))
    for col, label, k in SESSION_TRACES:
        if col in f.columns:
            blocks.append(FigureBlock(f"{col}-{session.session_id}", figures.overlay(
                [(label, t, f[col].to_numpy(dtype=float) * k, figures.TEST_COLOUR)],
                label.split(" [")[0].capitalize(), "time [s]", label)))
    if not blocks:
        blocks.append(Text("No plottable signal in this session."))
    return blocks
