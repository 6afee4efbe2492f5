"""Cooling τ from standstill sag, on pressure traces made by an independent forward gas model."""

import numpy as np
import pandas as pd
import pytest

from hhvalid.model import gas
from hhvalid.validate.cooling import fit_session_tau, gas_temperature_k, pooled_tau, standstill_windows


class _Acc:
    precharge_pa = 200e5
    precharge_temp_k = 293.15
    wall_temp_k = 303.15
    tau_pressure_exponent = 0.0


def _forward(tau_s, flows, dt=0.1, volume_m3=0.035, seed=0, noise_pa=0.3e5):
    """Forward (T, V_gas) integration of physics.md §1.5 driven by the oil flow [m³/s] into the accumulator.

    Returns a session frame with roller speed (0 while no flow), displacement fraction (±0.5 when flowing)
    and the measured HP pressure (Gaussian noise ``noise_pa``).
    """
    acc = _Acc()
    v_pre = gas.specific_volume_scalar(acc.precharge_pa, acc.precharge_temp_k)
    m = volume_m3 / v_pre
    temp = acc.wall_temp_k
    v_gas = m * gas.specific_volume_scalar(250e5, temp)  # soaked at 250 bar
    p, speed, disp = [], [], []
    for q in flows:
        v = v_gas / m
        p.append(gas.pressure_pa_scalar(v, temp))
        speed.append(0.0 if q == 0 else 5.0)
        disp.append(0.0 if q == 0 else (-0.5 if q > 0 else 0.5))
        h = dt / 20  # fine explicit sub-steps so the reference is accurate to well below the fit's CI
        for _ in range(20):
            v = v_gas / m
            dv = -q * h / m
            temp += ((acc.wall_temp_k - temp) / tau_s * h
                     - temp / gas.cv_scalar(v, temp) * gas.dpdt_v_scalar(v, temp) * dv)
            v_gas -= q * h
    rng = np.random.default_rng(seed)
    t = np.arange(len(flows)) * dt
    return pd.DataFrame({"vehicle_speed_m_per_s": speed, "pm_displacement_fraction": disp,
                         "hp_pressure_pa": np.array(p) + rng.normal(0, noise_pa, len(p))},
                        index=pd.Index(t, name="time_s"))


def _schedule(dt=0.1):
    q = 1.0e-3  # 1 l/s oil, ~8 l per 8 s charge (a strong regen)
    seg = []
    for charge_s, still_s, dis_s, rest_s in [(8, 60, 6, 20), (6, 90, 5, 20), (7, 45, 7, 30), (8, 120, 8, 20)]:
        seg += [q] * int(charge_s / dt) + [0.0] * int(still_s / dt) + [-q] * int(dis_s / dt) + [0.0] * int(rest_s / dt)
        seg += [-0.2 * q] * int(5 / dt)  # drive away (slow discharge, moving)
    return seg


def test_reconstructed_temperature_matches_forward_model():
    # noise-free: the pressure-driven reconstruction must reproduce the forward model's gas temperature
    acc = _Acc()
    flows = _schedule()
    frame = _forward(300.0, flows, noise_pa=0.0)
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
    frame = _forward(tau_true, _schedule(), seed=int(tau_true))
    wins = standstill_windows(frame)
    assert len(wins) == 4
    fit = fit_session_tau("s1", frame, _Acc())
    assert fit is not None and fit.n_windows == 4
    lo, hi = fit.tau_ci_s
    assert lo < tau_true < hi, fit.tau_ci_s
    assert fit.tau_s == pytest.approx(tau_true, rel=0.25)
    # sag: the fit reproduces the measured sag within the noise of two 0.5 s means (~0.1 bar)
    for w in fit.windows:
        assert w.sag_fit_pa == pytest.approx(w.sag_test_pa, abs=0.3e5)
        assert w.sag_test_pa > 0


def test_pooled_tau_is_between_sessions():
    f1 = fit_session_tau("a", _forward(300.0, _schedule(), seed=1), _Acc())
    f2 = fit_session_tau("b", _forward(300.0, _schedule(), seed=2), _Acc())
    tau, (lo, hi) = pooled_tau([f1, f2])
    assert min(f1.tau_s, f2.tau_s) <= tau <= max(f1.tau_s, f2.tau_s)
    assert lo < 300.0 < hi


def test_no_window_without_a_charge():
    frame = _forward(300.0, [0.0] * 1000)
    assert standstill_windows(frame) == []
    assert fit_session_tau("s", frame, _Acc()) is None
