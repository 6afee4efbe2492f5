"""The shift schedule identified from the logged gear (hhvalid.discover.gear_id) on both rig plants.

    python bench/bench_gear_id.py [--plants shared,independent] [--seeds 0,1,2,3,4] [--from-variant NAME]
                                  [--allowance]

For each plant and seed: a clean campaign and one with ``gear_strategy`` hidden (the truck runs the
``initial`` braking rule: down as soon as the lower gear's speed is at or below the up-shift speed),
built (or reused) by the detection harness under ``$HHVALID_HARNESS_CACHE``. Prints per campaign the
braking rule's form, each estimate with its 95 % interval beside the plant's truth, the stated values'
checks (gap beyond the interval and whether it exceeds the clean-campaign allowance,
:data:`hhvalid.discover.gear_id.ALLOWANCE_RAD_PER_S`) and the leave-one-session-out engaged-gear agreement
before → after with the rejected parameters fitted.

``--allowance`` measures the allowance instead: the largest |estimate − stated| per parameter over the
clean campaigns (from the vehicle file as stated) and, for a stated braking target, over the hidden
campaigns from ``hybrid-initial`` (trucks that run the stated target rule); seeds 0, 1, 2.

The plants' true schedules, read from their code (the identifier is not tuned to them): the shared plant
runs the model's binary map (hhvalid/rig/plant.py → model.gearbox.select_gear): ``realistic`` = braking
down-shift below the stated braking speed, ``initial`` = down to the lowest gear at or below the up-shift
speed. The independent AMT (hhvalid/rig/independent/loop.py ``_target_gear``) is load-dependent: up-shift
at 0.80–1.15 × the stated speed with load, driving down-shift at 1.00–1.25 × the stated one, coasting
down-shift at 0.95 × it, braking as the shared plant's (one gear at a time, ``initial``: the lower gear
below the up-shift speed).
"""

from __future__ import annotations

import argparse
import json
import math

from hhvalid import harness
from hhvalid.discover import gear_campaign as GC
from hhvalid.discover import gear_id as G
from hhvalid.discover.runner import CampaignModel
from hhvalid.pipeline import prepare_campaign

SHORT = {G.PARAM_UP: "up", G.PARAM_DOWN: "down", G.PARAM_COAST: "coast", G.PARAM_BRAKE: "brake",
         G.PARAM_BRAKE_TO: "brake_to"}
HIDDEN = {"gear_strategy": {"strategy": "initial"}}


def plant_truth(plant: str, vehicle, initial: bool) -> dict[str, str]:
    """The plant's true schedule in the model's terms (module docstring), as text."""
    d = vehicle.driveline
    up, down, brake = (d.upshift_engine_speed_rad_per_s, d.downshift_engine_speed_rad_per_s,
                       d.braking_downshift_engine_speed_rad_per_s)
    out = {"brake_to": f"{up:.1f}" if initial else "-", "brake": "governor" if initial else f"{brake:.1f}"}
    if plant == "independent":
        out.update(up=f"{0.8 * up:.0f}-{1.15 * up:.0f}", down=f"{down:.0f}-{1.25 * down:.0f}", coast=f"{0.95 * down:.1f}")
    else:
        out.update(up=f"{up:.1f}", down=f"{down:.1f}", coast=out["brake"])
    return out


def run(plant: str, seed: int, hidden: bool, from_variant: str | None, gain: bool = True) -> dict:
    folder, truth = harness.campaign(harness.Case(plant, seed, HIDDEN if hidden else {}))
    prep = prepare_campaign(folder)
    model = CampaignModel(prep, from_variant)
    sid = GC.identify_cycles(model.cycles, lambda c: model.vehicle_for(c, {}))
    res = {"plant": plant, "seed": seed, "hidden": hidden, "id": sid,
           "truth": plant_truth(plant, prep.vehicle, hidden)}
    if gain:
        res["folds"] = GC.session_folds(model, model.cycles, allowance=G.ALLOWANCE_RAD_PER_S)
    return res


def show(r: dict) -> None:
    sid = r["id"]
    est = "  ".join(f"{SHORT[k]} {e.value:.1f} [{e.ci[0]:.1f}, {e.ci[1]:.1f}] (truth {r['truth'][SHORT[k]]}, "
                    f"n={e.n_events})" for k, e in sid.estimates.items() if k in SHORT and e.identified)
    chk = "  ".join(f"{SHORT[c.parameter]} dev {c.deviation:+.1f} gap {c.gap:.1f}"
                    f"{' REJECTED' if c.excludes(G.ALLOWANCE_RAD_PER_S.get(c.parameter, 0.0)) else ''}"
                    for c in sid.checks() if c.estimate.identified)
    print(f"{r['plant']:<11} seed {r['seed']} {'gear_strategy hidden' if r['hidden'] else 'clean':<20} "
          f"form {sid.form}, lowest braking gear {sid.lowest_braking_gear} {sid.lowest_gear_counts}")
    print(f"    estimates [rad/s]: {est}")
    print(f"    stated checks: {chk}")
    if "folds" in r:
        print("    held-out session agreement: " + ", ".join(
            f"{f.held[0].split('#')[0]} {f.before:.3f} → {f.after:.3f}" for f in r["folds"]))


def allowance(plants: list[str], seeds: list[int]) -> dict[str, float]:
    worst: dict[str, float] = {}
    runs = [(p, s, False, None) for p in plants for s in seeds] + [(p, s, True, "hybrid-initial")
                                                                   for p in plants for s in seeds]
    for p, s, hidden, start in runs:
        sid = run(p, s, hidden, start, gain=False)["id"]
        for c in sid.checks():
            if c.estimate.identified and math.isfinite(c.deviation):
                worst[c.parameter] = max(worst.get(c.parameter, 0.0), abs(c.deviation))
    return worst


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--plants", default="shared,independent")
    ap.add_argument("--seeds", default="0,1,2,3,4")
    ap.add_argument("--from-variant", default=None)
    ap.add_argument("--allowance", action="store_true")
    a = ap.parse_args()
    plants = a.plants.split(",")
    seeds = [int(s) for s in a.seeds.split(",")]
    if a.allowance:
        print(json.dumps(allowance(plants, seeds if a.seeds != "0,1,2,3,4" else [0, 1, 2]), indent=1))
        return
    for p in plants:
        for s in seeds:
            for hidden in (True, False):
                show(run(p, s, hidden, a.from_variant))


if __name__ == "__main__":
    main()
