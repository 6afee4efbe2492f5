"""The one registry of catalogue mechanisms: each mechanism module registers its object on import."""

from __future__ import annotations

from hhvalid.discover.mechanisms.base import Mechanism
from hhvalid.errors import HhvalidError

#: mechanism id → mechanism, in registration order (the order discovery screens them in)
REGISTRY: dict[str, Mechanism] = {}

#: the order findings.json lists the where-the-mechanism-acts metrics in (the order they were introduced,
#: kept so successive findings.json files compare line by line); a mechanism not listed follows in
#: registry order
METRIC_ORDER = ("idle_fuel_offset", "road_load_error", "accumulator_heat_loss", "pump_leakage", "pto_torque_limit")


def register(mechanism: Mechanism, registry: dict[str, Mechanism] | None = None) -> Mechanism:
    """Add ``mechanism`` to the registry (default :data:`REGISTRY`); a second one with its id is refused."""
    reg = REGISTRY if registry is None else registry
    if mechanism.id in reg:
        raise HhvalidError(f"mechanism {mechanism.id!r} is registered twice", field="id",
                           hint="give the new mechanism its own id, or edit the existing module")
    reg[mechanism.id] = mechanism
    return mechanism


def where_metric_definitions(registry: dict[str, Mechanism] | None = None) -> dict[str, str]:
    """``where:<id>`` → definition of every registered mechanism's held-out metric where it acts."""
    reg = REGISTRY if registry is None else registry
    order = [i for i in METRIC_ORDER if i in reg] + [i for i in reg if i not in METRIC_ORDER]
    return {reg[i].metric_key: str(reg[i].held_out_metric) for i in order if reg[i].held_out_metric}
