"""Road load from the logged coasts for discovery: :mod:`hhvalid.validate.coastdown` over a discovery
model's cycles and their sessions (the vehicles as stated, sessions the model ignores left out).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from hhvalid.validate import coastdown
from hhvalid.validate.coastdown import CI_METHOD, PARAMETERS, RoadLoadId, SessionSpan

__all__ = ["CI_METHOD", "PARAMETERS", "RoadLoadId", "coast_force_rms_n", "identify_campaign", "session_spans"]


def _stated(model: Any) -> Any:
    return lambda c: model.vehicle_for(c, {})


def session_spans(model: Any, cycles: Sequence[Any]) -> list[SessionSpan]:
    """:func:`hhvalid.validate.coastdown.session_spans` of a discovery model's ``cycles``."""
    return coastdown.session_spans(model.prep, cycles, _stated(model), getattr(model, "ignored_sessions", {}))


def coast_force_rms_n(model: Any, cycles: Sequence[Any], f0_scale: float, f2_scale: float) -> float:
    """RMS [N] of the coast force residual (:func:`hhvalid.validate.coastdown.coast_force_rms_n`): the
    held-out metric of a road load decided from the coasts, where the road load acts alone."""
    return coastdown.coast_force_rms_n(cycles, _stated(model), session_spans(model, cycles), f0_scale, f2_scale)


def identify_campaign(model: Any, cycles: Sequence[Any]) -> RoadLoadId:
    """:func:`hhvalid.validate.coastdown.identify_prepared` over a discovery model's ``cycles``."""
    return coastdown.identify_prepared(model.prep, cycles, _stated(model), getattr(model, "ignored_sessions", {}))
