"""A small, fully known campaign written in the real formats (MF4 via asammdf, BLF/ASC via python-can).

Used by the ingest/align/fuel tests: the truth (clock offset, CAN fuel gain, logger power, per-cycle fuel)
is returned so tests can check what the pipeline recovers. Physics is deliberately simple (a Willans-like
fuel rate on the dyno road load); the pipeline only has to recover what was put in. Its EEC1 frames carry
a placeholder torque that this engine does not burn fuel by, so the manifest maps no engine torque and the
fuel stage books the logger's share on the Willans line, as the truth does.
"""

from __future__ import annotations

import datetime as dt
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hhvalid.cycles import load_cycle
from hhvalid.vehicle import load_vehicle

START = dt.datetime(2026, 3, 12, 9, 0, 0, tzinfo=dt.UTC)
RHO = 832.0
LHV = 43.0e6
# alternator · belt (manifest defaults) · Willans slope of the paper-truck vehicle file
ETA = 0.55 * 0.98 * load_vehicle("paper-truck").engine.willans_slope
F0, F2, MASS = 505.0, 2.18, 6600.0

DBC = """VERSION ""

NS_ :
    CM_
    BA_DEF_
    BA_
    BA_DEF_DEF_

BS_:

BU_: Engine Brakes

BO_ 2364539904 EEC1: 8 Engine
 SG_ ActualEngPercentTorque : 16|8@1+ (1,-125) [-125|125] "%" Vector__XXX
 SG_ EngSpeed : 24|16@1+ (0.125,0) [0|8031.875] "rpm" Vector__XXX

BO_ 2566844928 LFE1: 8 Engine
 SG_ EngFuelRate : 0|16@1+ (0.05,0) [0|3212.75] "L/h" Vector__XXX

BO_ 2566844672 CCVS1: 8 Brakes
 SG_ WheelBasedVehicleSpeed : 8|16@1+ (0.00390625,0) [0|250.996] "km/h" Vector__XXX

BA_DEF_ BO_ "VFrameFormat" ENUM "StandardCAN","ExtendedCAN","reserved","J1939PG";
BA_DEF_ "ProtocolType" STRING ;
BA_DEF_DEF_ "VFrameFormat" "J1939PG";
BA_DEF_DEF_ "ProtocolType" "";
BA_ "ProtocolType" "J1939";
BA_ "VFrameFormat" BO_ 2364539904 3;
BA_ "VFrameFormat" BO_ 2566844928 3;
BA_ "VFrameFormat" BO_ 2566844672 3;
"""


@dataclass
class Truth:
    can_offset_s: float
    can_fuel_gain: float
    logger_power_w: float
    cycles: dict[str, list[dict[str, float]]] = field(default_factory=dict)   # session → per cycle


def _session_traces(rng: np.random.Generator, n_cycles: int, warmup: bool, rate_hz: float, gap_s: float = 20.0):
    cyc = load_cycle("je05-midtown")
    T = cyc.duration_s
    k = n_cycles + (1 if warmup else 0)
    starts = [gap_s + i * (T + gap_s) for i in range(k)]
    t_end = starts[-1] + T + gap_s
    t = np.arange(0.0, t_end, 1.0 / rate_hz)
    demand = np.zeros_like(t)
    for s in starts:
        inside = (t >= s) & (t <= s + T)
        demand[inside] = np.interp(t[inside] - s, cyc.time_s, cyc.speed_m_per_s)
    lag = 0.7
    driven = np.interp(t - lag, t, demand) * (1 + 0.002 * rng.standard_normal()) + 0.01 * rng.standard_normal(t.size)
    driven = np.clip(driven, 0, None)
    return t, demand, driven, starts, T


def _fuel_truth(t: np.ndarray, v: np.ndarray, logger_w: float) -> np.ndarray:
    a = np.gradient(v, t)
    p = np.clip((F0 + F2 * v**2 + MASS * a) * v, 0, None)
    engine = 2.5e-4 + p / (0.38 * LHV)
    return engine + logger_w / (ETA * LHV)


def _j1939_frames(t_can: np.ndarray, t: np.ndarray, v: np.ndarray, fuel_kg_s: np.ndarray, gain: float):
    """(timestamps, ids, payloads) of EEC1 (50 ms), LFE1 and CCVS1 (100 ms)."""
    out = []
    def payload(n):
        return np.full((n, 8), 0xFF, dtype=np.uint8)
    for period, fid in ((0.05, 0x0CF00400), (0.1, 0x18FEF200), (0.1, 0x18FEF100)):
        tk = np.arange(t[0], t[-1], period) + (0.003 if fid != 0x0CF00400 else 0.0)
        vk = np.interp(tk, t, v)
        d = payload(tk.size)
        if fid == 0x0CF00400:
            rpm = 650.0 + 40.0 * vk
            raw = np.round(rpm / 0.125).astype(np.uint16)
            d[:, 3], d[:, 4] = raw & 0xFF, raw >> 8
            d[:, 2] = 125 + 30
        elif fid == 0x18FEF200:
            q_lph = np.interp(tk, t, fuel_kg_s) / RHO / gain * 3.6e6
            raw = np.round(q_lph / 0.05).astype(np.uint16)
            d[:, 0], d[:, 1] = raw & 0xFF, raw >> 8
        else:
            raw = np.round(vk * 3.6 * 256).astype(np.uint16)
            d[:, 1], d[:, 2] = raw & 0xFF, raw >> 8
        out.append((np.interp(tk, t, t_can), np.full(tk.size, fid, np.uint32), d))
    ts = np.concatenate([o[0] for o in out])
    order = np.argsort(ts, kind="stable")
    return ts[order], np.concatenate([o[1] for o in out])[order], np.concatenate([o[2] for o in out])[order]


def write_can_log(path: Path, ts_abs: np.ndarray, ids: np.ndarray, data: np.ndarray, *,
                  extra: list | None = None) -> None:
    import can

    msgs = [can.Message(timestamp=float(a), arbitration_id=int(i), is_extended_id=True, data=bytes(d), channel=0)
            for a, i, d in zip(ts_abs, ids, data)]
    msgs.extend(extra or [])
    msgs.sort(key=lambda m: m.timestamp)
    writer = can.BLFWriter(str(path)) if path.suffix == ".blf" else can.ASCWriter(str(path))
    with writer as w:
        for m in msgs:
            w.on_message_received(m)


def write_mf4(path: Path, groups: list[tuple[np.ndarray, dict[str, tuple[np.ndarray, str]]]]) -> None:
    """One channel group per timebase; ``groups`` = [(timestamps, {name: (samples, unit)})]."""
    from asammdf import MDF, Signal

    mdf = MDF(version="4.10")
    mdf.header.start_time = START
    for k, (tg, chans) in enumerate(groups):
        sigs = [Signal(samples=np.asarray(v, dtype="f8"), timestamps=tg, name=n, unit=unit)
                for n, (v, unit) in chans.items()]
        mdf.append(sigs, acq_name=f"group {k}")
    mdf.save(str(path), overwrite=True, compression=2)
    mdf.close()


def build(out: Path, *, sessions: tuple[tuple[str, str], ...] = (("base1", "baseline"), ("hyb1", "hybrid")),
          n_cycles: int = 2, warmup: bool = True, rate_hz: float = 20.0, can_format: str = "blf",
          can_offset_s: float = 0.0, can_fuel_gain: float = 1.06, logger_power_w: float = 320.0,
          nominal_logger_power_w: float = 300.0, sheet_noise_g: float = 2.0, seed: int = 0) -> Truth:
    """Write a campaign into ``out`` and return its truth."""
    out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    (out / "j1939.dbc").write_text(DBC)
    truth = Truth(can_offset_s, can_fuel_gain, logger_power_w)
    sheet = ["session,cycle,start_s,end_s,dispensed_g"]
    sess_toml = []
    for sid, conf in sessions:
        t, demand, driven, starts, T = _session_traces(rng, n_cycles, warmup, rate_hz)
        fuel = _fuel_truth(t, driven, logger_power_w)
        volts = 27.6 + 0.05 * rng.standard_normal(t.size)
        amps = logger_power_w / 27.6 + 0.05 * rng.standard_normal(t.size)
        chans: dict[str, tuple[np.ndarray, str]] = {
            "RollerSpeed": (driven * 3.6, "km/h"), "SpeedDemand": (demand * 3.6, "km/h")}
        slow = {"LoggerVoltage": (volts[::2], "V"), "LoggerCurrent": (amps[::2], "A")}
        groups = [(t, chans), (t[::2], slow)]
        if conf == "hybrid":
            groups.append((t, {"HP_Pressure": (250 + 30 * np.sin(t / 50) + 0.2 * rng.standard_normal(t.size), "bar")}))
        write_mf4(out / f"{sid}.mf4", groups)
        # CAN: its clock runs `can_offset_s` late: t_can = t_logger − offset (contracts.ClockOffset)
        t_can = START.timestamp() + t - can_offset_s
        ts, ids, data = _j1939_frames(t_can, t, driven, fuel, can_fuel_gain)
        write_can_log(out / f"{sid}.{can_format}", ts, ids, data)
        rows = []
        for i, s in enumerate(starts):
            idx = i if warmup else i + 1
            sel = (t >= s) & (t <= s + T)
            kg = float(np.trapezoid(fuel[sel], t[sel]))
            logger_kg = logger_power_w * T / (ETA * LHV)
            disp_g = kg * 1e3 + sheet_noise_g * rng.standard_normal()
            sheet.append(f"{sid},{idx},{s:.3f},{s + T:.3f},{disp_g:.1f}")
            rows.append({"index": idx, "t_start_s": s, "fuel_kg": kg, "logger_fuel_kg": logger_kg,
                         "dispensed_kg": round(disp_g, 1) / 1e3})
        truth.cycles[sid] = rows
        sess_toml.append(f'[[sessions]]\nid = "{sid}"\nconfiguration = "{conf}"\nlogger_file = "{sid}.mf4"\n'
                         f'can_file = "{sid}.{can_format}"\ncycles = {n_cycles}\nwarmup = {str(warmup).lower()}\n')
    (out / "fuel_sheet.csv").write_text("\n".join(sheet) + "\n")
    (out / "campaign.toml").write_text(MANIFEST.format(nominal=nominal_logger_power_w) + "\n".join(sess_toml))
    return truth


MANIFEST = """schema_version = 1
campaign = "mini"
vehicle = "paper-truck"
cycle = "je05-midtown"
dbc = "j1939.dbc"
fuel_sheet = "fuel_sheet.csv"

[dyno]
f0_n = 505.0
f2_n_per_m2_per_s2 = 2.18
test_mass_kg = 6600.0

[logger]
nominal_power_w = {nominal}

[channels]
vehicle_speed_m_per_s = {{ source = "logger", name = "RollerSpeed" }}
demand_speed_m_per_s = {{ source = "logger", name = "SpeedDemand" }}
logger_voltage_v = {{ source = "logger", name = "LoggerVoltage" }}
logger_current_a = {{ source = "logger", name = "LoggerCurrent" }}
hp_pressure_pa = {{ source = "logger", name = "HP_Pressure" }}
wheel_speed_can_m_per_s = {{ source = "can", name = "CCVS1.WheelBasedVehicleSpeed" }}
engine_speed_rad_per_s = {{ source = "can", name = "EEC1.EngSpeed" }}
can_fuel_rate_m3_per_s = {{ source = "can", name = "LFE1.EngFuelRate" }}

"""
