"""Accumulator energy integrals, stored-energy correction, closure and the pre-charge check."""

import math

import numpy as np
import pandas as pd
import pytest

from hhvalid.errors import HhvalidError
from hhvalid.model import gas
from hhvalid.validate.cooling import gas_temperature_k
from hhvalid.validate.energy import (
    PUMP_EFFICIENCY,
    accumulator_energy,
    closure_pct,
    corrected_fuel_kg,
    precharge_check,
)
from hhvalid.vehicle import load_vehicle

from .gas_forward import Acc, forward, schedule


@pytest.fixture(scope="module")
def truck():
    # the forward gas model's accumulator: 35 l, no foam, 200 bar at 20 °C, wall 30 °C
    return load_vehicle("paper-truck").with_overrides({"accumulator.foam_solid_fraction": 0.0,
                                                       "accumulator.precharge_pa": 200e5})


def _frame(x, hp_pa=300e5, w=200.0, n=101, dt=0.1):
    t = np.arange(n) * dt
    return pd.DataFrame({"hp_pressure_pa": hp_pa, "lp_pressure_pa": 3e5, "pm_displacement_fraction": x,
                         "pm_shaft_speed_rad_per_s": w}, index=pd.Index(t, name="time_s"))


def test_hydraulic_energy_of_constant_motoring(truck):
    # Δp·x·D·ω/2π = 297e5 · 0.5 · 80e-6 · 200/2π = 37.82 kW for 10 s = 378.2 kJ
    e = accumulator_energy(_frame(0.5), truck)
    assert e.delivered_j == pytest.approx(297e5 * 0.5 * 80e-6 * 200 / (2 * math.pi) * 10.0, rel=1e-9)
    assert e.absorbed_j == 0.0 and e.method.startswith("hydraulic")
    e2 = accumulator_energy(_frame(-0.25), truck)
    assert e2.absorbed_j == pytest.approx(0.5 * e.delivered_j, rel=1e-9) and e2.delivered_j == 0.0


def test_shaft_energy_when_only_torque_is_logged(truck):
    f = _frame(0.5).drop(columns=["pm_displacement_fraction"])
    f["pm_torque_nm"] = -100.0
    e = accumulator_energy(f, truck)
    assert e.absorbed_j == pytest.approx(100 * 200 * 10.0) and "shaft" in e.method
    with pytest.raises(HhvalidError, match="pm_displacement_fraction"):
        accumulator_energy(f.drop(columns=["pm_torque_nm"]), truck)


def test_stored_energy_correction_charges_a_depleted_accumulator(truck):
    # 100 kJ drawn from storage: Δm = 1e5 / (0.455 · 0.97 · 0.90 · 43e6) kg (willans, PTO, pump, LHV)
    dm = 1e5 / (truck.engine.willans_slope * truck.ddpm.pto_efficiency * PUMP_EFFICIENCY * 43e6)
    assert corrected_fuel_kg(1.0, 2e5, 1e5, truck) == pytest.approx(1.0 + dm)
    assert corrected_fuel_kg(1.0, 1e5, 2e5, truck) == pytest.approx(1.0 - dm)


def test_closure_of_a_lossless_accumulator_is_zero():
    from hhvalid.validate.energy import AccumulatorEnergy

    assert closure_pct(AccumulatorEnergy(60.0, 100.0, "x"), 0.0, 40.0) == pytest.approx(0.0)
    assert closure_pct(AccumulatorEnergy(50.0, 100.0, "x"), 0.0, 40.0) == pytest.approx(10.0)


def test_hydraulic_energy_balances_the_gas_work(truck):
    # the forward model with a very long τ (≈ adiabatic): ∫Δp·Q ≈ ∫p_gas dV; absorbed − delivered
    # over the whole run equals the change of gas internal energy, here checked against ∫p dV
    frame = forward(1e7, schedule(), noise_pa=0.0)
    e = accumulator_energy(frame.assign(lp_pressure_pa=0.0), truck)
    t = frame.index.to_numpy()
    p = frame["hp_pressure_pa"].to_numpy()
    q_in = -frame["pm_displacement_fraction"].to_numpy() * 80e-6 * frame["pm_shaft_speed_rad_per_s"].to_numpy() \
        / (2 * math.pi)
    work_in = np.sum(0.5 * (p[1:] * q_in[1:] + p[:-1] * q_in[:-1]) * np.diff(t))
    assert e.absorbed_j - e.delivered_j == pytest.approx(work_in, rel=1e-9)
    assert e.absorbed_j > 1e5


def test_precharge_check_recovers_the_precharge(truck):
    acc = Acc()
    frame = forward(300.0, schedule(), noise_pa=0.1e5)
    temp = gas_temperature_k(frame.index.to_numpy(), frame["hp_pressure_pa"].to_numpy(), 300.0, acc.wall_temp_k,
                             acc.precharge_pa, acc.precharge_temp_k)
    chk = precharge_check(frame, temp, truck)
    assert chk is not None and chk.n_events == 4
    assert chk.ci_pa[0] < 200e5 < chk.ci_pa[1]
    assert chk.precharge_pa == pytest.approx(200e5, rel=0.02)
    # the same events read with a vehicle stating 230 bar: the check says it differs
    wrong = truck.with_overrides({"accumulator.precharge_pa": 230e5})
    assert precharge_check(frame, temp, wrong).to_json()["differs"]


def test_gas_module_roundtrip_sanity():
    # BWR at 200 bar, 293.15 K: ρ ≈ 218 kg/m³ (35 l hold 7.65 kg, physics.md §0)
    assert 0.035 / gas.specific_volume_scalar(200e5, 293.15) == pytest.approx(7.65, rel=0.01)
