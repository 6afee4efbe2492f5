"""Is the report already written from exactly these inputs? Answered without loading the pipeline.

The key of a report hashes the content of every input of every stage (the campaign's files, the vehicle
file given), the hhvalid code and the options; ``report.json`` stores the key it was written from. A
re-run whose key matches, and whose files are all there, returns ``report.json``'s content at once.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

from hhvalid.paths import cache_dir
from hhvalid.paths import reports_root as reports_root_fn
from hhvalid.report.cache import code_digest, file_digests, stage_key

#: bump when report.json or the pages change shape in a way the code digest would not show
SCHEMA_VERSION = 1


def sha256_file(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def sweep_csv(campaign_dir: Path, root: Path | None) -> Path:
    return (root if root is not None else reports_root_fn(campaign_dir)) / Path(campaign_dir).resolve().name \
        / "sweep" / "sweep.csv"


def input_key_parts(campaign_dir: Path, vehicle: str | None, cache: Path) -> dict[str, Any]:
    """What every stage depends on: the campaign's files by content, the code, the vehicle given."""
    parts: dict[str, Any] = {"campaign": file_digests(Path(campaign_dir), cache / "digests.json"),
                             "code": code_digest(with_report=False), "vehicle": vehicle}
    if vehicle is not None and vehicle.endswith(".toml") and Path(vehicle).is_file():
        parts["vehicle_sha256"] = sha256_file(Path(vehicle))
    return parts


def report_key(campaign_dir: Path, vehicle: str | None, root: Path, options: dict[str, Any]) -> str:
    """The content key of a whole report: every input of every stage, the code, the options."""
    sweep = sweep_csv(campaign_dir, root)
    parts = {**input_key_parts(campaign_dir, vehicle, cache_dir(campaign_dir, root)), **options,
             "sweep": sha256_file(sweep) if sweep.is_file() else None, "report_code": code_digest()}
    return stage_key("report", parts)


def report_options(variant: str) -> dict[str, Any]:
    return {"variant": variant, "from_variant": "hybrid-initial", "schema": SCHEMA_VERSION}


def unchanged_report(out_dir: Path, key: str) -> dict[str, Any] | None:
    """report.json's content when the report there was written from exactly these inputs, else None."""
    try:
        summary = json.loads((out_dir / "report.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if summary.get("input_key") != key or not all(Path(p).is_file() for p in summary.get("files", [])):
        return None
    return {**summary, "unchanged": True}


def unchanged_campaign_report(campaign_dir: Path, *, vehicle: str | None = None, variant: str = "hybrid-improved",
                              reports_root: Path | None = None) -> tuple[str, dict[str, Any] | None]:
    """(the report's key, report.json's content if that report is current, else None)."""
    root = reports_root_fn(campaign_dir, reports_root)
    key = report_key(Path(campaign_dir), vehicle, root, report_options(variant))
    return key, unchanged_report(root / Path(campaign_dir).resolve().name, key)
