"""The sweep's page: the paper's Figure 7 (fuel saving vs pre-charge, per volume and displacement).

The sweep itself is the model's (:func:`hhvalid.model.commands.sweep_command`, which writes
``sweep.csv``); this module draws its result and writes ``sweep.html`` beside it, offline (plotly.js
written once beside the page, no CDN), as the campaign reports do.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pandas as pd
import plotly.graph_objects as go
from plotly.colors import sample_colorscale
from plotly.offline import get_plotlyjs
from plotly.subplots import make_subplots

from hhvalid.paths import atomic_write_text


def sweep_figure(df: pd.DataFrame) -> Any:
    """Figure 7: fuel saving [%] vs pre-charge [bar], one line per volume, one panel per displacement."""
    disps = sorted(df["displacement_cc"].unique())
    vols = sorted(df["volume_l"].unique())
    colours = sample_colorscale("Viridis", [i / max(1, len(vols) - 1) for i in range(len(vols))])
    fig = make_subplots(rows=1, cols=len(disps), shared_yaxes=True,
                        subplot_titles=[f"{d:g} cc/rev" for d in disps])
    for j, d in enumerate(disps, start=1):
        for vol, colour in zip(vols, colours):
            part = df[(df["displacement_cc"] == d) & (df["volume_l"] == vol)].sort_values("precharge_bar")
            fig.add_trace(go.Scatter(x=part["precharge_bar"], y=part["fuel_saving_pct"], mode="lines+markers",
                                     name=f"{vol:g} l", legendgroup=f"{vol:g}", showlegend=j == 1,
                                     line={"color": colour}), row=1, col=j)
        fig.update_xaxes(title_text="pre-charge [bar]", row=1, col=j)
    fig.update_yaxes(title_text="fuel saving vs baseline [%]", row=1, col=1)
    cyc = df.attrs.get("cycle", "")
    label = f"{cyc} (stand-in)" if df.attrs.get("stand_in") else cyc
    fig.update_layout(title=f"Fuel saving, charge-sustaining, {df.attrs.get('variant', '')} on {label}",
                      legend_title_text="accumulator volume", template="plotly_white")
    return fig


def write_sweep_page(result: dict[str, Any], out_dir: Path) -> dict[str, str]:
    """Write ``sweep.html`` (and ``plotly.min.js`` once) for a sweep result; the files written."""
    df = pd.DataFrame(result["rows"])
    df.attrs.update(cycle=result["cycle"], stand_in=result["stand_in"], variant=result["variant"])
    out_dir = Path(out_dir)
    html_path = out_dir / "sweep.html"
    atomic_write_text(html_path, sweep_figure(df).to_html(include_plotlyjs="directory", full_html=True))
    js = out_dir / "plotly.min.js"
    if not js.is_file():
        atomic_write_text(js, get_plotlyjs())
    return {"html": str(html_path), "plotly_js": str(js)}
