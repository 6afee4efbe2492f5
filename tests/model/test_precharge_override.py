"""A pre-charge override changes the gas, not the controller's pressure window.

The rig's truck keeps the thresholds its controller was calibrated for when nitrogen leaks out
(hhvalid.rig.campaign passes the stated pre-charge's p_min to the plant). The model must do the same,
or the model with the *true* (lower) pre-charge also moves its p_min down and empties the store ~25 bar
further than the truck: on the shared plant, seed 1, its held-out pressure RMS rose 7 → 25 bar while the
stated pre-charge gave 7 bar, and discovery read a correct pre-charge estimate as a worse model.
"""

from __future__ import annotations

import numpy as np
import pytest

from hhvalid.model.accumulator import pressure_limits_pa
from hhvalid.model.variants import apply_variant
from hhvalid.pipeline import prepare_campaign, split_cycles
from hhvalid.validate.simulation import cycle_vehicle, simulate_cycle
from hhvalid.vehicle import Vehicle

PRECHARGE = "accumulator.precharge_pa"
CONTROLLER_PRECHARGE = "accumulator.controller_precharge_pa"
# the HP transmitter's accuracy, 0.1 % of its 600 bar full scale (hhvalid/rig/logger.py, sensor P_HP):
# two models whose pressure RMS differ by less cannot be told apart by the logged pressure
SENSOR_ACCURACY_PA = 0.6e5


def test_a_precharge_override_keeps_the_controller_window(truck: Vehicle) -> None:
    p_min, p_max = pressure_limits_pa(truck)
    assert truck.accumulator.controller_precharge_pa is None
    assert p_min == pytest.approx(truck.accumulator.p_min_factor * truck.accumulator.precharge_pa)
    leaked = truck.with_overrides({PRECHARGE: 0.88 * truck.accumulator.precharge_pa})
    assert pressure_limits_pa(leaked) == (p_min, p_max)
    # a second override (discovery refining its estimate) still keeps the original calibration
    again = leaked.with_overrides({PRECHARGE: 0.80 * truck.accumulator.precharge_pa})
    assert pressure_limits_pa(again) == (p_min, p_max)


def test_a_redesign_recalibrates_the_controller(truck: Vehicle) -> None:
    pre = 150.0e5
    redesigned = truck.with_overrides({PRECHARGE: pre, CONTROLLER_PRECHARGE: None})
    assert pressure_limits_pa(redesigned)[0] == pytest.approx(truck.accumulator.p_min_factor * pre)
    # the paper's optimised system is a redesign: 250 bar pre-charge with a controller set up for it
    optimised = apply_variant(truck, "hybrid-optimised")
    assert pressure_limits_pa(optimised)[0] == pytest.approx(truck.accumulator.p_min_factor * 250.0e5)


def _held_out_rms_pa(prep, overrides: dict[str, float]) -> float:  # noqa: ANN001
    veh = cycle_vehicle(prep, "hybrid")
    veh = veh.with_overrides(overrides) if overrides else veh
    _, held = split_cycles([c for c in prep.cycles if c.configuration == "hybrid"])
    assert held
    sq, n = 0.0, 0
    for c in held:
        s = simulate_cycle(veh, c).series
        t = c.frame.index.to_numpy(dtype=float)
        sim = np.interp(t - t[0], s.index.to_numpy(dtype=float), s["hp_pressure_pa"].to_numpy(dtype=float))
        e = c.frame["hp_pressure_pa"].to_numpy(dtype=float) - sim
        e = e[np.isfinite(e)]
        sq, n = sq + float(np.sum(e ** 2)), n + e.size
    return float(np.sqrt(sq / n))


@pytest.fixture(scope="module")
def precharge_prep(rig_campaign, ingest_cache):  # noqa: ANN001
    folder, truth = rig_campaign({"precharge_loss": {}}, seed=1)
    return prepare_campaign(folder, cache_dir=ingest_cache / folder.name), truth


def test_the_true_precharge_tracks_the_logged_pressure(precharge_prep) -> None:  # noqa: ANN001
    prep, truth = precharge_prep
    true_pre = float(truth["vehicle_truth"][PRECHARGE])
    stated = _held_out_rms_pa(prep, {})
    true = _held_out_rms_pa(prep, {PRECHARGE: true_pre})
    assert true <= stated + SENSOR_ACCURACY_PA, (true / 1e5, stated / 1e5)
    # and the model still sees the pre-charge: the same loss applied twice over is clearly worse
    twice = _held_out_rms_pa(prep, {PRECHARGE: true_pre ** 2 / prep.vehicle.accumulator.precharge_pa})
    assert twice > true + 3 * SENSOR_ACCURACY_PA, (twice / 1e5, true / 1e5)


def test_clean_control_a_spurious_loss_does_not_fit(clean_prep) -> None:  # noqa: ANN001
    """On a clean campaign the stated pre-charge is the truth: a 12 % loss (the rig's default) must track
    the logged pressure clearly worse, so the override still reaches the gas."""
    prep, _ = clean_prep
    stated = _held_out_rms_pa(prep, {})
    spurious = _held_out_rms_pa(prep, {PRECHARGE: 0.88 * prep.vehicle.accumulator.precharge_pa})
    assert spurious > stated + 3 * SENSOR_ACCURACY_PA, (spurious / 1e5, stated / 1e5)
