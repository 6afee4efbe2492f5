"""The result of discovery and its JSON form (``findings.json``, schema_version 3)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from hhvalid.jsonutil import jsonable

#: 2: parameters[].interval (the gate on the reported interval and its model-form allowance),
#: gain.metric_key and gain.loco.by (session or cycle folds) with per-fold guards, rejected[].stated, start
#: 3: unexplained[].family and .allowance (the model-form allowance of its condition family);
#: session_holdout (per configuration: its sessions, the one held out before screening or why none is)
SCHEMA_VERSION = 3


@dataclass(frozen=True)
class DiscoveryResult:
    """Accepted mechanisms, measurement chain, rejected candidates, unexplained residual, gains."""

    campaign: str
    from_variant: str | None  # None: the vehicle file as stated
    findings: list[dict[str, Any]]
    measurement: list[dict[str, Any]]
    rejected: list[dict[str, Any]]
    unexplained: list[dict[str, Any]]
    gain: dict[str, Any]
    overrides: dict[str, Any]
    evidence: dict[str, Any] = field(default_factory=dict)
    calibration_cycles: list[str] = field(default_factory=list)
    held_out_cycles: list[str] = field(default_factory=list)
    n_simulations: int = 0
    refit: dict[str, Any] | None = None
    metric_definitions: dict[str, str] = field(default_factory=dict)
    fit_note: str = ""
    acceptance: dict[str, Any] = field(default_factory=dict)
    extended_vehicle: Any = None
    detectability: list[dict[str, Any]] | None = None
    ignored_sessions: dict[str, str] = field(default_factory=dict)
    session_holdout: dict[str, Any] = field(default_factory=dict)

    @property
    def mechanisms(self) -> list[str]:
        return [f["mechanism"] for f in self.findings]

    def measurement_entry(self, mid: str) -> dict[str, Any]:
        return next(e for e in self.measurement if e["id"] == mid)

    def to_json(self) -> dict[str, Any]:
        start = ("the vehicle file as stated" if self.from_variant is None
                 else f"the {self.from_variant} preset over the vehicle file")
        out = {"schema_version": SCHEMA_VERSION, "campaign": self.campaign, "from_variant": self.from_variant,
               "start": start,
               "findings": self.findings, "measurement": self.measurement, "rejected": self.rejected,
               "unexplained": self.unexplained, "gain": self.gain, "extended_overrides": self.overrides,
               "calibration_cycles": self.calibration_cycles, "held_out_cycles": self.held_out_cycles,
               "acceptance": self.acceptance, "metrics": self.metric_definitions, "fit": self.fit_note,
               "refit": self.refit, "n_simulations": self.n_simulations, "evidence": self.evidence,
               "ignored_sessions": self.ignored_sessions, "session_holdout": self.session_holdout}
        if self.detectability is not None:
            out["detectability"] = self.detectability
        return jsonable(out)
