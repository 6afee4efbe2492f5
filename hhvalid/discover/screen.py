"""A signature screen's result (:class:`Screen`) and the signature windows shared by its users.

A leaf of discovery: the screens (:mod:`hhvalid.discover.signatures`, :mod:`hhvalid.discover.direct`),
the fits and the metrics read it; it imports nothing of discovery (the mechanism only as a type).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:  # the mechanisms import the screens: the type only
    from hhvalid.discover.mechanisms.base import Mechanism

N_PLACEBO = 999
SEA_PRE_S = 3.0   # baseline window before the response window
SEA_POST_S = 3.0  # response after the logged downshift (CAN gear and fuel-rate latency ≈ 0.3 s)
SEA_LEAD_S = 1.5  # response window opens before the logged shift: the model may shift up to ~1 s earlier
MIN_SHIFT_S = 30.0       # circular placebo shifts at least this far (longer than any residual memory)
GEAR_GUARD_S = 4.0       # placebo event times keep this far from any logged gear change
SPEED_BIN_M_PER_S = 2.0  # placebo matching: speed band width


@dataclass
class Screen:
    mechanism: str
    statistic_name: str
    statistic: float
    p_value: float
    where: str
    amplitude: dict[str, float] = field(default_factory=dict)      # parameter → linearised change
    amplitude_ci: dict[str, tuple[float, float]] = field(default_factory=dict)
    sign_ok: bool = False
    n: int = 0
    p_placebo: float = float("nan")
    p_hac: float = float("nan")
    note: str = ""
    evidence: dict[str, Any] = field(default_factory=dict)
    regressors: list[np.ndarray] = field(default_factory=list)     # per relevant cycle, for VIF
    residuals: list[np.ndarray] = field(default_factory=list)      # the residual they explain (NaN outside)
    cycle_keys: list[str] = field(default_factory=list)
    alternative: dict[str, Any] = field(default_factory=dict)      # structural: the other setting
    design: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)  # cycle → (y, X)
    start: dict[str, float] = field(default_factory=dict)          # parameter values screened at
    common: bool = False  # one change shared by all parameters (their split is not separable)

    def linearised_change(self, m: Mechanism, keys: Sequence[str]) -> dict[str, float] | None:
        """Gauss–Newton step (OLS of y on X) using only the cycles ``keys``: parameter → change."""
        parts = [self.design[k] for k in keys if k in self.design]
        if not parts:
            return None
        y = np.concatenate([p[0] for p in parts])
        x = np.vstack([p[1] for p in parts])
        beta, *_ = np.linalg.lstsq(x, y, rcond=None)
        if self.common:
            beta = np.full(len(m.parameters), beta[0])
        return {p: float(convert(b, self.start[p], st, lg))
                for p, b, st, lg in zip(m.parameters, beta, m.step, m.log)}

    @property
    def testable(self) -> bool:
        return bool(np.isfinite(self.p_value))


def convert(beta: float, value: float, step: float, log: bool) -> float:
    """Sensitivity-regression coefficient → parameter change (log parameters: multiplicative step)."""
    return value * (step ** beta - 1.0) if log else beta * step


def untestable(m: Mechanism, why: str) -> Screen:
    return Screen(m.id, "", float("nan"), float("nan"), m.where, note=why)
