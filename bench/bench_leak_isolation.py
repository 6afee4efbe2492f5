"""DDPM leakage identified from logged inputs against the rig truth, on both plants.

    python bench/bench_leak_isolation.py [--plants shared,independent] [--seeds 0,1,2,3,4] [--amplitudes 2]
                                         [--clean-seeds 0,1,2] [--no-valve] [--out rows.jsonl]

Campaigns come from :func:`hhvalid.harness.cases` (``pump_leakage`` alone per seed, the first amplitude near
the mild end of its physical range, plus clean controls), cached under ``$HHVALID_HARNESS_CACHE``. Each
campaign's hybrid cycles go through :func:`hhvalid.discover.accumulator_id.identify` from the vehicle file
as stated (the independent truck states its isolation valve; ``--no-valve`` drops the statement, the
always-leaking rule of a bare Digital Displacement unit). The truth in the model's terms is
:func:`hhvalid.harness.model_leakage_scale` (the independent plant's law mapped to the model's at
its own operating points; the hidden k itself on the shared plant). One line per campaign: plant, seed, hidden k, the truth as a model
leakage scale, the fit with its 95 % interval, whether it covers the truth and whether it excludes the
stated scale; then the valve-close estimate (:mod:`hhvalid.discover.valve_leak`, behind a stated valve only)
against :func:`hhvalid.harness.model_leakage_scale_at_closes`. Slow (one campaign and two fits each);
not run in CI.
"""

from __future__ import annotations

import argparse
import json
import math
from typing import Any

from hhvalid import harness
from hhvalid.discover import accumulator_id as aid
from hhvalid.discover.runner import start_vehicle
from hhvalid.discover.valve_leak import valve_leak
from hhvalid.harness import model_leakage_scale, model_leakage_scale_at_closes
from hhvalid.pipeline import prepare_campaign


def one(case: harness.Case, valve: bool = True) -> dict[str, Any]:
    folder, truth = harness.campaign(case)
    prep = prepare_campaign(folder)
    veh = start_vehicle(prep, "hybrid", None)
    if not valve:
        veh = veh.with_overrides({"ddpm.isolation_valve_close_delay_s": None})
    cycles = [(c.key, c.frame) for c in prep.usable_cycles() if c.configuration == "hybrid"]
    res = aid.identify(cycles, veh)
    vl = valve_leak(cycles, veh)
    mapped = model_leakage_scale(truth, veh)
    s_true = mapped if mapped is not None else float(truth["vehicle_truth"][aid.LEAKAGE])
    idle = model_leakage_scale(truth, veh, "idle")
    spread = _law_spread(truth)
    v = res.values[aid.LEAKAGE]
    lo, hi = res.ci[aid.LEAKAGE]
    return {"plant": case.plant, "seed": case.seed, "k": case.effects.get("pump_leakage", {}).get("k", 1.0),
            "valve": veh.ddpm.isolation_valve_close_delay_s, "truth_scale": s_true, "truth_idle_scale": idle, "law_spread": spread,
            "fit": v, "lo": lo, "hi": hi, "covers": lo <= s_true <= hi,
            "excludes_stated": not lo <= res.stated[aid.LEAKAGE] <= hi,
            "log_error": math.log(v / s_true), "tau_s": res.values[aid.TAU], "tau_ci": list(res.ci[aid.TAU]),
            "precharge_bar": res.values[aid.PRECHARGE] / 1e5, "rmse_bar": res.rmse_pa / 1e5,
            # the valve-close estimate (behind a stated valve) against the truth where it reads it
            "close": None if vl is None else vl.scale, "close_ci": None if vl is None else list(vl.ci),
            "close_truth": None if vl is None else model_leakage_scale_at_closes(truth, veh, vl),
            "close_windows": None if vl is None else vl.n_windows}


def _law_spread(truth: dict[str, Any]) -> list[float] | None:
    """The 10/90 % time quantiles of the plant's leak over the linear law fitted to it, widest over the
    hybrid cycles (how far the model's linear law is from the plant's at single instants)."""
    cyc = [c for s in truth["sessions"].values() if s["configuration"] == "hybrid" for c in s["cycles"]
           if "leak_linear_ratio_p10" in c]
    if not cyc:
        return None
    return [min(c["leak_linear_ratio_p10"] for c in cyc), max(c["leak_linear_ratio_p90"] for c in cyc)]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--plants", default="shared,independent")
    ap.add_argument("--seeds", default="0,1,2,3,4")
    ap.add_argument("--amplitudes", type=int, default=2)
    ap.add_argument("--clean-seeds", default="0,1,2")
    ap.add_argument("--no-valve", action="store_true")
    ap.add_argument("--out", default=None)
    a = ap.parse_args()
    cs = harness.cases(plants=a.plants.split(","), mechanisms=["pump_leakage"],
                       seeds=[int(s) for s in a.seeds.split(",") if s], amplitudes=a.amplitudes,
                       clean_seeds=[int(s) for s in a.clean_seeds.split(",") if s])
    print(f"{'plant':12s} {'seed':>4s} {'k':>6s} | replay: {'truth':>7s} {'fit':>7s} {'95 % interval':>18s} covers "
          f"excl. | valve close: {'truth':>7s} {'fit':>7s} {'95 % interval':>18s} covers")
    for case in cs:
        row = one(case, valve=not a.no_valve)
        close = ""
        if row["close"] is not None and row["close_truth"] is not None:
            lo, hi = row["close_ci"]
            close = (f" | {row['close_truth']:7.2f} {row['close']:7.2f} [{lo:7.2f}, {hi:7.2f}] "
                     f"{lo <= row['close_truth'] <= hi}")
        print(f"{row['plant']:12s} {row['seed']:4d} {row['k']:6.2f} | {row['truth_scale']:7.2f} {row['fit']:7.2f} "
              f"[{row['lo']:7.2f}, {row['hi']:7.2f}] {str(row['covers']):6s} {row['excludes_stated']}{close}",
              flush=True)
        if a.out:
            with open(a.out, "a", encoding="utf-8") as f:
                f.write(json.dumps(row) + "\n")


if __name__ == "__main__":
    main()
