"""Which report the browser test opens: the sample campaign's once it ships, the fixture report before."""

from __future__ import annotations

import dataclasses
from pathlib import Path

from hhvalid.report.build import build_campaign_report, write_campaign_report
from hhvalid.report.maps import ddpm_efficiency_map, engine_bsfc_map
from hhvalid.report.stages import stage_available
from tests.report.fixtures import results

REPO = Path(__file__).resolve().parents[2]
SAMPLE = REPO / "raw_logs" / "sample-je05-midtown"


def sample_available() -> bool:
    return (SAMPLE / "campaign.toml").is_file() and stage_available("prepare")


def build_fixture_report(root: Path) -> tuple[Path, list[Path]]:
    res = results()
    veh = res.prepared.value.vehicle
    res = dataclasses.replace(res, maps={"engine": engine_bsfc_map(veh), "ddpm": ddpm_efficiency_map(veh)})
    write_campaign_report(res, root)
    out = root / res.campaign_id
    return out / "index.html", sorted(out.glob("session-*.html"))


def build_report_for_browser(root: Path) -> tuple[Path, list[Path]]:
    if sample_available():
        summary = build_campaign_report(SAMPLE, reports_root=root)
        out = Path(summary["index"]).parent
        return out / "index.html", sorted(out.glob("session-*.html"))[:1]
    return build_fixture_report(root)
