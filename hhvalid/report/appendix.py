"""The raw-data appendix: every JSON result flattened into key/value and record tables, as stored.

The designed pages show what a reader needs, in words and engineering units; this page keeps the whole
result findable by its machine keys (SI, full precision), for whoever scripts against the JSON files.
It is the only page where flattened JSON keys appear.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from hhvalid import __version__
from hhvalid.report.render import Block, KeyValues, Page, Section, Text, records_table, scalars
from hhvalid.report.results import CampaignResults

#: (section id, title, JSON file) of each stage result the appendix lists
RESULTS = (("raw-validation", "validation.json", "validation"), ("raw-findings", "findings.json", "discovery"),
           ("raw-findings-next", "findings-from-<variant>.json", "discovery_next"),
           ("raw-calibration", "calibration.json", "calibration"), ("raw-check", "check.json", "check"))


def _blocks(j: Mapping[str, Any], prefix: str) -> list[Block]:
    blocks: list[Block] = [KeyValues(scalars(dict(j)), title="scalars (flattened)")]
    for k, v in j.items():
        if isinstance(v, list) and v and all(isinstance(x, Mapping) for x in v):
            blocks.append(records_table(f"{prefix}-{k}", k, [dict(x) for x in v]))
        elif isinstance(v, Mapping):
            for k2, v2 in v.items():
                if isinstance(v2, list) and v2 and all(isinstance(x, Mapping) for x in v2):
                    blocks.append(records_table(f"{prefix}-{k}-{k2}", f"{k}.{k2}", [dict(x) for x in v2]))
    return blocks


def appendix_page(res: CampaignResults) -> Page:
    sections = []
    for sid, title, attr in RESULTS:
        outcome = getattr(res, attr)
        if outcome is None:  # no second discovery: the first one started from the validated variant
            continue
        if attr == "discovery_next" and outcome.ok:
            title = f"findings-from-{outcome.value.json.get('from_variant', 'validated')}.json"
        if not outcome.ok:
            sections.append(Section.not_available(sid, title, outcome.status, outcome.reason))
            continue
        j = outcome.value if attr == "check" else outcome.value.json
        sections.append(Section(sid, title, blocks=(
            Text(f"{title} flattened: nested keys joined with dots, SI units as stored.", "note"),
            *_blocks(j, sid))))
    return Page(title=f"{res.campaign_id} · raw data", subtitle="the JSON results, key by key (SI)",
                sections=tuple(sections), links=(("campaign report", "index.html"),),
                footer=f"hhvalid {__version__} · {res.provenance.get('generated_utc', '')}")
