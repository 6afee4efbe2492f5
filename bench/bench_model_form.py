"""The model-form allowance: ``hhvalid validate`` and discovery's identifications on clean rig campaigns.

    python bench/bench_model_form.py [--part validate|discovery] [--seeds 0,1,2] [--cycles 2]
                                     [--plants shared,independent] [--no-coast-down] [--jobs 2] [--write]

Builds (or reuses, under ``$HHVALID_HARNESS_CACHE`` or the temporary folder) clean independent-plant
campaigns for every seed and both PTO positions, validates each against ``hybrid-improved`` and prints
per cycle the fuel-economy error E (model − test, % of test), the accumulator delivered-energy error and the
HP pressure rms error, then rms and max |E| per quantity. ``--write`` stores them in
``hhvalid/data/model_form_allowance.toml`` (read by :func:`hhvalid.allowance.load_allowance`).

``--part discovery`` instead takes the detection harness's clean campaigns (:func:`hhvalid.harness.cases`,
default PTO position) of ``--plants`` and ``--seeds`` and measures, on the cycles discovery's acceptance
gate judges, each identified parameter's |estimate − stated| and the unexplained scan's |mean residual|
per condition family (:mod:`hhvalid.discover.model_form`); ``--write`` stores the largest in the file's
``[discovery]`` table, which the acceptance gate and the scan read.

``--part pto`` measures the one route a clean campaign cannot: the PTO limit's flat top (a clean truck
never reaches its limit). It takes the harness's campaigns with a hidden limit, at random physical
amplitudes and near the detectable limit (``--seeds``, both plants), and prints the plateau estimate's
log(estimate / truth) against its statistical interval; the largest |log| is the route's model-form
error: :data:`hhvalid.discover.acceptance.MEASURED_ALLOWANCE` holds it (0.034, 15 of 20 campaigns read).
"""

from __future__ import annotations

import argparse
import json
import tempfile
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from hhvalid import harness

ROOT = Path(__file__).resolve().parent.parent
POSITIONS = ("gearbox_input", "gearbox_output")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", default="0,1,2")
    ap.add_argument("--cycles", type=int, default=2)
    ap.add_argument("--write", action="store_true")
    ap.add_argument("--part", choices=("validate", "discovery", "pto"), default="validate")
    ap.add_argument("--plants", default="shared,independent")
    ap.add_argument("--jobs", type=int, default=1, help="discovery part: campaigns built side by side")
    ap.add_argument("--no-coast-down", action="store_true",
                    help="discovery part: sessions without the test plan's dyno coast-down (as the detection bench)")
    a = ap.parse_args()
    seeds = [int(s) for s in a.seeds.split(",")]
    if a.part == "discovery":
        discovery(a, seeds)
        return
    if a.part == "pto":
        pto_route(a, seeds)
        return
    dirs, names = [], []
    for pos in POSITIONS:
        for s in seeds:
            case = harness.Case("independent", s, {}, {"pto_position": pos, "cycles": a.cycles})
            d, _ = harness.campaign(case)
            dirs.append(d)
            names.append(f"independent/seed{s}/{pos}")
            print(f"built {names[-1]}: {d}", flush=True)
    with tempfile.TemporaryDirectory() as cache:
        m = harness.measure_model_form(dirs, cache)
    for r in m["rows"]:
        print(json.dumps(r))
    for k in ("fuel_economy_pct", "accumulator_energy_pct", "pressure_rmse_pa"):
        print(k, json.dumps(m[k]))
    if a.write:
        cmd = f"python bench/bench_model_form.py --seeds {a.seeds} --cycles {a.cycles} --write"
        p = harness.write_allowance(m, ROOT / "hhvalid" / "data" / "model_form_allowance.toml", cmd,
                                    [f"{n} (rate 50 Hz, step 5 ms, warm-up + {a.cycles} cycles je05-midtown)"
                                     for n in names])
        print("wrote", p)


def discovery(a: argparse.Namespace, seeds: list[int]) -> None:
    plants = a.plants.split(",")
    dirs, names = [], []
    kw = {"cycles": a.cycles, **({} if a.no_coast_down else {"coast_down": True})}
    clean = harness.cases(plants=plants, mechanisms=[], seeds=[], clean_seeds=seeds, **kw)
    with ProcessPoolExecutor(max_workers=max(a.jobs, 1)) as pool:  # campaigns built side by side
        built = list(pool.map(harness.campaign, clean))
    for c, (d, _) in zip(clean, built):
        dirs.append(d)
        plan = f"warm-up + {a.cycles} cycles je05-midtown{'' if a.no_coast_down else ' + dyno coast-down'}"
        names.append(f"{c.label} (rate 50 Hz, step 5 ms, {plan})")
        print(f"built {c.label}: {d}", flush=True)
    with tempfile.TemporaryDirectory() as cache:
        m = harness.measure_discovery_allowance(dirs, cache)
    for r in m["rows"]:
        print(json.dumps(r))
    print("parameters", json.dumps(m["parameters"]))
    print("unexplained", json.dumps(m["unexplained"], ensure_ascii=False))
    if a.write:
        cmd = (f"python bench/bench_model_form.py --part discovery --plants {a.plants} --seeds {a.seeds} "
               f"--cycles {a.cycles}{' --no-coast-down' if a.no_coast_down else ''} --write")
        p = harness.write_discovery_allowance(m, ROOT / "hhvalid" / "data" / "model_form_allowance.toml", cmd, names)
        print("wrote", p)


def pto_route(a: argparse.Namespace, seeds: list[int]) -> None:
    """The flat-top route's error where the true limit is known (module docstring, ``--part pto``)."""
    import math

    from hhvalid.discover.acceptance import allowance
    from hhvalid.discover.catalogue import CATALOGUE
    from hhvalid.discover.direct import screen_torque_plateau
    from hhvalid.discover.runner import CampaignModel
    from hhvalid.pipeline import prepare_campaign

    name, m = "ddpm.pto_torque_limit_nm", CATALOGUE["pto_torque_limit"]
    kw = {"plants": a.plants.split(","), "seeds": seeds, "mechanisms": ["pto_torque_limit"], "amplitudes": 1,
          "clean_seeds": [], "cycles": a.cycles, **({} if a.no_coast_down else {"coast_down": True})}
    cases = [*harness.cases(near_limit_first=True, **kw), *harness.cases(near_limit_first=False, **kw)]
    with ProcessPoolExecutor(max_workers=max(a.jobs, 1)) as pool:
        built = list(pool.map(harness.campaign, cases))
    errors = []
    for case, (folder, _) in zip(cases, built):
        model = CampaignModel(prepare_campaign(folder), None)
        s = screen_torque_plateau(m, model, {}, model.relevant_for(m))
        stated = float(model.value(name, {}))
        true = stated * case.effects["pto_torque_limit"]["scale"]
        if not s.testable or name not in s.amplitude:
            print(f"{case.label:55s} no flat top read ({s.note})", flush=True)
            continue
        est = stated + s.amplitude[name]
        lo, hi = (stated + x for x in s.amplitude_ci[name])
        errors.append(math.log(est / true))
        print(f"{case.label:55s} {s.evidence.get('route', ''):18s} estimate {est:6.1f} N·m, truth {true:6.1f}, "
              f"log(estimate/truth) {errors[-1]:+.4f}, statistical half-width {0.5 * math.log(hi / lo):.4f} (log)",
              flush=True)
    if errors:
        worst = max(abs(e) for e in errors)
        rms = math.sqrt(sum(e * e for e in errors) / len(errors))
        print(f"{len(errors)} campaigns read: max |log(estimate/truth)| {worst:.4f}, rms {rms:.4f}, "
              f"mean {sum(errors) / len(errors):+.4f}; the gate's allowance {allowance(name)[0]:.3f}")


if __name__ == "__main__":
    main()
