"""Ingest benchmark: one 5 kHz × 12 channel × 1500 s MDF4 (90 M samples), hhvalid's ingest vs asammdf.

Side by side, on the same file in page cache:
* asammdf's own ``MDF(path).select(<the 12 channels>)`` (the fast path, formats.md §1.4), in a fresh
  subprocess so its peak memory is its own;
* ``hhvalid.ingest.read_logger`` cold (worker process: select, unit conversion, quality flags on every raw
  sample, resampling to the 0.1 s raster, SHA-256, Parquet written to a fresh cache), helper already running;
* the same call again on the unchanged file (served from the Parquet cache).

Prints a table and, last, ``ingest_vs_select: ratio=X`` (cold ingest time / the faster of asammdf's
``select()`` with its default ``copy_master=True`` and with ``copy_master=False``; target ≤ 2).
Run: ``python bench/bench_ingest.py [--keep] [--reps 3]``. The file (≈ 360 MB) goes to a temp folder.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

FS, DUR = 5000, 1500
CHANNELS = {  # canonical → (file channel, unit, generator of the samples)
    "vehicle_speed_m_per_s": ("Roller_Speed", "km/h"), "demand_speed_m_per_s": ("Demand_Speed", "km/h"),
    "hp_pressure_pa": ("P_HP", "bar"), "lp_pressure_pa": ("P_LP", "bar"),
    "pm_shaft_speed_rad_per_s": ("DDPM_Speed", "rpm"), "pm_torque_nm": ("DDPM_Torque", "Nm"),
    "pm_displacement_fraction": ("DDPM_Displacement", "%"), "logger_voltage_v": ("Logger_U", "V"),
    "logger_current_a": ("Logger_I", "A"), "oil_temp_k": ("Oil_Temp", "degC"),
    "gear": ("Gear", ""), "pto_engaged": ("PTO_Engaged", ""),
}


def make_file(path: Path) -> None:
    from asammdf import MDF, Signal

    n = FS * DUR
    t = np.arange(n, dtype="f8") / FS
    rng = np.random.default_rng(1)
    base = {"Roller_Speed": 40 + 30 * np.sin(2 * np.pi * t / 300), "Demand_Speed": 40 + 30 * np.sin(2 * np.pi * t / 300),
            "P_HP": 250 + 50 * np.sin(2 * np.pi * t / 120), "P_LP": 3 + 0.2 * np.sin(t), "DDPM_Speed": 1500 + 500 * np.sin(t / 50),
            "DDPM_Torque": 300 * np.sin(t / 7), "DDPM_Displacement": 80 * np.sin(t / 9), "Logger_U": 27.6 + 0 * t,
            "Logger_I": 11 + 0 * t, "Oil_Temp": 50 + t / 100}
    sigs = []
    for name, unit in CHANNELS.values():
        if name in base:
            x = (base[name] + rng.normal(0, 0.05, n)).astype("f4")
        elif name == "Gear":
            x = np.clip(np.floor(t / 60) % 7, 0, 6).astype("f4")
        else:
            x = ((t // 200) % 2).astype("f4")
        sigs.append(Signal(x, t, name=name, unit=unit))
    m = MDF(version="4.10")
    m.append(sigs, common_timebase=True, acq_name="AI 5 kHz")
    m.save(str(path), overwrite=True, compression=0)
    m.close()


def select_once(path: str, copy_master: bool) -> dict[str, float]:
    """Time asammdf's select of the 12 channels; run in a fresh process (see --select)."""
    import resource

    from asammdf import MDF

    t0 = time.perf_counter()
    with MDF(path) as m:
        sig = m.select([name for name, _ in CHANNELS.values()], copy_master=copy_master)
        _ = [s.samples for s in sig]
    dt = time.perf_counter() - t0
    return {"s": dt, "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}


def can_bench(work: Path) -> tuple[float, float, int]:
    """A 1500 s J1939 BLF (EEC1 20 ms, LFE1/CCVS1/ETC2 100 ms, 200 frames/s of other ids): read, decode [s]."""
    import can

    from hhvalid.ingest.can import decode, load_dbc, read_can_log

    dbc_text = """VERSION ""
BS_:
BU_: E
BO_ 2364539904 EEC1: 8 E
 SG_ EngSpeed : 24|16@1+ (0.125,0) [0|8031.875] "rpm" Vector__XXX
BO_ 2566844928 LFE1: 8 E
 SG_ EngFuelRate : 0|16@1+ (0.05,0) [0|3212.75] "L/h" Vector__XXX
BO_ 2566844672 CCVS1: 8 E
 SG_ WheelBasedVehicleSpeed : 8|16@1+ (0.00390625,0) [0|250.996] "km/h" Vector__XXX
BO_ 2565866755 ETC2: 8 E
 SG_ TransCurrentGear : 24|8@1+ (1,-125) [-125|125] "" Vector__XXX
BA_DEF_ "ProtocolType" STRING ;
BA_ "ProtocolType" "J1939";
"""
    (work / "j.dbc").write_text(dbc_text)
    rng = np.random.default_rng(0)
    t0 = 1.8e9
    plan = [(0.02, 0x0CF00400), (0.1, 0x18FEF200), (0.1, 0x18FEF100), (0.1, 0x18F00503)]
    stamps = [np.arange(0, DUR, p) + 0.001 * i for i, (p, _) in enumerate(plan)]
    ids = [np.full(s.size, fid) for s, (_, fid) in zip(stamps, plan)]
    other = np.sort(rng.uniform(0, DUR, 200 * DUR))
    stamps.append(other)
    ids.append(rng.choice(np.arange(0x18FF0000, 0x18FF0020), other.size))
    ts, fid = np.concatenate(stamps), np.concatenate(ids)
    order = np.argsort(ts)
    data = rng.integers(0, 0xFA, (ts.size, 8), dtype=np.uint8)
    path = work / "bench.blf"
    with can.BLFWriter(str(path)) as w:
        for k in order:
            w.on_message_received(can.Message(timestamp=t0 + ts[k], arbitration_id=int(fid[k]), is_extended_id=True,
                                              data=bytes(data[k])))
    a = time.perf_counter()
    frames = read_can_log(path)
    b = time.perf_counter()
    decode(frames, load_dbc(work / "j.dbc"), {"engine_speed_rad_per_s": "EEC1.EngSpeed",
                                             "can_fuel_rate_m3_per_s": "LFE1.EngFuelRate",
                                             "wheel_speed_can_m_per_s": "CCVS1.WheelBasedVehicleSpeed",
                                             "gear": "ETC2.TransCurrentGear"}, can_file=str(path), dbc_file="j.dbc")
    return b - a, time.perf_counter() - b, int(ts.size)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--keep", action="store_true", help="keep the generated file")
    ap.add_argument("--select", help=argparse.SUPPRESS)
    ap.add_argument("--copy-master", type=int, default=1, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.select:
        print(json.dumps(select_once(args.select, bool(args.copy_master))))
        return
    from hhvalid.ingest import read_logger

    work = Path(tempfile.mkdtemp(prefix="hhvalid-bench-"))
    f = work / "bench_5khz_12ch_1500s.mf4"
    t0 = time.perf_counter()
    make_file(f)
    print(f"file: {f.stat().st_size / 1e6:.0f} MB, {len(CHANNELS)} ch × {FS} Hz × {DUR} s, written in "
          f"{time.perf_counter() - t0:.1f} s")
    chans = {k: v[0] for k, v in CHANNELS.items()}
    # start the reader helper once (a one-off per run, reported separately)
    t0 = time.perf_counter()
    tiny = work / "tiny.mf4"
    from asammdf import MDF, Signal
    with MDF(version="4.10") as m:
        m.append([Signal(np.zeros(10, "f4"), np.arange(10.0), name="x", unit="V")])
        m.save(str(tiny), overwrite=True)
    read_logger(tiny, {"logger_voltage_v": "x"}, cache_dir=work / "c0")
    helper_s = time.perf_counter() - t0
    sel, sel_nc, ours, rss_ours = [], [], [], []
    for i in range(args.reps):
        for cm, bucket in ((1, sel), (0, sel_nc)):
            out = subprocess.run([sys.executable, __file__, "--select", str(f), "--copy-master", str(cm)],
                                 capture_output=True, text=True, check=True)
            bucket.append(json.loads(out.stdout.strip().splitlines()[-1]))
        t0 = time.perf_counter()
        _, _, meta = read_logger(f, chans, cache_dir=work / f"cold{i}", raster_s=0.1)
        ours.append(time.perf_counter() - t0)
        rss_ours.append(meta["worker_peak_rss_mb"])
        print("  worker phases [s]:", {k: round(v, 2) for k, v in meta.get("timing_s", {}).items()})
    warm = []
    for _ in range(args.reps):
        t0 = time.perf_counter()
        read_logger(f, chans, cache_dir=work / "cold0", raster_s=0.1)
        warm.append(time.perf_counter() - t0)
    s_sel = statistics.median(r["s"] for r in sel)
    s_sel_nc = statistics.median(r["s"] for r in sel_nc)
    s_ours, s_warm = statistics.median(ours), statistics.median(warm)
    print(f"reader helper start (once per run): {helper_s:.2f} s")
    print(f"{'path':44} {'median s':>9} {'runs s':>24} {'peak RSS MB':>12}")
    print(f"{'asammdf MDF.select(12 ch)':44} {s_sel:9.2f} {str([round(r['s'], 2) for r in sel]):>24} "
          f"{statistics.median(r['peak_rss_mb'] for r in sel):12.0f}")
    print(f"{'asammdf MDF.select(12 ch, copy_master=False)':44} {s_sel_nc:9.2f} "
          f"{str([round(r['s'], 2) for r in sel_nc]):>24} {statistics.median(r['peak_rss_mb'] for r in sel_nc):12.0f}")
    print(f"{'hhvalid read_logger, cold (flags+raster+sha)':44} {s_ours:9.2f} {str([round(x, 2) for x in ours]):>24} "
          f"{statistics.median(rss_ours):12.0f}")
    print(f"{'hhvalid read_logger, from cache':44} {s_warm:9.3f} {str([round(x, 3) for x in warm]):>24} {'-':>12}")
    print(f"cache re-run speed-up: {s_ours / s_warm:.0f}x (target >= 10x)")
    t_read, t_dec, n_frames = can_bench(work)
    print(f"CAN BLF, {DUR} s, {n_frames} frames: python-can read {t_read:.2f} s, vectorised decode of 4 signals "
          f"{t_dec:.3f} s")
    if not args.keep:
        import shutil
        shutil.rmtree(work, ignore_errors=True)
    else:
        print(f"kept {work}")
    # against the faster of the two select() variants (hhvalid itself calls select with copy_master=False)
    print(f"ingest_vs_select: ratio={s_ours / min(s_sel, s_sel_nc):.2f}")


if __name__ == "__main__":
    os.environ.setdefault("PYTHONWARNINGS", "ignore")
    main()
