"""An independent forward model of the accumulator gas (physics.md §1.5) for validation tests."""

import numpy as np
import pandas as pd

from hhvalid.model import gas

DISPLACEMENT_M3_PER_REV = 80e-6
SHAFT_SPEED_RAD_PER_S = 157.08


class Acc:
    precharge_pa = 200e5
    precharge_temp_k = 293.15
    wall_temp_k = 303.15
    tau_pressure_exponent = 0.0


def forward(tau_s, flows, dt=0.1, volume_m3=0.035, seed=0, noise_pa=0.3e5, leak_m3_per_s_per_pa=0.0):
    """Forward (T, V_gas) integration of physics.md §1.5 driven by the oil flow [m³/s] into the accumulator.

    Returns a session frame with roller speed (0 while no flow), DDPM displacement fraction and shaft
    speed giving that flow, LP and HP pressure (Gaussian noise ``noise_pa``) and the true gas temperature.
    """
    acc = Acc()
    v_pre = gas.specific_volume_scalar(acc.precharge_pa, acc.precharge_temp_k)
    m = volume_m3 / v_pre
    temp = acc.wall_temp_k
    v_gas = m * gas.specific_volume_scalar(250e5, temp)  # soaked at 250 bar
    p, speed, disp, temps = [], [], [], []
    for q in flows:
        v = v_gas / m
        p.append(gas.pressure_pa_scalar(v, temp))
        temps.append(temp)
        speed.append(0.0 if q == 0 else 5.0)
        # commanded flow x·D·ω/2π equals the oil flow (no leakage); + x = motoring = oil out
        disp.append(-q * 2 * np.pi / (DISPLACEMENT_M3_PER_REV * SHAFT_SPEED_RAD_PER_S))
        h = dt / 20  # fine explicit sub-steps so the reference is accurate to well below the fit's CI
        for _ in range(20):
            v = v_gas / m
            q_net = q - leak_m3_per_s_per_pa * (gas.pressure_pa_scalar(v, temp) - 3e5)  # leak to the 3 bar LP side
            dv = -q_net * h / m
            temp += ((acc.wall_temp_k - temp) / tau_s * h
                     - temp / gas.cv_scalar(v, temp) * gas.dpdt_v_scalar(v, temp) * dv)
            v_gas -= q_net * h
    rng = np.random.default_rng(seed)
    t = np.arange(len(flows)) * dt
    shaft = np.where(np.array(disp) != 0, SHAFT_SPEED_RAD_PER_S, 0.0)
    return pd.DataFrame({"vehicle_speed_m_per_s": speed, "pm_displacement_fraction": disp,
                         "pm_shaft_speed_rad_per_s": shaft, "lp_pressure_pa": np.full(len(p), 3e5),
                         "hp_pressure_pa": np.array(p) + rng.normal(0, noise_pa, len(p)),
                         "true_gas_temp_k": temps},
                        index=pd.Index(t, name="time_s"))


def schedule(dt=0.1):
    q = 1.0e-3  # 1 l/s oil, ~8 l per 8 s charge (a strong regen)
    seg = []
    for charge_s, still_s, dis_s, rest_s in [(8, 60, 6, 20), (6, 90, 5, 20), (7, 45, 7, 30), (8, 120, 8, 20)]:
        seg += [q] * int(charge_s / dt) + [0.0] * int(still_s / dt) + [-q] * int(dis_s / dt) + [0.0] * int(rest_s / dt)
        seg += [-0.2 * q] * int(5 / dt)  # drive away (slow discharge, moving)
    return seg
