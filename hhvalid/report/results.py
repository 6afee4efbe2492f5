"""What a campaign report is made from: the outcome of every stage, plus provenance."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from hhvalid.report.stages import StageOutcome


@dataclass(frozen=True)
class CampaignResults:
    """Each stage's outcome; a section whose stage did not give a value says why.

    ``prepared.value`` is a :class:`hhvalid.contracts.PreparedCampaign`; ``validation.value``,
    ``calibration.value`` and ``discovery.value`` are :class:`StageValue`; ``check.value`` is the dict of
    :func:`hhvalid.check.check_campaign`.
    """

    campaign_id: str
    campaign_dir: str
    check: StageOutcome
    prepared: StageOutcome
    validation: StageOutcome
    calibration: StageOutcome
    discovery: StageOutcome
    sweep: StageOutcome | None = None
    maps: dict[str, Any] = field(default_factory=dict)  # "engine": (speed, torque, z, label), "ddpm": ...
    provenance: dict[str, Any] = field(default_factory=dict)

    def outcomes(self) -> list[StageOutcome]:
        out = [self.check, self.prepared, self.validation, self.calibration, self.discovery]
        return out + ([self.sweep] if self.sweep is not None else [])


@dataclass(frozen=True)
class StageValue:
    """A stage's JSON result (``to_json()``) and, where it has them, the arrays behind its plots."""

    json: dict[str, Any]
    traces: Any = None
    raw: Any = None
