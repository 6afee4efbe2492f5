"""Measurement-chain results: CAN clock offset, CAN fuel gain/offset, datalogger power.

These are not model mechanisms: they come from ingest (the session :class:`ClockOffset`), the fuel fit
(:class:`FuelFit`) and the logged supply voltage × current. Each is reported with its estimate, the
stated value, a 95 % interval and whether it differs significantly from the stated value.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from scipy import stats as sps

from hhvalid.contracts import ClockOffset, FuelFit, SessionData
from hhvalid.discover.records import MeasurementEntry, SessionOffset, SessionPower
from hhvalid.stats.hac import hac_ols

Z95 = float(sps.norm.ppf(0.975))

#: Type-B relative standard uncertainty of a logged supply voltage and of a current clamp (1 σ):
#: ±0.1 % for a Dewesoft analog input on a voltage divider, ±1 % for a Hall-effect current clamp
#: (typical data-sheet accuracies), combined in quadrature for the power U·I.
LOGGER_U_REL = 0.001
LOGGER_I_REL = 0.01


def _entry(mid: str, estimate: float | None, stated: float | None, ci: tuple[float, float] | None,
           significant: bool, unit: str, **extra: Any) -> MeasurementEntry:
    return MeasurementEntry(id=mid, estimate=estimate, stated=stated, ci=(ci[0], ci[1]) if ci is not None else None,
                            significant=bool(significant), unit=unit, **extra)


def pooled_offset(offsets: Sequence[ClockOffset]) -> tuple[float, float, float]:
    """Inverse-variance pooled offset [s], its standard error [s] and the Birge ratio.

    When sessions scatter more than their stated uncertainties allow (Birge ratio > 1) the standard
    error is inflated by it, so one over-confident session cannot make the pooled value significant.
    """
    x = np.array([o.offset_s for o in offsets], dtype=float)
    u = np.array([o.u_s for o in offsets], dtype=float)
    ok = np.isfinite(x) & np.isfinite(u) & (u > 0)
    x, u = x[ok], u[ok]
    if x.size == 0:
        return float("nan"), float("nan"), float("nan")
    w = 1.0 / u**2
    mean = float(np.sum(w * x) / np.sum(w))
    se = float(1.0 / np.sqrt(np.sum(w)))
    birge = 1.0
    if x.size > 1:
        chi2 = float(np.sum(w * (x - mean) ** 2))
        birge = float(np.sqrt(chi2 / (x.size - 1)))
        se *= max(birge, 1.0)
    return mean, se, birge


def can_time_offset(sessions: Sequence[SessionData]) -> MeasurementEntry:
    """Pooled CAN-vs-logger clock offset (``t_logger = t_can + offset``) against the stated 0 s."""
    offs = [s.clock_offset for s in sessions if s.clock_offset is not None]
    per = tuple(SessionOffset(session=s.session_id, offset_s=s.clock_offset.offset_s, u_s=s.clock_offset.u_s,
                              method=s.clock_offset.method, applied=s.clock_offset.applied)
                for s in sessions if s.clock_offset is not None)
    mean, se, birge = pooled_offset(offs)
    if not np.isfinite(mean):
        return _entry("can_time_offset", None, 0.0, None, False, "s", sessions=per,
                      note="no session has a CAN clock offset estimate")
    ci = (mean - Z95 * se, mean + Z95 * se)
    return _entry("can_time_offset", mean, 0.0, ci, not (ci[0] <= 0.0 <= ci[1]), "s", sessions=per,
                  birge_ratio=birge, note="applied by ingest before every other stage")


def can_fuel_gain(fit: FuelFit | None) -> MeasurementEntry:
    """Slope of dispensed fuel on ∫CAN fuel (stated 1), with the offset the fit kept, if any."""
    if fit is None:
        return _entry("can_fuel_gain", None, 1.0, None, False, "-", note="no fuel fit (no fuel sheet points)")
    ci = fit.a_ci
    if not all(np.isfinite(ci)):
        t = float(sps.t.ppf(0.975, max(fit.dof, 1)))
        ci = (fit.a - t * fit.a_se, fit.a + t * fit.a_se)
    extra: dict[str, Any] = {"n_points": fit.n, "offset_kept": bool(fit.b_kept), "offset_test": fit.b_test}
    if fit.b_kept:
        extra["offset_kg_per_s"] = fit.b_kg_per_s
        extra["offset_ci_kg_per_s"] = (fit.b_ci[0], fit.b_ci[1])
    return _entry("can_fuel_gain", float(fit.a), 1.0, (float(ci[0]), float(ci[1])),
                  not (ci[0] <= 1.0 <= ci[1]), "-", note="absorbed by the fuel fit", **extra)


def logger_power(sessions: Sequence[SessionData], stated_w: float) -> MeasurementEntry:
    """Mean logged U·I over all sessions against the manifest's nominal power.

    Per session the mean and its Newey–West standard error (the supply current is autocorrelated);
    pooled as the mean of session means with the larger of the propagated and the between-session
    standard error; the sensors' Type-B uncertainty (:data:`LOGGER_U_REL`, :data:`LOGGER_I_REL`) is
    added in quadrature, as GUM prescribes for a systematic calibration error shared by all samples.
    """
    means: list[float] = []
    ses: list[float] = []
    per: list[SessionPower] = []
    for s in sessions:
        f = s.frame
        if "logger_voltage_v" not in f or "logger_current_a" not in f:
            continue
        p = (f["logger_voltage_v"].to_numpy(float) * f["logger_current_a"].to_numpy(float))
        p = p[np.isfinite(p)]
        if p.size < 10:
            continue
        step = max(1, p.size // 20000)  # HAC on ≤ 20 k samples: the mean's SE does not need more
        fit = hac_ols(p[::step], np.ones((p[::step].size, 1)))
        means.append(float(p.mean()))
        ses.append(float(fit.se[0]))
        per.append(SessionPower(session=s.session_id, power_w=float(p.mean()), se_w=float(fit.se[0])))
    if not means:
        return _entry("logger_power", None, float(stated_w), None, False, "W",
                      note="logger supply voltage and current are not logged; the manifest's value is used")
    m = float(np.mean(means))
    se_prop = float(np.sqrt(np.sum(np.square(ses)))) / len(ses)
    se_between = float(np.std(means, ddof=1) / np.sqrt(len(means))) if len(means) > 1 else 0.0
    u_cal = m * float(np.hypot(LOGGER_U_REL, LOGGER_I_REL))
    u = float(np.sqrt(max(se_prop, se_between) ** 2 + u_cal**2))
    ci = (m - Z95 * u, m + Z95 * u)
    return _entry("logger_power", m, float(stated_w), ci, not (ci[0] <= stated_w <= ci[1]), "W",
                  sessions=tuple(per), note="from logged U·I; the fuel stage corrects measured fuel with it")


def measurement_section(sessions: Sequence[SessionData], fuel_fit: FuelFit | None,
                        stated_logger_w: float) -> tuple[MeasurementEntry, ...]:
    """The three measurement-chain entries of ``findings.json``."""
    return (can_time_offset(sessions), can_fuel_gain(fuel_fit), logger_power(sessions, stated_logger_w))
