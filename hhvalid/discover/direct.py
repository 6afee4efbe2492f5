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
    """
    tm, ts, gs, keys = [], [], [], []
    for g, c in enumerate(cycles):
        tr = model.trace(c, overrides)
        if "pm_torque_nm" not in tr.meas:
            continue
        tm.append(np.abs(np.nan_to_num(tr.meas["pm_torque_nm"])))
        ts.append(np.abs(np.nan_to_num(tr.sim["pm_torque_nm"])))
        gs.append(np.full(tm[-1].size, g))
        keys.append(c.key)
    if not tm:
        return untestable(m, "no logged DDPM torque")
    a, b, grp = np.concatenate(tm), np.concatenate(ts), np.concatenate(gs)
    active = a > 5.0
    if active.sum() < 200:
        return untestable(m, "too little DDPM activity")
    q99, level, q999 = np.quantile(a[active], [0.99, 0.995, 0.999])
    width = float((q999 - q99) / q999)
    demand = b > 1.05 * level
    veh = model.vehicle_for(next(c for c in cycles if c.key == keys[0]), overrides)
    ratio = float(veh.ddpm.pto_ratio)
    name = m.parameters[0]
    limit0 = float(model.value(name, overrides))
    est = float(level * ratio)
    pinned = a >= 0.97 * level
    se = float(np.std(a[pinned], ddof=1) / np.sqrt(max(stats.effective_sample_size(a[pinned]), 1.0))) \
        if pinned.sum() > 2 else float("nan")
    u = float(np.sqrt(se**2 + (TORQUE_U_REL * level) ** 2 + (PLATEAU_DEFINITION_U_REL * level) ** 2)) * ratio
    ci = (est - 1.96 * u - limit0, est + 1.96 * u - limit0)
    where = f"{m.where}: top-1 % width {100 * width:.1f} %, plateau {level:.0f} N·m, {int(demand.sum())} samples above it"
    plateau = width < PLATEAU_WIDTH
    evidence = {"kind": "plateau", "level_nm": float(level), "width": width, "limit_model_nm": limit0,
                "u_nm": u}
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
                  note="" if plateau else f"no torque plateau (top-1 % width {100 * width:.1f} %)", **common)
