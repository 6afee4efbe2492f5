"""The result of discovery and its JSON form (``findings.json``, schema_version 4)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from hhvalid.discover.records import Finding, Gain, MeasurementEntry, Rejected, Unexplained
from hhvalid.errors import HhvalidError
from hhvalid.jsonutil import jsonable

#: 2: parameters[].interval (the gate on the reported interval and its model-form allowance),
#: gain.metric_key and gain.loco.by (session or cycle folds) with per-fold guards, rejected[].stated, start
#: 3: unexplained[].family and .allowance (the model-form allowance of its condition family);
#: session_holdout (per configuration: its sessions, the one held out before screening or why none is)
#: 4: parameters[].ci is the reported interval, statistics widened by the model-form allowance;
#: parameters[].interval.ci_statistical holds the statistical part, .margin the reported edge's distance
#: beyond the stated value and .excludes_stated the gate (was .excludes_stated_beyond_allowance)
SCHEMA_VERSION = 4


@dataclass(frozen=True)
class DiscoveryResult:
    """Accepted mechanisms, measurement chain, rejected candidates, unexplained residual, gains."""

    campaign: str
    from_variant: str | None  # None: the vehicle file as stated
    findings: tuple[Finding, ...]
    measurement: tuple[MeasurementEntry, ...]
    rejected: tuple[Rejected, ...]
    unexplained: tuple[Unexplained, ...]
    gain: Gain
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
        return [f.mechanism for f in self.findings]

    def measurement_entry(self, mid: str) -> MeasurementEntry:
        return next(e for e in self.measurement if e.id == mid)

    def finding(self, mechanism: str) -> Finding:
        return next(f for f in self.findings if f.mechanism == mechanism)

    def to_json(self) -> dict[str, Any]:
        start = ("the vehicle file as stated" if self.from_variant is None
                 else f"the {self.from_variant} preset over the vehicle file")
        out = {"schema_version": SCHEMA_VERSION, "campaign": self.campaign, "from_variant": self.from_variant,
               "start": start,
               "findings": [f.to_json() for f in self.findings],
               "measurement": [e.to_json() for e in self.measurement],
               "rejected": [r.to_json() for r in self.rejected],
               "unexplained": [u.to_json() for u in self.unexplained], "gain": self.gain.to_json(),
               "extended_overrides": self.overrides,
               "calibration_cycles": self.calibration_cycles, "held_out_cycles": self.held_out_cycles,
               "acceptance": self.acceptance, "metrics": self.metric_definitions, "fit": self.fit_note,
               "refit": self.refit, "n_simulations": self.n_simulations, "evidence": self.evidence,
               "ignored_sessions": self.ignored_sessions, "session_holdout": self.session_holdout}
        if self.detectability is not None:
            out["detectability"] = self.detectability
        return jsonable(out)

    @classmethod
    def from_json(cls, d: Mapping[str, Any]) -> DiscoveryResult:
        """A result read back from its ``findings.json`` (schema 4); ``extended_vehicle`` is not in the
        file (it is written as a vehicle file of its own) and stays None."""
        if d.get("schema_version") != SCHEMA_VERSION:
            raise HhvalidError(f"schema_version {d.get('schema_version')!r}, this version reads {SCHEMA_VERSION}",
                               file="findings.json", field="schema_version", hint="run `hhvalid discover` again")
        return cls(campaign=d["campaign"], from_variant=d["from_variant"],
                   findings=tuple(Finding.from_json(f) for f in d["findings"]),
                   measurement=tuple(MeasurementEntry.from_json(e) for e in d["measurement"]),
                   rejected=tuple(Rejected.from_json(r) for r in d["rejected"]),
                   unexplained=tuple(Unexplained.from_json(u) for u in d["unexplained"]),
                   gain=Gain.from_json(d["gain"]), overrides=dict(d["extended_overrides"]),
                   evidence=dict(d["evidence"]), calibration_cycles=list(d["calibration_cycles"]),
                   held_out_cycles=list(d["held_out_cycles"]), n_simulations=d["n_simulations"],
                   refit=d["refit"], metric_definitions=dict(d["metrics"]), fit_note=d["fit"],
                   acceptance=dict(d["acceptance"]), detectability=d.get("detectability"),
                   ignored_sessions=dict(d["ignored_sessions"]), session_holdout=dict(d["session_holdout"]))
