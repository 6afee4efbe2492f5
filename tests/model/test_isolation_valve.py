"""The DDPM's isolation valve (``ddpm.isolation_valve_close_delay_s``): leakage only while it is open."""

from __future__ import annotations

import numpy as np
import pytest

from hhvalid.errors import VehicleError
from hhvalid.model import apply_variant, simulate
from hhvalid.model.ddpm import isolation_valve_open
from hhvalid.model.decompose import accumulator_energy

DELAY = "ddpm.isolation_valve_close_delay_s"


@pytest.fixture(scope="module")
def hybrid(truck):  # noqa: ANN001, ANN201
    return apply_variant(truck, "hybrid-improved")


def _stop(veh, make_ramp, **over):  # noqa: ANN001, ANN202
    """A launch, a braking stop (regeneration) and two minutes at standstill, nothing cooling (τ → ∞),
    so any pressure fall at standstill is leakage."""
    t, v = make_ramp(v_max=11.0, accel=0.6, cruise_s=5.0, stop_s=120.0)
    s = simulate(veh.with_overrides({"accumulator.tau_s": 1e9, "ddpm.leakage_scale": 20.0, **over}), t, v,
                 initial_pressure_pa=260e5).series
    stroked = s.index[s["pm_displacement_fraction"].to_numpy() != 0.0]
    return s, float(stroked[-1])


def test_valve_open_while_stroking_and_for_the_close_delay_after():
    t = np.arange(0.0, 12.0, 1.0)
    on = np.zeros(t.size, bool)
    on[[2, 3]] = True
    # shut before the first stroke; open from it until 4 s after the last one (inclusive), shut after
    want = np.array([0, 0, 1, 1, 1, 1, 1, 1, 0, 0, 0, 0], bool)
    assert np.array_equal(isolation_valve_open(t, on, 4.0), want)
    assert not isolation_valve_open(t, np.zeros(t.size, bool), 4.0).any()
    with pytest.raises(ValueError, match="samples"):
        isolation_valve_open(t, on[:-1], 4.0)


def test_a_closed_valve_stops_the_standstill_leak(hybrid, make_ramp):
    bare, _ = _stop(hybrid, make_ramp)
    valved, last = _stop(hybrid, make_ramp, **{DELAY: 4.0})
    p_bare, p_valved = bare["hp_pressure_pa"], valved["hp_pressure_pa"]
    after = valved.index > last + 4.0 + 0.2   # the valve has closed (one 0.1 s step of margin each side)
    # a bare DD unit leaks through its poppet valves all along the stop: 20 × the default law is ~1 bar
    # in two minutes; behind the closed valve nothing moves (τ → ∞): what is left is float round-off
    assert p_bare[after].iloc[0] - p_bare[after].iloc[-1] > 0.5e5
    assert abs(p_valved[after].iloc[0] - p_valved[after].iloc[-1]) < 1.0
    # until it closes the valve is open and the unit leaks as a bare one does
    opened = (valved.index > last + 0.2) & (valved.index < last + 4.0 - 0.2)
    assert p_valved[opened].iloc[0] - p_valved[opened].iloc[-1] > 1.0e3


def test_zero_delay_is_the_swashplate_rule(hybrid, make_ramp):
    # a swashplate unit leaks only while it strokes; a valve closing at once gives the same rule, so
    # every array of the run is identical, bit for bit
    swash = hybrid.with_overrides({"ddpm.kind": "swashplate"})
    a, _ = _stop(swash, make_ramp)
    b, _ = _stop(swash, make_ramp, **{DELAY: 0.0})
    assert list(a.columns) == list(b.columns)
    for col in a.columns:
        assert np.array_equal(a[col].to_numpy(), b[col].to_numpy(), equal_nan=True), col


def test_energy_closes_with_the_valve(hybrid, make_ramp):
    veh = hybrid.with_overrides({DELAY: 4.0, "ddpm.leakage_scale": 20.0})
    t, v = make_ramp(v_max=11.0, accel=0.6, cruise_s=5.0, stop_s=120.0)
    s = simulate(veh, t, v, initial_pressure_pa=260e5).series
    a = accumulator_energy(veh, s)
    # the decomposition's leak follows the core's valve: the closure is the EOS inversion's round-off
    # (tests/model/test_decompose.py's bound); the always-on rule would count two minutes of leakage more
    assert abs(a["closure_j"]) < 1e-6 * (a["in_j"] + a["out_j"])
    bare = accumulator_energy(veh.with_overrides({DELAY: None}), s)
    assert bare["leakage_j"] > a["leakage_j"] > 0.0


def test_a_negative_delay_is_a_clear_error(hybrid):
    with pytest.raises(VehicleError, match="greater than or equal") as err:
        hybrid.with_overrides({DELAY: -1.0})
    assert err.value.field == DELAY
