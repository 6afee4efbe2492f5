"""``hhvalid report .`` from inside a campaign folder: reports and caches go beside it, never inside."""

from __future__ import annotations

from pathlib import Path

import pytest

from hhvalid.paths import cache_dir, reports_root


def test_inside_a_campaign_folder_reports_go_beside_it(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("HHVALID_REPORTS", raising=False)
    monkeypatch.delenv("HHVALID_CACHE", raising=False)
    campaign = tmp_path / "tests" / "camp-1"
    (campaign / "sub").mkdir(parents=True)
    for where in (campaign, campaign / "sub"):
        monkeypatch.chdir(where)
        assert reports_root(Path(".") if where == campaign else Path("..")) == tmp_path / "tests" / "reports"
        c = cache_dir(Path("."), None) if where == campaign else None
        if c is not None:
            assert campaign.resolve() not in c.resolve().parents


def test_outside_it_the_rules_are_unchanged(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("HHVALID_REPORTS", raising=False)
    raw = tmp_path / "raw_logs" / "camp"
    raw.mkdir(parents=True)
    monkeypatch.chdir(raw)
    assert reports_root(Path(".")) == tmp_path / "reports"  # beside raw_logs/, as before
    elsewhere = tmp_path / "work"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    assert reports_root(tmp_path / "other-camp") == elsewhere / "reports"
