"""Direct signatures that need no model sensitivity: the p–V of charging events (pre-charge) and the
plateau of the logged DDPM torque (PTO torque limit). Both read the logs; they size the mechanism too.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from scipy import stats as sps

from hhvalid.discover import stats
from hhvalid.discover.runner import CampaignModel
from hhvalid.discover.screen import Screen, untestable
from hhvalid.model.roadload import coefficients, equivalent_mass_kg, road_load_force_n
from hhvalid.stats.hac import hac_ols
from hhvalid.validate.cooling import gas_temperature_k
from hhvalid.validate.energy import precharge_check

if TYPE_CHECKING:  # the mechanisms import these screens: the type only
    from hhvalid.discover.mechanisms.base import Mechanism

# -- p–V: pre-charge from charging events -----------------------------------------------------------

#: relative standard uncertainty of the oil volume from commanded displacement × shaft speed: a
#: Digital Displacement pump's volumetric efficiency is 97–99 % (docs/physics.md §3.2), not measured here
PV_FLOW_U_REL = 0.015


def screen_precharge(m: Mechanism, model: CampaignModel, overrides: dict[str, Any], cycles: Sequence[Any],
                     min_events: int = 5) -> Screen:
    """Pre-charge from the logged p–V of charging events (validate's check) against the model's value.

    Each regeneration event gives one estimate (oil added from the logged displacement and shaft
    speed, gas state from the logged pressure); the events are treated as independent repeats
    (Student t). This signature uses the logs only, so a mis-modelled regeneration torque or
    controller cannot imitate it.
    """
    est: list[float] = []
    keys = []
    p0 = float(model.value(m.parameters[0], overrides))
    for c in cycles:
        veh = model.vehicle_for(c, overrides)
        f = c.frame
        if "hp_pressure_pa" not in f:
            continue
        acc = veh.accumulator
        t = f.index.to_numpy(float)
        temp = gas_temperature_k(t, f["hp_pressure_pa"].to_numpy(float), acc.tau_s, acc.wall_temp_k,
                                 acc.precharge_pa, acc.precharge_temp_k,
                                 tau_pressure_exponent=acc.tau_pressure_exponent)
        chk = precharge_check(f, temp, veh)
        if chk is not None:
            est.extend(chk.per_event_pa)
            keys.append(c.key)
    if len(est) < min_events:
        return untestable(m, f"only {len(est)} charging events with a p–V estimate")
    a = np.asarray(est) - p0
    mean = float(a.mean())
    se = float(a.std(ddof=1) / np.sqrt(a.size))
    # the oil volume comes from the *commanded* flow: its error is shared by every event (Type B)
    u = float(np.hypot(se, PV_FLOW_U_REL * (p0 + mean)))
    tq = float(sps.t.ppf(0.975, a.size - 1))
    p = float(2 * sps.norm.sf(abs(mean / u))) if u > 0 else 0.0
    name = m.parameters[0]
    return Screen(m.id, "pre-charge from p–V minus the model's [Pa]", mean, p,
                  f"{m.where}: {a.size} charging events", amplitude={name: mean},
                  amplitude_ci={name: (mean - max(tq * se, 1.96 * u), mean + max(tq * se, 1.96 * u))},
                  sign_ok=bool(np.sign(mean) == m.sign),
                  n=int(a.size), p_hac=p, note="direct signature (p–V), events as independent repeats",
                  cycle_keys=keys, evidence={"kind": "pv", "per_event_pa": [float(x) for x in est],
                                             "model_pa": p0})


# -- torque plateau: PTO torque limit ------------------------------------------------------------------

#: a clipped torque: the top 1 % of |T| (its 99–99.9 % quantiles) lies within 5 %. Measured on the
#: detection harness (2 cycles, dyno coast-down): clean and other-mechanism campaigns 6.0–19 % (shared
#: plant 6.0–8.7 %, independent 11.8–19 %), clipped ones 0.5–0.8 % on the shared plant and 2.2–4.3 % on
#: the independent one, whose logged torque is the unit's own displacement × Δp estimate (≈ 1.5 % noise)
PLATEAU_WIDTH = 0.05
TORQUE_U_REL = 0.01     # Type-B relative standard uncertainty of the logged DDPM torque (1 %)
#: where the limit acts against where the torque is logged: a unit's logged torque is its own estimate
#: (displacement × Δp, after the command's slew and lag), which sits up to 3.1 % below the torque limit it
#: is clipped at (rig, hidden limits 341–420 N·m: plateau/limit 0.969–0.977 on the independent plant,
#: 0.99–1.01 on the shared one, seeds 0–4). Rectangular over 3.1 %: u = 0.031/√3
PLATEAU_DEFINITION_U_REL = 0.031 / 3 ** 0.5


#: a held-back flat top: where the logged torque sits on its top (within 3 % of the level) while the unit
#: had displacement in reserve (|x| below this: at that pressure it could have given more) and the logged
#: motion needed more than it gave, the torque was held at a ceiling, not at the unit's capacity nor at
#: a demand that happened to be flat. On the independent plant a limit at 0.81–0.84 × stated is reached
#: in one braking event per cycle (~1.5 s, 0.7 % of the active samples: the top-1 % band straddles it,
#: width 4–7 %), there at |x| 0.87–0.97 while clean campaigns reach their top at full displacement
RESERVE_FRACTION = 0.97
#: the motion's demand exceeds the logged torque by more than this: the demand from logged motion
#: (m_eq·a + road load)·v/ω ignores the unit's efficiency, the engine's drag and any friction braking, so
#: where the unit met the demand it reads up to 1.18 × the logged torque at the top with displacement in
#: reserve (clean campaigns of the shared plant, seeds 0–9, 25–45 samples each), 1.25 × on 1–2 isolated
#: samples of the independent one, and up to 1.26 × where the AMT holds lower gears (gear_strategy
#: "initial" on the independent plant: the engine's drag takes more of the braking); clipped samples read
#: 1.32–1.41 × (independent plant, limits 0.81 and 0.84 × stated, seeds 0 and 1)
DEMAND_MARGIN = 0.25
#: [s] held-back flat top needed: clean campaigns of both plants (seeds 0–9) show at most 0.1 s of it and
#: gear_strategy "initial" campaigns 0.3 s (isolated samples on a torque ramp); a limit at 0.81–0.84 ×
#: stated 1.1–1.7 s per cycle (independent plant, the whole 2-cycle session 2.6–2.9 s)
MIN_HELD_S = 1.0


def motion_demand_nm(speed_m_per_s: np.ndarray, accel_m_per_s2: np.ndarray, shaft_speed_rad_per_s: np.ndarray,
                     vehicle: Any) -> np.ndarray:
    """The torque at the DDPM shaft the logged motion asks for [N·m], signed as the wheel power (+ driving,
    − braking): (m_eq·a + F_road(v))·v/ω, with m_eq declutched (no engine inertia) and a the logged
    speed's slope (:meth:`hhvalid.discover.traces.CycleTrace.accel`). An upper bound of the unit's share
    where the unit alone would act: the engine and the brakes take any rest."""
    v = np.nan_to_num(np.asarray(speed_m_per_s, float))
    f0, f1, f2 = coefficients(vehicle)
    power_w = (float(equivalent_mass_kg(vehicle, 0.0)) * np.asarray(accel_m_per_s2, float)
               + road_load_force_n(v, f0, f1, f2)) * v
    return power_w / np.maximum(np.abs(np.nan_to_num(np.asarray(shaft_speed_rad_per_s, float))), 1.0)


def held_back(torque_nm: np.ndarray, displacement_fraction: np.ndarray, demand_nm: np.ndarray) -> np.ndarray:
    """Samples where the unit gave less torque than the logged motion asked (by ``DEMAND_MARGIN``, the same
    direction) while it had displacement in reserve (``RESERVE_FRACTION``)."""
    t = np.abs(np.nan_to_num(torque_nm))
    x = np.nan_to_num(displacement_fraction)
    d = np.nan_to_num(demand_nm)
    return (t > 5.0) & (np.abs(x) < RESERVE_FRACTION) & (np.sign(x) == np.sign(d)) & \
        (np.abs(d) >= (1.0 + DEMAND_MARGIN) * t)


def screen_torque_plateau(m: Mechanism, model: CampaignModel, overrides: dict[str, Any], cycles: Sequence[Any]
                          ) -> Screen:
    """A ceiling in the logged DDPM torque below the model's limit.

    Plateau: the 99.0–99.9 % quantiles of the logged |T| lie within ``PLATEAU_WIDTH``; its level
    (99.5 %) × the PTO ratio estimates the limit at the PTO shaft. Significance: where the model demands
    more than the plateau, the model's torque exceeds the logged one (Newey–West); where it never does
    (a truck whose controller asks less than the model's), the flat top itself is the evidence: its level
    against the stated limit, z = (limit − level·ratio)/u with u the plateau's standard error ⊕ the
    torque's Type-B terms. No clean campaign of either rig plant has a flat top (top-1 % width 6–18 % on
    seeds 0–6), so a plateau is not model form. Without a plateau the mechanism is not indicated,
    whatever the torque difference (a softer controller is not a limit).

    A limit the truck reaches rarely (one braking event a cycle) fills less than the top 1 %; its flat
    top is then read as held back (:func:`held_back`): at least ``MIN_HELD_S`` on the top with
    displacement in reserve while the logged motion asked for more. That is evidence the demand exceeded
    a ceiling; the plateau's level is then the median of those samples.
    """
    tm, ts, gs, hs, dts, keys = [], [], [], [], [], []
    motion = ("pm_displacement_fraction", "pm_shaft_speed_rad_per_s", "vehicle_speed_m_per_s")
    for g, c in enumerate(cycles):
        tr = model.trace(c, overrides)
        if "pm_torque_nm" not in tr.meas:
            continue
        tm.append(np.abs(np.nan_to_num(tr.meas["pm_torque_nm"])))
        ts.append(np.abs(np.nan_to_num(tr.sim["pm_torque_nm"])))
        gs.append(np.full(tm[-1].size, g))
        dts.append(np.full(tm[-1].size, tr.dt_s))
        if all(k in tr.meas for k in motion):
            d = motion_demand_nm(tr.speed(), tr.accel(), tr.meas["pm_shaft_speed_rad_per_s"],
                                 model.vehicle_for(c, overrides))
            hs.append(held_back(tr.meas["pm_torque_nm"], tr.meas["pm_displacement_fraction"], d))
        else:  # not logged: no held-back evidence
            hs.append(np.zeros(tm[-1].size, bool))
        keys.append(c.key)
    if not tm:
        return untestable(m, "no logged DDPM torque")
    a, b, grp = np.concatenate(tm), np.concatenate(ts), np.concatenate(gs)
    active = a > 5.0
    if active.sum() < 200:
        return untestable(m, "too little DDPM activity")
    q99, level, q999 = np.quantile(a[active], [0.99, 0.995, 0.999])
    width = float((q999 - q99) / q999)
    held = np.concatenate(hs) & (a >= 0.97 * level)
    held_s = float(np.sum(np.concatenate(dts)[held]))
    by_width, by_hold = width < PLATEAU_WIDTH, held_s >= MIN_HELD_S
    pinned = a >= 0.97 * level
    if by_hold and not by_width:  # the flat top is the held-back samples, not the top 1 %
        level, pinned = float(np.median(a[held])), held
    demand = b > 1.05 * level
    veh = model.vehicle_for(next(c for c in cycles if c.key == keys[0]), overrides)
    ratio = float(veh.ddpm.pto_ratio)
    name = m.parameters[0]
    limit0 = float(model.value(name, overrides))
    est = float(level * ratio)
    se = float(np.std(a[pinned], ddof=1) / np.sqrt(max(stats.effective_sample_size(a[pinned]), 1.0))) \
        if pinned.sum() > 2 else float("nan")
    u = float(np.sqrt(se**2 + (TORQUE_U_REL * level) ** 2 + (PLATEAU_DEFINITION_U_REL * level) ** 2)) * ratio
    ci = (est - 1.96 * u - limit0, est + 1.96 * u - limit0)
    where = (f"{m.where}: top-1 % width {100 * width:.1f} %, held back on the top {held_s:.1f} s, plateau "
             f"{level:.0f} N·m, {int(demand.sum())} samples above it")
    plateau = by_width or by_hold
    evidence = {"kind": "plateau", "level_nm": float(level), "width": width, "held_back_s": held_s,
                "route": "top-1 % width" if by_width else "held-back flat top" if by_hold else "none",
                "limit_model_nm": limit0, "u_nm": u}
    common: dict[str, Any] = dict(amplitude={name: est - limit0}, amplitude_ci={name: ci}, sign_ok=bool(plateau and est < limit0),
                  cycle_keys=keys, start={name: limit0}, evidence=evidence)
    if demand.sum() < 20:
        if not plateau:
            return untestable(m, f"the model never demands more than the logged ceiling and the logged torque "
                                 f"has no flat top ({where})")
        z = (limit0 - est) / u if u > 0 else float("inf")
        p = float(2.0 * sps.norm.sf(abs(z)))
        return Screen(m.id, "stated limit − logged flat top × PTO ratio [N·m]", float(limit0 - est), p,
                      f"{where}; the logged flat top against the stated limit", n=int(pinned.sum()), p_hac=p,
                      note="direct signature (logged torque flat top; the model never demands more)", **common)
    fit = hac_ols((b - a)[demand], np.ones((int(demand.sum()), 1)), groups=grp[demand])
    p = float(fit.p[0]) if plateau else 1.0
    return Screen(m.id, "model − logged |T| above the plateau [N·m]", float(fit.beta[0]), p, where,
                  n=int(demand.sum()), p_hac=float(fit.p[0]),
                  note="" if plateau else f"no torque plateau (top-1 % width {100 * width:.1f} %, held back "
                                          f"{held_s:.1f} s)", **common)
