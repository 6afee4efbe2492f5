"""What a difference between truck and model costs in the validation table (bench/bench_paper_table.py,
docs/paper-comparison.md "No catalogue cause gets the truck to the paper's table"): a fixed extra fuel
weighs on the hybrid's error by its smaller fuel, and every MJ the accumulator does not return is burnt."""

import numpy as np
import pytest

from hhvalid.cycles import load_cycle
from hhvalid.model import apply_variant, simulate_charge_sustaining
from hhvalid.vehicle import load_vehicle


@pytest.fixture(scope="module")
def table():
    veh = load_vehicle("paper-truck")
    cyc = load_cycle("je05-midtown")
    t = np.arange(cyc.time_s[0], cyc.time_s[-1] + 1e-9, 0.1)
    v = np.interp(t, cyc.time_s, cyc.speed_m_per_s)

    def run(overrides):
        out = [simulate_charge_sustaining(apply_variant(veh.with_overrides(overrides), name), t, v,
                                          with_series=False).summary for name in ("baseline", "hybrid-improved")]
        return out[0].km_per_l, out[1].km_per_l, out[1].acc_delivered_j

    stated = run({})

    def errors(overrides):
        """(diesel E, hybrid E, accumulator [% of the model]) of the stated model against the true truck."""
        kd, kh, acc = run(overrides)
        return 100 * (stated[0] / kd - 1), 100 * (stated[1] / kh - 1), 100 * (stated[2] - acc) / stated[2]

    return stated, errors


def test_fuel_added_to_both_weighs_on_the_hybrid_by_its_smaller_fuel(table):
    # 1 kW at standstill in both configurations (the same standstill time): the same kilograms, so the
    # hybrid's error is the diesel's × km/l_hybrid / km/l_diesel (its fuel is that much smaller); to 0.1 %
    # (measured: equal to 1e-14, both runs idle at the same point for the same time)
    (kd, kh, _), errors = table
    ed, eh, ea = errors({"engine.idle_extra_power_w": 1000.0})
    assert ed > 1.0 and ea == pytest.approx(0.0, abs=1e-9)
    assert eh / ed == pytest.approx(kh / kd, rel=1e-3)


def test_energy_the_accumulator_does_not_return_is_burnt(table):
    # 20 × leakage: the accumulator returns less, and each MJ it does not return the engine supplies
    # through its marginal efficiency (Willans slope 0.41-0.43) after the PTO and the unit (~0.87): about
    # 2 MJ of fuel per MJ. A point of the 1.60 MJ is 16 kJ, 33 kJ of fuel against the hybrid's 13.3 MJ:
    # 0.25 % of its fuel economy; the bounds take the slope's 0.40-0.46 range and ±15 % on the chain
    # (measured 0.274)
    _, errors = table
    ed, eh, ea = errors({"ddpm.leakage_scale": 20.0})
    assert ed == pytest.approx(0.0, abs=1e-9) and ea > 3.0
    assert 0.20 < eh / ea < 0.32, (eh, ea)
