"""V&V 20 algebra and fuel-economy propagation."""

import math

import pytest

from hhvalid.stats.comparison import VV20, is_resolved, validation_u
from hhvalid.validate.uncertainty import (
    cov_pct,
    fe_u_from_fuel_u,
    fuel_measurement_shared_u_kg,
    improvement_pct,
    improvement_u_pct,
    km_per_l,
    mean_and_u,
    t_interval,
)


def test_km_per_l_of_the_paper_baseline():
    # 10.0 km on 1.653 l of diesel (832 kg/m³) is 6.05 km/l (the paper's measured baseline)
    fuel_kg = 10.0 / 6.05 * 1e-3 * 832.0
    assert km_per_l(10_000.0, fuel_kg, 832.0) == pytest.approx(6.05, rel=1e-12)


def test_vv20_resolution():
    # E = 0.10, u_val = √(0.01² + 0.02² + 0.02²) = 0.03 → |E| > 2·u_val: resolved
    c = VV20(s=6.15, d=6.05, u_num=0.01, u_input=0.02, u_d=0.02)
    assert c.e == pytest.approx(0.10)
    assert c.u_val == pytest.approx(0.03)
    assert c.resolved
    assert not VV20(s=6.08, d=6.05, u_num=0.01, u_input=0.02, u_d=0.02).resolved
    assert validation_u(0.01, 0.02, 0.02) == pytest.approx(0.03)
    # exactly at the band edge is not resolved (|E| must exceed 2·u_val); an unknown u_val never is
    assert not is_resolved(0.06, 0.03) and is_resolved(-0.061, 0.03) and not is_resolved(0.5, float("nan"))


def test_fe_uncertainty_scales_with_relative_fuel_uncertainty():
    assert fe_u_from_fuel_u(6.0, 2.0, 0.02) == pytest.approx(0.06)


def test_improvement_and_its_uncertainty():
    # paper: 7.47 / 6.05 → +23.5 %
    assert improvement_pct(7.47, 6.05) == pytest.approx(23.47, abs=0.01)
    # 1 % on each FE: ratio 1.2347 · √2 % = 1.746 points
    assert improvement_u_pct(7.47, 0.0747, 6.05, 0.0605) == pytest.approx(1.2347 * math.sqrt(2), rel=1e-3)


def test_repeatability_statistics():
    vals = [6.0, 6.1, 5.9]
    assert cov_pct(vals) == pytest.approx(100 * 0.1 / 6.0)
    lo, hi = t_interval(vals)
    # t(0.975, 2) = 4.303; se = 0.1/√3
    assert hi - 6.0 == pytest.approx(4.303 * 0.1 / math.sqrt(3), rel=1e-3)
    assert lo < 6.0 < hi
    m, um = mean_and_u([1.0, 2.0], [0.3, 0.4])
    assert m == 1.5 and um == pytest.approx(0.25)
    assert math.isnan(cov_pct([1.0]))


def test_the_shared_part_of_u_d_is_the_logger_share_alone():
    # 10 % of a 20 g logger share is 2 g, the same for every cycle; dispensing scatter and scale
    # resolution are drawn at each weighing and belong to the cycles' spread, not to a shared term
    from types import SimpleNamespace

    assert fuel_measurement_shared_u_kg(SimpleNamespace(logger_fuel_kg=0.020)) == pytest.approx(0.002)
    assert fuel_measurement_shared_u_kg(SimpleNamespace(logger_fuel_kg=None)) == 0.0
