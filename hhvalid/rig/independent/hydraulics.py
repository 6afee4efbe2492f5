"""The pump/motor of the independent truck: torque losses, leakage, isolation valve and valve lag.

Loss law (a Wilson-type split, not the affine power-loss model of the project's model): at
displacement fraction x (0..1) the ideal torque is x·T_full with T_full = D·Δp/2π, and the unit loses

    T_loss = c_p·T_full·(0.3 + 0.7·x) + c_v·ω + T_c

(pressure-proportional friction of the active and idling cylinders, viscous drag, Coulomb drag).
Motoring: T = x·T_full − T_loss; pumping: |T| = x·T_full + T_loss.

Leakage from HP to LP grows as a power of the pressure difference with a speed term,

    q_leak = k·q_ref·(Δp/Δp_ref)^n·(0.5 + 0.5·ω/ω_ref)   (n = 1.25: partly turbulent seat leakage)

and flows only while the isolation valve between the accumulator and the unit is open: the valve
closes after the unit has idled (x = 0) for ``ISOLATION_DELAY_S`` and opens again on the next
displacement command. The displacement follows its command with a first-order valve-timing lag.
"""

from __future__ import annotations

import math

from numba import njit

C_PRESSURE = 0.022           # pressure-friction coefficient [-] (≈ 3 % torque loss at full stroke)
C_VISCOUS_PER_M3 = 5.0e1     # viscous drag per displacement [N·m·s/rad per m³/rev] (0.004 N·m·s at 80 cc)
T_COULOMB_PER_M3 = 2.5e4     # Coulomb drag per displacement [N·m per m³/rev] (2 N·m at 80 cc)
LEAK_REF_M3_PER_S = 0.025e-3 / 60.0   # 0.025 l/min at Δp_ref and ω_ref (a tight digital-displacement unit)
LEAK_DP_REF_PA = 300.0e5
LEAK_EXPONENT = 1.25
LEAK_W_REF_RAD_PER_S = 157.0  # 1500 rpm
ISOLATION_DELAY_S = 4.0
DISPLACEMENT_LAG_S = 0.04     # about one shaft revolution at 1500 rpm: the valves act once per stroke


@njit(cache=True)
def loss_torque_nm(x: float, w: float, dp: float, disp: float, loss_scale: float) -> float:
    t_full = disp * max(dp, 0.0) / (2.0 * math.pi)
    return loss_scale * (C_PRESSURE * t_full * (0.3 + 0.7 * x) + C_VISCOUS_PER_M3 * disp * abs(w)
                         + T_COULOMB_PER_M3 * disp * (1.0 if abs(w) > 1.0 else abs(w)))


@njit(cache=True)
def shaft_torque_nm(x: float, motoring: bool, w: float, dp: float, disp: float, loss_scale: float) -> float:
    """Shaft torque (+ motoring, − pumping or drag) at displacement fraction ``x``."""
    t_full = disp * max(dp, 0.0) / (2.0 * math.pi)
    loss = loss_torque_nm(x, w, dp, disp, loss_scale)
    if x <= 0.0:
        return -(C_VISCOUS_PER_M3 * disp * abs(w) + T_COULOMB_PER_M3 * disp * min(abs(w), 1.0)) * loss_scale
    if motoring:
        return x * t_full - loss
    return -(x * t_full + loss)


@njit(cache=True)
def displacement_for(want_nm: float, motoring: bool, w: float, dp: float, disp: float, loss_scale: float) -> float:
    """Displacement fraction that gives the wanted shaft torque (0 when it cannot be given), 0..1."""
    t_full = disp * max(dp, 0.0) / (2.0 * math.pi)
    if t_full <= 1e-6:
        return 0.0
    drag = loss_scale * (C_VISCOUS_PER_M3 * disp * abs(w) + T_COULOMB_PER_M3 * disp * min(abs(w), 1.0))
    cp = loss_scale * C_PRESSURE
    if motoring:
        x = (want_nm + drag + 0.3 * cp * t_full) / (t_full * (1.0 - 0.7 * cp))
    else:
        x = (abs(want_nm) - drag - 0.3 * cp * t_full) / (t_full * (1.0 + 0.7 * cp))
    return min(max(x, 0.0), 1.0)


@njit(cache=True)
def leakage_m3_per_s(dp: float, w: float, leak_scale: float) -> float:
    if dp <= 0.0:
        return 0.0
    speed = 0.5 + 0.5 * abs(w) / LEAK_W_REF_RAD_PER_S
    return leak_scale * LEAK_REF_M3_PER_S * (dp / LEAK_DP_REF_PA) ** LEAK_EXPONENT * speed


@njit(cache=True)
def lag(x: float, x_cmd: float, dt: float) -> float:
    return x + (x_cmd - x) * min(dt / DISPLACEMENT_LAG_S, 1.0)
