"""Pump/motor loss models against the efficiency anchors of physics.md §3."""

from __future__ import annotations

import numpy as np
import pytest

from hhvalid.errors import VehicleError
from hhvalid.model.ddpm import (
    COEFF_INDEX,
    DIGITAL_DISPLACEMENT,
    coefficients_for,
    efficiency,
    leakage_flow_m3_per_s,
    loss_power_w,
)
from hhvalid.units import RPM


@pytest.fixture(scope="module")
def swash(truck):  # noqa: ANN001, ANN201
    # the 107 cc/rev unit the constants were measured on (Pourmovahed, Beachley & Fronczak 1992b)
    return coefficients_for(truck.with_overrides({"ddpm.kind": "swashplate", "ddpm.displacement_m3_per_rev": 107e-6}))


# physics.md §3.3 table [C], Wilson-type model with the Pourmovahed 1992b constants
SWASH_TABLE = [
    ("pump", 2000, 300e5, (0.475, 0.664, 0.824, 0.889)),
    ("motor", 2000, 300e5, (0.319, 0.609, 0.811, 0.884)),
    ("pump", 1000, 200e5, (0.441, 0.651, 0.828, 0.900)),
]


@pytest.mark.parametrize(("mode", "rpm", "dp", "expected"), SWASH_TABLE)
def test_swashplate_efficiency_table(swash, mode: str, rpm: float, dp: float, expected) -> None:  # noqa: ANN001
    got = [efficiency("swashplate", mode, x, rpm * RPM, dp, swash) for x in (0.1, 0.2, 0.5, 1.0)]
    # 1.5 points: the table charges the compressibility flow as a flow, the model as a power
    np.testing.assert_allclose(got, expected, atol=0.015)


def test_digital_displacement_anchors(truck) -> None:  # noqa: ANN001
    c = coefficients_for(truck)
    # physics.md §3.2 (Rampen, Eureka 2006): peak ≈ 97 %, most of the map > 90 %, ≈ 85 % at 20 % load
    assert efficiency("digital_displacement", "pump", 1.0, 1500 * RPM, 300e5, c) == pytest.approx(0.97, abs=0.01)
    grid = [efficiency("digital_displacement", m, x, n * RPM, dp, c)
            for m in ("pump", "motor") for x in (0.5, 1.0) for n in (800, 1500, 2500) for dp in (150e5, 300e5)]
    assert min(grid) > 0.90
    assert 0.84 < efficiency("digital_displacement", "pump", 0.2, 1500 * RPM, 200e5, c) < 0.92


def test_dd_losses_fall_with_enabled_fraction_unlike_swashplate(truck, swash) -> None:  # noqa: ANN001
    dd = coefficients_for(truck)
    dd_gap = (efficiency("digital_displacement", "pump", 1.0, 2000 * RPM, 300e5, dd)
              - efficiency("digital_displacement", "pump", 0.2, 2000 * RPM, 300e5, dd))
    sw_gap = (efficiency("swashplate", "pump", 1.0, 2000 * RPM, 300e5, swash)
              - efficiency("swashplate", "pump", 0.2, 2000 * RPM, 300e5, swash))
    assert dd_gap < 0.5 * sw_gap  # the reason for choosing DD in part-load braking (physics.md §3.3)
    disp = dd[COEFF_INDEX["displacement_m3_per_rev"]]
    losses = [loss_power_w(DIGITAL_DISPLACEMENT, x, 150.0, 250e5, disp, dd, 1.0) for x in (0.0, 0.5, 1.0)]
    assert losses[0] < losses[1] < losses[2]
    assert losses[1] - losses[0] == pytest.approx(losses[2] - losses[1])  # affine in x
    assert loss_power_w(DIGITAL_DISPLACEMENT, 1.0, 150.0, 250e5, disp, dd, 0.0) == 0.0
    assert loss_power_w(DIGITAL_DISPLACEMENT, 1.0, 150.0, 250e5, disp, dd, 2.0) == pytest.approx(2 * losses[2])


def test_leakage_flows_at_zero_displacement(truck) -> None:  # noqa: ANN001
    c = coefficients_for(truck)
    q = leakage_flow_m3_per_s(300e5, c, 1.0)
    assert q == pytest.approx(0.02e-3 / 60, rel=0.05)  # default 0.02 l/min at 300 bar (ddpm.DD_DEFAULTS)
    assert leakage_flow_m3_per_s(300e5, c, 3.0) == pytest.approx(3 * q)
    assert leakage_flow_m3_per_s(0.0, c, 1.0) == 0.0
    assert leakage_flow_m3_per_s(-1e5, c, 1.0) == 0.0


def test_displacement_scales_losses_and_unknown_coefficient(truck) -> None:  # noqa: ANN001
    big = coefficients_for(truck.with_overrides({"ddpm.displacement_m3_per_rev": 160e-6}))
    small = coefficients_for(truck)
    assert big[COEFF_INDEX["k1"]] == pytest.approx(2 * small[COEFF_INDEX["k1"]])
    over = coefficients_for(truck.with_overrides({"ddpm.loss_coefficients": {"k1": 9.0}}))
    assert over[COEFF_INDEX["k1"]] == 9.0
    with pytest.raises(VehicleError, match="k99"):
        coefficients_for(truck.with_overrides({"ddpm.loss_coefficients": {"k99": 1.0}}))
