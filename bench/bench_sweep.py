"""The paper's Figure 7 sweep: ≥ 300 charge-sustaining configurations, wall time on local processes.

    python bench/bench_sweep.py [--cycle je05] [--precharge-bar 150:300:10] [--volume-l 20:50:5]
                                [--displacement-cc 60,80,96] [--workers 2] [--scheduler tcp://...]

Default grid: 16 pre-charges × 7 volumes × 3 displacements = 336 configurations of the
``hybrid-initial`` variant (the paper's specification model) over the whole JE05 stand-in, at the
model's 10 Hz raster, plus the baseline. The numba cache is warmed before timing (one untimed run),
as it is after the first ever run of the CLI. Target: < 10 s on 2 cores. ``--scheduler local`` runs the
same sweep on a dask.distributed LocalCluster of ``--workers`` processes (the CPU figure then covers
only this process, not the cluster's workers).

Last line: ``sweep_300: value=X s``.
"""

from __future__ import annotations

import argparse
import os
import resource
import time


def main() -> None:
    from hhvalid.model.sweep import (
        STEP_S,
        parse_range,
        predictive_summary,
        run_sweep,
        sim_inputs,
        variant_vehicle,
    )

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cycle", default="je05")
    ap.add_argument("--precharge-bar", default="150:300:10")
    ap.add_argument("--volume-l", default="20:50:5")
    ap.add_argument("--displacement-cc", default="60,80,96")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--step", type=float, default=STEP_S)
    ap.add_argument("--scheduler", default=None,
                    help="Dask scheduler address, or 'local' for a dask.distributed LocalCluster of --workers")
    args = ap.parse_args()
    cluster = None
    if args.scheduler == "local":
        from dask.distributed import LocalCluster

        cluster = LocalCluster(n_workers=args.workers, threads_per_worker=1, processes=True,
                               dashboard_address=None)
        args.scheduler = cluster.scheduler_address

    n = (len(parse_range(args.precharge_bar)) * len(parse_range(args.volume_l))
         * len(parse_range(args.displacement_cc)))
    _, t, v = sim_inputs(args.cycle, args.step)
    t0 = time.perf_counter()
    predictive_summary(variant_vehicle("paper-truck", "hybrid-initial"), t, v)   # warm the numba cache
    if args.scheduler:      # and the cluster's workers (import, cache load), as a long-lived cluster is
        run_sweep("je05-midtown", "200", "30:40:5", "80", scheduler=args.scheduler)
    warm = time.perf_counter() - t0
    load = os.getloadavg()[0]
    children0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    self0 = resource.getrusage(resource.RUSAGE_SELF)
    t0 = time.perf_counter()
    df = run_sweep(args.cycle, args.precharge_bar, args.volume_l, args.displacement_cc,
                   workers=args.workers, scheduler=args.scheduler, step_s=args.step)
    wall = time.perf_counter() - t0
    children1, self1 = resource.getrusage(resource.RUSAGE_CHILDREN), resource.getrusage(resource.RUSAGE_SELF)
    # CPU seconds of this process and its (finished) worker processes: on a busy machine, cpu / workers
    # estimates the wall time the same sweep takes on idle cores
    cpu = sum(b.ru_utime + b.ru_stime - a.ru_utime - a.ru_stime
              for a, b in ((children0, children1), (self0, self1)))
    ok = df[df["error"] == ""]
    best = ok.loc[ok["fuel_saving_pct"].idxmax()]
    methods = ok["cs_method"].value_counts().to_dict()
    print(f"{n} configurations on {args.cycle}{' (stand-in)' if df.attrs['stand_in'] else ''}, "
          f"{len(t)} steps each, {args.workers} workers{' on ' + args.scheduler if args.scheduler else ''}")
    print(f"warm-up run {warm:.2f} s; sweep {wall:.2f} s = {1e3 * wall / n:.1f} ms per configuration "
          f"(charge-sustaining: {methods}; failed: {len(df) - len(ok)})")
    if args.scheduler is None:
        print(f"CPU {cpu:.2f} s over {args.workers} workers → {cpu / args.workers:.2f} s on idle cores "
              f"(load average at start {load:.1f} on {os.cpu_count()} CPUs)")
    else:
        print(f"load average at start {load:.1f} on {os.cpu_count()} CPUs (cluster CPU time not measured)")
    print(f"baseline {df.attrs['baseline_km_per_l']:.3f} km/l; best saving {best['fuel_saving_pct']:.1f} % at "
          f"{best['precharge_bar']:g} bar, {best['volume_l']:g} l, {best['displacement_cc']:g} cc/rev")
    if cluster is not None:
        cluster.close()
    print(f"sweep_300: value={wall:.2f} s")


if __name__ == "__main__":
    main()
