"""Which report the browser test opens: the sample campaign's once it ships, the fixture report before.

The sample report is built once per code version and cached under ``$HHVALID_TEST_CACHE/report/<key>``,
the key hashing every hhvalid source and data file and the sample's files (name, size, mtime), so a
change anywhere rebuilds it and an unchanged checkout reuses it. It is built in a temporary folder and
renamed into place, so parallel workers never see half a report.
"""

from __future__ import annotations

import dataclasses
import hashlib
import os
from pathlib import Path
from unittest import mock

import hhvalid
from hhvalid.report.build import build_campaign_report, write_campaign_report
from hhvalid.report.maps import ddpm_efficiency_map, engine_bsfc_map
from hhvalid.report.stages import stage_available
from tests.report.fixtures import results

REPO = Path(__file__).resolve().parents[2]
SAMPLE = REPO / "raw_logs" / "sample-je05-midtown"
SAMPLE_TRUTH = REPO / "tests" / "data" / "sample-je05-midtown.truth.json"


def sample_available() -> bool:
    return (SAMPLE / "campaign.toml").is_file() and stage_available("prepare")


def build_fixture_report(root: Path) -> tuple[Path, list[Path]]:
    res = results()
    veh = res.prepared.value.vehicle
    res = dataclasses.replace(res, maps={"engine": engine_bsfc_map(veh), "ddpm": ddpm_efficiency_map(veh)})
    write_campaign_report(res, root)
    out = root / res.campaign_id
    return out / "index.html", sorted(out.glob("session-*.html"))


def _key() -> str:
    h = hashlib.sha256()
    pkg = Path(hhvalid.__file__).parent
    for p in sorted(pkg.rglob("*")):
        if p.is_file() and "__pycache__" not in p.parts and p.suffix not in (".nbi", ".nbc", ".pyc"):
            h.update(str(p.relative_to(pkg)).encode())
            h.update(p.read_bytes())
    for p in sorted(SAMPLE.iterdir()):
        st = p.stat()
        h.update(f"{p.name}:{st.st_size}:{st.st_mtime_ns}".encode())
    return h.hexdigest()[:20]


def sample_report() -> Path:
    """The reports root holding the sample campaign's report (built once per code version)."""
    from hhvalid.rig.testing import build_once, cache_root

    def build(tmp: Path) -> None:
        # decoded sessions shared with the other tests
        with mock.patch.dict(os.environ, {"HHVALID_CACHE": str(cache_root() / "ingest")}):
            build_campaign_report(SAMPLE, reports_root=tmp)
        (tmp / "done").write_text("ok\n")

    return build_once(cache_root() / "report" / _key(), "done", build)


def build_report_for_browser(root: Path) -> tuple[Path, list[Path]]:
    if sample_available():
        out = sample_report() / SAMPLE.name
        return out / "index.html", sorted(out.glob("session-*.html"))[:1]
    return build_fixture_report(root)
