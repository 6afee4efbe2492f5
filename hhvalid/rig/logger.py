"""The datalogger: sensors (noise, offset, quantisation) and the MDF4 file as Dewesoft exports it.

Channels are grouped by sample rate, one MDF channel group (with its own ``Time`` master) per rate,
as a Dewesoft MDF4 export has them. Channels faster than the plant step are interpolated from it,
then get their sensor's noise — so a 5 kHz pressure looks like a 5 kHz pressure, not a staircase.
Units are those a test engineer sets in Dewesoft (bar, km/h, rpm, N·m, %, V, A, °C).
"""

from __future__ import annotations

from dataclasses import dataclass
from datetime import datetime
from pathlib import Path

import numpy as np

from hhvalid import units as u


@dataclass(frozen=True)
class Sensor:
    """One analog channel: ``name`` and ``unit`` as in the file; noise/offset/resolution in file units."""

    name: str
    unit: str
    comment: str
    canonical: str       # the canonical signal it measures (for the manifest's channel map)
    dimension: str
    noise: float         # white noise std
    offset_std: float    # per-session calibration offset std
    resolution: float    # quantisation step
    group: str           # "fast" | "dyno" | "slow"


SENSORS: tuple[Sensor, ...] = (
    Sensor("P_HP", "bar", "AI 1: HP accumulator pressure, transmitter 0-600 bar, 0.1 % FS",
           "hp_pressure_pa", u.PRESSURE, 0.15, 0.25, 600.0 / 65536, "fast"),
    Sensor("P_LP", "bar", "AI 2: LP (boost) pressure, transmitter 0-25 bar",
           "lp_pressure_pa", u.PRESSURE, 0.01, 0.02, 25.0 / 65536, "fast"),
    Sensor("DDPM_Speed", "rpm", "CNT 1: DDPM shaft speed, 60-tooth wheel",
           "pm_shaft_speed_rad_per_s", u.ANGULAR_SPEED, 1.5, 0.0, 0.5, "fast"),
    Sensor("DDPM_Torque", "N*m", "AMC2 CAN->AO: DDPM shaft torque estimate (+ motoring)",
           "pm_torque_nm", u.TORQUE, 1.5, 0.5, 0.1, "fast"),
    Sensor("DDPM_Displacement", "%", "AMC2 CAN->AO: displacement demand (+ motoring, - pumping)",
           "pm_displacement_fraction", u.FRACTION, 0.0, 0.0, 0.1, "fast"),
    Sensor("Roller_Speed", "km/h", "Dyno roller speed (encoder via dyno controller)",
           "vehicle_speed_m_per_s", u.SPEED, 0.02, 0.0, 0.01, "dyno"),
    Sensor("Demand_Speed", "km/h", "Driver's aid: speed demand of the cycle",
           "demand_speed_m_per_s", u.SPEED, 0.0, 0.0, 0.01, "dyno"),
    Sensor("PTO_Engaged", "-", "DI 1: PTO engaged switch",
           "pto_engaged", u.DIMENSIONLESS, 0.0, 0.0, 1.0, "dyno"),
    Sensor("Logger_U", "V", "AI 7: logger supply voltage", "logger_voltage_v", u.VOLTAGE, 0.03, 0.02, 0.001, "slow"),
    Sensor("Logger_I", "A", "AI 8: logger supply current, clamp 0-50 A",
           "logger_current_a", u.CURRENT, 0.04, 0.03, 0.001, "slow"),
    Sensor("Oil_Temp", "degC", "AI 5: hydraulic oil temperature, PT100",
           "oil_temp_k", u.TEMPERATURE, 0.05, 0.2, 0.01, "slow"),
)


def group_rates(rate_hz: float) -> dict[str, float]:
    """Sample rate of each channel group for a logging rate ``rate_hz`` (the fastest group)."""
    return {"fast": float(rate_hz), "dyno": float(min(rate_hz, 100.0)), "slow": float(min(rate_hz, 10.0))}


def measure(sensor: Sensor, t_plant: np.ndarray, true_si: np.ndarray, t_out: np.ndarray,
            rng: np.random.Generator) -> np.ndarray:
    """What the channel records at ``t_out``: interpolated truth in file units + offset + noise, quantised."""
    factor, off = u.si_factor(sensor.unit, sensor.dimension)
    x = (np.interp(t_out, t_plant, true_si) - off) / factor
    if sensor.offset_std > 0:
        x = x + sensor.offset_std * rng.standard_normal()
    if sensor.noise > 0:
        x = x + sensor.noise * rng.standard_normal(t_out.size)
    return np.round(x / sensor.resolution) * sensor.resolution


def write_mdf(path: Path, start: datetime, t_plant: np.ndarray, truths: dict[str, np.ndarray], rate_hz: float,
              rng: np.random.Generator, *, comment: str, can_frames: np.ndarray | None = None,
              can_times_s: np.ndarray | None = None, dbc_bytes: bytes | None = None) -> None:
    """Write the session's MF4 (and, when given, the CAN frames as ASAM bus logging inside it)."""
    from asammdf import MDF, Signal, Source

    rates = group_rates(rate_hz)
    t_end = float(t_plant[-1])
    mdf = MDF(version="4.10")
    mdf.header.start_time = start
    mdf.header.comment = comment
    for grp in ("fast", "dyno", "slow"):
        fs = rates[grp]
        t = np.arange(int(np.floor(t_end * fs)) + 1) / fs
        sigs = []
        for s in SENSORS:
            if s.group != grp or s.canonical not in truths:
                continue
            vals = measure(s, t_plant, truths[s.canonical], t, rng)
            dtype = "<u1" if s.canonical == "pto_engaged" else "<f4"
            sigs.append(Signal(samples=vals.astype(dtype), timestamps=t, name=s.name, unit=s.unit,
                               comment=s.comment))
        if sigs:
            mdf.append(sigs, acq_name=f"Dewesoft {fs:g} Hz", comment=f"DEWESoft acquisition {fs:g} Hz")
    if can_frames is not None and can_times_s is not None:
        src = Source(name="CAN1", path="CAN1", comment="vehicle J1939 bus", source_type=Source.SOURCE_BUS,
                     bus_type=Source.BUS_TYPE_CAN)
        mdf.append(Signal(samples=can_frames, timestamps=can_times_s, name="CAN_DataFrame", source=src),
                   acq_name="CAN1", comment="CAN bus logging")
        if dbc_bytes is not None:
            mdf.attach(dbc_bytes, file_name="j1939.dbc", comment="DBC", embedded=True)
    # asammdf stamps its own file-history block with the wall clock: write ours, dated by the test
    # (same seed → same bytes)
    from asammdf.blocks.v4_blocks import FileHistory

    fh = FileHistory()
    fh.time_stamp = start
    fh.comment = ("<FHcomment><TX>exported from DEWESoft X as MDF 4.10</TX><tool_id>hhvalid.rig</tool_id>"
                  "<tool_vendor>hhvalid</tool_vendor><tool_version>1</tool_version></FHcomment>")
    mdf.file_history = [fh]
    path.parent.mkdir(parents=True, exist_ok=True)
    mdf.save(str(path), overwrite=True, compression=2, add_history_block=False)
    mdf.close()


def write_csv(path: Path, t_plant: np.ndarray, truths: dict[str, np.ndarray], rate_hz: float,
              rng: np.random.Generator) -> None:
    """The session as Dewesoft's CSV export in a European locale: ``;`` between columns, ``,`` as the
    decimal mark, channel names in row 1 and units in row 2, every channel resampled to one rate
    (Dewesoft exports on a common time base), time in s from the start of storing in ``Time``."""
    fs = float(min(rate_hz, 100.0))
    t = np.arange(int(np.floor(float(t_plant[-1]) * fs)) + 1) / fs
    names, units, cols = ["Time"], ["s"], [t]
    for s in SENSORS:
        if s.canonical in truths:
            names.append(s.name)
            units.append(s.unit)
            cols.append(measure(s, t_plant, truths[s.canonical], t, rng))
    data = np.column_stack(cols)
    data[data == 0.0] = 0.0  # no "-0,0000" from quantised noise
    lines = [";".join(names), ";".join(units)]
    fmt = ["%.3f"] + ["%.0f" if n == "PTO_Engaged" else "%.4f" for n in names[1:]]
    lines += [";".join(f % x for f, x in zip(fmt, row)).replace(".", ",") for row in data]
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
