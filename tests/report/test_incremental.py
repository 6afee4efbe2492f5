"""Incremental reports on a rig campaign through the real ingest path: a session dropped in is decoded
alone (the others come from the cache), the campaign-wide fuel fit is redone, the new page appears."""

from __future__ import annotations

import shutil
import tomllib
from pathlib import Path
from typing import Any

import pytest

from hhvalid.report import build, stages
from hhvalid.report.build import build_campaign_report
from tests.report.campaign_edit import drop_in_session


def _cache_entries(root: Path) -> dict[str, int]:
    return {p.parent.name: p.stat().st_mtime_ns for p in root.glob(".cache/*/files/*/meta.json")}


@pytest.mark.slow
def test_new_session_is_ingested_alone(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from hhvalid.rig.testing import cached_campaign

    src, _ = cached_campaign()
    campaign = tmp_path / "raw_logs" / "campaign"
    shutil.copytree(src, campaign)
    real = stages.stage_function

    def only_ingest(name: str) -> Any:  # the other stages are not what this test is about
        if name in ("check", "validate", "calibrate", "discover"):
            raise stages.StageUnavailable(f"{name} left out of this test")
        return real(name)

    monkeypatch.setattr(build, "stage_function", only_ingest)
    monkeypatch.delenv("HHVALID_CACHE", raising=False)  # the cache goes beside these reports
    root = tmp_path / "reports"
    first = build_campaign_report(campaign, reports_root=root)
    assert first["stages"]["prepare"]["status"] == "ok", first["problems"]
    before = _cache_entries(root)
    n_sessions = len(tomllib.loads((campaign / "campaign.toml").read_text())["sessions"])
    assert len(before) == 2 * n_sessions  # logger + CAN file per session

    drop_in_session(campaign, like="hybrid-1", new_id="hybrid-2")
    second = build_campaign_report(campaign, reports_root=root)
    after = _cache_entries(root)
    assert {k: after[k] for k in before} == before  # untouched: read from the cache
    assert len(set(after) - set(before)) == 2  # only the new session's two files were decoded
    assert (root / "campaign" / "session-hybrid-2.html").is_file()
    fit_points = (root / "campaign" / "tables" / "index--fuel_points.csv").read_text().splitlines()
    assert any(line.startswith("hybrid-2#1") for line in fit_points)  # the campaign-wide fit includes it
    assert second["stages"]["prepare"]["status"] == "ok"
