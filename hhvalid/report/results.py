"""What a campaign report is made from: the outcome of every stage, plus provenance."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from hhvalid.discover.result import DiscoveryResult
from hhvalid.report.render import Section
from hhvalid.report.stages import StageOutcome


@dataclass(frozen=True)
class CampaignResults:
    """Each stage's outcome; a section whose stage did not give a value says why.

    ``prepared.value`` is a :class:`hhvalid.contracts.PreparedCampaign`; ``validation.value``,
    ``calibration.value`` and ``discovery.value`` are :class:`StageValue`; ``check.value`` is the dict of
    :func:`hhvalid.check.check_campaign`. ``discovery_next`` is the second step of the paper's story:
    discovery again from the validated variant (what its improved model still lacks), or None when the
    first discovery already started there.
    """

    campaign_id: str
    campaign_dir: str
    check: StageOutcome
    prepared: StageOutcome
    validation: StageOutcome
    calibration: StageOutcome
    discovery: StageOutcome
    sweep: StageOutcome | None = None
    discovery_next: StageOutcome | None = None
    maps: dict[str, Any] = field(default_factory=dict)  # "engine": (speed, torque, z, label), "ddpm": ...
    provenance: dict[str, Any] = field(default_factory=dict)

    def outcomes(self) -> list[StageOutcome]:
        out = [self.check, self.prepared, self.validation, self.calibration, self.discovery]
        return out + [o for o in (self.discovery_next, self.sweep) if o is not None]


@dataclass(frozen=True)
class StageValue:
    """A stage's JSON result (``to_json()``) and, where it has them, the arrays behind its plots."""

    json: dict[str, Any]
    traces: Any = None
    raw: Any = None


def findings_of(value: StageValue) -> DiscoveryResult:
    """The discovery stage's ``findings.json`` read back as records (:mod:`hhvalid.discover.records`)."""
    return DiscoveryResult.from_json(value.json)


def stage_value(outcome: StageOutcome, id: str, title: str) -> tuple[Any, Section | None]:
    """``(value, None)`` when the stage gave a value, else ``(None, section)``: the section ``id`` that
    says the stage is not available (or failed), with its one-line reason. Every report section opens
    with it."""
    if outcome.ok:
        return outcome.value, None
    return None, Section.not_available(id, title, outcome.status, f"{outcome.stage}: {outcome.reason}")
