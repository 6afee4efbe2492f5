"""The record of arrays every step reads: the vehicle's tables and the loop's own arrays.

A numba structref, a reference to one struct made once per run inside the compiled core: a step
receives one pointer however many arrays it reads. The steps are compiled ``forceinline`` (LLVM's
``alwaysinline``, applied after numba pruned the reference counting inside each step), so handing them
the record costs no call and no reference counting of its arrays; the typed parameter record
(:class:`hhvalid.model.core.CoreParams`, floats only) goes beside it by value, where the compiler keeps
its fields in registers. (Measured on the JE05-midtown stand-in: a NamedTuple holding the same arrays
ran the loop 2.3× slower, the parameters inside the structref 4-13 % slower by variant, all bit-identical.)

Fields (``FIELDS``): the tables ``ratios`` (total ratio per gear), ``sg``/``tg``/``fg`` (engine map
speed and torque grids [rad/s, N·m], fuel grid [kg/s]), ``full_load`` and ``motoring`` (curves over
``sg`` [N·m]), ``coeffs`` (DDPM loss coefficients, :data:`hhvalid.model.ddpm.COEFF_NAMES`), the shift
lines ``shift_t``/``shift_down``/``shift_up`` (engine torque → driving down/up-shift speeds; empty = the
fixed speeds of the parameter record); the limits step's ``omega_in`` (input speed per gear, scratch)
and ``up_g``/``down_g`` (driving shift speeds per gear, kept while braking); the integrate step's
``out``, ``state`` and ``tot`` (:data:`hhvalid.model.steps.integrate.OUT_NAMES`, p/T/V_gas per sample,
:data:`~hhvalid.model.steps.integrate.TOTAL_NAMES`).
"""

from __future__ import annotations

from types import SimpleNamespace

from numba import config
from numba.core import types
from numba.experimental import structref

FIELDS = ("ratios", "sg", "tg", "fg", "full_load", "motoring", "coeffs", "shift_t", "shift_down",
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
        if getattr(config, "DISABLE_JIT", False):  # numba sets its config names at run time
            # the pure-Python run (NUMBA_DISABLE_JIT=1: debugging, coverage) has no structref machinery
            return SimpleNamespace(**dict(zip(FIELDS, values, strict=True)))
        return structref.StructRefProxy.__new__(cls, *values)


structref.define_proxy(CoreRecord, CoreRecordType, list(FIELDS))
