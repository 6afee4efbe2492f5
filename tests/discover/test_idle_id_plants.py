"""The idle load from settled standstill fuel on both rig plants: a hidden idle load round-trips into the
interval, a clean campaign stays at the stated value.

Campaigns are the detection harness's (warm-up + 2 cycles + the dyno coast-down, whose declutched roll at
idle speed is the reference), built once under the harness cache. The hidden loads are issue 12's power
study draws that went unnamed (independent seed 0: 823.8 W; shared seed 1: 635.3 W), so the harness cache
shares their campaigns."""

from __future__ import annotations

import pytest

from hhvalid import harness, units
from hhvalid.discover import can_zero as cz
from hhvalid.discover import idle_id as iid
from hhvalid.discover import idle_map as imap
from hhvalid.discover.runner import CampaignModel
from hhvalid.model.engine import EngineMap
from hhvalid.pipeline import prepare_campaign, split_cycles

KW = {"cycles": 2, "coast_down": True}
#: the power study's draws (harness.cases, draw_seed 0, amplitudes=1, near_limit_first=False)
HIDDEN = {("independent", 0): 823.7961717851333, ("shared", 1): 635.260111681696}


@pytest.fixture(autouse=True)
def _outputs_in_tmp(tmp_path, monkeypatch):
    monkeypatch.setenv("HHVALID_CACHE", str(tmp_path / "cache"))


def _identified(plant: str, seed: int, effects: dict):
    folder, truth = harness.campaign(harness.Case(plant, seed, effects, KW))
    model = CampaignModel(prepare_campaign(folder), None)
    cal, _held = split_cycles(model.cycles)
    value, ci, res = iid.identify_campaign(model, cal)
    veh = model.vehicle_for(cal[0], {})
    true_w = float(harness.model_vehicle_truth(truth)[iid.PARAMETER])
    return value, ci, res, veh, float(model.prep.manifest.fuel.density_kg_per_m3), true_w


def _bit_w(veh, density_kg_per_m3: float) -> float:
    """One J1939 LFE1 bit of the fuel rate as load at the stated idle [W] (through the map's marginal)."""
    w = float(veh.engine.idle_speed_rad_per_s)
    slope = imap.slope_kg_per_j(imap.map_fuel(veh), w, iid.stated_idle_load_w(veh))
    return density_kg_per_m3 * cz.CAN_RESOLUTION_L_PER_H * units.L_PER_H / slope


@pytest.mark.slow
@pytest.mark.parametrize(("plant", "seed"), sorted(HIDDEN))
def test_a_hidden_idle_load_round_trips_into_the_interval(plant, seed):
    extra = HIDDEN[(plant, seed)]
    value, ci, res, veh, rho, true_w = _identified(plant, seed, {"idle_fuel_offset": {"power_w": extra}})
    assert true_w == pytest.approx(extra)
    assert res.usable and res.n_reference_windows >= 2 and res.method == iid.CI_METHOD, res
    assert ci[0] <= true_w <= ci[1], (value, ci, res)
    assert ci[0] > 0.0, (value, ci)  # identified: the statistical interval alone excludes the stated 0 W
    # how far the estimate may be from the truth: the two readings' rounding (one bit at most), the CAN
    # gain (±2.5 % on these ECUs, 3 % with its re-fit) and the map's chord slope between its nodes
    # (its bound M·h/2s: ±30 % on the medium lorry's 50 N·m grid, whose truck reads it by bicubic spline)
    w = float(veh.engine.idle_speed_rad_per_s)
    load = iid.stated_idle_load_w(veh)
    r = imap.map_slope_rel_bound(imap.map_fuel(veh), EngineMap.for_vehicle(veh).torque_grid_nm, w,
                                 load / w, (load + true_w) / w)
    assert abs(value - true_w) <= _bit_w(veh, rho) + (r + 0.03) * true_w, (value, true_w, r)


@pytest.mark.slow
@pytest.mark.parametrize("plant", harness.PLANTS)
def test_clean_control_stays_at_the_stated_idle_load(plant):
    value, ci, res, veh, rho, true_w = _identified(plant, 7, {})
    assert res.usable and res.n_reference_windows >= 2, res
    assert true_w == 0.0 and ci[0] <= 0.0 <= ci[1], (value, ci)
    # standstill and rolling idle carry the same stated load: the same rate, read to the same bit (a
    # difference of one bit at most where a small change carries one reading across a boundary)
    assert abs(value) <= _bit_w(veh, rho), value
