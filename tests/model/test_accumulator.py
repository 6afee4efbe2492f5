"""Accumulator gas: BWR nitrogen and the thermal time-constant model against physics.md §1-§2 values."""

from __future__ import annotations

import numpy as np
import pytest

from hhvalid.model import accumulator, gas


@pytest.fixture(scope="module")
def bare(truck):  # noqa: ANN001, ANN201
    """35 l, no foam, 200 bar pre-charge at 20 °C, wall at 20 °C: the setup of physics.md §1-§2."""
    return truck.with_overrides({"accumulator.foam_solid_fraction": 0.0, "accumulator.wall_temp_k": 293.15,
                                 "accumulator.precharge_temp_k": 293.15, "accumulator.tau_s": 1e12,
                                 "accumulator.p_max_pa": 450e5})


# (density kg/m³, T K, pressure bar): Span et al. (2000) reference EOS via CoolProp 8.0.0 (physics.md §1.2)
SPAN_2000 = [(212.54, 300.0, 200.0), (371.09, 300.0, 420.0)]


@pytest.mark.parametrize(("rho", "t", "p_bar"), SPAN_2000)
def test_bwr_against_reference_eos(rho: float, t: float, p_bar: float) -> None:
    assert float(gas.pressure_pa(1.0 / rho, t)) / 1e5 == pytest.approx(p_bar, rel=0.005)
    assert float(accumulator.gas.density_kg_per_m3(p_bar * 1e5, t)) == pytest.approx(rho, rel=0.005)


# (T K, p bar, density kg/m³, cv J/(kg·K)): Span et al. (2000) nitrogen reference EOS, computed with
# CoolProp 8.0.0 PropsSI('D'/'CVMASS', 'T', T, 'P', p, 'Nitrogen') and tabulated here (CoolProp is not a dependency)
SPAN_2000_GRID = [
    (250.0, 50.0, 69.544, 761.32), (250.0, 200.0, 268.096, 798.88), (250.0, 420.0, 442.354, 827.33),
    (300.0, 50.0, 56.344, 754.66), (300.0, 200.0, 212.537, 781.13), (300.0, 420.0, 371.088, 806.48),
    (350.0, 50.0, 47.668, 752.60), (350.0, 200.0, 178.031, 772.64), (350.0, 420.0, 319.938, 794.35),
    (400.0, 50.0, 41.440, 753.58), (400.0, 200.0, 154.174, 769.59), (400.0, 420.0, 281.960, 788.23),
]


@pytest.mark.parametrize(("t", "p_bar", "rho", "cv"), SPAN_2000_GRID)
def test_bwr_density_and_cv_on_a_grid(t: float, p_bar: float, rho: float, cv: float) -> None:
    got_rho = float(gas.density_kg_per_m3(p_bar * 1e5, t))
    # physics.md §1.2: ≤ 0.5 % for 250-400 K and 20-420 bar, except 1.7 % at 250 K / 420 bar
    assert got_rho == pytest.approx(rho, rel=0.018 if (t == 250.0 and p_bar == 420.0) else 0.005)
    # physics.md §1.4: the BWR real-gas cv under-predicts by up to 4.5 %
    assert float(gas.cv(1.0 / got_rho, t)) == pytest.approx(cv, rel=0.045)
    assert float(gas.cv(1.0 / got_rho, t)) <= cv * 1.001


@pytest.mark.parametrize(("p0_bar", "mass_kg"), [(200.0, 7.65), (250.0, 9.21)])
def test_precharge_mass(bare, p0_bar: float, mass_kg: float) -> None:  # noqa: ANN001
    veh = bare.with_overrides({"accumulator.precharge_pa": p0_bar * 1e5})
    # physics.md §0: N2 in 35 l at 200 / 250 bar and 20 °C (Span 2000)
    assert accumulator.precharge_state(veh)[0] == pytest.approx(mass_kg, rel=0.01)


def test_foam_solid_fraction_reduces_gas(truck) -> None:  # noqa: ANN001
    v3 = truck.with_overrides({"accumulator.foam_solid_fraction": 0.03})
    v0 = truck.with_overrides({"accumulator.foam_solid_fraction": 0.0})
    assert accumulator.precharge_state(v3)[0] == pytest.approx(0.97 * accumulator.precharge_state(v0)[0])


@pytest.mark.parametrize(("p0_bar", "iso_l", "iso_kj"), [(200.0, 14.8, 417.0), (250.0, 10.7, 343.0)])
def test_isothermal_storage(bare, p0_bar: float, iso_l: float, iso_kj: float) -> None:  # noqa: ANN001
    veh = bare.with_overrides({"accumulator.precharge_pa": p0_bar * 1e5})
    v_gas = float(accumulator.gas_volume_m3(veh, 420e5, 293.15))
    # physics.md §0: oil volume and stored work from pre-charge to 420 bar at 20 °C
    assert (35e-3 - v_gas) * 1e3 == pytest.approx(iso_l, rel=0.02)
    assert accumulator.stored_energy_j(veh, 420e5, 293.15) / 1e3 == pytest.approx(iso_kj, rel=0.02)
    assert accumulator.stored_energy_j(veh, p0_bar * 1e5, 293.15) == pytest.approx(0.0, abs=1.0)


def test_adiabatic_charge_then_cooling(bare) -> None:  # noqa: ANN001
    # physics.md §0 [C]: 200 → 420 bar isentropic takes 10.3 l and ends at 89 °C (BWR cv under-predicts,
    # so about 4 % more temperature rise, physics.md §1.4); cooling at constant volume to 20 °C → 310 bar
    t = np.linspace(0.0, 5.0, 501)
    p, temp, vg = accumulator.simulate_gas(bare, t, np.full(t.size, 10.3e-3 / 5.0), 200e5)
    assert p[-1] / 1e5 == pytest.approx(420.0, rel=0.015)
    assert temp[-1] - 273.15 == pytest.approx(89.0, abs=4.0)
    cooled = bare.with_overrides({"accumulator.tau_s": 20.0})
    t2 = np.linspace(0.0, 400.0, 4001)
    p2, temp2, _ = accumulator.simulate_gas(cooled, t2, np.zeros(t2.size), float(p[-1]), float(temp[-1]))
    assert temp2[-1] == pytest.approx(293.15, abs=0.01)
    assert p2[-1] / 1e5 == pytest.approx(310.0, rel=0.01)


def _round_trip_efficiency(veh, tau_s: float, dwell_s: float) -> tuple[float, float, float]:  # noqa: ANN001
    """physics.md §2.3 set-up: from 210 bar, 5 s charge of 9.09 l, dwell, 5 s discharge back."""
    veh = veh.with_overrides({"accumulator.tau_s": tau_s})
    dt = 0.01
    t = np.arange(0.0, 10.0 + dwell_s + dt / 2, dt)
    q = np.where(t < 5.0, 9.09e-3 / 5.0, np.where(t < 5.0 + dwell_s, 0.0, -9.09e-3 / 5.0))
    p, _, vg = accumulator.simulate_gas(veh, t, q, 210e5)
    work = -np.diff(vg) * 0.5 * (p[:-1] + p[1:])  # work on the gas, per step
    w_in, w_out = work[work > 0].sum(), -work[work < 0].sum()
    i_end_charge = int(round(5.0 / dt))
    return w_out / w_in, p[i_end_charge] / 1e5, p[i_end_charge + int(round(dwell_s / dt))] / 1e5


@pytest.mark.parametrize(("tau", "dwell", "eta"), [(10.0, 0.0, 0.945), (60.0, 30.0, 0.894), (300.0, 120.0, 0.914),
                                                   (1000.0, 120.0, 0.970)])
def test_time_constant_efficiency_table(bare, tau: float, dwell: float, eta: float) -> None:  # noqa: ANN001
    # physics.md §2.3 table [C] (BWR + τ model, 35 l, 200 bar pre-charge at 20 °C)
    got, _, _ = _round_trip_efficiency(bare, tau, dwell)
    assert got == pytest.approx(eta, abs=0.01)


def test_dwell_pressure_sag(bare) -> None:  # noqa: ANN001
    # physics.md §2.3: τ = 60 s, 10 s dwell: 416 → 400 bar
    _, p_end, p_after = _round_trip_efficiency(bare, 60.0, 10.0)
    assert p_end == pytest.approx(416.0, abs=5.0)
    assert p_end - p_after == pytest.approx(16.0, abs=2.0)


def test_tau_pressure_exponent_slows_cooling_at_high_density(bare) -> None:  # noqa: ANN001
    t = np.linspace(0.0, 60.0, 601)
    hot = dict(initial_pressure_pa=400e5, initial_temp_k=360.0)
    flat = bare.with_overrides({"accumulator.tau_s": 60.0})
    steep = bare.with_overrides({"accumulator.tau_s": 60.0, "accumulator.tau_pressure_exponent": 1.0})
    _, t_flat, _ = accumulator.simulate_gas(flat, t, np.zeros(t.size), **hot)
    _, t_steep, _ = accumulator.simulate_gas(steep, t, np.zeros(t.size), **hot)
    assert t_steep[-1] > t_flat[-1] + 2.0  # ρ above pre-charge density → larger τ → less cooling


def test_pressure_limits(truck) -> None:  # noqa: ANN001
    p_min, p_max = accumulator.pressure_limits_pa(truck)
    assert p_min == pytest.approx(1.1 * truck.accumulator.precharge_pa)
    assert p_max == truck.accumulator.p_max_pa


def test_lower_precharge_shifts_pressure_volume_curve(truck) -> None:  # noqa: ANN001
    low = truck.with_overrides({"accumulator.precharge_pa": 170e5})
    oil = 8e-3
    v_eff = accumulator.effective_volume_m3(truck)
    p_nom = float(accumulator.gas_pressure_pa(truck, v_eff - oil, 303.15))
    p_low = float(accumulator.gas_pressure_pa(low, v_eff - oil, 303.15))
    assert p_low < 0.9 * p_nom
