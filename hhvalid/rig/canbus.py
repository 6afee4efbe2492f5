"""The truck's J1939 bus: DBC, frames at their real periods and resolutions, BLF/ASC/MF4 logs.

Parameter groups (SAE J1939-71 layouts as in docs/formats.md §3.1):

=========  ======  ==========  =====================================================================
PG         period  id          signals written
=========  ======  ==========  =====================================================================
EEC1       20 ms   0x0CF00400  engine speed 0.125 rpm/bit; actual and driver's demand torque 1 %/bit −125
LFE1       100 ms  0x18FEF200  engine fuel rate 0.05 l/h per bit; instantaneous fuel economy 1/512 km/l
ETC2       100 ms  0x18F00503  selected and current gear (1/bit, −125); actual gear ratio 0.001/bit
CCVS1      100 ms  0x18FEF100  wheel-based vehicle speed 1/256 km/h per bit; brake switch (2 bits)
=========  ======  ==========  =====================================================================

The frames are encoded with numpy (all signals are byte-aligned little-endian), then written with
python-can (BLF, ASC) or as an ASAM MDF4 bus-logging structure (``CAN_DataFrame``) for the MF4.
Timestamps are the CAN interface's clock: ``t_can = t_logger − offset`` (``t_logger = t_can + offset``).
"""

from __future__ import annotations

import io
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path

import numpy as np

EEC1_ID = 0x0CF00400
LFE1_ID = 0x18FEF200
ETC2_ID = 0x18F00503
CCVS1_ID = 0x18FEF100

DBC_TEXT = """VERSION ""

NS_ :
    CM_
    BA_DEF_
    BA_
    VAL_
    BA_DEF_DEF_

BS_:

BU_: Engine Transmission Brakes

BO_ 2364539904 EEC1: 8 Engine
 SG_ EngTorqueMode : 0|4@1+ (1,0) [0|15] "" Vector__XXX
 SG_ DriversDemandEngPercentTorque : 8|8@1+ (1,-125) [-125|125] "%" Vector__XXX
 SG_ ActualEngPercentTorque : 16|8@1+ (1,-125) [-125|125] "%" Vector__XXX
 SG_ EngSpeed : 24|16@1+ (0.125,0) [0|8031.875] "rpm" Vector__XXX
 SG_ SrcAddrssOfCtrllngDvcFrEngCtrl : 40|8@1+ (1,0) [0|255] "" Vector__XXX

BO_ 2566844928 LFE1: 8 Engine
 SG_ EngFuelRate : 0|16@1+ (0.05,0) [0|3212.75] "L/h" Vector__XXX
 SG_ EngInstantaneousFuelEconomy : 16|16@1+ (0.001953125,0) [0|125.5] "km/L" Vector__XXX
 SG_ EngThrottleValve1Pos : 48|8@1+ (0.4,0) [0|100] "%" Vector__XXX

BO_ 2565866755 ETC2: 8 Transmission
 SG_ TransSelectedGear : 0|8@1+ (1,-125) [-125|125] "" Vector__XXX
 SG_ TransActualGearRatio : 8|16@1+ (0.001,0) [0|64.255] "" Vector__XXX
 SG_ TransCurrentGear : 24|8@1+ (1,-125) [-125|125] "" Vector__XXX

BO_ 2566844672 CCVS1: 8 Brakes
 SG_ ParkingBrakeSwitch : 2|2@1+ (1,0) [0|3] "" Vector__XXX
 SG_ WheelBasedVehicleSpeed : 8|16@1+ (0.00390625,0) [0|250.996] "km/h" Vector__XXX
 SG_ BrakeSwitch : 28|2@1+ (1,0) [0|3] "" Vector__XXX

CM_ BO_ 2364539904 "Electronic Engine Controller 1, PGN 61444 (0xF004), prio 3, 20 ms";
CM_ BO_ 2566844928 "Fuel Economy (Liquid), PGN 65266 (0xFEF2), prio 6, 100 ms";
CM_ BO_ 2565866755 "Electronic Transmission Controller 2, PGN 61445 (0xF005), prio 6, 100 ms";
CM_ BO_ 2566844672 "Cruise Control/Vehicle Speed 1, PGN 65265 (0xFEF1), prio 6, 100 ms";
BA_DEF_ SG_ "SPN" INT 0 524287;
BA_DEF_ BO_ "VFrameFormat" ENUM "StandardCAN","ExtendedCAN","reserved","J1939PG";
BA_DEF_ "ProtocolType" STRING ;
BA_DEF_DEF_ "SPN" 0;
BA_DEF_DEF_ "VFrameFormat" "J1939PG";
BA_DEF_DEF_ "ProtocolType" "";
BA_ "ProtocolType" "J1939";
BA_ "VFrameFormat" BO_ 2364539904 3;
BA_ "VFrameFormat" BO_ 2566844928 3;
BA_ "VFrameFormat" BO_ 2565866755 3;
BA_ "VFrameFormat" BO_ 2566844672 3;
BA_ "SPN" SG_ 2364539904 EngTorqueMode 899;
BA_ "SPN" SG_ 2364539904 DriversDemandEngPercentTorque 512;
BA_ "SPN" SG_ 2364539904 ActualEngPercentTorque 513;
BA_ "SPN" SG_ 2364539904 EngSpeed 190;
BA_ "SPN" SG_ 2364539904 SrcAddrssOfCtrllngDvcFrEngCtrl 1483;
BA_ "SPN" SG_ 2566844928 EngFuelRate 183;
BA_ "SPN" SG_ 2566844928 EngInstantaneousFuelEconomy 184;
BA_ "SPN" SG_ 2566844928 EngThrottleValve1Pos 51;
BA_ "SPN" SG_ 2565866755 TransSelectedGear 524;
BA_ "SPN" SG_ 2565866755 TransActualGearRatio 526;
BA_ "SPN" SG_ 2565866755 TransCurrentGear 523;
BA_ "SPN" SG_ 2566844672 ParkingBrakeSwitch 70;
BA_ "SPN" SG_ 2566844672 WheelBasedVehicleSpeed 84;
BA_ "SPN" SG_ 2566844672 BrakeSwitch 597;
"""

#: canonical signal → DBC ``Message.Signal`` and its unit (for the manifest's channel map)
CAN_CHANNELS = {
    "engine_speed_rad_per_s": ("EEC1.EngSpeed", "rpm"),
    "engine_torque_nm": ("EEC1.ActualEngPercentTorque", "%"),
    "can_fuel_rate_m3_per_s": ("LFE1.EngFuelRate", "L/h"),
    "gear": ("ETC2.TransCurrentGear", None),
    "wheel_speed_can_m_per_s": ("CCVS1.WheelBasedVehicleSpeed", "km/h"),
    "brake": ("CCVS1.BrakeSwitch", None),
}


@dataclass(frozen=True)
class CanTruth:
    """What the bus reports, in the CAN interface's clock (s from the logger's start)."""

    engine_speed_rpm: np.ndarray
    torque_pct: np.ndarray
    fuel_rate_l_per_h: np.ndarray
    gear: np.ndarray
    speed_kmh: np.ndarray
    brake: np.ndarray


def u16_field(x: np.ndarray) -> np.ndarray:
    """A J1939 2-byte field: rounded, clipped to the valid range (0xFAFF and above are reserved)."""
    return np.clip(np.round(x), 0, 0xFAFF).astype(np.uint16)


def u8_field(x: np.ndarray) -> np.ndarray:
    """A J1939 1-byte field: rounded, clipped to the valid range (0xFA and above are reserved)."""
    return np.clip(np.round(x), 0, 0xFA).astype(np.uint8)


def held_at(t_plant: np.ndarray, x: np.ndarray, t: np.ndarray) -> np.ndarray:
    """``x`` as a state the ECU holds: the last plant value at or before each send time ``t``."""
    return x[np.clip(np.searchsorted(t_plant, t, side="right") - 1, 0, t_plant.size - 1)]


def merged_frames(parts: list[tuple[np.ndarray, np.ndarray, np.ndarray]]
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Frames of every message in time order, from the interface's start on (it logs nothing before)."""
    t_all = np.concatenate([p[0] for p in parts])
    order = np.argsort(t_all, kind="stable")
    ids = np.concatenate([p[1] for p in parts])[order]
    data = np.concatenate([p[2] for p in parts])[order]
    t_all = t_all[order]
    keep = t_all >= 0.0
    return t_all[keep], ids[keep], data[keep]


def _sample(t_plant: np.ndarray, x: np.ndarray, t: np.ndarray, held: bool = False) -> np.ndarray:
    return held_at(t_plant, x, t) if held else np.interp(t, t_plant, x)


def build_frames(t_plant: np.ndarray, truth: CanTruth, gear_ratios: np.ndarray, offset_s: float,
                 rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """All frames of the session: (t_can_s sorted, ids uint32, data (n, 8) uint8).

    ``truth`` arrays are on ``t_plant`` in logger time; a frame sent at logger time t carries the
    values at t and is stamped ``t − offset_s`` by the CAN interface.
    """
    t_end = float(t_plant[-1])
    parts = []
    for period, phase, fid in ((0.02, 0.003, EEC1_ID), (0.1, 0.011, LFE1_ID), (0.1, 0.047, ETC2_ID),
                               (0.1, 0.071, CCVS1_ID)):
        n = int((t_end - phase) / period)
        # transmit jitter of a real ECU task (≤ 1 ms)
        t = phase + np.arange(n) * period + rng.uniform(0.0, 1e-3, n)
        data = np.full((n, 8), 0xFF, dtype=np.uint8)
        if fid == EEC1_ID:
            rpm = _sample(t_plant, truth.engine_speed_rpm, t)
            pct = _sample(t_plant, truth.torque_pct, t)
            data[:, 0] = 0xF0  # torque mode 0, high-resolution torque not available
            data[:, 1] = u8_field(np.maximum(pct, 0.0) + 125.0)
            data[:, 2] = u8_field(pct + 125.0)
            raw = u16_field(rpm / 0.125)
            data[:, 3], data[:, 4] = raw & 0xFF, raw >> 8
            data[:, 5] = 0x00
        elif fid == LFE1_ID:
            q = _sample(t_plant, truth.fuel_rate_l_per_h, t)
            raw = u16_field(q / 0.05)
            data[:, 0], data[:, 1] = raw & 0xFF, raw >> 8
            kmh = _sample(t_plant, truth.speed_kmh, t)
            fe = np.where(q > 0.05, kmh / np.maximum(q, 0.05), 0.0)
            raw = u16_field(np.minimum(fe, 125.5) * 512.0)
            data[:, 2], data[:, 3] = raw & 0xFF, raw >> 8
        elif fid == ETC2_ID:
            g = _sample(t_plant, truth.gear, t, held=True).astype(int)
            data[:, 0] = u8_field(g + 125.0)
            ratio = gear_ratios[np.clip(g - 1, 0, gear_ratios.size - 1)]
            raw = u16_field(ratio / 0.001)
            data[:, 1], data[:, 2] = raw & 0xFF, raw >> 8
            data[:, 3] = u8_field(g + 125.0)
        else:
            kmh = _sample(t_plant, truth.speed_kmh, t)
            raw = u16_field(kmh * 256.0)
            data[:, 0] = 0xF3  # parking brake off (00 in bits 3-4), others n/a
            data[:, 1], data[:, 2] = raw & 0xFF, raw >> 8
            br = _sample(t_plant, truth.brake, t, held=True) > 0.5
            data[:, 3] = np.where(br, 0xDF, 0xCF).astype(np.uint8)  # bits 5-6 = 01 pressed / 00 released
        parts.append((t - offset_s, np.full(n, fid, dtype=np.uint32), data))
    return merged_frames(parts)


def _messages(epoch_s: float, t: np.ndarray, ids: np.ndarray, data: np.ndarray):
    import can

    for ti, fid, row in zip((epoch_s + t).tolist(), ids.tolist(), data):
        yield can.Message(timestamp=ti, arbitration_id=fid, is_extended_id=True, data=bytes(row), channel=0)


def write_blf(path: Path, epoch_s: float, t: np.ndarray, ids: np.ndarray, data: np.ndarray) -> None:
    import can

    with can.BLFWriter(str(path)) as w:
        for msg in _messages(epoch_s, t, ids, data):
            w.on_message_received(msg)


def _asc_date(epoch_s: float) -> str:
    """CANoe's header date with a 3-digit millisecond field (python-can 4.6 writes ``.3`` for 3 ms, which
    its own reader takes for 300 ms)."""
    import can

    dt = datetime.fromtimestamp(epoch_s)
    return dt.strftime(can.ASCWriter.FORMAT_DATE.format(f"{dt.microsecond // 1000:03d}"))


def write_asc(path: Path, epoch_s: float, t: np.ndarray, ids: np.ndarray, data: np.ndarray) -> None:
    """ASC through python-can, with the header dates written from the log's own times (python-can puts
    the wall clock in the ``date`` line, which would make every run differ)."""
    import can

    buf = io.StringIO()
    w = can.ASCWriter(buf)
    for msg in _messages(epoch_s, t, ids, data):
        w.on_message_received(msg)
    lines = buf.getvalue().split("\n")
    lines[0] = f"date {_asc_date(epoch_s)}"
    k = next(i for i, line in enumerate(lines) if line.startswith("Begin Triggerblock"))
    lines[k] = f"Begin Triggerblock {_asc_date(epoch_s + float(t[0]))}"
    path.write_text("\n".join(lines) + "End TriggerBlock\n", encoding="utf-8")


def mdf_bus_frames(t: np.ndarray, ids: np.ndarray, data: np.ndarray) -> np.ndarray:
    """The ``CAN_DataFrame`` structured samples of ASAM MDF4 bus logging (docs/formats.md §1.1)."""
    n = t.size
    frames = np.zeros(n, dtype=[("CAN_DataFrame.BusChannel", "<u1"), ("CAN_DataFrame.ID", "<u4"),
                                ("CAN_DataFrame.IDE", "<u1"), ("CAN_DataFrame.DLC", "<u1"),
                                ("CAN_DataFrame.DataLength", "<u1"), ("CAN_DataFrame.DataBytes", "(8,)u1"),
                                ("CAN_DataFrame.Dir", "<u1")])
    frames["CAN_DataFrame.BusChannel"] = 1
    frames["CAN_DataFrame.ID"] = ids
    frames["CAN_DataFrame.IDE"] = 1
    frames["CAN_DataFrame.DLC"] = 8
    frames["CAN_DataFrame.DataLength"] = 8
    frames["CAN_DataFrame.DataBytes"] = data
    return frames
