"""The catalogue of model mechanisms (docs/design.md §5): one module per mechanism, one registry.

Each module builds its :class:`~hhvalid.discover.mechanisms.base.Mechanism` as ``MECHANISM``
(parameters, bounds, where it acts, screen, estimate, interval method, held-out metric, the rig effect
that hides it); :data:`MODULES` registers them in the catalogue's order, the order discovery screens
them in (:func:`~hhvalid.discover.mechanisms.registry.register` refuses a second mechanism with an id).
"""

from __future__ import annotations

from hhvalid.discover.mechanisms import (
    accumulator_heat_loss,
    clutched_motoring,
    downshift_fuelling,
    gear_strategy,
    idle_fuel_offset,
    precharge_loss,
    pto_torque_limit,
    pump_leakage,
    road_load_error,
)
from hhvalid.discover.mechanisms.base import Mechanism
from hhvalid.discover.mechanisms.registry import REGISTRY, register, where_metric_definitions

__all__ = ["CATALOGUE", "MODULES", "REGISTRY", "Mechanism", "register", "where_metric_definitions"]

#: the mechanism modules, in the catalogue's order (a new mechanism: its module, then its place here)
MODULES = (downshift_fuelling, gear_strategy, clutched_motoring, accumulator_heat_loss, road_load_error,
           pto_torque_limit, precharge_loss, pump_leakage, idle_fuel_offset)
for _module in MODULES:
    register(_module.MECHANISM)

#: mechanism id → mechanism, in the catalogue's order
CATALOGUE = REGISTRY
