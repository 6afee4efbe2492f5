"""Fuel per downshift measured at the logged downshifts, against the model's fuel in the same window.

The ECU's synchronisation fuel shows after each logged downshift (the engaged gear falls; timed at the
AMT's neutral onset, :meth:`hhvalid.discover.traces.CycleTrace.measured_downshifts`): injected in
neutral, reported by the CAN rate 0.1–0.35 s later as a 100 ms task sum (which keeps the integral), so
it lands in a short response window after the event (``RESPONSE_LEAD_S``, ``RESPONSE_POST_S``). In a
braking cascade the downshifts come ~2 s apart, so a one-sided window excess (response less the seconds
before, as the screen's superposed epochs) counts a neighbour's pulse in its response or its baseline:
on the independent plant it read 0.55–0.6 × the injected fuel. Here every logged downshift is a
unit-mass box on the response window, the boxes add where they overlap, and the fuel residual is
regressed on that pulse train; both are high-passed by one ``HIGH_PASS_S`` (8 s, a cascade's length)
moving average first, so the slow residual a shift carries (the engine's load through it, the model's own shift seconds away) does not
enter, and the coefficient is the mass per downshift.

The model is run **without its own downshift fuel** (``engine.downshift_fuel_g = 0``): its shifts come
at its own times and number (on the independent plant it makes ~30 shifts where the truck logs ~38, and
only 40–55 % of its per-shift fuel lands in the logged windows), so subtracting a model that carries a
per-shift fuel would remove a share that depends on how well the model's shift schedule matches, not on
the ECU. Against the pulse-free model the coefficient is the ECU's fuel per downshift itself, read at the
truck's own events.

Where the campaign has baseline sessions (the PTO disengaged: the engine alone) they give the estimate:
in hybrid sessions the DDPM's shift assist and braking regeneration act in the same windows and the
model's hydraulic controller places them differently (on the independent plant the hybrid windows read
~0.25 g per shift more than the baseline ones at the same ECU fuel), a second subsystem's form error in
the measurement of the first. Without baseline sessions the hybrid ones are used and that is said.

The interval is the regression's Newey–West (HAC) interval, autocovariances within each cycle (panel
HAC: cycles are not one series), 95 %, in quadrature with a method term: the high-pass does not
separate residual structure on the cascade's own scale from the pulses, so the estimate with a
half-length high-pass differs; that difference is taken as a rectangular half-width.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import ndimage, stats

from hhvalid import units
from hhvalid.stats.hac import hac_ols

#: the parameter this module identifies
PARAMETER = "engine.downshift_fuel_g"
#: fewer logged downshifts than this in the preferred configuration: use all
MIN_EVENTS = 20
#: [s] the response window around the logged neutral onset: the synchronisation fuel is injected while in
#: neutral (an AMT's 0.3–0.6 s), the CAN rate reports it 0.1–0.35 s later summed over 100 ms and held
#: for its 100 ms broadcast, so 1.0 s after the onset holds it; 0.25 s before it covers the logger's gear
#: sampling and a clock residual after ingest's offset correction
RESPONSE_LEAD_S = 0.25
RESPONSE_POST_S = 1.0
#: [s] the high-pass that takes the slow residual (the engine's load through the shift, the model's own
#: shift elsewhere) from both the residual and the pulse regressor: as long as a braking cascade (three or
#: four downshifts ~2 s apart), so a cascade's pulses are not read as a slow bump. On the independent
#: plant's clean campaigns (seeds 0–2) it reads the stated 0.30 g as 0.296–0.302 g; with 4 s, 0.36–0.38 g
HIGH_PASS_S = 8.0
#: [s] samples this close to a logged downshift enter the regression
NEAR_S = 4.0
#: the configuration where the engine acts alone around a shift (manifest ``configuration``)
ENGINE_ALONE = "baseline"
CI_METHOD = ("fuel per logged downshift: the high-passed fuel residual against the model without its own "
             f"downshift fuel, regressed on unit-mass pulses −{RESPONSE_LEAD_S:g}…+{RESPONSE_POST_S:g} s around "
             "each logged neutral onset (a cascade's pulses add), baseline sessions where logged (the engine "
             "alone); Newey–West interval within cycles ⊕ the high-pass length's method term (downshift_id)")


@dataclass(frozen=True)
class DownshiftId:
    """The fuel per downshift [g] with its 95 % interval and what it was read from."""

    fuel_g: float
    ci_g: tuple[float, float]
    n_events: int
    cycles: tuple[str, ...]
    configurations: tuple[str, ...]
    note: str = ""
    u_method_g: float = 0.0

    @property
    def usable(self) -> bool:
        return bool(np.isfinite(self.fuel_g) and np.all(np.isfinite(self.ci_g)))

    def to_json(self) -> dict[str, Any]:
        return {"fuel_g": self.fuel_g, "ci_g": list(self.ci_g), "n_events": self.n_events,
                "cycles": list(self.cycles), "configurations": list(self.configurations), "note": self.note,
                "u_method_g": self.u_method_g, "method": CI_METHOD}


def pulse_regressor(n: int, events: np.ndarray, dt_s: float, lead_s: float = RESPONSE_LEAD_S,
                    post_s: float = RESPONSE_POST_S) -> np.ndarray:
    """Σ over events of a unit-mass box [t − lead, t + post) [1/s]: the CAN fuel rate of 1 kg per event
    (its regression coefficient is the mass per event). Overlapping boxes add (a braking cascade)."""
    x = np.zeros(n)
    nl, npost = max(int(round(lead_s / dt_s)), 0), max(int(round(post_s / dt_s)), 1)
    width = (nl + npost) * dt_s
    for e in np.asarray(events, int):
        x[max(e - nl, 0):min(e + npost, n)] += 1.0 / width
    return x


def high_pass(x: np.ndarray, dt_s: float, window_s: float = HIGH_PASS_S) -> np.ndarray:
    """``x`` less its centred moving average over ``window_s`` (NaN stays NaN; the average skips it)."""
    x = np.asarray(x, float)
    ok = np.isfinite(x)
    w = max(int(round(window_s / dt_s)), 1)
    num = ndimage.uniform_filter1d(np.where(ok, x, 0.0), w, mode="nearest")
    den = ndimage.uniform_filter1d(ok.astype(float), w, mode="nearest")
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(ok & (den > 0), x - num / den, np.nan)


def event_design(residual_kg_per_s: np.ndarray, events: np.ndarray, dt_s: float,
                 high_pass_s: float = HIGH_PASS_S) -> tuple[np.ndarray, np.ndarray]:
    """(high-passed residual [kg/s], high-passed pulse regressor [1/s]) on the samples within ``NEAR_S``
    of an event: one filter on both, so the regression of one on the other is unbiased for the mass per
    event whatever slow residual the shift carries."""
    n = np.asarray(residual_kg_per_s).size
    y = high_pass(residual_kg_per_s, dt_s, high_pass_s)
    x = high_pass(pulse_regressor(n, events, dt_s), dt_s, high_pass_s)
    near = np.zeros(n, bool)
    k = int(round(NEAR_S / dt_s))
    for e in np.asarray(events, int):
        near[max(e - k, 0):min(e + k + 1, n)] = True
    m = near & np.isfinite(y) & np.isfinite(x)
    return y[m], x[m]


def regression_interval(designs: Sequence[tuple[np.ndarray, np.ndarray]], level: float = 0.95
                        ) -> tuple[float, tuple[float, float]]:
    """Mass per event [kg] and its interval: least squares of the high-passed residual on the high-passed
    pulse regressor, Newey–West within each cycle (panel HAC: cycles are not one series)."""
    designs = [d for d in designs if d[0].size]
    nan = (float("nan"), (float("nan"), float("nan")))
    if not designs:
        return nan
    y = np.concatenate([d[0] for d in designs])
    x = np.concatenate([d[1] for d in designs])
    if y.size < 10 or not np.any(x != 0):
        return nan
    groups = np.concatenate([np.full(d[0].size, i) for i, d in enumerate(designs)])
    fit = hac_ols(y, x[:, None], groups=groups)
    ci = fit.ci(level)[0]
    return float(fit.beta[0]), (float(ci[0]), float(ci[1]))


def identify(model: Any, cycles: Sequence[Any], overrides: dict[str, Any] | None = None) -> DownshiftId:
    """The fuel per downshift over ``cycles`` (module docstring) with the model under ``overrides`` (its
    own downshift fuel set to zero)."""
    ov = {**(overrides or {}), PARAMETER: 0.0}
    designs: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    short: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    n_ev: dict[str, int] = {}
    for c in cycles:
        tr = model.trace(c, ov)
        ev = tr.measured_downshifts()
        n_ev[c.key] = int(ev.size)
        if ev.size:
            designs[c.key] = event_design(tr.fuel_residual(), ev, tr.dt_s)
            short[c.key] = event_design(tr.fuel_residual(), ev, tr.dt_s, 0.5 * HIGH_PASS_S)
    alone = [c for c in cycles if c.configuration == ENGINE_ALONE]
    n_alone = sum(n_ev[c.key] for c in alone)
    use = alone if n_alone >= MIN_EVENTS else list(cycles)
    note = ("baseline sessions: the engine alone" if use is alone else
            f"{n_alone} logged downshifts in baseline sessions (< {MIN_EVENTS}): all sessions used, the DDPM "
            "acts in the same windows")
    mean, (lo, hi) = regression_interval([designs[c.key] for c in use if c.key in designs])
    # the slow residual's separation from the pulses is not unique: the half-length high-pass's estimate
    # differs by what the residual holds on the cascade's own scale; that difference is a rectangular
    # half-width of method uncertainty, in quadrature with the regression's
    alt, _ = regression_interval([short[c.key] for c in use if c.key in short])
    u_method = abs(alt - mean) / np.sqrt(3.0) if np.isfinite(alt) else 0.0
    half = float(np.hypot(0.5 * (hi - lo), 1.96 * u_method))
    g = 1.0 / units.G
    return DownshiftId(mean * g, ((mean - half) * g, (mean + half) * g), sum(n_ev[c.key] for c in use),
                       tuple(c.key for c in use), tuple(sorted({c.configuration for c in use})), note,
                       u_method_g=u_method * g)


#: the held-out metric where the mechanism acts (findings.json gain.metric)
METRIC = ("post_shift_fuel_rms_kg_per_s (high-passed fuel residual within ±4 s of each logged downshift, the "
          "model's per-shift fuel placed at the logged downshifts)")


def post_shift_rms(model: Any, cycle: Any, fuel_g: float, overrides: dict[str, Any] | None = None) -> float:
    """The held-out metric on one cycle [kg/s]: RMS of ``y − m·x`` near its logged downshifts, with ``y``
    the high-passed residual against the model without its own downshift fuel, ``x`` the high-passed
    unit pulses at the logged downshifts and ``m`` = ``fuel_g`` per downshift (:data:`METRIC`). Placing
    the per-shift fuel at the truck's own events rather than the model's keeps the metric on the
    mechanism (the model's shift schedule is another one's). NaN without logged downshifts."""
    tr = model.trace(cycle, {**(overrides or {}), PARAMETER: 0.0})
    ev = tr.measured_downshifts()
    if ev.size == 0:
        return float("nan")
    y, x = event_design(tr.fuel_residual(), ev, tr.dt_s)
    if y.size < 10:
        return float("nan")
    e = y - fuel_g * units.G * x
    return float(np.sqrt(np.mean(e**2)))


@dataclass(frozen=True)
class DownshiftTest:
    """The signature test: the per-shift fuel's change from the stated value [g] (its HAC interval and
    p-value) and its placebo p-value (the same regression at matched non-shift times)."""

    change_g: float
    ci_g: tuple[float, float]
    p_hac: float
    p_placebo: float
    n_events: int
    placebo_q_g: tuple[float, float, float]
    cycles: tuple[str, ...]
    note: str = ""


def _coefficient(y: np.ndarray, x: np.ndarray) -> float:
    sxx = float(np.dot(x, x))
    return float(np.dot(x, y) / sxx) if sxx > 0 else float("nan")


def stated_value_test(model: Any, cycles: Sequence[Any], overrides: dict[str, Any], placebo_draws: Any,
                n_placebo: int) -> DownshiftTest:
    """Does the stated per-shift fuel θ₀ (``overrides``' or the vehicle's) explain the fuel at the logged
    downshifts? The residual against the model without its own downshift fuel, less θ₀ at the logged
    downshifts, regressed on the pulses there (:func:`identify`'s regression, its configurations): the
    coefficient is θ̂ − θ₀ with its HAC p-value. ``placebo_draws(trace, events, n)`` gives per cycle an
    (n, events) array of matched non-shift sample indices; the same regression at those times gives the
    placebo distribution of the coefficient."""
    theta0 = float(model.value(PARAMETER, overrides))
    ident = identify(model, cycles, overrides)
    use = [c for c in cycles if c.key in ident.cycles]
    ov = {**overrides, PARAMETER: 0.0}
    designs, pl = [], []
    for c in use:
        tr = model.trace(c, ov)
        ev = tr.measured_downshifts()
        if ev.size == 0:
            continue
        y, x = event_design(tr.fuel_residual(), ev, tr.dt_s)
        designs.append((y - theta0 * units.G * x, x))
        if n_placebo:
            r0 = tr.fuel_residual() - theta0 * units.G * pulse_regressor(tr.time_s.size, ev, tr.dt_s)
            pl.append((r0, tr.dt_s, placebo_draws(tr, ev, n_placebo)))
    c_hat, (lo, hi) = regression_interval(designs)
    nan3 = (float("nan"),) * 3
    if not np.isfinite(c_hat):
        return DownshiftTest(float("nan"), (float("nan"), float("nan")), float("nan"), float("nan"),
                             ident.n_events, nan3, ident.cycles, "no logged downshift with a full window")
    se = (hi - lo) / (2 * 1.96)
    p_hac = float(2 * stats.norm.sf(abs(c_hat) / se)) if se > 0 else float("nan")
    p_pl, q = float("nan"), nan3
    if pl:
        draws = np.empty(n_placebo)
        for k in range(n_placebo):
            num = den = 0.0
            for r0, dt, d in pl:
                if d.shape[0] <= k:
                    continue
                y, x = event_design(r0, d[k], dt)
                num, den = num + float(np.dot(x, y)), den + float(np.dot(x, x))
            draws[k] = num / den if den > 0 else np.nan
        draws = draws[np.isfinite(draws)]
        if draws.size:
            p_pl = float((1 + np.sum(np.abs(draws) >= abs(c_hat))) / (1 + draws.size))
            q = tuple(float(v) / units.G for v in np.quantile(draws, [0.025, 0.5, 0.975]))  # type: ignore[assignment]
    g = 1.0 / units.G
    return DownshiftTest(c_hat * g, (lo * g, hi * g), p_hac, p_pl, ident.n_events, q, ident.cycles, ident.note)
