"""Gear strategy: the AMT shifts on another schedule than the model's (the continuous shift schedule).

The schedule is a subsystem identified from its logged inputs (:mod:`hhvalid.discover.gear_id`): every
logged shift gives the engine speed it happened at, every braking downshift its old- and new-gear speeds
(a threshold or a target rule), the braking stops the lowest gear held.

* **Screen**: the stated schedule (the start model's, presets applied) judged by the statistic each of
  its values predicts, each check's interval beyond the clean-campaign allowance
  (``gear_id.ALLOWANCE_RAD_PER_S``); its p-value (Bonferroni over the checks) is the screen's: the logged
  shifts themselves decide whether the stated schedule holds.
* **Held-out sessions**: leave one session out, the schedule fitted on the other sessions' shifts and
  what they reject applied to the held-out session's model; the share of moving time in the engaged CAN
  gear must rise on every held-out session (the screen's sign; the gain and its Newey–West p over the
  held-out cycles are in the evidence).
* **Extension**: a ``gear_strategy`` preset that the logged shifts do not reject is said as the preset;
  otherwise the rejected values (their braking rule as one) fitted on the screened cycles. The values and
  intervals identified on the calibration cycles are reported for those of the mechanism's parameters
  (``MECHANISM_PARAMETERS["gear_strategy"]``) that are schedule values; every estimate, check and fold is
  in the screen's evidence (``evidence.gear_strategy.schedule``).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from hhvalid.discover import gear_campaign, gear_id
from hhvalid.discover.mechanisms.base import Agreement, Logged, Mechanism
from hhvalid.discover.runner import CampaignModel
from hhvalid.discover.screen import Screen, untestable
from hhvalid.discover.traces import CycleTrace
from hhvalid.stats.hac import hac_ols
from hhvalid.vehicle import MECHANISM_PARAMETERS

STATISTIC = "gain in agreement with the engaged CAN gear on held-out sessions [share of moving time]"


def _identify(model: CampaignModel, overrides: dict[str, Any], cycles: Sequence[Any],
              stated_from: Sequence[Any] | None = None) -> gear_id.ScheduleId:
    return gear_campaign.identify_cycles(cycles, lambda c: model.vehicle_for(c, overrides), stated_from=stated_from)


def _reference(model: CampaignModel, overrides: dict[str, Any], cycles: Sequence[Any]) -> Any:
    """The start model's vehicle on the configuration under test (a preset applies to hybrid cycles)."""
    return model.vehicle_for(next((c for c in cycles if c.configuration != "baseline"), cycles[0]), overrides)


def _folds(tested: Sequence[Any], pool: Sequence[Any]) -> list[tuple[list[Any], list[Any]]]:
    """(fit, held) pairs: each session of the ``tested`` cycles held out (each cycle, when they lie in one
    session), the schedule fitted on the ``pool`` cycles of every other session (the truck's AMT is one for
    all sessions), or, when no other session has any, on the pool's other cycles."""
    sessions = list(dict.fromkeys(c.session_id for c in tested))
    groups = ([[c for c in tested if c.session_id == s] for s in sessions] if len(sessions) >= 2 else
              [[c] for c in tested])
    out = []
    for held in groups:
        keys, sess = {c.key for c in held}, {c.session_id for c in held}
        fit = [c for c in pool if c.session_id not in sess] or [c for c in pool if c.key not in keys]
        if fit:
            out.append((fit, held))
    return out


class GearStrategy(Mechanism):
    def alternative_value(self, current: Any) -> Any:
        return "realistic" if current == "initial" else "initial"

    def agreement(self, model: CampaignModel, cycle: Any, base: CycleTrace, other: CycleTrace,
                  overrides: dict[str, Any]) -> Agreement | None:
        """Agreement with the logged engaged gear, other schedule against current, per moving sample."""
        if "gear" not in base.meas:
            return None
        d = gear_id.agreement_change(base.time_s, base.meas["gear"], base.sim["gear"], other.sim["gear"],
                                     base.speed())
        return d, bool(np.any(np.round(other.sim["gear"]) != np.round(base.sim["gear"]))), None

    def screen(self, model: CampaignModel, overrides: dict[str, Any], cycles: Sequence[Any],
               rng: np.random.Generator) -> Screen:
        logged = [c for c in cycles if "gear" in c.frame]
        if not logged:
            return untestable(self, "no logged gear (ETC2 current gear)")
        # the shifts of every screened cycle tell of the one AMT; the model under test is the one on ``cycles``
        pool = [c for c in model.cycles if "gear" in c.frame] or logged
        sid = _identify(model, overrides, pool, stated_from=logged)
        allow = gear_id.ALLOWANCE_RAD_PER_S
        checks = [c for c in sid.checks() if c.estimate.identified]
        if not checks:
            return untestable(self, f"too few logged shifts between forward gears ({len(sid.events)})")
        p_checks = min(1.0, len(checks) * min(c.p_value(allow.get(c.parameter, 0.0)) for c in checks))
        bad = gear_id.rejected(sid, allow)
        alt = gear_id.fitted_overrides(sid, _reference(model, overrides, logged), allow)
        ys: list[np.ndarray] = []
        gs: list[np.ndarray] = []
        fold_gain: list[float] = []
        keys: list[str] = []
        fold_json: list[dict[str, Any]] = []
        for fit, held in _folds(logged, pool):
            fsid = _identify(model, overrides, fit, stated_from=held)
            fbad = gear_id.rejected(fsid, allow)
            fov = {**overrides, **gear_id.fitted_overrides(fsid, _reference(model, overrides, held), allow)}
            for c in held:
                base, other = model.trace(c, overrides), model.trace(c, fov)
                ys.append(gear_id.agreement_change(base.time_s, base.meas["gear"],
                                                   base.sim["gear"], other.sim["gear"], base.speed()))
                gs.append(np.full(ys[-1].size, len(keys)))
                keys.append(c.key)
            fold_gain.append(float(np.mean(np.concatenate(ys[-len(held):]))))
            fold_json.append({"held_out": [c.key for c in held], "rejected": fbad,
                              "fitted": {k: v for k, v in fov.items() if k not in overrides}})
        evidence: dict[str, Any] = {"kind": "agreement", "schedule": sid.to_json(), "allowance_rad_per_s": allow,
                                    "p_checks": p_checks, "folds": fold_json}
        y = np.concatenate(ys) if ys else np.empty(0)
        if y.size == 0:
            return untestable(self, "no held-out session or cycle to check the fitted schedule on")
        if np.any(y != 0):
            fit_m = hac_ols(y, np.ones((y.size, 1)), groups=np.concatenate(gs))
            stat, se, p_held = float(fit_m.beta[0]), float(fit_m.se[0]), float(fit_m.p[0])
        else:  # no fold changed the model: nothing gained
            stat, se, p_held = 0.0, 0.0, 1.0
        for f, gain in zip(fold_json, fold_gain):
            f["gain"] = gain
        evidence.update({"mean": stat, "se": se, "p_held_out": p_held, "alternative": alt})
        amp = {c.parameter: c.deviation for c in checks if c.parameter in bad}
        amp_ci = {c.parameter: (c.estimate.ci[0] - c.stated, c.estimate.ci[1] - c.stated)
                  for c in checks if c.parameter in bad}
        # the logged shifts decide whether the stated schedule holds (p of the checks); the fitted one must
        # then agree better with the engaged gear on every held-out session ("sign": the direction of the gain)
        return Screen(self.id, STATISTIC, stat, p_checks,
                      f"{self.where}: {len(sid.events)} logged shifts, braking rule {sid.form or 'not identified'}",
                      amplitude=amp, amplitude_ci=amp_ci, sign_ok=bool(fold_gain) and min(fold_gain) > 0,
                      n=int(y.size), p_hac=p_held,
                      note=("the stated schedule is held by the logged shifts (every value inside its interval ± "
                            "the clean-campaign allowance)" if not bad else
                            "continuous schedule identified from the logged shifts; held-out sessions judge it"),
                      cycle_keys=keys, alternative=alt, evidence=evidence)

    def logged_identification(self, model: CampaignModel, cycles: Sequence[Any]
                              ) -> tuple[dict[str, Logged], str | None]:
        """The identified schedule values with their intervals on ``cycles`` (the calibration cycles)."""
        logged = [c for c in cycles if "gear" in c.frame]
        if not logged:
            return {}, "no logged gear on the calibration cycles"
        sid = _identify(model, {}, logged)
        alt = gear_id.fitted_overrides(sid, _reference(model, {}, logged), gear_id.ALLOWANCE_RAD_PER_S)
        if set(alt) <= {"driveline.gear_strategy"}:
            return {}, None  # a preset explains the shifts: its values are the preset's (evidence: schedule)
        bad = set(gear_id.rejected(sid, gear_id.ALLOWANCE_RAD_PER_S))
        if bad & set(gear_id.BRAKING_RULE):
            bad |= set(gear_id.BRAKING_RULE)
        est = {p: e for p, e in sid.estimates.items() if p in bad and p in self.parameters and e.identified}
        if sid.form == "target":
            est.pop(gear_id.PARAM_BRAKE, None)  # the speed braking downshifts happened at, not a threshold
        else:
            est.pop(gear_id.PARAM_BRAKE_TO, None)
        return {p: (e.value, e.ci, gear_id.CI_METHOD) for p, e in est.items()}, None


MECHANISM = GearStrategy(
    "gear_strategy", "structural", MECHANISM_PARAMETERS["gear_strategy"], "gear", 0,
    "the AMT shifts on another schedule than the model's",
    "logged shifts between forward gears (CAN ETC2 current gear, neutral bridged)", needs=("gear",),
    rig_effect="gear_strategy", interval_method=gear_id.CI_METHOD)
