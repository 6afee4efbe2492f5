"""Plotly figures for the reports: data in, ``go.Figure`` out, no I/O.

Long traces are decimated with min-max LTTB (tsdownsample) before they reach a figure, so a page stays
light, and every trace is an SVG ``Scatter`` (``Scattergl`` renders ~15× slower in headless chromium
with a software GPU; docs/formats.md §0.12).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import plotly.graph_objects as go
from plotly.subplots import make_subplots
from tsdownsample import MinMaxLTTBDownsampler

from hhvalid import units as u
from hhvalid.stats.comparison import K_COVERAGE
from hhvalid.units import BAR, KMH

#: points per decimated trace; ~2 000 keeps a 765 s cycle's shape at the pixel level of an 1100 px plot
MAX_POINTS = 2000

TEST_COLOUR = "#1f77b4"
MODEL_COLOUR = "#d62728"
DEMAND_COLOUR = "#7f7f7f"

#: a lean layout template: plotly's built-in ones embed ~10 kB of styling for every trace type per figure
TEMPLATE = go.layout.Template(layout={
    "paper_bgcolor": "white", "plot_bgcolor": "white", "font": {"size": 12},
    "colorway": [TEST_COLOUR, MODEL_COLOUR, "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", DEMAND_COLOUR],
    "xaxis": {"gridcolor": "#e5e9ee", "zerolinecolor": "#c9d1d9", "automargin": True},
    "yaxis": {"gridcolor": "#e5e9ee", "zerolinecolor": "#c9d1d9", "automargin": True},
})


def decimate(x: np.ndarray, y: np.ndarray, n_out: int = MAX_POINTS) -> tuple[np.ndarray, np.ndarray]:
    """Min-max LTTB decimation keeping peaks; NaNs are dropped first (the downsampler needs finite y)."""
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    keep = np.isfinite(x) & np.isfinite(y)
    x, y = x[keep], y[keep]
    if x.size <= n_out:
        return x, y
    idx = MinMaxLTTBDownsampler().downsample(x, y, n_out=n_out)
    return x[idx], y[idx]


def _layout(fig: go.Figure, title: str, x_title: str, y_title: str, height: int = 380) -> go.Figure:
    # legend above the plot, right; title left: neither collides with an axis title
    fig.update_layout(title={"text": title, "x": 0.0, "xanchor": "left"}, xaxis_title=x_title,
                      yaxis_title=y_title, height=height, margin={"l": 60, "r": 20, "t": 70, "b": 50},
                      template=TEMPLATE,
                      legend={"orientation": "h", "y": 1.0, "yanchor": "bottom", "x": 1.0, "xanchor": "right"})
    return fig


def line(x: np.ndarray, y: np.ndarray, name: str, colour: str | None = None, dash: str | None = None,
         n_out: int = MAX_POINTS) -> go.Scatter:
    xd, yd = decimate(x, y, n_out)
    return go.Scatter(x=xd, y=yd, name=name, mode="lines",
                      line={"color": colour, "dash": dash, "width": 1.4})


def overlay(series: Sequence[tuple[str, np.ndarray, np.ndarray, str | None]], title: str, x_title: str,
            y_title: str) -> go.Figure:
    """Several lines on one axis, each (name, x, y, colour), decimated."""
    n_out = max(400, MAX_POINTS // max(1, len(series) // 2))
    fig = go.Figure([line(x, y, name, colour, n_out=n_out) for name, x, y, colour in series])
    return _layout(fig, title, x_title, y_title)


def speed_trace(time_s: np.ndarray, demand_m_per_s: np.ndarray, measured_m_per_s: np.ndarray,
                title: str) -> go.Figure:
    """Speed demand vs measured (roller) [km/h on the axis for the reader; data SI in]."""

    return overlay([("demand", time_s, demand_m_per_s / KMH, DEMAND_COLOUR),
                    ("measured", time_s, measured_m_per_s / KMH, TEST_COLOUR)],
                   title, "time [s]", "speed [km/h]")


def fuel_fit(can_integral_kg: np.ndarray, dispensed_kg: np.ndarray, fitted_kg: np.ndarray,
             labels: Sequence[str], a: float, a_ci: tuple[float, float], title: str) -> go.Figure:
    """Dispensed vs CAN-integrated fuel per cycle: points, the fitted slope with its CI band, residuals."""
    x = np.asarray(can_integral_kg, float) * u.G_PER_KG
    d = np.asarray(dispensed_kg, float) * u.G_PER_KG
    f = np.asarray(fitted_kg, float) * u.G_PER_KG
    fig = make_subplots(rows=2, cols=1, shared_xaxes=True, row_heights=[0.7, 0.3], vertical_spacing=0.06)
    order = np.argsort(x)
    xs = np.linspace(0.0, float(np.nanmax(x)) * 1.05 if x.size else 1.0, 50)
    lo, hi = (a_ci if all(np.isfinite(a_ci)) else (a, a))
    fig.add_trace(go.Scatter(x=np.concatenate([xs, xs[::-1]]), y=np.concatenate([xs * hi, (xs * lo)[::-1]]),
                             fill="toself", fillcolor="rgba(214,39,40,0.15)", line={"width": 0},
                             name="95% CI of the slope", hoverinfo="skip"), row=1, col=1)
    fig.add_trace(go.Scatter(x=xs, y=a * xs, mode="lines", name=f"slope a = {a:.4f}",
                             line={"color": MODEL_COLOUR}), row=1, col=1)
    fig.add_trace(go.Scatter(x=x[order], y=f[order], mode="markers", name="fitted (a·∫CAN + b·T)",
                             marker={"symbol": "x", "color": MODEL_COLOUR}), row=1, col=1)
    fig.add_trace(go.Scatter(x=x, y=d, mode="markers", name="dispensed", text=list(labels),
                             marker={"color": TEST_COLOUR, "size": 9}), row=1, col=1)
    fig.add_trace(go.Scatter(x=x, y=d - f, mode="markers", name="residual", text=list(labels),
                             marker={"color": TEST_COLOUR}, showlegend=False), row=2, col=1)
    fig.add_hline(y=0.0, line={"color": DEMAND_COLOUR, "width": 1}, row=2, col=1)  # type: ignore[arg-type]
    _layout(fig, title, "", "", height=480)  # first: it sets the first axes' titles, the subplots' follow
    fig.update_yaxes(title_text="dispensed [g]", row=1, col=1)
    fig.update_yaxes(title_text="residual [g]", row=2, col=1)
    fig.update_xaxes(title_text="∫ CAN fuel rate dt [g]", row=2, col=1)
    return fig


def bars_test_model(labels: Sequence[str], test: Sequence[float], model: Sequence[float],
                    test_err: Sequence[float] | None, title: str, y_title: str) -> go.Figure:
    """Grouped bars, test with its uncertainty as error bars, model beside it."""
    err = None if test_err is None else {"type": "data", "array": list(test_err), "visible": True}
    fig = go.Figure([go.Bar(x=list(labels), y=list(test), name="test", marker_color=TEST_COLOUR, error_y=err),
                     go.Bar(x=list(labels), y=list(model), name="model", marker_color=MODEL_COLOUR)])
    fig.update_layout(barmode="group")
    return _layout(fig, title, "", y_title)


def scatter_points(x: np.ndarray, y: np.ndarray, name: str, title: str, x_title: str, y_title: str,
                   background: tuple[np.ndarray, np.ndarray, np.ndarray, str] | None = None,
                   n_out: int = 3000) -> go.Figure:
    """Operating points (decimated by stride: a cloud has no time order to keep) over an optional map."""
    x = np.asarray(x, float)
    y = np.asarray(y, float)
    keep = np.isfinite(x) & np.isfinite(y)
    x, y = x[keep], y[keep]
    if x.size > n_out:
        idx = np.linspace(0, x.size - 1, n_out).astype(int)
        x, y = x[idx], y[idx]
    traces: list[go.BaseTraceType] = []
    if background is not None:
        gx, gy, gz, label = background
        traces.append(go.Contour(x=gx, y=gy, z=gz, colorscale="Viridis", opacity=0.75, name=label,
                                 colorbar={"title": {"text": label}}, contours={"showlabels": True}))
    traces.append(go.Scatter(x=x, y=y, mode="markers", name=name,
                             marker={"size": 3, "color": "rgba(0,0,0,0.45)"}))
    return _layout(go.Figure(traces), title, x_title, y_title, height=440)


def sankey(nodes: Sequence[str], links: Sequence[tuple[int, int, float]], title: str, unit: str) -> go.Figure:
    """An energy-flow diagram; link values in ``unit`` (already converted for reading)."""
    src, dst, val = zip(*links, strict=True) if links else ((), (), ())
    fig = go.Figure(go.Sankey(
        valueformat=".3f", valuesuffix=f" {unit}",
        node={"label": list(nodes), "pad": 18, "thickness": 16},
        link={"source": list(src), "target": list(dst), "value": list(val)},
    ))
    fig.update_layout(title=title, height=380, margin={"l": 20, "r": 20, "t": 50, "b": 20}, template=TEMPLATE)
    return fig


def epoch_band(lag_s: np.ndarray, mean: np.ndarray, band_lo: np.ndarray | None, band_hi: np.ndarray | None,
               title: str, y_title: str) -> go.Figure:
    """A superposed-epoch residual around events, with the placebo band where the stage gives one."""
    traces: list[go.BaseTraceType] = []
    if band_lo is not None and band_hi is not None:
        traces.append(go.Scatter(x=np.concatenate([lag_s, lag_s[::-1]]),
                                 y=np.concatenate([band_hi, band_lo[::-1]]), fill="toself",
                                 fillcolor="rgba(127,127,127,0.25)", line={"width": 0}, name="placebo band"))
    traces.append(go.Scatter(x=lag_s, y=mean, mode="lines+markers", name="residual at events",
                             line={"color": MODEL_COLOUR}))
    fig = go.Figure(traces)
    fig.add_vline(x=0.0, line={"color": DEMAND_COLOUR, "dash": "dot"})
    return _layout(fig, title, "time from event [s]", y_title)


def heat_sag(time_s: np.ndarray, test_pa: np.ndarray, model_pa: np.ndarray | None, title: str) -> go.Figure:

    series = [("test", time_s, np.asarray(test_pa) / BAR, TEST_COLOUR)]
    if model_pa is not None:
        series.append(("model", time_s, np.asarray(model_pa) / BAR, MODEL_COLOUR))
    return overlay(series, title, "time since standstill [s]", "HP pressure [bar]")


def sags(windows: Sequence[dict], title: str, max_windows: int = 60) -> go.Figure:
    """Standstill windows overlaid: pressure change from the window start [bar] vs time in the window."""

    traces: list[go.BaseTraceType] = []
    for i, w in enumerate(windows[:max_windows]):
        t = np.asarray(w["time_s"], float)
        p = np.asarray(w["test_pa"], float)
        t0, p0 = t[0], p[0]
        name = f"{w.get('session', '')} {w.get('t_start_s', '')}"
        traces.append(go.Scatter(x=t - t0, y=(p - p0) / BAR, mode="lines", name=name, legendgroup="test",
                                 showlegend=i == 0, line={"color": TEST_COLOUR, "width": 1}, opacity=0.6))
        if w.get("model_pa") is not None:
            traces.append(go.Scatter(x=t - t0, y=(np.asarray(w["model_pa"], float) - p0) / BAR, mode="lines",
                                     name="model", legendgroup="model", showlegend=i == 0,
                                     line={"color": MODEL_COLOUR, "width": 1, "dash": "dash"}))
    if traces:
        traces[0].name = "test"
    return _layout(go.Figure(traces), title, "time since standstill [s]", "pressure change [bar]")


def timeline(x: Sequence[str], series: dict[str, Sequence[float | None]], title: str, y_title: str
             ) -> go.Figure:
    """One marker line per series over an ordinal x (campaign dates) for the cross-campaign page."""
    # test series in the test colour, model series in the model colour; several of one kind differ by dash
    dashes = ("solid", "dash", "dot", "dashdot")
    kinds: dict[str, int] = {}
    traces = []
    for k, v in series.items():
        kind = "model" if "model" in k else "test"
        n = kinds[kind] = kinds.get(kind, -1) + 1
        traces.append(go.Scatter(x=list(x), y=list(v), mode="lines+markers", name=k,
                                 line={"color": MODEL_COLOUR if kind == "model" else TEST_COLOUR,
                                       "dash": dashes[n % len(dashes)]},
                                 marker={"symbol": ("circle", "square", "diamond", "triangle-up")[n % 4]}))
    fig = go.Figure(traces)
    fig.update_xaxes(type="category")
    return _layout(fig, title, "campaign (test date)", y_title)


# -- validation report figures -----------------------------------------------------------------------
BAND_COLOUR = "rgba(31,119,180,0.18)"


def error_chart(labels: Sequence[str], error_pct: Sequence[float | None], u_val_pct: Sequence[float | None],
                groups: Sequence[str], title: str, x_title: str = "model error E = S/D − 1 [%]") -> go.Figure:
    """E ± 2·u_val per row (configuration, then its cycles), with the zero line: ASME V&V 20's reading.

    A row whose bar crosses zero is not resolved: the model's error is inside the validation uncertainty.
    """
    fig = go.Figure()
    y = list(labels)
    for g in dict.fromkeys(groups):
        idx = [i for i, gg in enumerate(groups) if gg == g]
        e = [error_pct[i] for i in idx]
        u2 = [K_COVERAGE * u if u is not None else None for u in (u_val_pct[i] for i in idx)]
        fig.add_trace(go.Scatter(
            x=e, y=[y[i] for i in idx], mode="markers", name=g,
            marker={"color": MODEL_COLOUR if g.startswith("campaign") else TEST_COLOUR,
                    "size": 11 if g.startswith("campaign") else 7,
                    "symbol": "diamond" if g.startswith("campaign") else "circle"},
            error_x={"type": "data", "array": u2, "visible": True, "thickness": 1.5, "width": 4}))
    fig.add_vline(x=0.0, line={"color": "#333", "width": 1.2})
    fig.update_yaxes(autorange="reversed", type="category", title_text="configuration / cycle")
    fig.update_xaxes(zeroline=False)
    _layout(fig, title, x_title, "configuration / cycle", height=max(260, 60 + 26 * len(y)))
    fig.update_layout(margin={"l": 140, "r": 20, "t": 50, "b": 60})
    return fig


def test_model_intervals(panels: Sequence[dict], title: str) -> go.Figure:
    """Side-by-side panels, each test (with its interval) against model per row.

    Each panel: ``{"title", "x_title", "rows": [(label, test, test_lo, test_hi, model, model_lo, model_hi)]}``
    """
    fig = make_subplots(rows=1, cols=len(panels), subplot_titles=[p["title"] for p in panels],
                        horizontal_spacing=0.18)
    for k, p in enumerate(panels, start=1):
        rows = p["rows"]
        labels = [r[0] for r in rows]
        for who, i, colour, sym in (("test", 1, TEST_COLOUR, "circle"), ("model", 4, MODEL_COLOUR, "diamond")):
            v = [r[i] for r in rows]
            lo = [None if r[i + 1] is None or r[i] is None else r[i] - r[i + 1] for r in rows]
            hi = [None if r[i + 2] is None or r[i] is None else r[i + 2] - r[i] for r in rows]
            fig.add_trace(go.Scatter(
                x=v, y=labels, mode="markers", name=who, legendgroup=who, showlegend=k == 1,
                marker={"color": colour, "size": 9, "symbol": sym},
                error_x={"type": "data", "symmetric": False, "array": hi, "arrayminus": lo, "visible": True,
                         "thickness": 1.5, "width": 4}), row=1, col=k)
        fig.update_xaxes(title_text=p["x_title"], row=1, col=k)
        fig.update_yaxes(type="category", autorange="reversed", title_text=p.get("y_title", "cycle"), row=1, col=k)
    n = max(len(p["rows"]) for p in panels)
    _layout(fig, title, panels[0]["x_title"], panels[0].get("y_title", "cycle"), height=max(300, 140 + 30 * n))
    fig.update_layout(margin={"l": 60, "r": 20, "t": 110, "b": 50}, legend={"y": 1.12})  # above subplot titles
    return fig


def cooling_windows(windows: Sequence[dict], title: str, max_windows: int = 60) -> go.Figure:
    """Every standstill window referred to its own start: Δp measured, fitted and model vs time in window.

    Each window: ``{"time_s", "test_bar", "fit_bar" | None, "model_bar" | None}``, already Δ from the start.
    """
    traces: list[go.BaseTraceType] = []
    for i, w in enumerate(windows[:max_windows]):
        t = np.asarray(w["time_s"], float)
        for key_, name, colour, dash, width in (("test_bar", "measured", TEST_COLOUR, None, 1.0),
                                                ("fit_bar", "fitted (τ of the session)", "#2ca02c", "dot", 1.0),
                                                ("model_bar", "model", MODEL_COLOUR, "dash", 1.0)):
            y = w.get(key_)
            if y is None:
                continue
            traces.append(go.Scatter(x=t, y=np.asarray(y, float), mode="lines", name=name, legendgroup=name,
                                     showlegend=i == 0, line={"color": colour, "width": width, "dash": dash},
                                     opacity=0.75))
    return _layout(go.Figure(traces), title, "time since the window's start [s]",
                   "pressure change from the window's start [bar]", height=420)


def interval_points(labels: Sequence[str], values: Sequence[float | None],
                    cis: Sequence[tuple[float, float] | None], title: str, x_title: str,
                    reference: float | None = None, reference_name: str = "model",
                    y_title: str = "session") -> go.Figure:
    """A value with its 95 % interval per row (τ per session), with the model's value as a line."""
    lo = [None if c is None or v is None else v - c[0] for v, c in zip(values, cis, strict=True)]
    hi = [None if c is None or v is None else c[1] - v for v, c in zip(values, cis, strict=True)]
    fig = go.Figure(go.Scatter(
        x=list(values), y=list(labels), mode="markers", name="test (95 % interval)",
        marker={"color": TEST_COLOUR, "size": 9},
        error_x={"type": "data", "symmetric": False, "array": hi, "arrayminus": lo, "visible": True}))
    if reference is not None:
        fig.add_vline(x=reference, line={"color": MODEL_COLOUR, "dash": "dash"})
        fig.add_trace(go.Scatter(x=[reference, reference], y=[labels[0], labels[-1]], mode="lines",
                                 name=reference_name, line={"color": MODEL_COLOUR, "dash": "dash"}))
    fig.update_yaxes(type="category", autorange="reversed")
    return _layout(fig, title, x_title, y_title, height=max(220, 120 + 32 * len(labels)))


def before_after(labels: Sequence[str], before: Sequence[float | None], after: Sequence[float | None],
                 title: str, y_title: str) -> go.Figure:
    """Held-out error per fold, before → after a fix (grey: the model without it; model colour: with it)."""
    fig = go.Figure([go.Bar(x=list(labels), y=list(before), name="model without the mechanism",
                            marker_color=DEMAND_COLOUR),
                     go.Bar(x=list(labels), y=list(after), name="model with it", marker_color=MODEL_COLOUR)])
    fig.update_layout(barmode="group")
    fig.update_xaxes(type="category")
    return _layout(fig, title, "held-out cycle", y_title, height=320)
