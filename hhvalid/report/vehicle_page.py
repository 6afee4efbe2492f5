"""``hhvalid vehicle check``: the checks of :mod:`hhvalid.model.vehicle_check` with a campaign's logged
operating points, and the page of ``--html``: the engine map as the model will use it.

One figure: BSFC contours over engine speed [rpm] × brake torque [N·m] from the map as the model
evaluates it (after resampling), the full-load and motoring curves, the map's stated points, and, with
a campaign, the logged operating points coloured by whether the map states them. A table of the
check's figures sits under it. The page is a single offline file (plotly.js inline, no CDN) so that it
can travel with the vehicle file.
"""

from __future__ import annotations

import html
from pathlib import Path
from typing import Any

import numpy as np
import plotly.graph_objects as go

from hhvalid.errors import HhvalidError
from hhvalid.model.engine import EngineMap
from hhvalid.model.vehicle_check import check_vehicle, map_coverage
from hhvalid.paths import atomic_write_text
from hhvalid.pipeline import prepare_campaign
from hhvalid.units import RPM
from hhvalid.vehicle import load_vehicle

#: BSFC above this is idle-like operation; clipping keeps the contour colours on the useful range
BSFC_CLIP_G_PER_KWH = 500.0
#: logged points drawn (decimated evenly beyond this, to keep the page light)
MAX_OPERATING_POINTS = 20000


def vehicle_figure(emap: Any, operating: tuple[np.ndarray, np.ndarray] | None = None, title: str = "") -> go.Figure:
    """BSFC map, torque curves, stated points and (optionally) logged (speed [rad/s], torque [N·m])."""
    sg = emap.speed_grid_rad_per_s
    speed = np.linspace(sg[0], sg[-1], 120)
    torque = np.linspace(0.0, float(emap.full_load_torque_nm.max()), 100)
    s, t = np.meshgrid(speed, torque)
    z = emap.bsfc_g_per_kwh(s, t)
    z = np.where(t <= emap.max_torque_nm(s), np.minimum(z, BSFC_CLIP_G_PER_KWH), np.nan)
    fig = go.Figure()
    fig.add_trace(go.Contour(x=speed / RPM, y=torque, z=z, name="BSFC", colorscale="Viridis", reversescale=True,
                             contours={"showlabels": True}, colorbar={"title": "BSFC [g/kWh]"},
                             hovertemplate="%{x:.0f} rpm, %{y:.0f} N·m: %{z:.0f} g/kWh<extra></extra>"))
    fig.add_trace(go.Scatter(x=sg / RPM, y=emap.full_load_torque_nm, name="full load", mode="lines",
                             line={"color": "black", "width": 3}))
    fig.add_trace(go.Scatter(x=sg / RPM, y=emap.motoring_torque_nm, name="motoring", mode="lines",
                             line={"color": "grey", "width": 2, "dash": "dash"}))
    if emap.stated is not None:
        st = emap.stated
        fig.add_trace(go.Scatter(x=st.speed_rad_per_s / RPM, y=st.torque_nm, name="stated points", mode="markers",
                                 marker={"color": "white", "size": 6, "line": {"color": "black", "width": 1}},
                                 customdata=st.fuel_rate_kg_per_s * 3.6e6,
                                 hovertemplate="%{x:.0f} rpm, %{y:.1f} N·m: %{customdata:.0f} g/h<extra></extra>"))
    if operating is not None:
        w, tq = (np.asarray(a, float) for a in operating)
        ok = np.isfinite(w) & np.isfinite(tq)
        w, tq = w[ok], tq[ok]
        if w.size > MAX_OPERATING_POINTS:
            keep = np.linspace(0, w.size - 1, MAX_OPERATING_POINTS).astype(int)
            w, tq = w[keep], tq[keep]
        inside = emap.inside_stated_points(w, tq) & (tq <= emap.max_torque_nm(w) * 1.02)
        for mask, name, colour in ((inside, "logged, within stated points", "rgba(30,120,220,0.35)"),
                                   (~inside, "logged, outside stated points", "rgba(220,40,40,0.6)")):
            fig.add_trace(go.Scattergl(x=w[mask] / RPM, y=tq[mask], name=name, mode="markers",
                                       marker={"color": colour, "size": 3}))
    fig.update_layout(title=title or "Engine map as the model uses it", template="plotly_white", height=620,
                      xaxis_title="engine speed [rpm]", yaxis_title="brake torque [N·m]",
                      legend={"orientation": "h", "y": -0.15})
    return fig


def _rows(result: dict[str, Any], prefix: str = "") -> list[tuple[str, str]]:
    out: list[tuple[str, str]] = []
    for k, v in result.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out += _rows(v, key + ".")
        elif isinstance(v, list) and v and isinstance(v[0], dict):
            for i, item in enumerate(v):
                out += _rows(item, f"{key}[{i}].")
        else:
            out.append((key, f"{v:.4g}" if isinstance(v, float) else str(v)))
    return out


def write_vehicle_page(result: dict[str, Any], fig: go.Figure, path: Path) -> Path:
    """Write the page (figure + the check's figures) to ``path`` as one self-contained HTML file."""
    rows = "\n".join(f"<tr><td>{html.escape(k)}</td><td>{html.escape(v)}</td></tr>" for k, v in _rows(result))
    body = fig.to_html(full_html=False, include_plotlyjs=True)
    page = (f"<!doctype html><html><head><meta charset='utf-8'><title>{html.escape(str(result.get('vehicle')))}"
            "</title><style>body{font-family:sans-serif;margin:2em}td{padding:2px 10px;border-bottom:1px solid #ddd}"
            f"</style></head><body><h1>Vehicle {html.escape(str(result.get('vehicle')))}</h1>{body}"
            f"<h2>What the vehicle file implies</h2><table>{rows}</table></body></html>")
    path = Path(path)
    atomic_write_text(path, page)
    return path


def logged_operating_points(campaign_dir: Path) -> tuple[np.ndarray, np.ndarray]:
    """Logged engine speed [rad/s] and torque [N·m] of every cycle of a campaign (warm-up included)."""
    prep = prepare_campaign(campaign_dir)
    speed, torque = [], []
    for cyc in prep.cycles:
        f = cyc.frame
        if "engine_speed_rad_per_s" in f and "engine_torque_nm" in f:
            speed.append(f["engine_speed_rad_per_s"].to_numpy(float))
            torque.append(f["engine_torque_nm"].to_numpy(float))
    if not speed:
        raise HhvalidError("no cycle logs engine speed and engine torque", file=campaign_dir,
                           hint="map engine_speed_rad_per_s and engine_torque_nm (EEC1) in campaign.toml")
    return np.concatenate(speed), np.concatenate(torque)


def vehicle_check_command(vehicle_file: str, campaign_dir: Path | None = None,
                          html_path: Path | None = None) -> dict[str, Any]:
    """:func:`~hhvalid.model.vehicle_check.check_vehicle`; with a campaign the map's coverage of its logged
    operating points; with ``html_path`` the map page written there."""
    vehicle = load_vehicle(vehicle_file)
    result = {"file": str(vehicle_file), **check_vehicle(vehicle)}
    emap = EngineMap.for_vehicle(vehicle)
    operating = None
    if campaign_dir is not None:
        operating = logged_operating_points(Path(campaign_dir))
        result["campaign"] = {"folder": str(campaign_dir),
                              **map_coverage(emap, *operating, vehicle.engine.idle_speed_rad_per_s)}
    if html_path is not None:
        fig = vehicle_figure(emap, operating, title=f"{vehicle.vehicle.id}: engine map as the model uses it")
        result["html"] = str(write_vehicle_page(result, fig, Path(html_path)))
    return result
