"""Detection table of ``hhvalid discover`` on both rig plants: named where hidden / named where not hidden,
and named alone with the rig's true value inside the reported interval.

    python bench/bench_detection.py [--plants shared,independent] [--seeds 0,1,2,3,4] [--amplitudes 2]
                                    [--clean-seeds 0,1,2] [--mechanisms a,b] [--pairs a+b,c+d] [--pair-seeds 0,1,2]
                                    [--cycles 2]
                                    [--no-coast-down] [--random-amplitudes] [--from-variant V] [--jobs 2]
                                    [--out results.jsonl]

Campaigns come from :func:`hhvalid.harness.cases` (each mechanism alone per seed, the first amplitude near
the mild end of its physical range, the second anywhere in it, plus clean controls and the given pairs) and
are cached under ``$HHVALID_HARNESS_CACHE`` (or the temporary folder). Each session ends with the test
plan's dyno coast-down unless ``--no-coast-down``. Discovery runs with the vehicle file as stated
(``--from-variant`` to start from a preset) and writes its findings to a temporary reports folder;
``--jobs`` campaigns are built and discovered side by side in worker processes. Slow (one discovery per
campaign); not run in CI. ``--out`` keeps one JSON line per campaign (hidden, named, truth in interval).
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

from hhvalid import harness
from hhvalid.discover.result import DiscoveryResult


def _one(case: harness.Case, from_variant: str | None) -> tuple[harness.Case, list[str], list[str], float]:
    from hhvalid.discover.commands import discover_command

    t0 = time.perf_counter()
    folder, truth = harness.campaign(case)
    with tempfile.TemporaryDirectory() as reports:
        data = discover_command(folder, from_variant=from_variant, reports_root=reports)
    _, named, covered = harness.outcome(case, DiscoveryResult.from_json(data), truth)
    return case, sorted(named), sorted(covered or ()), time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--plants", default="shared,independent")
    ap.add_argument("--seeds", default="0,1,2,3,4")
    ap.add_argument("--amplitudes", type=int, default=2)
    ap.add_argument("--clean-seeds", default="0,1,2")
    ap.add_argument("--mechanisms", default="")
    ap.add_argument("--pairs", default="", help="mechanisms hidden together, e.g. pump_leakage+idle_fuel_offset")
    ap.add_argument("--pair-seeds", default="", help="seeds of the pairs (default: --seeds)")
    ap.add_argument("--cycles", type=int, default=2)
    ap.add_argument("--no-coast-down", action="store_true")
    ap.add_argument("--random-amplitudes", action="store_true",
                    help="every amplitude anywhere in its physical range (default: the first near the mild end)")
    ap.add_argument("--from-variant", default=None)
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--out", default="")
    a = ap.parse_args()
    pairs = [tuple(p.split("+")) for p in a.pairs.split(",") if p]
    kw: dict[str, Any] = {"cycles": a.cycles}
    if not a.no_coast_down:
        kw["coast_down"] = True
    case_list = harness.cases(plants=a.plants.split(","), seeds=[int(s) for s in a.seeds.split(",")],
                              mechanisms=a.mechanisms.split(",") if a.mechanisms else None,
                              amplitudes=a.amplitudes, clean_seeds=[int(s) for s in a.clean_seeds.split(",") if s],
                              pairs=pairs, near_limit_first=not a.random_amplitudes,
                              pair_seeds=[int(x) for x in a.pair_seeds.split(",")] if a.pair_seeds else None, **kw)
    results = []
    out = Path(a.out).open("a", encoding="utf-8") if a.out else None
    with ProcessPoolExecutor(max_workers=max(a.jobs, 1)) as pool:
        for case, named, covered, dt in pool.map(_one, case_list, [a.from_variant] * len(case_list)):
            results.append((case, frozenset(named), frozenset(covered)))
            line = {"case": case.label, "hidden": sorted(case.hidden), "named": named,
                    "truth_in_interval": covered, "seconds": round(dt, 1)}
            print(json.dumps(line), flush=True)
            if out is not None:
                out.write(json.dumps(line) + "\n")
                out.flush()
    if out is not None:
        out.close()
    print(harness.format_table(harness.detection_table(results)))


if __name__ == "__main__":
    main()
