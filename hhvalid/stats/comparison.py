"""How a model compares with a test: the ASME V&V 20 comparison and relative changes in percent.

V&V 20-2009: the comparison error ``E = S − D`` (simulation minus data) is read against the validation
uncertainty ``u_val = √(u_num² + u_input² + u_D²)`` (numerical, input and data uncertainty, taken as
independent). With the coverage factor k = 2 (≈ 95 %) the model error is *resolved* by the data when
``|E| > k·u_val``; otherwise it cannot be told from zero with these data. Everything in hhvalid that says
"resolved" asks :func:`is_resolved`, and every u_val is :func:`validation_u`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: coverage factor of the reported intervals (≈ 95 % for a normal error)
K_COVERAGE = 2.0


def validation_u(u_num: float, u_input: float, u_d: float) -> float:
    """u_val = √(u_num² + u_input² + u_D²), all in one unit."""
    return math.sqrt(u_d**2 + u_input**2 + u_num**2)  # this order: the JSON figures stay bit-identical


def is_resolved(e: float, u_val: float, k: float = K_COVERAGE) -> bool:
    """True when |E| > k·u_val: the data show a model error (False where E or u_val is not finite)."""
    return bool(np.isfinite(e) and np.isfinite(u_val) and abs(e) > k * u_val)


def relative_change_pct(value: float | np.ndarray, reference: float | np.ndarray) -> float | np.ndarray:
    """``100 · (value / reference − 1)`` [%]: a fuel-economy gain, or a model's relative error."""
    out = 100.0 * (np.asarray(value, float) / np.asarray(reference, float) - 1.0)
    return float(out) if np.ndim(out) == 0 else out


@dataclass(frozen=True)
class VV20:
    """One V&V 20 comparison: E = S − D with its validation uncertainty u_val and whether it is resolved.

    ``relative=False``: S, D and the u's in one unit, E = S − D in that unit. ``relative=True``: the u's
    in percent of D, and E = 100·(S/D − 1) [%] (a fuel economy's error, read against u_val in % of the
    test value). The validation tables compute E, u_val and "resolved" here and nowhere else.
    """

    s: float
    d: float
    u_num: float
    u_input: float
    u_d: float
    relative: bool = False

    @property
    def e(self) -> float:
        return float(relative_change_pct(self.s, self.d)) if self.relative else self.s - self.d

    @property
    def u_val(self) -> float:
        return validation_u(self.u_num, self.u_input, self.u_d)

    @property
    def resolved(self) -> bool:
        """True when |E| > k·u_val (k = 2): a model error is shown by the data."""
        return is_resolved(self.e, self.u_val)

    def to_json(self, scale: float = 1.0) -> dict[str, float | bool]:
        return {"E": self.e * scale, "u_val": self.u_val * scale, "u_num": self.u_num * scale,
                "u_input": self.u_input * scale, "u_D": self.u_d * scale,
                "E_over_u_val": self.e / self.u_val if self.u_val > 0 else float("inf"),
                "resolved": self.resolved}
