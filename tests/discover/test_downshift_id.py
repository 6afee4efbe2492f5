"""Fuel per downshift from the logged downshifts (hhvalid.discover.downshift_id)."""

from __future__ import annotations

import numpy as np
import pytest

from hhvalid.discover import downshift_id as did

DT_S = 0.1


def _series(mass_kg: float, rng: np.random.Generator, n_cascades: int = 40, background: bool = True
            ) -> tuple[np.ndarray, list[int]]:
    """A fuel residual [kg/s] with braking cascades of three downshifts 2 s apart; each downshift's fuel
    arrives 0.2–0.5 s after the logged neutral onset, spread over 0.4 s (the CAN rate's delay and task
    sum); a slow residual through each cascade (the engine's load through the shifts) and white noise.
    Residual structure on the cascade's own scale (a few seconds) is not separated from the pulses: the
    high-pass is a cascade long (downshift_id.HIGH_PASS_S)."""
    n = int(n_cascades * 30.0 / DT_S)
    r = rng.normal(0.0, 2e-4, n)
    t = np.arange(n) * DT_S
    events: list[int] = []
    for k in range(n_cascades):
        t0 = 10.0 + 30.0 * k
        if background:  # the braking approach's load: a bump of σ = 4 s (≈ 10 s long), larger than the pulses
            r += 4e-4 * np.exp(-0.5 * ((t - t0 - 2.0) / 4.0) ** 2)
        for j in range(3):
            te = t0 + 2.0 * j
            events.append(int(round(te / DT_S)))
            delay = rng.uniform(0.2, 0.5)
            sel = (t >= te + delay) & (t < te + delay + 0.4)
            r[sel] += mass_kg / 0.4
    return r, events


class _Trace:
    def __init__(self, r: np.ndarray, ev: list[int]) -> None:
        self._r, self._ev, self.dt_s = r, np.array(ev), DT_S
        self.time_s = np.arange(r.size) * DT_S

    def measured_downshifts(self) -> np.ndarray:
        return self._ev

    def fuel_residual(self) -> np.ndarray:
        return self._r


class _Cycle:
    def __init__(self, key: str, configuration: str) -> None:
        self.key, self.configuration = key, configuration


class _Model:
    """Cycles' residual traces by key (the model's own downshift fuel is taken out by the caller)."""

    def __init__(self, traces: dict[str, _Trace]) -> None:
        self.traces = traces
        self.overrides: list[dict] = []

    def trace(self, c: _Cycle, overrides: dict) -> _Trace:
        self.overrides.append(overrides)
        return self.traces[c.key]


@pytest.mark.parametrize("mass_g", [0.0, 0.5, 1.2])
def test_the_regression_reads_the_mass_per_downshift_through_cascades_and_slow_residuals(mass_g):
    rng = np.random.default_rng(7)
    r, ev = _series(mass_g * 1e-3, rng)
    model = _Model({"baseline-1#1": _Trace(r, ev)})
    res = did.identify(model, [_Cycle("baseline-1#1", "baseline")])
    assert res.ci_g[0] <= mass_g <= res.ci_g[1], res
    # 120 events, 2e-4 kg/s white noise, each pulse's random 0.2–0.5 s delay (scatter growing with the
    # mass) and the braking approach's bump, part of which the high-pass lets through (the method term):
    # the 95 % interval stays within a quarter gram
    assert res.ci_g[1] - res.ci_g[0] < 0.25
    # the statistical part alone is narrower: the method term is what carries the bump
    mean, (lo, hi) = did.regression_interval([did.event_design(r, np.array(ev), DT_S)])
    assert hi - lo < (res.ci_g[1] - res.ci_g[0]) * 1e-3 and res.u_method_g > 0.0


def test_a_one_sided_window_excess_miscounts_a_cascade_neighbours_pulse():
    # the reason for the regression: the screen's excess (response −1.5…+3 s less the 3 s before) takes
    # the next shift's pulse of a cascade 2 s later into its response and the previous one into its
    # baseline; the regression counts each pulse once
    from hhvalid.discover.stats import excess_kernel

    rng = np.random.default_rng(8)
    r, ev = _series(1e-3, rng, background=False)
    sea = float(np.nanmean(excess_kernel(r, DT_S, 3.0, 3.0, 1.5)[ev]))
    mean, _ = did.regression_interval([did.event_design(r, np.array(ev), DT_S)])
    assert abs(sea - 1e-3) > 0.2e-3 and mean == pytest.approx(1e-3, rel=0.05)


def test_pulse_regressor_has_unit_mass_per_event_and_overlaps_add():
    x = did.pulse_regressor(200, np.array([50, 55]), DT_S)
    assert np.sum(x) * DT_S == pytest.approx(2.0)
    width_s = (round(did.RESPONSE_LEAD_S / DT_S) + round(did.RESPONSE_POST_S / DT_S)) * DT_S  # whole samples
    assert x.max() == pytest.approx(2.0 / width_s)


def test_no_events_no_estimate():
    mean, ci = did.regression_interval([])
    assert np.isnan(mean) and np.isnan(ci[0])


def test_identify_reads_baseline_sessions_against_the_model_without_its_downshift_fuel():
    # baseline cycles carry 0.8 g per shift, hybrid ones a DDPM artefact of −0.4 g in the same windows
    rng = np.random.default_rng(9)
    model = _Model({"baseline-1#1": _Trace(*_series(0.8e-3, rng)), "hybrid-1#1": _Trace(*_series(0.4e-3, rng))})
    cycles = [_Cycle("baseline-1#1", "baseline"), _Cycle("hybrid-1#1", "hybrid")]
    res = did.identify(model, cycles, {"engine.downshift_fuel_g": 0.3})
    assert all(o[did.PARAMETER] == 0.0 for o in model.overrides)
    assert res.usable and res.configurations == ("baseline",) and res.ci_g[0] <= 0.8 <= res.ci_g[1]
    # without baseline sessions the hybrid ones are used, and the note says so
    only = did.identify(model, cycles[1:])
    assert only.configurations == ("hybrid",) and "all sessions" in only.note


def _rig_identify(effects: dict, seed: int):
    from hhvalid.discover.runner import CampaignModel
    from hhvalid.pipeline import prepare_campaign
    from hhvalid.rig.testing import cached_campaign

    cdir, truth = cached_campaign(effects=effects, seed=seed, plant="independent")
    model = CampaignModel(prepare_campaign(cdir))
    return model, did.identify(model, model.cycles), float(truth["vehicle_truth"][did.PARAMETER])


@pytest.mark.slow
def test_independent_plant_fuel_per_downshift_interval_covers_the_truth():
    model, res, true_g = _rig_identify({"downshift_fuelling": {"fuel_g": 0.8}}, 3)
    assert res.usable and res.configurations == ("baseline",)
    assert res.ci_g[0] <= true_g <= res.ci_g[1], (res, true_g)


@pytest.mark.slow
def test_independent_plant_clean_control_holds_the_stated_fuel_and_the_screen_rejects():
    from hhvalid.discover.mechanisms.downshift_fuelling import MECHANISM

    model, res, true_g = _rig_identify({}, 2)
    assert res.ci_g[0] <= true_g <= res.ci_g[1], (res, true_g)
    s = MECHANISM.screen(model, {}, model.cycles, np.random.default_rng(0))
    lo, hi = s.amplitude_ci[did.PARAMETER]
    assert lo <= 0.0 <= hi  # no change from the stated per-shift fuel
