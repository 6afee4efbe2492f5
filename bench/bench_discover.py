"""Bench: discovery on the sample campaign (target: under a minute on 2 cores, design.md §6).

    python bench/bench_discover.py [raw_logs/sample-je05-midtown] [--from-variant hybrid-initial]

Prepares the campaign once (ingest cache warm, as in ``hhvalid report`` re-runs), then times
``discover_campaign`` and prints the findings, the number of model simulations and the ratio to the
60 s target.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

TARGET_S = 60.0


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("campaign", nargs="?", default=str(Path(__file__).resolve().parents[1] / "raw_logs"
                                                        / "sample-je05-midtown"))
    ap.add_argument("--from-variant", default="hybrid-initial")
    args = ap.parse_args()
    from hhvalid.discover import discover_campaign
    from hhvalid.pipeline import prepare_campaign

    t0 = time.perf_counter()
    prep = prepare_campaign(args.campaign)
    t1 = time.perf_counter()
    res = discover_campaign(prep, from_variant=args.from_variant)
    t2 = time.perf_counter()
    print(json.dumps({"campaign": Path(args.campaign).name, "from_variant": args.from_variant,
                      "prepare_s": round(t1 - t0, 2), "discover_s": round(t2 - t1, 2),
                      "target_s": TARGET_S, "ratio_to_target": round((t2 - t1) / TARGET_S, 3),
                      "n_simulations": res.n_simulations, "findings": res.mechanisms,
                      "rejected": {r.mechanism: r.why for r in res.rejected}}, indent=2))
    print(f"discover_sample: value={t2 - t0:.2f} s")


if __name__ == "__main__":
    main()
