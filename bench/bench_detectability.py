"""Bench: detectability table (smallest amplitude found with ≥ 80 % power) for a rig campaign design.

    python bench/bench_detectability.py [--seeds 5] [--cycles 2] [--mechanism downshift_fuelling ...]

Synthesises rig campaigns (one hidden effect per amplitude of the default grid and per seed), runs
the full pipeline and discovery on each, and prints the table with the wall time. Many campaigns:
this is a bench, not a test.
"""

from __future__ import annotations

import argparse
import json
import time


def main() -> None:
    from hhvalid.discover.detectability import DEFAULT_AMPLITUDES, detectability_table

    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--cycles", type=int, default=2)
    ap.add_argument("--rate-hz", type=float, default=50)
    ap.add_argument("--mechanism", action="append", default=None)
    args = ap.parse_args()
    grid = {k: v for k, v in DEFAULT_AMPLITUDES.items() if not args.mechanism or k in args.mechanism}
    design = {"sessions": ("baseline", "hybrid"), "cycles": args.cycles, "rate_hz": args.rate_hz,
              "step_s": 0.005}
    t0 = time.perf_counter()
    rows = detectability_table(design, grid, seeds=list(range(args.seeds)),
                               progress=lambda m: print(m, flush=True))
    print(json.dumps({"design": design, "seeds": args.seeds, "wall_s": round(time.perf_counter() - t0, 1),
                      "table": rows}, indent=2, default=str))
    reached = sum(bool(r.get("reached")) for r in rows)
    print(f"detectability_reached: value={reached}/{len(rows)} mechanisms")


if __name__ == "__main__":
    main()
