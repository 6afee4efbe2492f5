"""Bench: validation and calibration on the sample campaign, and the coverage of calibration intervals.

    python bench/bench_validate.py [--campaign raw_logs/sample-je05-midtown] [--coverage 20]

1. Wall time of ``validate_campaign`` (with the V&V 20 sensitivity and step-halving runs) and of
   ``calibrate_campaign`` with the default parameter set, on an already prepared campaign.
2. ``--coverage N``: for every default parameter, N data sets made by the model with a known value (on
   the measured speeds of the campaign, 3 g fuel and 0.3 bar pressure noise) are fitted; the share of
   95 % intervals that cover the known value is printed (an honest interval gives ≈ 0.95).
The headline is printed last as ``NAME: value=X unit``.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _timings(prep) -> dict:  # noqa: ANN001
    from hhvalid.calibrate import calibrate_campaign
    from hhvalid.validate import validate_campaign

    validate_campaign(prep, sensitivity=False)  # compile/warm caches
    t0 = time.perf_counter()
    val = validate_campaign(prep).to_json()
    t_val = time.perf_counter() - t0
    t0 = time.perf_counter()
    cal = calibrate_campaign(prep).to_json()
    t_cal = time.perf_counter() - t0
    return {"validate_s": round(t_val, 2), "calibrate_default_set_s": round(t_cal, 2),
            "baseline_error_pct": val["configurations"]["baseline"]["error_pct"],
            "hybrid_error_pct": val["configurations"]["hybrid"]["error_pct"],
            "improvement": {k: val["improvement"][k] for k in ("test_pct", "model_pct", "u_val_pct")},
            "tau_s": val["cooling"]["tau_s"], "tau_ci_s": val["cooling"]["tau_ci_s"],
            "calibrated": {k: (v["value"], v["ci"]) for k, v in cal["parameters"].items()},
            "holdout": {k: cal["holdout"][k]["fuel_rms_error_pct"] for k in ("before", "after")
                        if k in cal["holdout"]}}


def _coverage(prep, n: int) -> dict:  # noqa: ANN001
    sys.path.insert(0, str(ROOT / "tests"))
    from calibrate.model_data import model_campaign  # the tests' model-made data
    from calibrate.test_fit_roundtrip import KNOWN

    from hhvalid.calibrate import DEFAULT_PARAMETERS, fit_parameters
    from hhvalid.validate.simulation import cycle_vehicle

    out = {}
    for name, value in KNOWN.items():
        hits = 0
        for seed in range(n):
            data = model_campaign(prep, {name: value}, seed=1000 + seed)
            base = {cfg: cycle_vehicle(data, cfg, "hybrid-improved") for cfg in ("baseline", "hybrid")}
            fit = fit_parameters(data, data.usable_cycles(), {name: DEFAULT_PARAMETERS[name]}, base)
            hits += fit.ci[name][0] < value < fit.ci[name][1]
        out[name] = hits / n
        print(f"coverage {name}: {hits}/{n}", flush=True)
    return out


def main() -> None:
    from hhvalid.pipeline import prepare_campaign

    ap = argparse.ArgumentParser()
    ap.add_argument("--campaign", default=str(ROOT / "raw_logs" / "sample-je05-midtown"))
    ap.add_argument("--coverage", type=int, default=0)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as cache:
        t0 = time.perf_counter()
        prep = prepare_campaign(args.campaign, cache_dir=cache)
        result = {"campaign": args.campaign, "prepare_s": round(time.perf_counter() - t0, 2), **_timings(prep)}
        if args.coverage:
            result["coverage_95"] = _coverage(prep, args.coverage)
    print(json.dumps(result, indent=2, default=str))
    if args.coverage:
        worst = min(result["coverage_95"].values())
        print(f"calibration_ci_coverage_min: value={worst:.2f} fraction")
    print(f"validate_sample: value={result['validate_s']:.2f} s")


if __name__ == "__main__":
    main()
