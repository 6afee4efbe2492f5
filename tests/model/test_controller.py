"""The controller module (hhvalid.model.controller): the greedy law's bands, hysteresis and minimum time in
mode, the PTO torque limit, the stop-start off rule in the split, the law registry and its dispatch."""

from __future__ import annotations

import pytest

from hhvalid.errors import VehicleError
from hhvalid.model import apply_variant, simulate
from hhvalid.model.controller import (
    CONTROLLERS,
    GREEDY,
    MODE_IDLE,
    MODE_MOTOR,
    MODE_REGEN,
    greedy_mode,
    law_id,
    split,
)
from hhvalid.model.simulate import pack_parameters


@pytest.fixture(scope="module")
def prm(truck):  # noqa: ANN001, ANN201
    return pack_parameters(apply_variant(truck, "hybrid-improved"))


def mid_pressure(prm) -> float:  # noqa: ANN001
    return 0.5 * (prm.p_min + prm.p_max)


def test_registry_names_the_default_law(truck) -> None:  # noqa: ANN001
    assert truck.controller.law == "greedy"
    assert CONTROLLERS["greedy"] == GREEDY == law_id("greedy")
    assert len(set(CONTROLLERS.values())) == len(CONTROLLERS)  # ids are unique


def test_unknown_law_is_a_vehicle_error_naming_the_field(truck, midtown) -> None:  # noqa: ANN001
    with pytest.raises(VehicleError, match="unknown controller law") as e:
        law_id("fuzzy")
    assert "controller.law" in str(e.value)
    bad = truck.model_copy(update={"controller": truck.controller.model_copy(update={"law": "fuzzy"})})
    t, v = midtown
    with pytest.raises(VehicleError):
        simulate(bad, t[:50], v[:50])


def test_dead_band_keeps_the_ddpm_idle(prm) -> None:  # noqa: ANN001
    p = mid_pressure(prm)
    band = prm.torque_band
    # inside ±band at the DDPM shaft: neither regen nor motor is wanted (clean control for the two below)
    for req in (0.0, 0.9 * band, -0.9 * band):
        assert greedy_mode(prm, MODE_IDLE, 10.0, req, 10.0, p, True, True) == (MODE_IDLE, 10.0)
    assert greedy_mode(prm, MODE_IDLE, 10.0, 2 * band, 10.0, p, True, True) == (MODE_MOTOR, 0.0)
    assert greedy_mode(prm, MODE_IDLE, 10.0, -2 * band, 10.0, p, True, True) == (MODE_REGEN, 0.0)
    # the DDPM not available (standstill, beyond its speed): idle whatever the demand
    assert greedy_mode(prm, MODE_IDLE, 10.0, 2 * band, 10.0, p, True, False) == (MODE_IDLE, 10.0)


def test_pressure_hysteresis(prm) -> None:  # noqa: ANN001
    req = 10 * prm.torque_band
    inside = prm.p_min + 0.5 * prm.pressure_band  # above p_min, below p_min + band
    # not motoring yet: must see p_min + band to start; already motoring: continues down to p_min
    assert greedy_mode(prm, MODE_IDLE, 10.0, req, 10.0, inside, True, True)[0] == MODE_IDLE
    assert greedy_mode(prm, MODE_MOTOR, 10.0, req, 10.0, inside, True, True)[0] == MODE_MOTOR
    assert greedy_mode(prm, MODE_MOTOR, 10.0, req, 10.0, prm.p_min - 1.0, True, True)[0] == MODE_IDLE
    near_full = prm.p_max - 0.5 * prm.pressure_band
    assert greedy_mode(prm, MODE_IDLE, 10.0, -req, 10.0, near_full, True, True)[0] == MODE_IDLE
    assert greedy_mode(prm, MODE_REGEN, 10.0, -req, 10.0, near_full, True, True)[0] == MODE_REGEN
    # too slow to regenerate
    assert greedy_mode(prm, MODE_IDLE, 10.0, -req, 0.5 * prm.regen_min_speed, near_full - prm.pressure_band,
                       True, True)[0] == MODE_IDLE


def test_minimum_time_in_mode(prm) -> None:  # noqa: ANN001
    p = mid_pressure(prm)
    req = 10 * prm.torque_band
    early = 0.5 * prm.min_mode_time
    # regen → motor before min_mode_time: through idle first (dropping to idle is at once)
    assert greedy_mode(prm, MODE_REGEN, early, req, 10.0, p, True, True) == (MODE_IDLE, 0.0)
    assert greedy_mode(prm, MODE_IDLE, early, req, 10.0, p, True, True) == (MODE_IDLE, early)
    assert greedy_mode(prm, MODE_IDLE, prm.min_mode_time, req, 10.0, p, True, True) == (MODE_MOTOR, 0.0)


def test_clutched_motoring(prm) -> None:  # noqa: ANN001
    assert prm.clutched_motoring > 0.5  # the shipped truck motors only through a closed clutch
    req, p = 10 * prm.torque_band, mid_pressure(prm)
    assert greedy_mode(prm, MODE_IDLE, 10.0, req, 10.0, p, False, True)[0] == MODE_IDLE
    free = prm._replace(clutched_motoring=0.0)
    assert greedy_mode(free, MODE_IDLE, 10.0, req, 10.0, p, False, True)[0] == MODE_MOTOR


def split_at(prm, t_ref, drag_ref=0.0, engine_on=True, moving=True, shifting=False, p=None):  # noqa: ANN001, ANN201
    p = mid_pressure(prm) if p is None else p
    return split(GREEDY, prm, t_ref, drag_ref, 10.0, p, MODE_IDLE, 10.0, engine_on, moving, True, shifting,
                 moving)


def test_request_within_the_pto_torque_limit(prm) -> None:  # noqa: ANN001
    lim = prm.pto_limit / prm.pto_ratio
    mode, _, _, req, _ = split_at(prm, 0.3 * prm.pto_limit)
    assert mode == MODE_MOTOR and req == pytest.approx(0.3 * prm.pto_limit / prm.pto_ratio, rel=1e-12)
    assert split_at(prm, 5 * prm.pto_limit)[3] == lim
    mode, _, _, req, _ = split_at(prm, -5 * prm.pto_limit)
    assert mode == MODE_REGEN and req == -lim


def test_regen_takes_what_the_engine_drag_leaves(prm) -> None:  # noqa: ANN001
    t_ref, drag = -0.2 * prm.pto_limit, -0.05 * prm.pto_limit
    req = split_at(prm, t_ref, drag_ref=drag)[3]
    assert req == pytest.approx((t_ref - drag) * prm.pto_eff / prm.pto_ratio, rel=1e-12)
    # drag covers the whole braking demand: nothing to regenerate
    assert split_at(prm, t_ref, drag_ref=2 * t_ref)[3] == 0.0


def test_stopped_engine_asks_for_the_pto_loss_too(prm) -> None:  # noqa: ANN001
    t_ref = 0.2 * prm.pto_limit
    on = split_at(prm, t_ref)[3]
    off = split_at(prm, t_ref, engine_on=False)[3]
    assert off == pytest.approx(on / prm.pto_eff, rel=1e-12)


def test_shift_idles_the_ddpm_and_keeps_the_law_state(prm) -> None:  # noqa: ANN001
    assert prm.pto_output < 0.5  # the shipped PTO is on the gearbox input
    mode, ctrl, timer, _, _ = split(GREEDY, prm, 0.3 * prm.pto_limit, 0.0, 10.0, mid_pressure(prm), MODE_MOTOR,
                                    0.2, True, True, True, True, True)
    assert (mode, ctrl, timer) == (MODE_IDLE, MODE_MOTOR, 0.2)


def test_split_turns_the_engine_off_at_standstill_with_stop_start(prm) -> None:  # noqa: ANN001
    ss = prm._replace(stop_start=1.0)
    can_launch = prm.p_min + prm.pressure_band + 1e5
    assert not split_at(ss, 0.0, moving=False, p=can_launch)[4]
    assert split_at(ss, 0.0, moving=False, p=prm.p_min + 0.5 * prm.pressure_band)[4]  # cannot launch
    assert split_at(ss, 0.0, moving=True, p=can_launch)[4]                            # only at rest
    assert split_at(prm, 0.0, moving=False, p=can_launch)[4]                          # not fitted
