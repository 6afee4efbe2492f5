"""Cooling τ from standstill sag, on pressure traces made by an independent forward gas model."""

import pytest

from hhvalid.model import gas
from hhvalid.validate.cooling import fit_session_tau, gas_temperature_k, pooled_tau, standstill_windows
from hhvalid.vehicle import load_vehicle

from .gas_forward import Acc, forward, schedule


def _truck(leakage_scale=0.0):
    """The forward model's accumulator on the paper truck (35 l, no foam, 200 bar at 20 °C, wall 30 °C)."""
    return load_vehicle("paper-truck").with_overrides({"accumulator.foam_solid_fraction": 0.0,
                                                       "accumulator.precharge_pa": 200e5,
                                                       "ddpm.leakage_scale": leakage_scale})


def test_reconstructed_temperature_matches_forward_model():
    # noise-free: the pressure-driven reconstruction must reproduce the forward model's gas temperature
    acc = Acc()
    flows = schedule()
    frame = forward(300.0, flows, noise_pa=0.0)
    t = frame.index.to_numpy()
    temp = gas_temperature_k(t, frame["hp_pressure_pa"].to_numpy(), 300.0, acc.wall_temp_k,
                             acc.precharge_pa, acc.precharge_temp_k)
    # forward temperature recomputed from (p, v): only compare the peak rise after the first charge
    # BWR + §1.5: an 8 l adiabatic-ish charge from 250 bar heats N2 by tens of K; the reconstruction is
    # a second-order scheme at 0.1 s, so 0.5 K is its discretisation budget here
    i = int(8 / 0.1)
    v_pre = gas.specific_volume_scalar(acc.precharge_pa, acc.precharge_temp_k)
    m = 0.035 / v_pre
    v_gas = m * gas.specific_volume_scalar(250e5, acc.wall_temp_k) - 1.0e-3 * 8.0
    p_i = frame["hp_pressure_pa"].iloc[i]
    # invert P(v, T) = p_i for T at the known gas volume
    from scipy.optimize import brentq
    t_true = brentq(lambda tt: gas.pressure_pa_scalar(v_gas / m, tt) - p_i, 250, 450)
    assert temp[i] - acc.wall_temp_k > 20.0
    assert temp[i] == pytest.approx(t_true, abs=0.5)


@pytest.mark.parametrize("tau_true", [120.0, 600.0])
def test_fitted_tau_covers_truth(tau_true):
    frame = forward(tau_true, schedule(), seed=int(tau_true))
    wins = standstill_windows(frame)
    assert len(wins) == 4
    fit = fit_session_tau("s1", frame, _truck())
    assert fit is not None and fit.n_windows == 4
    lo, hi = fit.tau_ci_s
    assert lo < tau_true < hi, fit.tau_ci_s
    assert fit.tau_s == pytest.approx(tau_true, rel=0.25)
    # sag: the fit reproduces the measured sag within the noise of two 0.5 s means (~0.1 bar)
    for w in fit.windows:
        assert w.sag_fit_pa == pytest.approx(w.sag_test_pa, abs=0.3e5)
        assert w.sag_test_pa > 0


def test_pooled_tau_is_between_sessions():
    f1 = fit_session_tau("a", forward(300.0, schedule(), seed=1), _truck())
    f2 = fit_session_tau("b", forward(300.0, schedule(), seed=2), _truck())
    tau, (lo, hi) = pooled_tau([f1, f2])
    assert min(f1.tau_s, f2.tau_s) <= tau <= max(f1.tau_s, f2.tau_s)
    assert lo < 300.0 < hi


def test_no_window_without_a_charge():
    frame = forward(300.0, [0.0] * 1000)
    assert standstill_windows(frame) == []
    assert fit_session_tau("s", frame, _truck()) is None


def test_stated_leakage_is_not_read_as_cooling():
    # the DD machine leaks k·Δp out of the HP side even at standstill (hhvalid.model.ddpm); here 4× the
    # default 1.1e-14 m³/(s·Pa) (≈ 0.1 l/min at 380 bar), which drops the pressure by a few bar a
    # minute, as much as the cooling does at τ = 600 s
    k = 4 * 1.1e-14
    frame = forward(600.0, schedule(), seed=5, leak_m3_per_s_per_pa=k)
    stated = fit_session_tau("s", frame, _truck(leakage_scale=4.0))
    assert stated.tau_ci_s[0] < 600.0 < stated.tau_ci_s[1]
    ignored = fit_session_tau("s", frame, _truck(leakage_scale=0.0))
    assert ignored.tau_ci_s[1] < 600.0  # leakage read as cooling: τ biased low


def test_a_stated_isolation_valve_stops_the_stated_leak_in_the_window():
    # a unit behind an isolation valve leaks only until the valve closes after its last stroke: with a
    # zero close delay the standstill sag is the gas's alone, whatever leak the vehicle states
    frame = forward(600.0, schedule(), seed=5, leak_m3_per_s_per_pa=0.0)
    valved = _truck(leakage_scale=4.0).with_overrides({"ddpm.isolation_valve_close_delay_s": 0.0})
    fit = fit_session_tau("s", frame, valved)
    assert fit.tau_ci_s[0] < 600.0 < fit.tau_ci_s[1]
    # control: the same stated leak without the valve is subtracted from a sag it is not in (τ read high)
    always = fit_session_tau("s", frame, _truck(leakage_scale=4.0))
    assert always.tau_ci_s[0] > 600.0
