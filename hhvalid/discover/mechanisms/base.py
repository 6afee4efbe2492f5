"""The mechanism as an object: what it is (the catalogue's data) and how discovery tests, sizes and
judges it (the hooks). Each catalogue mechanism is one module of this package that overrides only what
differs from the defaults of its kind:

- ``event``: superposed epochs of the fuel-rate residual around logged events, sized by the dispensed-fuel
  balance (:func:`hhvalid.discover.signatures.screen_downshift`, :func:`hhvalid.discover.fitting.event_estimate`);
- ``continuous``: the model's sensitivity regressed on the residual inside :meth:`Mechanism.where_mask`
  (:func:`hhvalid.discover.signatures.screen_continuous`), fitted by trace least squares
  (:func:`hhvalid.discover.fitting.fit_mechanisms`) or, for a ``direct_estimator``, by its screen;
- ``structural``: a switch judged by its direct signature in the logs (:meth:`Mechanism.agreement`).

``sign`` is the physical direction of the deviation the catalogue story describes (+1: the truck's
value is larger than the model's, −1 smaller, 0 either); a fitted change against it is rejected.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from hhvalid.discover import fitting
from hhvalid.discover import signatures as sig
from hhvalid.discover.runner import METRIC_NAMES, CampaignModel
from hhvalid.discover.screen import Screen
from hhvalid.discover.traces import CycleTrace
from hhvalid.vehicle import Vehicle

Kind = Literal["event", "continuous", "structural"]
Channel = Literal["fuel", "pressure", "pm_torque", "gear", "pv", "sea", "declutched_motoring"]
#: physical search bounds of one parameter around the model's value
Bound = Callable[[float], tuple[float, float]]
#: per-cycle direct signature of a structural switch: agree(alternative) − agree(current) per sample, whether
#: the two settings' models differ on the cycle, and per-episode means (None: judged over moving time)
Agreement = tuple[np.ndarray, bool, np.ndarray | None]
#: a parameter identified from the logs alone: (value, 95 % interval, interval method)
Logged = tuple[float, tuple[float, float], str]

#: the interval method of a continuous mechanism sized by trace least squares
SENSITIVITY_INTERVAL = "Newey–West sensitivity regression ∪ Student t over cycles"


@dataclass(frozen=True)
class Mechanism:
    id: str
    kind: Kind
    parameters: tuple[str, ...]
    channel: Channel
    sign: int
    story: str
    where: str
    configurations: tuple[str, ...] = ("baseline", "hybrid")
    #: continuous: relative (log) or absolute sensitivity step per parameter
    step: tuple[float, ...] = ()
    log: tuple[bool, ...] = ()
    needs: tuple[str, ...] = ()
    #: physical search bounds, one rule per parameter (structural switches have none)
    bound_rules: tuple[Bound, ...] = ()
    #: the rig effect (:data:`hhvalid.rig.effects.EFFECTS` id) that hides this mechanism in a campaign
    rig_effect: str = ""
    #: the held-out metric where the mechanism acts (``where:<id>``); None: its channel's cycle metric
    held_out_metric: str | None = None
    #: how the reported 95 % interval is made (findings.json ``ci_method``)
    interval_method: str = SENSITIVITY_INTERVAL
    #: the interval method when :meth:`refine` gave its own interval
    refined_interval_method: str | None = None
    #: the signature is the sag *within* each condition window (referenced to the window's start)
    windowed: bool = False
    #: parameters whose split the runs may not separate: tested and fitted as one common scale unless
    #: the split regression separates them (:func:`hhvalid.discover.signatures.screen_continuous`)
    common_scale: bool = False
    #: a circular-shift placebo can fail on this regressor (not for one ∝ 1 over the whole drive)
    placebo: bool = True
    #: sized by its signature's own estimator rather than trace least squares
    direct_estimator: bool = False
    #: identified from the logs alone (not the closed loop's sensitivity): no trajectory-fudge guard
    logged_inputs: bool = False
    #: estimate and reported interval from the logged-input accumulator identification (accumulator_id)
    accumulator_identified: bool = False
    #: a load inferred from fuel through the engine's marginal (Willans) efficiency
    via_marginal_efficiency: bool = False

    # -- what it is ---------------------------------------------------------------------------------

    def bounds(self, vehicle: Vehicle) -> list[tuple[float, float]]:
        """Physical search bounds of each parameter around the model's value."""
        return [rule(float(vehicle.get(p))) for p, rule in zip(self.parameters, self.bound_rules, strict=True)]

    def perturbed(self, vehicle: Vehicle, scale: float = 1.0) -> dict[str, Any]:
        """Overrides moving each parameter by its sensitivity step (× ``scale``)."""
        out: dict[str, Any] = {}
        for p, s, lg in zip(self.parameters, self.step, self.log):
            v = float(vehicle.get(p))
            out[p] = v * float(s) ** scale if lg else v + s * scale
        return out

    @property
    def metric_key(self) -> str:
        """Key of the held-out metric (findings.json ``metrics``)."""
        return f"where:{self.id}" if self.held_out_metric else self.channel

    def metric_definition(self, key: str) -> str:
        """The definition of a held-out metric key (this mechanism's own, or a channel's)."""
        return self.held_out_metric if self.held_out_metric and key == self.metric_key else METRIC_NAMES[key]

    # -- where it acts ------------------------------------------------------------------------------

    def where_mask(self, tr: CycleTrace, vehicle: Any, phi: np.ndarray) -> np.ndarray:
        """The operating condition (from the logs) in which the mechanism is tested."""
        return np.ones(tr.time_s.size, bool)

    def metric_mask(self, tr: CycleTrace, vehicle: Any) -> np.ndarray | None:
        """Samples of the held-out metric where it acts (None: too few); the tested condition by default."""
        return self.where_mask(tr, vehicle, np.zeros(tr.time_s.size))

    def where_metric(self, model: CampaignModel, tr: CycleTrace, cycle: Any, overrides: dict[str, Any],
                     vehicle: Any) -> float:
        """The held-out metric where it acts on one cycle's trace under ``overrides``."""
        return sig.where_metric(self, tr, vehicle)

    def held_out_pairs(self, model: CampaignModel, overrides: dict[str, Any], est: dict[str, Any],
                       cycles: Sequence[Any]) -> list[tuple[float, float]] | None:
        """A held-out metric that compares estimates rather than traces: per held-out cycle (before,
        after) for the model under ``overrides`` against the estimate ``est``; None (default): the
        metric is a trace metric (:attr:`metric_key`)."""
        return None

    # -- screen -------------------------------------------------------------------------------------

    def regressors(self, x: np.ndarray, tr: CycleTrace, vehicle: Any) -> np.ndarray:
        """The sensitivity regressors as regressed (e.g. rescaled to the logged state)."""
        return x

    def alternative_value(self, current: Any) -> Any:
        """Structural: the other setting of the switch."""
        return not bool(current)

    def agreement(self, model: CampaignModel, cycle: Any, base: CycleTrace, other: CycleTrace,
                  overrides: dict[str, Any]) -> Agreement | None:
        """Structural: the direct signature on one cycle (None: the logs lack its signals)."""
        raise NotImplementedError(f"structural mechanism {self.id} defines no direct signature")

    def screen(self, model: CampaignModel, overrides: dict[str, Any], cycles: Sequence[Any],
               rng: np.random.Generator) -> Screen:
        """The signature test on ``cycles`` (non-empty) under the model with ``overrides``."""
        if self.kind == "event":
            return sig.screen_downshift(self, model.traces(overrides, cycles), rng)
        if self.kind == "structural":
            return sig.screen_structural(self, model, overrides, cycles)
        return sig.screen_continuous(self, model, overrides, cycles, rng)

    # -- estimate and interval ----------------------------------------------------------------------

    def estimate(self, model: CampaignModel, overrides: dict[str, Any], cycles: Sequence[Any],
                 max_nfev: int = 15) -> dict[str, float] | None:
        """Parameter values fitted on ``cycles`` (:func:`hhvalid.discover.fitting.estimate`)."""
        if self.direct_estimator:  # the signature's own estimate
            s0 = sig.screen(self, model, overrides, cycles, np.random.default_rng(0))
            if not s0.amplitude:
                return None
            return {p: float(model.value(p, overrides)) + s0.amplitude[p] for p in self.parameters}
        if self.kind == "event":
            return fitting.event_estimate(model, self, overrides, cycles)
        fit = fitting.fit_mechanisms(model, [self], overrides, cycles, max_nfev=max_nfev)
        return None if fit is None else {p: fit.values[p] for p in self.parameters}

    def refine(self, model: CampaignModel, overrides: dict[str, Any], cycles: Sequence[Any],
               est: dict[str, float]) -> tuple[dict[str, float], dict[str, tuple[float, float]]]:
        """A direct estimate refined by a second method: (estimate, its own interval or {})."""
        return est, {}

    def own_interval(self, model: CampaignModel, overrides: dict[str, Any], cycles: Sequence[Any]
                     ) -> dict[str, tuple[float, float]] | None:
        """The 95 % interval from the mechanism's own estimator (None: discovery's generic interval)."""
        return None

    def interval_route(self, model: CampaignModel, cycles: Sequence[Any]) -> str | None:
        """The identification route whose own model-form allowance judges the reported interval
        (:func:`hhvalid.discover.acceptance.route_key`), or None: the parameter's general allowance."""
        return None

    def logged_identification(self, model: CampaignModel, cycles: Sequence[Any]
                              ) -> tuple[dict[str, Logged], str | None]:
        """Parameters identified from the logs alone, apart from the closed loop, and (when the logs could
        not identify them) why the closed-loop estimate is kept."""
        return {}, None
