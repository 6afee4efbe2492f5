"""``hhvalid vehicle new`` and ``hhvalid vehicle check``: template, figures, bad data, coverage."""

from __future__ import annotations

import json
import shutil
from importlib import resources
from pathlib import Path

import pytest
from typer.testing import CliRunner

from hhvalid import cli
from hhvalid.vehicle import load_vehicle, save_vehicle
from hhvalid.vehicletemplate import MEANINGS, schema_fields

runner = CliRunner()
SUPPLIER = Path(str(resources.files("hhvalid") / "data" / "engine" / "supplier"))
SAMPLE = Path(__file__).resolve().parents[1] / "raw_logs" / "sample-je05-midtown"


def test_every_field_has_a_unit_and_meaning() -> None:
    assert set(schema_fields()) == set(MEANINGS)
    assert all(unit and meaning for unit, meaning in MEANINGS.values())


def test_new_writes_a_commented_file_that_loads_back(tmp_path) -> None:  # noqa: ANN001
    out = tmp_path / "mine.toml"
    res = runner.invoke(cli.app, ["vehicle", "new", str(out), "--from", "paper-truck"])
    assert res.exit_code == 0, res.output
    text = out.read_text()
    lines = text.splitlines()
    for dotted in schema_fields():
        name = dotted.split(".", 1)[1]
        as_key = any(line.lstrip("# ").startswith(f"{name} =") and "[" in line for line in lines)
        as_table = f"[{dotted}]" in lines and f"# {MEANINGS[dotted][1]}" in lines
        assert as_key or as_table, dotted
    assert "= 1800 rpm" in text and "= 200 bar" in text  # rad/s and Pa also in the units people use
    truck = load_vehicle("paper-truck")
    assert load_vehicle(str(out)).model_dump(exclude={"base_dir"}) == truck.model_dump(exclude={"base_dir"})
    again = runner.invoke(cli.app, ["vehicle", "new", str(out)])
    assert again.exit_code == 2 and "not overwritten" in again.output


def test_check_builtin_truck_prints_its_figures() -> None:
    res = runner.invoke(cli.app, ["vehicle", "check", "paper-truck", "--json"])
    assert res.exit_code == 0, res.output
    j = json.loads(res.output)
    e = j["engine"]
    # hhvalid/data/engine/README.md: bare-engine idle ≈ 0.31 l/h at 700 rpm, best BSFC ≈ 207 g/kWh at 2200 rpm
    assert e["idle_fuel_l_per_h"] == pytest.approx(0.31, abs=0.01)
    assert e["best_bsfc_g_per_kwh"] == pytest.approx(207.0, abs=2.0)
    assert e["best_bsfc_speed_rpm"] == pytest.approx(2200.0, abs=100.0)
    # make_default_map.py: 430 N·m peak torque, 130 kW at 3200 rpm
    assert e["peak_torque_nm"] == pytest.approx(430.0) and e["rated_power_kw"] == pytest.approx(130.0, abs=0.5)
    assert [g["gear"] for g in j["gears"]] == [1, 2, 3, 4, 5, 6]
    # 5th is direct: governor 3500 rpm × 0.36 m / 4.875 = 97.4 km/h
    assert j["gears"][4]["governor_speed_km_h"] == pytest.approx(3500 * 0.10472 * 0.36 / 4.875 * 3.6, rel=1e-3)
    r50 = j["road_load"][0]
    v = 50 / 3.6  # F = 505 + 2.18·v² (paper-truck.toml)
    assert r50["force_n"] == pytest.approx(505.0 + 2.18 * v * v) and r50["power_kw"] == pytest.approx(
        (505.0 + 2.18 * v * v) * v / 1e3)
    assert 0 < j["accumulator"]["usable_energy_kj"] < 1000
    text = runner.invoke(cli.app, ["vehicle", "check", "paper-truck"]).output
    assert "idle fuel at 700 rpm" in text and "best BSFC" in text and "road load at 80 km/h" in text


def _supplier_truck(folder: Path) -> Path:
    for f in SUPPLIER.iterdir():
        shutil.copy(f, folder / f.name)
    veh = load_vehicle("paper-truck").with_overrides({
        "engine.map_file": str(folder / "generic-3l-130kw.scattered.csv"),
        "engine.full_load_file": str(folder / "generic-3l-130kw.vfld"),
        "driveline.shift_lines_file": str(folder / "generic-3l-130kw.vgbs")})
    save_vehicle(veh, folder / "truck.toml")
    return folder / "truck.toml"


def test_check_of_a_broken_map_exits_2_with_the_row(tmp_path) -> None:  # noqa: ANN001
    path = _supplier_truck(tmp_path)
    ok = runner.invoke(cli.app, ["vehicle", "check", str(path)])
    assert ok.exit_code == 0, ok.output  # the control: the intact files check clean
    m = tmp_path / "generic-3l-130kw.scattered.csv"
    lines = m.read_text().splitlines()
    lines[19] = lines[19].rsplit(",", 1)[0] + ",-5.0"  # file line 20
    m.write_text("\n".join(lines) + "\n")
    res = runner.invoke(cli.app, ["vehicle", "check", str(path)])
    assert res.exit_code == 2
    assert "generic-3l-130kw.scattered.csv" in res.output and "line 20: negative fuel rate" in res.output


def test_check_of_crossing_shift_lines_exits_2(tmp_path) -> None:  # noqa: ANN001
    path = _supplier_truck(tmp_path)
    (tmp_path / "generic-3l-130kw.vgbs").write_text(
        "engine torque [Nm], downshift rpm [1/min], upshift rpm [1/min]\n0,1000,1800\n300,1900,1850\n")
    res = runner.invoke(cli.app, ["vehicle", "check", str(path)])
    assert res.exit_code == 2 and "line 3: the down-shift speed is not below" in res.output


def test_saved_vehicle_keeps_its_data_files(tmp_path) -> None:  # noqa: ANN001
    path = _supplier_truck(tmp_path)
    v = load_vehicle(str(path))
    out = tmp_path / "copy" / "v.toml"
    save_vehicle(v, out)
    w = load_vehicle(str(out))
    for dotted in ("engine.full_load_file", "driveline.shift_lines_file"):
        assert w.data_path(dotted).resolve() == v.data_path(dotted).resolve()  # type: ignore[union-attr]


@pytest.mark.skipif(not SAMPLE.is_dir(), reason="the sample campaign is not in this checkout")
def test_check_with_campaign_reports_coverage_and_draws_the_page(tmp_path) -> None:  # noqa: ANN001
    path = _supplier_truck(tmp_path)
    html = tmp_path / "map.html"
    res = runner.invoke(cli.app, ["vehicle", "check", str(path), "--campaign", str(SAMPLE), "--html", str(html),
                                  "--json"])
    assert res.exit_code == 0, res.output
    c = json.loads(res.output)["campaign"]
    assert c["n_points"] > 1000
    # the scattered map's points span the engine's whole speed range and load, so a logged campaign of
    # the same engine lies within them but for the slivers between a speed line's top point and the
    # curve (the full-load curve bends between the stated speeds): a few percent at most
    assert 0.0 <= c["outside_stated_share"] < 0.05
    page = html.read_text()
    assert "logged, within stated points" in page and "stated points" in page and "full load" in page
