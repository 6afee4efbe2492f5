"""Detection table of ``hhvalid discover`` on both rig plants: named where hidden / named where not hidden.

    python bench/bench_detection.py [--plants shared,independent] [--seeds 0,1,2,3,4] [--amplitudes 2]
                                    [--clean-seeds 0,1,2] [--mechanisms a,b] [--cycles 2] [--from-variant V]

Campaigns come from :func:`hhvalid.harness.cases` (each mechanism alone per seed, the first amplitude near
the mild end of its physical range, plus clean controls) and are cached under ``$HHVALID_HARNESS_CACHE`` (or
the temporary folder). Discovery runs with the vehicle file as stated (``--from-variant`` to start from a
preset) and writes its findings to a temporary reports folder. Slow (one discovery per campaign); not run in CI.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

from hhvalid import harness
from hhvalid.discover.result import DiscoveryResult


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--plants", default="shared,independent")
    ap.add_argument("--seeds", default="0,1,2,3,4")
    ap.add_argument("--amplitudes", type=int, default=2)
    ap.add_argument("--clean-seeds", default="0,1,2")
    ap.add_argument("--mechanisms", default="")
    ap.add_argument("--cycles", type=int, default=2)
    ap.add_argument("--from-variant", default=None)
    a = ap.parse_args()
    from hhvalid.discover.commands import discover_command

    case_list = harness.cases(plants=a.plants.split(","), seeds=[int(s) for s in a.seeds.split(",")],
                              mechanisms=a.mechanisms.split(",") if a.mechanisms else None,
                              amplitudes=a.amplitudes, clean_seeds=[int(s) for s in a.clean_seeds.split(",")],
                              cycles=a.cycles)
    with tempfile.TemporaryDirectory() as reports:
        def discover(folder: Path) -> frozenset[str]:
            t0 = time.perf_counter()
            data = discover_command(folder, from_variant=a.from_variant, reports_root=reports)
            names = harness.named_in_findings(DiscoveryResult.from_json(data))
            print(f"{folder.name}: {sorted(names)} ({time.perf_counter() - t0:.0f} s)", flush=True)
            return names

        rows, results = harness.run_detection(case_list, discover)
    for c, names in results:
        print(json.dumps({"case": c.label, "hidden": sorted(c.hidden), "named": sorted(names)}))
    print(harness.format_table(rows))


if __name__ == "__main__":
    main()
