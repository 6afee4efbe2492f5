"""Backward-facing quasi-static model of the (hybrid) truck: one module per component.

Public API (docs/architecture.md "Model API"): :func:`simulate`, :func:`simulate_charge_sustaining`,
:func:`apply_variant`, :func:`stored_energy_j`, :class:`SimResult`.
"""

from hhvalid.model.accumulator import pressure_limits_pa, stored_energy_j
from hhvalid.model.charge import simulate_charge_sustaining
from hhvalid.model.engine import EngineMap
from hhvalid.model.simulate import SimResult, simulate
from hhvalid.model.variants import apply_variant, can_launch_hydraulically, variant_names

__all__ = ["EngineMap", "SimResult", "apply_variant", "can_launch_hydraulically", "pressure_limits_pa",
           "simulate", "simulate_charge_sustaining", "stored_energy_j", "variant_names"]
