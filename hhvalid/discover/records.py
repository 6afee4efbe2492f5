"""The typed records of ``findings.json`` (schema_version 4): findings, measurement chain, rejected
candidates, unexplained residuals and the overall held-out gain.

Every record is frozen; ``to_json()`` gives the schema's dict (same keys, same order; optional keys
absent when the record holds None) and ``from_json()`` reads it back. Values are kept as the builders
computed them (a NaN stays NaN until :func:`hhvalid.jsonutil.jsonable` writes it as null, an integer
stays an integer), so a result written from these records is byte-identical to the former dicts.
Units: a quantity's unit is in its field name where the schema names it (``offset_s``, ``power_w``);
a parameter estimate is in its dotted parameter's own unit (``hhvalid.vehicle``), a measurement entry
in its ``unit``, an unexplained residual in the unit of its ``metric`` (``fuel_rate_kg_per_s``, ``hp_pressure_pa``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal

Interval = tuple[float, float]
Scale = Literal["log", "linear"]


def _pair(x: Sequence[Any] | None) -> Interval | None:
    return None if x is None else (x[0], x[1])


def _list(x: Interval | None) -> list[Any] | None:
    return None if x is None else [x[0], x[1]]


def _num(x: Any) -> float:
    """A JSON number read back for a record that computes with it (null was NaN)."""
    return math.nan if x is None else float(x)


@dataclass(frozen=True)
class IntervalVerdict:
    """The acceptance gate's verdict on a reported interval (:func:`hhvalid.discover.acceptance.judge_interval`).

    ``ci`` is the reported 95 % interval: the estimator's statistical interval (``statistical``) widened on
    each side by the model-form allowance on the parameter's natural scale, because model form is a bias
    of unknown sign bounded by what clean campaigns show, not a scatter that averages out. ``margin`` is
    the distance of that interval's near edge beyond the stated value (natural scale; < 0: it holds the
    stated value); the gate passes when it is positive: the interval reported is the interval judged."""

    parameter: str
    scale: Scale
    stated: float
    ci: tuple[float, float]
    allowance: float
    allowance_source: str
    margin: float
    statistical: tuple[float, float] = (math.nan, math.nan)

    @property
    def excludes(self) -> bool:
        return bool(math.isfinite(self.margin) and self.margin > 0.0)

    def describe(self) -> str:
        """One line for a rejection reason: the reported interval, how it was formed, the stated value."""
        lo, hi = self.ci
        slo, shi = self.statistical
        return (f"{self.parameter} {lo:.4g}…{hi:.4g} (statistical {slo:.4g}…{shi:.4g} ± allowance "
                f"{self.allowance:.3g}, {self.scale} scale) against the stated {self.stated:.4g}")

    def to_json(self) -> dict[str, Any]:
        return {"scale": self.scale, "stated": self.stated, "ci_statistical": list(self.statistical),
                "allowance": self.allowance, "allowance_source": self.allowance_source, "ci": list(self.ci),
                "margin": self.margin, "excludes_stated": self.excludes}

    @classmethod
    def from_json(cls, parameter: str, d: Mapping[str, Any]) -> IntervalVerdict:
        """The verdict on ``parameter`` from its JSON (``parameters[].interval``; null was NaN);
        ``excludes_stated`` follows from the margin, as when it was written."""
        scale: Scale = "log" if d["scale"] == "log" else "linear"
        lo, hi = d["ci"]
        slo, shi = d["ci_statistical"]
        return cls(parameter, scale, _num(d["stated"]), (_num(lo), _num(hi)), _num(d["allowance"]),
                   str(d["allowance_source"]), _num(d["margin"]), (_num(slo), _num(shi)))


@dataclass(frozen=True)
class ParameterEstimate:
    """One parameter of a finding: the extended model's value, the start model's, the reported 95 %
    interval (statistics ⊕ model-form allowance, :class:`IntervalVerdict`) and how its statistical part was
    obtained, the joint least-squares interval, and the gate's verdict on it (structural mechanisms: no
    interval)."""

    name: str
    value: Any  # the parameter's unit (hhvalid.vehicle); a setting's name for structural mechanisms
    from_value: Any
    ci: Interval | None
    ci_method: str | None = None
    ci_least_squares: Interval | None = None
    interval: IntervalVerdict | None = None

    def to_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {"name": self.name, "value": self.value, "from_value": self.from_value,
                               "ci": _list(self.ci)}
        if self.ci_method is not None:
            out["ci_method"] = self.ci_method
        if self.ci_least_squares is not None:
            out["ci_least_squares"] = _list(self.ci_least_squares)
        if self.interval is not None:
            out["interval"] = self.interval.to_json()
        return out

    @classmethod
    def from_json(cls, d: Mapping[str, Any]) -> ParameterEstimate:
        iv = d.get("interval")
        return cls(name=d["name"], value=d["value"], from_value=d["from_value"], ci=_pair(d["ci"]),
                   ci_method=d.get("ci_method"), ci_least_squares=_pair(d.get("ci_least_squares")),
                   interval=IntervalVerdict.from_json(d["name"], iv) if iv is not None else None)


@dataclass(frozen=True)
class FindingEvidence:
    """The screen that named the mechanism: its statistic, p-values (signature, placebo, HAC), where it
    looks and over how many samples or events; ``split``: F0/F2-style split regression, when made."""

    statistic: str
    value: float
    p_value: float
    p_placebo: float
    p_hac: float
    where: str
    n: int
    split: Any = None

    def to_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {"statistic": self.statistic, "value": self.value, "p_value": self.p_value,
                               "p_placebo": self.p_placebo, "p_hac": self.p_hac, "where": self.where,
                               "n": self.n}
        if self.split is not None:
            out["split"] = self.split
        return out

    @classmethod
    def from_json(cls, d: Mapping[str, Any]) -> FindingEvidence:
        return cls(statistic=d["statistic"], value=d["value"], p_value=d["p_value"], p_placebo=d["p_placebo"],
                   p_hac=d["p_hac"], where=d["where"], n=d["n"], split=d.get("split"))


@dataclass(frozen=True)
class LocoFold:
    """One leave-one-out fold: the held-out unit, the metric before/after, the gain, the estimate fitted
    without it, and the guard observables (metric name → [before, after])."""

    held_out: str
    before: float
    after: float
    gain: float
    estimate: dict[str, Any]
    guards: dict[str, tuple[float, float]]

    def to_json(self) -> dict[str, Any]:
        return {"held_out": self.held_out, "before": self.before, "after": self.after, "gain": self.gain,
                "estimate": self.estimate, "guards": {k: list(v) for k, v in self.guards.items()}}

    @classmethod
    def from_json(cls, d: Mapping[str, Any]) -> LocoFold:
        return cls(held_out=d["held_out"], before=d["before"], after=d["after"], gain=d["gain"],
                   estimate=dict(d["estimate"]), guards={k: (v[0], v[1]) for k, v in d["guards"].items()})


@dataclass(frozen=True)
class LocoSummary:
    """Leave-one-session (or cycle) out: mean gain, share of folds improved, the unit, the folds."""

    mean_gain: float
    share_improved: float
    by: str  # "session" or "cycle"
    folds: tuple[LocoFold, ...]

    def to_json(self) -> dict[str, Any]:
        return {"mean_gain": self.mean_gain, "share_improved": self.share_improved, "by": self.by,
                "folds": [f.to_json() for f in self.folds]}

    @classmethod
    def from_json(cls, d: Mapping[str, Any]) -> LocoSummary:
        return cls(mean_gain=d["mean_gain"], share_improved=d["share_improved"], by=d["by"],
                   folds=tuple(LocoFold.from_json(f) for f in d["folds"]))


@dataclass(frozen=True)
class FindingGain:
    """A mechanism's held-out gain on its metric (``metric_key``, SI): the extended model without it
    (``before``) and with it (``after``), the start model's value, the cycles, and the LOCO folds."""

    metric: str
    metric_key: str
    before: float | None
    after: float | None
    from_variant: float | None
    attribution: str
    held_out: tuple[str, ...]
    loco: LocoSummary

    def to_json(self) -> dict[str, Any]:
        return {"metric": self.metric, "metric_key": self.metric_key, "before": self.before,
                "after": self.after, "from_variant": self.from_variant, "attribution": self.attribution,
                "held_out": list(self.held_out), "loco": self.loco.to_json()}

    @classmethod
    def from_json(cls, d: Mapping[str, Any]) -> FindingGain:
        return cls(metric=d["metric"], metric_key=d["metric_key"], before=d["before"], after=d["after"],
                   from_variant=d["from_variant"], attribution=d["attribution"], held_out=tuple(d["held_out"]),
                   loco=LocoSummary.from_json(d["loco"]))


@dataclass(frozen=True)
class Finding:
    """An accepted mechanism: its id, kind and story, the screen's evidence, its parameters (the first
    is the schema's ``parameter``) and its held-out gain."""

    mechanism: str
    kind: str
    story: str
    evidence: FindingEvidence
    parameters: tuple[ParameterEstimate, ...]
    gain: FindingGain

    @property
    def parameter(self) -> ParameterEstimate:
        return self.parameters[0]

    def to_json(self) -> dict[str, Any]:
        plist = [p.to_json() for p in self.parameters]
        return {"mechanism": self.mechanism, "kind": self.kind, "story": self.story,
                "evidence": self.evidence.to_json(), "parameter": plist[0], "parameters": plist,
                "gain": self.gain.to_json()}

    @classmethod
    def from_json(cls, d: Mapping[str, Any]) -> Finding:
        return cls(mechanism=d["mechanism"], kind=d["kind"], story=d["story"],
                   evidence=FindingEvidence.from_json(d["evidence"]),
                   parameters=tuple(ParameterEstimate.from_json(p) for p in d["parameters"]),
                   gain=FindingGain.from_json(d["gain"]))


@dataclass(frozen=True)
class SessionOffset:
    """One session's CAN-vs-logger clock offset (``t_logger = t_can + offset_s``)."""

    session: str
    offset_s: float
    u_s: float
    method: str
    applied: bool

    def to_json(self) -> dict[str, Any]:
        return {"session": self.session, "offset_s": self.offset_s, "u_s": self.u_s, "method": self.method,
                "applied": self.applied}


@dataclass(frozen=True)
class SessionPower:
    """One session's mean logged logger supply power and its Newey–West standard error."""

    session: str
    power_w: float
    se_w: float

    def to_json(self) -> dict[str, Any]:
        return {"session": self.session, "power_w": self.power_w, "se_w": self.se_w}


def _session_from_json(d: Mapping[str, Any]) -> SessionOffset | SessionPower:
    if "offset_s" in d:
        return SessionOffset(session=d["session"], offset_s=d["offset_s"], u_s=d["u_s"], method=d["method"],
                             applied=d["applied"])
    return SessionPower(session=d["session"], power_w=d["power_w"], se_w=d["se_w"])


@dataclass(frozen=True)
class MeasurementEntry:
    """One measurement-chain quantity estimated against its stated value (in ``unit``), with the
    entry-specific details the schema carries when they exist."""

    id: str
    estimate: float | None
    stated: float | None
    ci: Interval | None
    significant: bool
    unit: str
    sessions: tuple[SessionOffset | SessionPower, ...] | None = None
    birge_ratio: float | None = None
    note: str | None = None
    n_points: int | None = None
    offset_kept: bool | None = None
    offset_test: str | None = None
    offset_kg_per_s: float | None = None
    offset_ci_kg_per_s: Interval | None = None

    def to_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {"id": self.id, "estimate": self.estimate, "stated": self.stated,
                               "ci": _list(self.ci), "significant": self.significant, "unit": self.unit}
        if self.sessions is not None:
            out["sessions"] = [s.to_json() for s in self.sessions]
        for k in ("birge_ratio", "note", "n_points", "offset_kept", "offset_test", "offset_kg_per_s"):
            if getattr(self, k) is not None:
                out[k] = getattr(self, k)
        if self.offset_ci_kg_per_s is not None:
            out["offset_ci_kg_per_s"] = _list(self.offset_ci_kg_per_s)
        return out

    @classmethod
    def from_json(cls, d: Mapping[str, Any]) -> MeasurementEntry:
        ss = d.get("sessions")
        return cls(id=d["id"], estimate=d["estimate"], stated=d["stated"], ci=_pair(d["ci"]),
                   significant=d["significant"], unit=d["unit"],
                   sessions=tuple(_session_from_json(s) for s in ss) if ss is not None else None,
                   birge_ratio=d.get("birge_ratio"), note=d.get("note"), n_points=d.get("n_points"),
                   offset_kept=d.get("offset_kept"), offset_test=d.get("offset_test"),
                   offset_kg_per_s=d.get("offset_kg_per_s"), offset_ci_kg_per_s=_pair(d.get("offset_ci_kg_per_s")))


@dataclass(frozen=True)
class Rejected:
    """A candidate left out, why, its last screen's statistics, its estimated change (``amplitude``,
    from ``stated``) with interval, and where the screen looked."""

    mechanism: str
    why: str
    statistic: float
    p_value: float
    p_placebo: float
    p_hac: float
    amplitude: dict[str, Any]  # parameter → change (structural: the other setting)
    amplitude_ci: dict[str, Interval]
    where: str
    stated: dict[str, Any]

    def to_json(self) -> dict[str, Any]:
        return {"mechanism": self.mechanism, "why": self.why, "statistic": self.statistic,
                "p_value": self.p_value, "p_placebo": self.p_placebo, "p_hac": self.p_hac,
                "amplitude": self.amplitude, "amplitude_ci": {k: list(v) for k, v in self.amplitude_ci.items()},
                "where": self.where, "stated": self.stated}

    @classmethod
    def from_json(cls, d: Mapping[str, Any]) -> Rejected:
        return cls(mechanism=d["mechanism"], why=d["why"], statistic=d["statistic"], p_value=d["p_value"],
                   p_placebo=d["p_placebo"], p_hac=d["p_hac"], amplitude=dict(d["amplitude"]),
                   amplitude_ci={k: (v[0], v[1]) for k, v in d["amplitude_ci"].items()}, where=d["where"],
                   stated=dict(d["stated"]))


@dataclass(frozen=True)
class Unexplained:
    """A condition where the residual of ``metric`` concentrates beyond its family's model-form
    allowance: mean residual (``size``, the metric's unit) with interval, Holm p-value, concentration
    (share of squared residual / share of time), time share, the statement."""

    metric: str
    condition: str
    family: str
    size: float
    size_ci: Interval
    allowance: float
    p_value_holm: float
    concentration: float
    time_share: float
    statement: str

    def to_json(self) -> dict[str, Any]:
        return {"metric": self.metric, "condition": self.condition, "family": self.family, "size": self.size,
                "size_ci": [self.size_ci[0], self.size_ci[1]], "allowance": self.allowance,
                "p_value_holm": self.p_value_holm, "concentration": self.concentration,
                "time_share": self.time_share, "statement": self.statement}

    @classmethod
    def from_json(cls, d: Mapping[str, Any]) -> Unexplained:
        lo, hi = d["size_ci"]
        return cls(metric=d["metric"], condition=d["condition"], family=d["family"], size=d["size"],
                   size_ci=(lo, hi), allowance=d["allowance"], p_value_holm=d["p_value_holm"],
                   concentration=d["concentration"], time_share=d["time_share"], statement=d["statement"])


@dataclass(frozen=True)
class MetricChange:
    """A held-out metric of the start model (``before``) and of the extended model (``after``), SI."""

    before: float
    after: float

    def to_json(self) -> dict[str, Any]:
        return {"before": self.before, "after": self.after}


@dataclass(frozen=True)
class Gain:
    """The overall held-out gain: the held-out cycles and, per metric name, before → after."""

    held_out: tuple[str, ...]
    metrics: dict[str, MetricChange]

    def to_json(self) -> dict[str, Any]:
        return {"held_out": list(self.held_out), "metrics": {k: v.to_json() for k, v in self.metrics.items()}}

    @classmethod
    def from_json(cls, d: Mapping[str, Any]) -> Gain:
        return cls(held_out=tuple(d["held_out"]),
                   metrics={k: MetricChange(before=v["before"], after=v["after"]) for k, v in d["metrics"].items()})
