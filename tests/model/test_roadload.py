"""Road load and equivalent mass."""

from __future__ import annotations

import numpy as np
import pytest

from hhvalid.model.roadload import G_M_PER_S2, equivalent_mass_kg, road_load_force_n


def test_energy_over_a_ramp_matches_the_analytic_integral() -> None:
    # v = a·t on [0, T]: ∫(F0 + F1 v + F2 v²)·v dt = F0·aT²/2 + F1·a²T³/3 + F2·a³T⁴/4
    a, big_t, f0, f1, f2 = 0.5, 40.0, 400.0, 3.0, 2.2
    t = np.linspace(0.0, big_t, 40001)
    v = a * t
    numeric = np.trapezoid(road_load_force_n(v, f0, f1, f2) * v, t)
    analytic = f0 * a * big_t**2 / 2 + f1 * a**2 * big_t**3 / 3 + f2 * a**3 * big_t**4 / 4
    assert numeric == pytest.approx(analytic, rel=1e-6)


def test_no_rolling_resistance_at_rest_and_grade() -> None:
    assert float(road_load_force_n(0.0, 400.0, 0.0, 2.0)) == 0.0
    # 1 % grade, 6600 kg: m·g·sin(atan 0.01)
    grade = np.arctan(0.01)
    got = float(road_load_force_n(10.0, 400.0, 0.0, 2.0, grade, 6600.0))
    assert got == pytest.approx(400 + 200 + 6600 * G_M_PER_S2 * np.sin(grade))


def test_equivalent_mass(truck) -> None:  # noqa: ANN001
    r = truck.driveline.wheel_radius_m
    base = truck.mass.test_mass_kg + (truck.mass.wheel_inertia_kg_m2 + truck.mass.driveline_inertia_kg_m2) / r**2
    assert float(equivalent_mass_kg(truck, 0.0)) == pytest.approx(base)
    i1 = truck.driveline.gear_ratios[0] * truck.driveline.final_drive_ratio
    extra = float(equivalent_mass_kg(truck, i1)) - base
    assert extra == pytest.approx(truck.engine.inertia_kg_m2 * i1**2 / r**2)
    # physics.md §5: δ_rot ≈ 0.03-0.08 in high gears, more in 1st and 2nd
    i_top = truck.driveline.gear_ratios[-1] * truck.driveline.final_drive_ratio
    delta_top = float(equivalent_mass_kg(truck, i_top)) / truck.mass.test_mass_kg - 1
    assert 0.01 < delta_top < 0.08
    assert float(equivalent_mass_kg(truck, i1)) / truck.mass.test_mass_kg - 1 > 0.2
