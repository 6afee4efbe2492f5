"""The mechanism catalogue (docs/design.md §5): the public entry point of
:mod:`hhvalid.discover.mechanisms`, one module per mechanism (what it is, which vehicle parameter switches
it on, which residual shows it, where, and how it is tested, sized and judged) in one registry.

Kinds:

- ``event``: the residual responds around discrete events (downshifts) → superposed-epoch analysis,
  placebo = event times shuffled among non-event samples matched on speed band × gear.
- ``continuous``: a parameter with an amplitude → the model's own sensitivity to the parameter
  (``φ = ŝ(θ₀ + δ) − ŝ(θ₀)``, driven by the logs) regressed on the residual inside the mechanism's
  operating condition, Newey–West standard errors; placebo = circular shifts of φ (and its condition
  mask) against the residual within each cycle.
- ``structural``: a switch (gear strategy, clutched motoring) → its direct signature in the logs
  (gear trace, motoring while declutched) compared for the two settings, and the held-out gain.

``sign`` is the physical direction of the deviation the catalogue story describes (+1: the truck's
value is larger than the model's, −1 smaller, 0 either); a fitted change against it is rejected.
"""

from __future__ import annotations

from hhvalid.discover.mechanisms import CATALOGUE, Mechanism
from hhvalid.discover.mechanisms.base import Channel, Kind

__all__ = ["CATALOGUE", "MEASUREMENT_IDS", "Channel", "Kind", "Mechanism"]

MEASUREMENT_IDS = ("can_time_offset", "can_fuel_gain", "logger_power")
