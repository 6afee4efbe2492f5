"""Steps per second: the hhvalid hybrid model vs NREL FASTSim 3, side by side, same cycle length.

    python bench/bench_fastsim.py [--repeats 20] [--cycle je05-midtown] [--step 0.1]

hhvalid runs the ``paper-truck`` with the ``hybrid-improved`` variant (one plain run, the compiled
core loop already loaded; the compile / cache-load time is reported separately). FASTSim 3 runs a
Class-4 diesel truck over the *same* speed trace (same number of steps). FASTSim 3.1 ships no
Class-4 truck among its resources (only light-duty vehicles), so the bench builds one from FASTSim's
own conventional-vehicle template (``2012_Ford_Fusion.yaml``) with Class-4 parameters: 6.6 t,
C_d·A = 0.8 × 4.5 m², C_rr 0.0078, six 0.36 m wheels, a 130 kW fuel converter with a diesel efficiency
curve (peak 42 %). Its speed does not depend on those values. Both keep every step's outputs:
FASTSim its history vectors (its default), hhvalid its output arrays (``with_series=False`` skips only
building the pandas frame, whose cost is printed too). The headline compares those two. Times are
the best of ``--repeats`` runs in *CPU* time of the process (``time.process_time``), so that other
work on a shared machine disturbs the ratio less than it would wall-clock times.

FASTSim is an optional extra (``pip install fastsim``; ``pip install -e .[bench]``). It pins
``plotly~=6``, so it may live in a separate environment: point ``HHVALID_FASTSIM_PYTHON`` at that
interpreter and the FASTSim half runs there, in a subprocess. If FASTSim cannot be imported either
way, the bench says so and prints the hhvalid figure alone.

Last line: ``model_vs_fastsim: ratio=X`` (hhvalid steps/s ÷ FASTSim steps/s; target ≥ 10).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

CLASS4 = {"mass_kg": 6600.0, "drag_coef": 0.8, "frontal_area_m2": 4.5, "wheel_rr_coef": 0.0078,
          "wheel_radius_m": 0.36, "num_wheels": 6, "fc_max_w": 130e3, "fc_peak_eff": 0.42}


def fastsim_steps_per_s(time_s: list[float], speed_m_per_s: list[float], repeats: int) -> dict:
    """Run FASTSim 3's Class-4 diesel truck over the trace; best-of-``repeats`` timing."""
    import warnings

    import fastsim as fs

    warnings.filterwarnings("ignore", category=DeprecationWarning)
    d = fs.Vehicle.from_resource("2012_Ford_Fusion.yaml").to_pydict()
    d["name"] = "Class-4 diesel truck (FASTSim conventional template, hhvalid bench)"
    d["mass_kilograms"] = CLASS4["mass_kg"]
    ch = d["chassis"]
    ch.update({"drag_coef": CLASS4["drag_coef"], "frontal_area_square_meters": CLASS4["frontal_area_m2"],
               "wheel_rr_coef": CLASS4["wheel_rr_coef"], "wheel_radius_meters": CLASS4["wheel_radius_m"],
               "num_wheels": CLASS4["num_wheels"], "drive_type": "RWD",
               "glider_mass_kilograms": None, "cargo_mass_kilograms": None})
    fc = d["pt_type"]["Conv"]["fc"]
    fc["pwr_out_max_watts"] = CLASS4["fc_max_w"]
    eff = fc["eff_interp_from_pwr_out"]["data"]["values"]["data"]
    fc["eff_interp_from_pwr_out"]["data"]["values"]["data"] = [e * CLASS4["fc_peak_eff"] / max(eff) for e in eff]
    veh = fs.Vehicle.from_pydict(d)
    cyc = fs.Cycle.from_pydict({"time_seconds": time_s, "speed_meters_per_second": speed_m_per_s})
    best = float("inf")
    sd = fs.SimDrive(veh, cyc)
    for _ in range(repeats):
        sd = fs.SimDrive(veh, cyc)       # a fresh drive each time (walk() consumes it)
        t0 = time.process_time()
        sd.walk()
        best = min(best, time.process_time() - t0)
    fuel_j = float(sd.to_dataframe()["veh.pt_type.Conv.fc.history.energy_fuel_joules"].iloc[-1])
    return {"version": getattr(fs, "__version__", "?"), "steps": len(time_s), "best_s": best,
            "steps_per_s": len(time_s) / best, "fuel_mj": fuel_j / 1e6}


def _fastsim_side(t: np.ndarray, v: np.ndarray, repeats: int) -> tuple[dict | None, str]:
    try:
        import fastsim  # noqa: F401
    except ImportError:
        pass
    else:
        return fastsim_steps_per_s(t.tolist(), v.tolist(), repeats), "this environment"
    python = os.environ.get("HHVALID_FASTSIM_PYTHON")
    if not python:
        return None, "fastsim is not importable here and HHVALID_FASTSIM_PYTHON is not set"
    with tempfile.TemporaryDirectory() as tmp:
        src = Path(tmp) / "cycle.json"
        src.write_text(json.dumps({"t": t.tolist(), "v": v.tolist(), "repeats": repeats}))
        proc = subprocess.run([python, __file__, "--fastsim-worker", str(src)], capture_output=True,
                              text=True, timeout=600)
    if proc.returncode != 0:
        return None, f"FASTSim subprocess ({python}) failed: {proc.stderr.strip().splitlines()[-1:]}"
    return json.loads(proc.stdout.strip().splitlines()[-1]), python


def _best_time(fn, repeats: int) -> float:  # noqa: ANN001
    best = float("inf")
    for _ in range(repeats):
        t0 = time.process_time()
        fn()
        best = min(best, time.process_time() - t0)
    return best


def _hhvalid_side(cycle: str, step_s: float, repeats: int) -> dict:
    from hhvalid.model import simulate
    from hhvalid.model.sweep import sim_inputs, variant_vehicle

    _, t, v = sim_inputs(cycle, step_s)
    veh = variant_vehicle("paper-truck", "hybrid-improved")
    t0 = time.perf_counter()
    res = simulate(veh, t, v, with_series=False)     # first call: numba compile or cache load
    first = time.perf_counter() - t0
    # per-step outputs are kept in arrays either way; with_series also builds the pandas frame
    core = _best_time(lambda: simulate(veh, t, v, with_series=False), repeats)
    framed = _best_time(lambda: simulate(veh, t, v), repeats)
    return {"steps": len(t), "first_call_s": first, "best_s": core, "framed_s": framed,
            "steps_per_s": len(t) / core, "km_per_l": float(res.summary.km_per_l), "t": t, "v": v}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cycle", default="je05-midtown")
    ap.add_argument("--step", type=float, default=0.1)
    ap.add_argument("--repeats", type=int, default=20)
    ap.add_argument("--fastsim-worker", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.fastsim_worker:
        job = json.loads(Path(args.fastsim_worker).read_text())
        print(json.dumps(fastsim_steps_per_s(job["t"], job["v"], job["repeats"])))
        return
    hh = _hhvalid_side(args.cycle, args.step, args.repeats)
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"cycle {args.cycle} at {1 / args.step:g} Hz: {hh['steps']} steps; best of {args.repeats}; "
          f"load average {load:.1f} on {os.cpu_count()} CPUs")
    print(f"hhvalid  paper-truck hybrid-improved: first call {hh['first_call_s'] * 1e3:8.1f} ms "
          f"(compile or cache load), run {hh['best_s'] * 1e3:7.2f} ms, {hh['steps_per_s']:12.0f} steps/s "
          f"({hh['km_per_l']:.2f} km/l); with the pandas series frame {hh['framed_s'] * 1e3:.2f} ms")
    fs, where = _fastsim_side(hh["t"], hh["v"], args.repeats)
    if fs is None:
        print(f"FASTSim 3 NOT RUN: {where}. Install it (pip install fastsim, or in a separate venv and set "
              "HHVALID_FASTSIM_PYTHON) for the side-by-side figure; hhvalid figure alone:")
        print(f"model_steps_per_s: value={hh['steps_per_s']:.0f} steps/s")
        return
    print(f"FASTSim  {fs['version']} Class-4 diesel truck ({where}): run {fs['best_s'] * 1e3:7.2f} ms, "
          f"{fs['steps_per_s']:12.0f} steps/s ({fs['steps']} steps, fuel {fs['fuel_mj']:.1f} MJ)")
    print(f"model_vs_fastsim: ratio={hh['steps_per_s'] / fs['steps_per_s']:.2f}")


if __name__ == "__main__":
    sys.exit(main())
