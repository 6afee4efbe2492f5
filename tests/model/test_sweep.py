import json

import numpy as np
import pandas as pd
import pytest

from hhvalid import units
from hhvalid.cycles import load_cycle, window
from hhvalid.errors import HhvalidError
from hhvalid.model.commands import simulate_command, sweep_command
from hhvalid.model.sweep import (
    fuel_saving_pct,
    parse_range,
    predictive_summary,
    run_sweep,
    sim_inputs,
    variant_vehicle,
)
from hhvalid.report.sweep_page import sweep_figure, write_sweep_page


@pytest.mark.parametrize(
    "text, expected",
    [
        ("150:300:10", [150.0 + 10 * i for i in range(16)]),     # both ends included (design.md §1)
        ("20:50:5", [20, 25, 30, 35, 40, 45, 50]),
        ("60,80,96", [60, 80, 96]),
        (" 60, 80 ,96 ", [60, 80, 96]),
        ("200", [200]),
        ("0.5:1.5:0.25", [0.5, 0.75, 1.0, 1.25, 1.5]),
        ("0.1:0.3:0.1", [0.1, 0.2, 0.3]),                        # float steps: end still included
        ("35:35:5", [35]),
        ("150:300:40", [150, 190, 230, 270, 300]),               # b appended: both ends always included
    ],
)
def test_parse_range(text, expected):
    got = parse_range(text)
    assert got == pytest.approx(expected, abs=1e-12)
    assert len(got) == len(expected)


@pytest.mark.parametrize(
    "text, match",
    [("300:150:10", "b ≥ a"), ("150:300:0", "step > 0"),
     ("150:300", "a:b:step"), ("a,b", "not a number"), ("", "empty"), ("1:nan:1", "finite")],
)
def test_parse_range_errors(text, match):
    with pytest.raises(HhvalidError, match=match) as exc:
        parse_range(text, name="precharge_bar")
    assert exc.value.field == "precharge_bar"


def test_parse_range_passes_lists_through():
    assert parse_range([60, 80.5]) == [60.0, 80.5]


def test_fuel_saving_definition():
    assert fuel_saving_pct(0.8, 1.0) == pytest.approx(20.0)


# a short stop-and-go excerpt keeps the sweep tests fast (three launches and stops)
@pytest.fixture(scope="module")
def short_cycle():
    return window(load_cycle("je05-midtown"), 0.0, 180.0)


@pytest.fixture(scope="module")
def local_sweep(short_cycle):
    return run_sweep(short_cycle, "180:220:40", [35], "60,96", workers=2, step_s=0.2)


def test_tiny_sweep_local(local_sweep, short_cycle):
    df = local_sweep
    assert len(df) == 4
    assert set(map(tuple, df[["precharge_bar", "volume_l", "displacement_cc"]].to_numpy())) == {
        (180, 35, 60), (220, 35, 60), (180, 35, 96), (220, 35, 96)}
    assert (df["error"] == "").all()
    assert np.isfinite(df["fuel_saving_pct"]).all()
    assert df.attrs["cycle"] == short_cycle.id and df.attrs["stand_in"]
    # the sweep's numbers are exactly those of a direct charge-sustaining run of that configuration
    _, t, v = sim_inputs(short_cycle, 0.2)
    base = predictive_summary(variant_vehicle("paper-truck", "baseline"), t, v)
    # a swept configuration is a design: its controller is set up for its own pre-charge
    veh = variant_vehicle("paper-truck", "hybrid-initial").with_overrides(
        {"accumulator.precharge_pa": 220e5, "accumulator.controller_precharge_pa": None,
         "accumulator.volume_m3": 35e-3, "ddpm.displacement_m3_per_rev": 96e-6})
    direct = predictive_summary(veh, t, v)
    row = df[(df.precharge_bar == 220) & (df.displacement_cc == 96)].iloc[0]
    assert row["fuel_kg"] == pytest.approx(direct.fuel_kg, rel=1e-12)
    assert row["fuel_saving_pct"] == pytest.approx(fuel_saving_pct(direct.fuel_kg, base.fuel_kg),
                                                   rel=1e-12)
    # the overrides reach the model: the displacement changes the result
    a = df[(df.precharge_bar == 220) & (df.displacement_cc == 60)].iloc[0]
    assert a["fuel_kg"] != row["fuel_kg"]


def test_sweep_in_process_equals_processes(local_sweep, short_cycle):
    serial = run_sweep(short_cycle, "180:220:40", [35], "60,96", workers=1, step_s=0.2)
    np.testing.assert_allclose(serial["fuel_kg"], local_sweep["fuel_kg"], rtol=1e-12)


def test_sweep_on_dask_local_cluster(local_sweep, short_cycle):
    distributed = pytest.importorskip("dask.distributed")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=True,
                                  dashboard_address=None) as cluster:
        df = run_sweep(short_cycle, "180:220:40", [35], "60,96", scheduler=cluster.scheduler_address,
                       step_s=0.2)
    np.testing.assert_allclose(df["fuel_kg"], local_sweep["fuel_kg"], rtol=1e-12)
    np.testing.assert_allclose(df["fuel_saving_pct"], local_sweep["fuel_saving_pct"], rtol=1e-12)


def test_unreachable_scheduler_is_a_clear_error(short_cycle):
    with pytest.raises(HhvalidError, match="cannot reach the Dask scheduler"):
        run_sweep(short_cycle, "200", [35], "80", scheduler="tcp://127.0.0.1:9", step_s=0.5,
                  connect_timeout_s=1.0)


def test_sweep_figure_lines_and_facets(local_sweep):
    fig = sweep_figure(local_sweep)
    assert len(fig.data) == 2                       # 1 volume × 2 displacement panels
    titles = [a.text for a in fig.layout.annotations]
    assert titles == ["60 cc/rev", "96 cc/rev"]
    assert list(fig.data[0].x) == [180.0, 220.0]
    assert "stand-in" in fig.layout.title.text


# ----------------------------------------------------------------------------- command functions

def _write_cycle_csv(path, cycle):
    lines = ["time_s,speed_kmh"] + [f"{t:g},{v / units.KMH:.4f}" for t, v in zip(cycle.time_s, cycle.speed_m_per_s)]
    path.write_text("\n".join(lines) + "\n")
    return path


def test_simulate_command_numbers_and_series_files(tmp_path):
    out = simulate_command("je05-midtown", "paper-truck", "hybrid-improved", out=tmp_path / "run.parquet")
    json.dumps(out)
    assert out["cycle"]["stand_in"] and out["cycle"]["id"] == "je05-midtown"
    # km/l is distance over fuel; MJ are the summary's joules / 1e6
    assert out["km_per_l"] == pytest.approx(out["distance_km"] / out["fuel_l"], rel=1e-9)
    assert out["distance_km"] == pytest.approx(load_cycle("je05-midtown").distance_m / 1e3, rel=1e-6)
    assert out["acc_delivered_mj"] > 0 and out["acc_absorbed_mj"] > 0
    assert out["charge_sustaining"]["method"] in ("secant", "equivalent_fuel")
    series = pd.read_parquet(out["out"])
    assert series["time_s"].iloc[-1] == pytest.approx(765.0) and len(series) == 7651
    assert {"fuel_rate_kg_per_s", "hp_pressure_pa", "gear"} <= set(series.columns)
    csv = simulate_command("je05-midtown", "paper-truck", "baseline", out=tmp_path / "base.csv")
    assert pd.read_csv(csv["out"]).shape[0] == 7651
    assert csv["acc_delivered_mj"] == 0.0


def test_simulate_command_flags_trace_misses(tmp_path):
    # 0 → 120 km/h in 12 s (2.8 m/s²): far beyond a laden 6.6 t truck with 130 kW
    p = tmp_path / "drag_race.csv"
    p.write_text("time_s,speed_kmh\n0,0\n12,120\n30,120\n60,0\n")
    out = simulate_command(str(p), "paper-truck", "baseline")
    assert out["trace_miss"]["n_samples"] > 0
    assert out["trace_miss"]["duration_s"] > 1.0
    assert out["trace_miss"]["max_shortfall_n"] > 1000.0
    assert 0.0 <= out["trace_miss"]["times_s"][0] < 12.0


def test_simulate_command_errors(tmp_path):
    with pytest.raises(HhvalidError, match="unsupported file type"):
        simulate_command("je05-midtown", "paper-truck", "baseline", out=tmp_path / "run.xlsx")
    raw = tmp_path / "raw_logs" / "c1"
    with pytest.raises(HhvalidError, match="raw_logs"):
        simulate_command("je05-midtown", "paper-truck", "baseline", out=raw / "run.csv")
    assert not raw.exists()
    with pytest.raises(HhvalidError, match="stop-start"):       # clutched motoring cannot launch
        simulate_command("je05-midtown", "paper-truck", "hybrid-improved", stop_start=True)


def test_sweep_command_writes_table_and_figure(tmp_path, short_cycle):
    cyc = _write_cycle_csv(tmp_path / "short.csv", short_cycle)
    out = sweep_command(str(cyc), "180:220:40", "35", "60,96", out_dir=tmp_path / "out")
    json.dumps(out)
    assert out["n_configurations"] == 4 and out["n_failed"] == 0
    table = pd.read_csv(out["files"]["csv"])
    assert len(table) == 4
    assert out["best"]["fuel_saving_pct"] == pytest.approx(table["fuel_saving_pct"].max())
    per = out["best_by_displacement"]
    assert [b["displacement_cc"] for b in per] == [60.0, 96.0]
    for b in per:
        assert b["fuel_saving_pct"] == pytest.approx(
            table.loc[table["displacement_cc"] == b["displacement_cc"], "fuel_saving_pct"].max())
    files = write_sweep_page(out, tmp_path / "out")
    html = (tmp_path / "out" / "sweep.html").read_text()
    assert files["html"] == str(tmp_path / "out" / "sweep.html")
    assert 'src="plotly.min.js"' in html and (tmp_path / "out" / "plotly.min.js").stat().st_size > 1e6


def test_infeasible_configuration_is_a_row_with_its_reason(short_cycle):
    # paper-truck p_max 380 bar: a 360 bar pre-charge gives p_min = 1.1 × 360 = 396 bar > p_max
    df = run_sweep(short_cycle, "200,360", [35], "80", workers=1, step_s=0.5)
    bad = df[df.precharge_bar == 360].iloc[0]
    assert "no usable pressure range" in bad["error"]
    assert np.isnan(bad["fuel_saving_pct"])
    good = df[df.precharge_bar == 200].iloc[0]
    assert good["error"] == "" and np.isfinite(good["fuel_saving_pct"])
