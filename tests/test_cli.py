"""The command line: every command present, one-line errors, exit codes, --json, range grammar."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import pytest
from typer.testing import CliRunner

from hhvalid import cli
from hhvalid.errors import HhvalidError, ManifestError
from hhvalid.report import build, stages
from tests.report.fixtures import calibration_value, findings_value, prepared_campaign, validation_value

runner = CliRunner()
COMMANDS = ("check", "report", "validate", "calibrate", "discover", "simulate", "paper", "sweep", "synth", "export")


def _patch_stage(monkeypatch: pytest.MonkeyPatch, name: str, func: Any, **more: Any) -> None:
    real = stages.stage_function
    table = {name: func, **more}

    def fake(n: str) -> Any:
        return table[n] if n in table else real(n)

    monkeypatch.setattr(cli, "stage_function", fake)
    monkeypatch.setattr(build, "stage_function", fake)
    monkeypatch.setattr(stages, "stage_function", fake)  # export looks it up on the module


def test_help_lists_every_command() -> None:
    res = runner.invoke(cli.app, ["--help"])
    assert res.exit_code == 0
    for c in COMMANDS:
        assert c in res.output
    for c in COMMANDS:
        assert runner.invoke(cli.app, [c, "--help"]).exit_code == 0, c


def test_range_includes_both_ends() -> None:
    v = cli.parse_range("150:300:10", "--precharge-bar")
    assert len(v) == 16 and v[0] == 150.0 and v[-1] == 300.0
    assert cli.parse_range("20:50:7", "--volume-l")[-1] == 50.0  # step not dividing the span: end kept
    assert cli.parse_range("35", "--volume-l") == [35.0]
    for bad in ("a:b:c", "300:150:10", "1:2:0", "1:2"):
        with pytest.raises(HhvalidError, match="--"):
            cli.parse_range(bad, "--precharge-bar")
    assert cli.parse_list("60,80,96", "--displacement-cc") == [60.0, 80.0, 96.0]


def test_missing_campaign_is_one_line_and_nonzero(tmp_path: Path) -> None:
    res = runner.invoke(cli.app, ["export", str(tmp_path / "nope"), "--out", str(tmp_path / "o")])
    assert res.exit_code == cli.EXIT_ERROR
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "campaign folder not found" in lines[0] and "nope" in lines[0]


def test_unavailable_stage_says_so(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(stages.STAGES, "paper_command", ("hhvalid.not_here", "paper_command"))
    res = runner.invoke(cli.app, ["paper"])
    assert res.exit_code == cli.EXIT_ERROR
    assert "hhvalid.not_here.paper_command is not available yet" in res.stderr
    assert "Traceback" not in res.stderr


def test_user_error_one_line_and_traceback_with_v(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    def boom(*args: Any) -> dict[str, Any]:
        raise ManifestError("sessions.0.cycles: must be >= 1", file="raw_logs/x/campaign.toml")

    _patch_stage(monkeypatch, "validate_command", boom)
    res = runner.invoke(cli.app, ["validate", str(tmp_path)])
    assert res.exit_code == cli.EXIT_ERROR
    assert res.stderr.strip() == "error: raw_logs/x/campaign.toml: sessions.0.cycles: must be >= 1"
    res_v = runner.invoke(cli.app, ["-v", "validate", str(tmp_path)])
    assert res_v.exit_code == cli.EXIT_ERROR and "Traceback" in res_v.stderr


def test_bug_is_one_line_too(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    _patch_stage(monkeypatch, "validate_command", lambda *a: 1 / 0)
    res = runner.invoke(cli.app, ["validate", str(tmp_path)])
    assert res.exit_code == cli.EXIT_ERROR
    assert res.stderr.strip().endswith("(run with -v for the traceback)")


def test_json_output_is_strict_json(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    seen: list[tuple[Any, ...]] = []

    def fake(*args: Any) -> dict[str, Any]:
        seen.append(args)
        return {"schema_version": 1, "variant": args[1], "configurations": {"hybrid": {"error_pct": math.nan}}}

    _patch_stage(monkeypatch, "validate_command", fake)
    res = runner.invoke(cli.app, ["validate", str(tmp_path), "--variant", "hybrid-initial", "--json"])
    assert res.exit_code == 0, res.stderr
    out = json.loads(res.stdout)
    assert out["variant"] == "hybrid-initial" and out["configurations"]["hybrid"]["error_pct"] is None
    assert seen[0][0] == tmp_path and seen[0][2] is None  # vehicle defaults to the campaign's


def test_check_not_reportable_exits_1(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    _patch_stage(monkeypatch, "check", lambda d: {"ok": False, "reasons": ["base1.mf4: truncated"]})
    res = runner.invoke(cli.app, ["check", str(tmp_path), "--json"])
    assert res.exit_code == cli.EXIT_NOT_OK
    assert json.loads(res.stdout)["ok"] is False and "base1.mf4: truncated" in res.stderr
    res = runner.invoke(cli.app, ["check", str(tmp_path)])
    assert res.exit_code == cli.EXIT_NOT_OK and "NOT reportable" in res.stdout


def test_check_prints_inputs_and_buses(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    result = {"ok": False, "reasons": ["vehicle.toml: engine map x.csv not found"],
              "inputs": {"vehicle": {"ok": True, "source": "vehicle.toml"},
                         "engine_map": {"ok": False, "source": "x.csv", "reason": "file not found"}},
              "can_buses": {"hybrid-1": {"decoded_bus": 2, "buses": {
                  "1": {"frames": 10, "matched": 0, "n_unknown_ids": 3, "error": 1, "remote": 0},
                  "2": {"frames": 950, "matched": 950, "n_unknown_ids": 0, "error": 0, "remote": 2}}}}}
    _patch_stage(monkeypatch, "check", lambda d: result)
    res = runner.invoke(cli.app, ["check", str(tmp_path)], terminal_width=200)
    assert res.exit_code == cli.EXIT_NOT_OK
    assert "engine map x.csv: FAILS: file not found" in res.stdout
    rows = [line for line in res.stdout.splitlines() if "hybrid-1" in line]
    assert len(rows) == 2 and "2*" in rows[1] and "950" in rows[1] and "1*" not in rows[0]


def test_calibrate_and_synth_pass_repeated_options(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    got: dict[str, tuple[Any, ...]] = {}
    _patch_stage(monkeypatch, "calibrate_command", lambda *a: got.setdefault("cal", a) and {"ok": True})
    res = runner.invoke(cli.app, ["calibrate", str(tmp_path), "--param", "road_load.f0_scale=0.8:1.2",
                                  "--param", "engine.downshift_fuel_g"])
    assert res.exit_code == 0, res.stderr
    assert got["cal"][1] == ["road_load.f0_scale=0.8:1.2", "engine.downshift_fuel_g"]
    _patch_stage(monkeypatch, "synth_command", lambda *a: got.setdefault("synth", a) and {"ok": True})
    res = runner.invoke(cli.app, ["synth", str(tmp_path / "c"), "--seed", "3", "--effect", "downshift_fuelling:fuel_g=0.8",
                                  "--effect", "can_time_offset", "--can-format", "asc", "--cycles", "1"])
    assert res.exit_code == 0, res.stderr
    a = got["synth"]
    assert a[1] == 3 and a[2] == ["downshift_fuelling:fuel_g=0.8", "can_time_offset"] and a[4] == "asc" and a[5] == ["baseline", "hybrid"] and a[6] == 1
    res = runner.invoke(cli.app, ["synth", str(tmp_path / "d"), "--can-format", "xls"])
    assert res.exit_code == cli.EXIT_ERROR and "--can-format" in res.stderr


def test_export_and_report_commands(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    campaign = tmp_path / "raw_logs" / "fixture-campaign"
    campaign.mkdir(parents=True)
    (campaign / "campaign.toml").write_text("schema_version = 1\n")  # prepare is replaced below
    prep = prepared_campaign()
    # the stages are replaced by fixtures: this tests the command, not the stages
    _patch_stage(monkeypatch, "prepare", lambda d, **kw: prep, check=lambda d, **kw: {"ok": True, "reasons": []},
                 validate=lambda p, **kw: validation_value(p).json, calibrate=lambda p, *a, **kw: calibration_value().json,
                 discover=lambda p, **kw: findings_value().json)
    res = runner.invoke(cli.app, ["export", str(campaign), "--out", str(tmp_path / "exp"), "--json"])
    assert res.exit_code == 0, res.stderr
    assert json.loads(res.stdout)["n_cycles"] == len(prep.cycles)
    res = runner.invoke(cli.app, ["export", str(campaign), "--out", str(campaign / "out")])
    assert res.exit_code == cli.EXIT_ERROR and "never writes under raw_logs" in res.stderr
    res = runner.invoke(cli.app, ["report", str(campaign), "--json"])
    assert res.exit_code == 0, res.stderr
    summary = json.loads(res.stdout)
    index = tmp_path / "reports" / "fixture-campaign" / "index.html"  # reports/ beside raw_logs/
    assert Path(summary["index"]) == index and index.is_file()
    assert not any(p.name.endswith(".html") for p in campaign.rglob("*"))  # nothing under raw_logs/
    res = runner.invoke(cli.app, ["report", str(tmp_path / "raw_logs")])
    assert res.exit_code == 0, res.stderr
    assert (tmp_path / "reports" / "index.html").is_file()


def test_sweep_variant_and_best_per_displacement(tmp_path: Path) -> None:
    res = runner.invoke(cli.app, ["sweep", "--cycle", "je05-midtown", "--precharge-bar", "150:250:50", "--volume-l",
                                  "35", "--displacement-cc", "40,96", "--variant", "hybrid-improved", "--json"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.output)
    assert out["variant"] == "hybrid-improved" and out["n_configurations"] == 6
    per = {b["displacement_cc"]: b["fuel_saving_pct"] for b in out["best_by_displacement"]}
    # the realistic gear strategy holds higher gears while braking, so a 40 cc/rev unit runs out of torque
    # (paper, "a larger-displacement DDPM could have been installed"): at its best pre-charge the
    # 96 cc/rev unit saves more (23.1 % against 20.0 % on the stand-in)
    assert per[96.0] > per[40.0] + 1.0 > 1.0
    bad = runner.invoke(cli.app, ["sweep", "--precharge-bar", "200", "--volume-l", "35", "--displacement-cc", "60",
                                  "--variant", "no-such"])
    assert bad.exit_code == 2 and "variant" in bad.output


def test_paper_table_points_stand_in_rows_at_the_cycle_note(monkeypatch: pytest.MonkeyPatch) -> None:
    from hhvalid.model.paper import STAND_IN_NOTE

    rows = [{"id": "spec_je05_gain_pct", "paper": 28.0, "model": 9.0, "gap": -19.0, "unit": "%", "stand_in": True,
             "notes": f"{STAND_IN_NOTE}; hybrid-initial: the paper's first model"},
            {"id": "wltp_gain_pct", "paper": 24.0, "model": 19.6, "gap": 0.0, "unit": "%", "stand_in": False,
             "notes": "WLTC class 3b without extra-high"}]
    assumed = [{"what": "engine.idle_speed_rad_per_s", "value": "73.3", "why": "assumed: 700 rpm"}]
    _patch_stage(monkeypatch, "paper_command",
                 lambda *a: {"rows": rows, "cycle_note": "JE05 rows use a STAND-IN", "assumed": assumed})
    monkeypatch.setattr(cli.out, "width", 200)             # a wide terminal: the table's cells unwrapped
    res = runner.invoke(cli.app, ["paper"])
    assert res.exit_code == 0, res.output
    assert "STAND-IN JE05 trace (cycle note below); hybrid-initial: the paper's first model" in res.stdout
    assert "WLTC class 3b without extra-high" in res.stdout
    assert STAND_IN_NOTE[:60] not in res.stdout          # the caveat once, in the cycle note, not per row
    assert "cycle note: JE05 rows use a STAND-IN" in res.stdout
    assert "  - engine.idle_speed_rad_per_s = 73.3: assumed: 700 rpm" in res.stdout   # one line each, not a repr
