"""Write the shipped sample campaign ``raw_logs/sample-je05-midtown/`` and its truth.

    python scripts/make_sample_campaign.py            # from the repository root

The rig (hhvalid.rig) drives a clean paper-truck: baseline (PTO disengaged) and hybrid sessions of
warm-up + 3 JE05-midtown cycles each, on the hybrid-improved vehicle, i.e. with the three causes the
paper found relative to its first model (realistic gear strategy, downshift fuelling, motoring only
clutched in) and the foam-filled accumulator's nominal cooling. No hidden effect is switched on.
The paper measured 6.05 km/l diesel, 7.47 km/l hybrid, +23.5 % and ≈1.3 MJ from the accumulator per
cycle; the rig's truth for this campaign is 6.10 km/l, 7.48 km/l, +22.6 % and 1.51 MJ (the hybrid gain
is set by the vehicle file's hybrid system). The script prints the truth beside the paper's values. The truth goes to
``tests/data/sample-je05-midtown.truth.json`` (outside raw_logs/: the pipeline never reads it).
Same script, same bytes.
"""

from __future__ import annotations

import argparse
import json
import shutil
from pathlib import Path

from hhvalid.rig import synth_campaign

ROOT = Path(__file__).resolve().parent.parent
NAME = "sample-je05-midtown"
SEED = 2021          # the paper's year; any fixed seed gives a reproducible campaign
RATE_HZ = 200        # fast analog group; dyno group 100 Hz, slow group 10 Hz
# the dyno's road-load setting for this campaign: F0 above the vehicle file's 505 N (a box body on a warm
# but not hot dyno, within 6 %), chosen with the rig's truth so the diesel baseline lands near the paper's
# 6.05 km/l; F2 and the inertia (fully laden 6.6 t) as the vehicle file
DYNO = {"f0_n": 535.0, "f1_n_per_m_per_s": 0.0, "f2_n_per_m2_per_s2": 2.18, "test_mass_kg": 6600.0}
PAPER = {"baseline km/l": 6.05, "hybrid km/l": 7.47, "improvement %": 23.5, "acc delivered MJ": 1.292}


def summary(truth: dict) -> dict[str, float]:
    def cycles(conf: str) -> list[dict]:
        return [c for s in truth["sessions"].values() if s["configuration"] == conf for c in s["cycles"]
                if c["index"] > 0]

    b, h = cycles("baseline"), cycles("hybrid")
    kb = sum(c["km_per_l"] for c in b) / len(b)
    kh = sum(c["km_per_l"] for c in h) / len(h)
    return {"baseline km/l": kb, "hybrid km/l": kh, "improvement %": 100 * (kh / kb - 1),
            "acc delivered MJ": sum(c["acc_delivered_j"] for c in h) / len(h) / 1e6}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=ROOT / "raw_logs" / NAME)
    ap.add_argument("--truth", type=Path, default=ROOT / "tests" / "data" / f"{NAME}.truth.json")
    args = ap.parse_args()
    if args.out.exists():
        shutil.rmtree(args.out)
    synth_campaign(args.out, seed=SEED, effects={}, rate_hz=RATE_HZ, can_format="blf",
                   sessions=("baseline", "hybrid"), cycles=3, cycle="je05-midtown", truth_path=args.truth,
                   step_s=0.002, vehicle="paper-truck", test_date="2026-06-01", dyno=DYNO)
    truth = json.loads(args.truth.read_text(encoding="utf-8"))
    size = sum(p.stat().st_size for p in args.out.iterdir())
    print(f"{args.out}: {size / 1e6:.1f} MB")
    for k, v in summary(truth).items():
        print(f"  {k:18s} rig truth {v:7.3f}   paper {PAPER[k]:7.3f}")


if __name__ == "__main__":
    main()
