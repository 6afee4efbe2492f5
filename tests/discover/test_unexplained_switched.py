"""The unexplained scan on an out-of-catalogue load switched by the coolant temperature (a fan with its
own hysteresis), with a clean control, and its episode-clustered interval on a slowly drifting residual."""

import numpy as np
import pytest

from hhvalid.discover import unexplained
from hhvalid.discover.traces import CycleTrace

ZERO_C_K = 273.15
FAN_ON_C, FAN_OFF_C = 91.0, 86.0  # the rig's coolant fan defaults (hhvalid.rig.effects.CoolantFan)


def _coolant_and_fan(n: int, dt: float, phase_s: float) -> tuple[np.ndarray, np.ndarray]:
    """A coolant temperature that a thermostat lets climb at 0.03 K/s and a fan pulls down at 0.1 K/s
    from its switch-on to its switch-off temperature; logged at J1939's 1 K resolution."""
    temp = np.empty(n)
    fan = np.zeros(n, bool)
    x, on = FAN_OFF_C + 0.03 * phase_s, False
    for i in range(n):
        if x > FAN_ON_C:
            on = True
        elif x < FAN_OFF_C:
            on = False
        x += (-0.1 if on else 0.03) * dt
        temp[i], fan[i] = x, on
    return np.round(temp) + ZERO_C_K, fan


def _trace(rng: np.random.Generator, load_kg_per_s: float, phase_s: float, n: int = 9000) -> CycleTrace:
    dt = 0.1
    t = np.arange(n) * dt
    v = np.where((t % 120) < 30, 0.0, 8.0 + 4 * np.sin(t / 7))
    coolant, fan = _coolant_and_fan(n, dt, phase_s)
    fuel_m = 1e-3 + rng.normal(0, 5e-5, n) + np.where(fan, load_kg_per_s, 0.0)
    meas = {"vehicle_speed_m_per_s": v, "fuel_rate_kg_per_s": fuel_m, "engine_speed_rad_per_s": np.full(n, 90.0),
            "coolant_temp_k": coolant}
    return CycleTrace("s#1", "s", "hybrid", 1, dt, t, meas, {"fuel_rate_kg_per_s": np.full(n, 1e-3)})


def test_a_fan_switched_by_coolant_temperature_is_unexplained_in_the_coolant_condition():
    # 1.5e-4 kg/s while the fan runs: a 2.5 kW fan at ~38 % brake efficiency on diesel (42.8 MJ/kg),
    # in a residual whose noise (5e-5 kg/s) is below it, as on steady running
    rng = np.random.default_rng(11)
    traces = [_trace(rng, 1.5e-4, 0.0), _trace(rng, 1.5e-4, 60.0)]
    hits = unexplained.scan(traces, idle_rad_per_s=80.0, allowance={})
    assert hits, "the switched load was not found"
    assert hits[0].family == "coolant temperature: switched", [h.condition for h in hits]
    assert all(h.family.startswith("coolant temperature") for h in hits), [h.condition for h in hits]
    assert hits[0].metric == "fuel_rate_kg_per_s"
    # the relay is on from the top (91 °C) down to the median: the first part of the fan's run and the
    # seconds at 91 °C before it, so its mean is the load diluted, well clear of zero
    assert "on ≥ 91 °C" in hits[0].condition
    assert 0.5e-4 < hits[0].size_ci[0] and hits[0].size_ci[1] < 1.5e-4


def test_the_same_coolant_cycle_without_the_load_is_clean():
    rng = np.random.default_rng(12)
    traces = [_trace(rng, 0.0, 0.0), _trace(rng, 0.0, 60.0)]
    assert unexplained.scan(traces, idle_rad_per_s=80.0, allowance={}) == []


def test_switched_relay_holds_its_state_between_the_levels():
    pattern = [86, 88, 91, 90, 89, 88, 87, 89, 90, 91]
    tr = _trace(np.random.default_rng(0), 0.0, 0.0, n=4 * len(pattern))
    tr.meas["coolant_temp_k"] = np.array(pattern * 4, float)
    # levels pooled from the trace: on at its 99th percentile (91 °C), off at its median (89 °C)
    fam, fn = next(v for k, v in unexplained.conditions([tr], 80.0).items()
                   if k.startswith("coolant temperature switched"))
    assert fam == "coolant temperature: switched"
    assert fn(tr).tolist() == [False, False, True, True, False, False, False, False, False, True] * 4


def test_a_drifting_residual_in_few_episodes_gets_the_episode_clustered_interval():
    # a residual that drifts over minutes, inside a condition visited four times (a minute at 36 km/h in
    # every five): clustering by episode counts four observations, the interval takes Student t on 3 dof
    rng = np.random.default_rng(13)
    n, dt = 12000, 0.1
    t = np.arange(n) * dt
    inside = (t % 300) > 240
    drift = np.cumsum(rng.normal(0, 1e-5, n))
    meas = {"vehicle_speed_m_per_s": np.where(inside, 10.0, 5.0), "fuel_rate_kg_per_s": 1e-3 + drift,
            "engine_speed_rad_per_s": np.full(n, 90.0)}
    tr = CycleTrace("s#1", "s", "hybrid", 1, dt, t, meas, {"fuel_rate_kg_per_s": np.full(n, 1e-3)})
    ep = unexplained.episodes(inside, int(round(unexplained.EPISODE_GAP_S / dt)))
    assert np.unique(ep[inside]).size == 4 and (ep[~inside] == -1).all()
    row = next(r for r in unexplained.condition_rows([tr], 80.0) if r["condition"] == "speed 30–50 km/h")
    assert row["n_episodes"] == 4
    # scipy: t.ppf(0.975, 3) = 3.182446
    assert unexplained.half_width(row) == pytest.approx(3.182446 * row["se_episodes"], rel=1e-6)
    assert unexplained.half_width(row) > unexplained.Z95 * row["se"]
