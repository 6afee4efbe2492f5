"""Rig throughput: one 765 s JE05-midtown cycle at a 1 ms plant step with 1 kHz logging (target < 15 s),
and the shipped sample campaign (warm-up + 3 cycles, two sessions; target < 2 min).

    python bench/bench_rig.py

Times are wall-clock on this machine after one compile run (numba caches to disk). The last line is
``rig_cycle_1ms: value=X s``.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

from hhvalid.rig import synth_campaign

ROOT = Path(__file__).resolve().parent.parent


def one_cycle(out: Path) -> float:
    t0 = time.perf_counter()
    synth_campaign(out, seed=0, sessions=("hybrid",), cycles=1, warmup=False, rate_hz=1000, step_s=0.001,
                   can_format="blf")
    return time.perf_counter() - t0


def sample(out: Path) -> float:
    sys.path.insert(0, str(ROOT / "scripts"))
    import make_sample_campaign as msc

    t0 = time.perf_counter()
    synth_campaign(out, seed=msc.SEED, rate_hz=msc.RATE_HZ, cycles=3, step_s=0.002, dyno=msc.DYNO,
                   truth_path=out.parent / "sample.truth.json")
    return time.perf_counter() - t0


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        tmp_p = Path(tmp)
        one_cycle(tmp_p / "warm")  # compile / load the numba cache
        t_sample = sample(tmp_p / "sample")
        size = sum(p.stat().st_size for p in (tmp_p / "sample").iterdir()) / 1e6
        print(f"rig_sample_campaign: value={t_sample:.2f} s (target < 120 s; {size:.1f} MB)")
        t_cycle = one_cycle(tmp_p / "cycle")
        size = sum(p.stat().st_size for p in (tmp_p / "cycle").iterdir()) / 1e6
        print(f"rig one cycle: {size:.1f} MB written (target < 15 s)")
        print(f"rig_cycle_1ms: value={t_cycle:.2f} s")


if __name__ == "__main__":
    main()
