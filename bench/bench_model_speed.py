"""Speed of the model: compile time and per-run time of a hybrid JE05-midtown run at 10 Hz.

    python bench/bench_model_speed.py [--repeats 200] [--variant hybrid-improved] [--step 0.1]
                                      [--baseline DIR] [--rounds 3] [--compare-only]

Compile time is measured in a fresh interpreter with an empty numba cache (``NUMBA_CACHE_DIR`` set to
a temporary folder), and again in a fresh interpreter with the project's warm cache (what the CLI
pays on start). The per-run time is the plain :func:`hhvalid.model.simulate` call (no time-series
frame; the frame's extra cost is printed too), the core already loaded; the headline is the best of
``--repeats`` runs, as ``timeit`` reports, because other processes share the cores; the median is
printed beside it. Target: < 5 ms.

``--baseline DIR``: a folder holding another version of the ``hhvalid`` package (for instance
``git archive <commit> hhvalid | tar -x -C DIR``); the per-run timing of both versions then runs in
fresh interpreters, alternating for ``--rounds`` rounds so that both see the same load, and the steps/s
are printed side by side with their ratio per round, its median over the rounds (the figure to quote:
robust to a round that another process slowed down) and the ratio of the best rounds (the model's
speed target: within 10 % of the baseline). ``--compare-only`` stops after that comparison.

Last line: ``model_run: value=X ms``.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

_FIRST_CALL = """
import time, numpy as np
t0 = time.perf_counter()
from hhvalid.vehicle import load_vehicle
from hhvalid.cycles import load_cycle, resample
from hhvalid.model import apply_variant, simulate
t1 = time.perf_counter()
c = resample(load_cycle("je05-midtown"), {step})
simulate(apply_variant(load_vehicle("paper-truck"), "{variant}"), c.time_s, c.speed_m_per_s)
t2 = time.perf_counter()
print(t1 - t0, t2 - t1)
"""


_PER_RUN = """
import time, numpy as np
from hhvalid.vehicle import load_vehicle
from hhvalid.cycles import load_cycle, resample
from hhvalid.model import apply_variant, simulate
c = resample(load_cycle("je05-midtown"), {step})
t, v = np.asarray(c.time_s), np.asarray(c.speed_m_per_s)
veh = apply_variant(load_vehicle("paper-truck"), "{variant}")
simulate(veh, t, v)
best = 1e9
for _ in range({repeats}):
    t0 = time.perf_counter()
    simulate(veh, t, v, with_series=False)
    best = min(best, time.perf_counter() - t0)
print(t.size - 1, best)
"""


def steps_per_s(variant: str, step: float, repeats: int, package_dir: str | None) -> float:
    """Best steps/s of ``repeats`` runs in a fresh interpreter, of the package in ``package_dir`` (None:
    the installed one)."""
    env = dict(os.environ)
    if package_dir is not None:
        env["PYTHONPATH"] = os.pathsep.join([package_dir, env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    code = _PER_RUN.format(step=step, variant=variant, repeats=repeats)
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True,
                         cwd=package_dir or None)
    steps, best = out.stdout.split()[-2:]
    return int(steps) / float(best)


def compare(args: argparse.Namespace) -> None:
    """Baseline against the installed package, alternating rounds; best steps/s of each."""
    here, base = [], []
    for _ in range(args.rounds):
        base.append(steps_per_s(args.variant, args.step, args.repeats, args.baseline))
        here.append(steps_per_s(args.variant, args.step, args.repeats, None))
    print(f"steps/s (best of {args.repeats} runs, per round): baseline {' '.join(f'{x:.3g}' for x in base)}; "
          f"this tree {' '.join(f'{x:.3g}' for x in here)}")
    ratios = [h / b for h, b in zip(here, base, strict=True)]
    print(f"ratio per round (this tree / baseline): {' '.join(f'{r:.3f}' for r in ratios)}")
    print(f"steps/s best: baseline {max(base):.4g}  this tree {max(here):.4g}  "
          f"ratio of the best {max(here) / max(base):.3f}, median ratio {float(np.median(ratios)):.3f} "
          f"(load average {os.getloadavg()[0]:.1f})")


def first_call_s(variant: str, step: float, cache_dir: str | None) -> tuple[float, float]:
    env = dict(os.environ)
    if cache_dir is not None:
        env["NUMBA_CACHE_DIR"] = cache_dir
    out = subprocess.run([sys.executable, "-c", _FIRST_CALL.format(step=step, variant=variant)], env=env,
                         capture_output=True, text=True, check=True)
    imp, first = (float(x) for x in out.stdout.split()[-2:])
    return imp, first


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=200)
    ap.add_argument("--variant", default="hybrid-improved")
    ap.add_argument("--step", type=float, default=0.1)
    ap.add_argument("--baseline", default=None, help="folder holding another version of the hhvalid package")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--compare-only", action="store_true", help="with --baseline: only the side-by-side steps/s")
    args = ap.parse_args()
    if args.baseline is not None:
        compare(args)
        if args.compare_only:
            return

    with tempfile.TemporaryDirectory() as tmp:
        imp_cold, cold = first_call_s(args.variant, args.step, tmp)
    first_call_s(args.variant, args.step, None)  # make sure the project cache is warm
    imp_warm, warm = first_call_s(args.variant, args.step, None)
    print(f"import hhvalid.model: {imp_cold:.2f} s (empty cache), {imp_warm:.2f} s (warm cache)")
    print(f"first simulate, empty numba cache (compile): {cold:.2f} s")
    print(f"first simulate, warm numba cache (load):     {warm:.2f} s")

    from hhvalid.cycles import load_cycle, resample
    from hhvalid.model import apply_variant, simulate
    from hhvalid.vehicle import load_vehicle

    c = resample(load_cycle("je05-midtown"), args.step)
    t, v = np.asarray(c.time_s), np.asarray(c.speed_m_per_s)
    veh = apply_variant(load_vehicle("paper-truck"), args.variant)
    simulate(veh, t, v)

    def timed(**kw: bool) -> np.ndarray:
        out = np.empty(args.repeats)
        for i in range(args.repeats):
            t0 = time.perf_counter()
            simulate(veh, t, v, **kw)
            out[i] = time.perf_counter() - t0
        return out * 1e3

    plain = timed(with_series=False)
    framed = timed(with_series=True)
    steps = t.size - 1
    print(f"cycle je05-midtown (stand-in), {t[-1]:.0f} s at {1 / args.step:.0f} Hz = {steps} steps, "
          f"variant {args.variant}, {args.repeats} runs, load average {os.getloadavg()[0]:.1f}")
    print(f"per run, arrays only: best {plain.min():.2f} ms, median {np.median(plain):.2f} ms "
          f"({steps / plain.min() * 1e3:.3g} steps/s at best)")
    print(f"per run, with the pandas series: best {framed.min():.2f} ms, median {np.median(framed):.2f} ms")
    print(f"model_run: value={plain.min():.2f} ms")


if __name__ == "__main__":
    main()
