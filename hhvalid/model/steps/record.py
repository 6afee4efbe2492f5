"""The record every step reads: the typed parameter record, the vehicle's tables and the loop's arrays.

A numba structref, a reference to one struct made once per run inside the compiled core: a step
receives one pointer however many fields it reads. With the steps compiled ``forceinline`` (LLVM's
``alwaysinline``, applied after numba pruned the reference counting inside each step) handing the
record to a step costs no call, no copy of the 53 parameters and no reference counting of its arrays.
(A NamedTuple of the same fields runs the loop 2.3× slower: each call would copy and count all of it.)

Fields (``FIELDS``): ``prm`` (:class:`hhvalid.model.core.CoreParams`); the tables ``ratios`` (total ratio
per gear), ``sg``/``tg``/``fg`` (engine map speed and torque grids [rad/s, N·m], fuel grid [kg/s]),
``full_load`` and ``motoring`` (curves over ``sg`` [N·m]), ``coeffs`` (DDPM loss coefficients,
:data:`hhvalid.model.ddpm.COEFF_NAMES`), the shift lines ``shift_t``/``shift_down``/``shift_up`` (engine
torque → driving down/up-shift speeds; empty = the fixed speeds of ``prm``); the limits step's
``omega_in`` (input speed per gear, scratch) and ``up_g``/``down_g`` (driving shift speeds per gear,
kept while braking); the integrate step's ``out``, ``state`` and ``tot``
(:data:`hhvalid.model.steps.integrate.OUT_NAMES`, p/T/V_gas per sample,
:data:`~hhvalid.model.steps.integrate.TOTAL_NAMES`).
"""

from __future__ import annotations

from types import SimpleNamespace

from numba import config
from numba.core import types
from numba.experimental import structref

FIELDS = ("prm", "ratios", "sg", "tg", "fg", "full_load", "motoring", "coeffs", "shift_t", "shift_down",
          "shift_up", "omega_in", "up_g", "down_g", "out", "state", "tot")


@structref.register
class CoreRecordType(types.StructRef):
    """numba type of :class:`CoreRecord`."""

    def preprocess_fields(self, fields):
        return tuple((name, types.unliteral(typ)) for name, typ in fields)


class CoreRecord(structref.StructRefProxy):
    """The record of one run (module docstring), made inside the compiled core with the ``FIELDS`` in
    order."""

    def __new__(cls, *values):
        if config.DISABLE_JIT:
            # the pure-Python run (NUMBA_DISABLE_JIT=1: debugging, coverage) has no structref machinery
            return SimpleNamespace(**dict(zip(FIELDS, values, strict=True)))
        return structref.StructRefProxy.__new__(cls, *values)


structref.define_proxy(CoreRecord, CoreRecordType, list(FIELDS))
