"""The independent truck's J1939 bus as a real AMT truck sends it.

Parameter groups (SAE J1939-71):

=========  ======  ==========  ===================================================================
PG         period  id          signals
=========  ======  ==========  ===================================================================
EEC1       20 ms   0x0CF00400  engine speed (SPN 190, 0.125 rpm/bit); actual/demand torque (SPN 513/512)
LFE1       100 ms  0x18FEF200  fuel rate (SPN 183, 0.05 l/h per bit)
ETC2       100 ms  0x18F00503  selected gear (SPN 524), actual ratio (SPN 526, n/a in neutral), current
                               gear (SPN 523): 0 while the AMT is in neutral through every shift
CCVS1      100 ms  0x18FEF100  wheel-based speed (SPN 84), brake switch (SPN 597), clutch switch (SPN 598)
ET1        1 s     0x18FEEE00  engine coolant temperature (SPN 110, 1 °C/bit, −40 °C)
=========  ======  ==========  ===================================================================

2-bit states: 00 off / released, 01 on / pressed, 11 not available. An AMT without a clutch pedal
may send the clutch switch as 11 on every frame (``clutch_switch=False``). Sensor errors are those
of a truck: the wheel-based speed reads high by the tyre's rolling-radius error and the engine's
percent torque is its own estimate (gain and offset), both quantised at the signal's resolution.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hhvalid import units as u
from hhvalid.rig.canbus import held_at, merged_frames, u8_field, u16_field

EEC1_ID = 0x0CF00400
LFE1_ID = 0x18FEF200
ETC2_ID = 0x18F00503
CCVS1_ID = 0x18FEF100
ET1_ID = 0x18FEEE00

WHEEL_SPEED_SCALE = 1.006   # CCVS1 speed / true speed: tyre worn 0.6 % below the ECU's radius
TORQUE_GAIN = 0.98          # the ECU's torque estimate / true indicated torque
TORQUE_OFFSET_PCT = 1.0     # [%]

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

BO_ 2565866755 ETC2: 8 Transmission
 SG_ TransSelectedGear : 0|8@1+ (1,-125) [-125|125] "" Vector__XXX
 SG_ TransActualGearRatio : 8|16@1+ (0.001,0) [0|64.255] "" Vector__XXX
 SG_ TransCurrentGear : 24|8@1+ (1,-125) [-125|125] "" Vector__XXX

BO_ 2566844672 CCVS1: 8 Brakes
 SG_ ParkingBrakeSwitch : 2|2@1+ (1,0) [0|3] "" Vector__XXX
 SG_ WheelBasedVehicleSpeed : 8|16@1+ (0.00390625,0) [0|250.996] "km/h" Vector__XXX
 SG_ BrakeSwitch : 28|2@1+ (1,0) [0|3] "" Vector__XXX
 SG_ ClutchSwitch : 30|2@1+ (1,0) [0|3] "" Vector__XXX

BO_ 2566843904 ET1: 8 Engine
 SG_ EngCoolantTemp : 0|8@1+ (1,-40) [-40|210] "degC" Vector__XXX

CM_ BO_ 2364539904 "Electronic Engine Controller 1, PGN 61444 (0xF004), prio 3, 20 ms";
CM_ BO_ 2566844928 "Fuel Economy (Liquid), PGN 65266 (0xFEF2), prio 6, 100 ms";
CM_ BO_ 2565866755 "Electronic Transmission Controller 2, PGN 61445 (0xF005), prio 6, 100 ms";
CM_ BO_ 2566844672 "Cruise Control/Vehicle Speed 1, PGN 65265 (0xFEF1), prio 6, 100 ms";
CM_ BO_ 2566843904 "Engine Temperature 1, PGN 65262 (0xFEEE), prio 6, 1 s";
CM_ SG_ 2565866755 TransCurrentGear "0 = neutral: an AMT reports 0 while it is between gears";
CM_ SG_ 2566844672 ClutchSwitch "00 released, 01 pressed (clutch disengaged), 11 not available";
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
BA_ "VFrameFormat" BO_ 2566843904 3;
BA_ "SPN" SG_ 2364539904 EngTorqueMode 899;
BA_ "SPN" SG_ 2364539904 DriversDemandEngPercentTorque 512;
BA_ "SPN" SG_ 2364539904 ActualEngPercentTorque 513;
BA_ "SPN" SG_ 2364539904 EngSpeed 190;
BA_ "SPN" SG_ 2364539904 SrcAddrssOfCtrllngDvcFrEngCtrl 1483;
BA_ "SPN" SG_ 2566844928 EngFuelRate 183;
BA_ "SPN" SG_ 2566844928 EngInstantaneousFuelEconomy 184;
BA_ "SPN" SG_ 2565866755 TransSelectedGear 524;
BA_ "SPN" SG_ 2565866755 TransActualGearRatio 526;
BA_ "SPN" SG_ 2565866755 TransCurrentGear 523;
BA_ "SPN" SG_ 2566844672 ParkingBrakeSwitch 70;
BA_ "SPN" SG_ 2566844672 WheelBasedVehicleSpeed 84;
BA_ "SPN" SG_ 2566844672 BrakeSwitch 597;
BA_ "SPN" SG_ 2566844672 ClutchSwitch 598;
BA_ "SPN" SG_ 2566843904 EngCoolantTemp 110;
"""


def can_channels() -> dict[str, tuple[str, str | None]]:
    """Canonical signal → (DBC ``Message.Signal``, unit) for the manifest.

    The clutch switch is mapped whether or not the truck sends it: "not available" on every frame is
    what such a truck logs, and ingest makes that signal absent.
    """
    ch: dict[str, tuple[str, str | None]] = {
        "engine_speed_rad_per_s": ("EEC1.EngSpeed", "rpm"),
        "engine_torque_nm": ("EEC1.ActualEngPercentTorque", "%"),
        "can_fuel_rate_m3_per_s": ("LFE1.EngFuelRate", "L/h"),
        "gear": ("ETC2.TransCurrentGear", None),
        "selected_gear": ("ETC2.TransSelectedGear", None),
        "wheel_speed_can_m_per_s": ("CCVS1.WheelBasedVehicleSpeed", "km/h"),
        "brake": ("CCVS1.BrakeSwitch", None),
        "coolant_temp_k": ("ET1.EngCoolantTemp", "degC"),
        "clutch_switch": ("CCVS1.ClutchSwitch", None),
    }
    return ch


@dataclass(frozen=True)
class BusTruth:
    """Plant-step truth for the bus (logger time)."""

    engine_speed_rpm: np.ndarray
    torque_pct: np.ndarray
    fuel_rate_l_per_h: np.ndarray
    current_gear: np.ndarray
    selected_gear: np.ndarray
    clutch_open: np.ndarray
    speed_kmh: np.ndarray
    brake: np.ndarray
    coolant_c: np.ndarray


def frames(t_plant: np.ndarray, truth: BusTruth, gear_ratios: np.ndarray, offset_s: float, clutch_switch: bool,
           rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """All frames: (t_can_s sorted, ids, data (n, 8) uint8); stamped ``t − offset_s`` by the interface."""
    t_end = float(t_plant[-1])
    parts = []
    for period, phase, fid in ((0.02, 0.004, EEC1_ID), (0.1, 0.013, LFE1_ID), (0.1, 0.052, ETC2_ID),
                               (0.1, 0.077, CCVS1_ID), (1.0, 0.31, ET1_ID)):
        n = int((t_end - phase) / period)
        t = phase + np.arange(n) * period + rng.uniform(0.0, 1.5e-3, n)
        data = np.full((n, 8), 0xFF, dtype=np.uint8)
        if fid == EEC1_ID:
            rpm = np.interp(t, t_plant, truth.engine_speed_rpm)
            pct = TORQUE_GAIN * np.interp(t, t_plant, truth.torque_pct) + TORQUE_OFFSET_PCT
            data[:, 0] = 0xF0
            data[:, 1] = u8_field(np.maximum(pct, 0.0) + 125.0)
            data[:, 2] = u8_field(pct + 125.0)
            raw = u16_field(rpm / 0.125)
            data[:, 3], data[:, 4] = raw & 0xFF, raw >> 8
            data[:, 5] = 0x00
        elif fid == LFE1_ID:
            q = np.interp(t, t_plant, truth.fuel_rate_l_per_h)
            raw = u16_field(q / 0.05)
            data[:, 0], data[:, 1] = raw & 0xFF, raw >> 8
            kmh = np.interp(t, t_plant, truth.speed_kmh) * WHEEL_SPEED_SCALE
            fe = np.where(q > 0.05, kmh / np.maximum(q, 0.05), 0.0)
            raw = u16_field(np.minimum(fe, 125.5) * 512.0)
            data[:, 2], data[:, 3] = raw & 0xFF, raw >> 8
        elif fid == ETC2_ID:
            cur = np.round(held_at(t_plant, truth.current_gear, t)).astype(int)
            sel = np.round(held_at(t_plant, truth.selected_gear, t)).astype(int)
            data[:, 0] = u8_field(sel + 125.0)
            ratio = gear_ratios[np.clip(cur - 1, 0, gear_ratios.size - 1)]
            raw = np.where(cur > 0, u16_field(ratio / 0.001), 0xFFFF).astype(np.uint16)
            data[:, 1], data[:, 2] = raw & 0xFF, raw >> 8
            data[:, 3] = u8_field(cur + 125.0)
        elif fid == CCVS1_ID:
            kmh = np.interp(t, t_plant, truth.speed_kmh) * WHEEL_SPEED_SCALE
            raw = u16_field(kmh * 256.0)
            data[:, 0] = 0xF3
            data[:, 1], data[:, 2] = raw & 0xFF, raw >> 8
            br = held_at(t_plant, truth.brake, t) > 0.5
            brake_bits = np.where(br, 0b01, 0b00)
            if clutch_switch:
                clutch_bits = np.where(held_at(t_plant, truth.clutch_open, t) > 0.5, 0b01, 0b00)
            else:
                clutch_bits = np.full(n, 0b11)
            # byte 4: bits 1-2 cruise active, 3-4 cruise enable (both n/a), 5-6 brake, 7-8 clutch
            data[:, 3] = (0b1111 | (brake_bits << 4) | (clutch_bits << 6)).astype(np.uint8)
        else:
            c = np.interp(t, t_plant, truth.coolant_c)
            data[:, 0] = u8_field(c + 40.0)
        parts.append((t - offset_s, np.full(n, fid, dtype=np.uint32), data))
    return merged_frames(parts)


def ecu_fuel_l_per_h(t: np.ndarray, fuel_kg_per_s: np.ndarray, density: float, gain: float, offset_l_per_h: float,
                     delay_s: float, dt: float) -> np.ndarray:
    """The ECU's fuel rate: injected quantity summed over its 100 ms task (a moving sum), delayed, with
    a gain and an offset [l/h]."""
    q = fuel_kg_per_s / density / u.L_PER_H
    w = max(int(round(0.1 / dt)), 1)
    c = np.cumsum(np.concatenate([[0.0], q]))
    avg = np.empty_like(q)
    avg[w:] = (c[w + 1:] - c[1:-w]) / w
    avg[:w] = c[1:w + 1] / np.arange(1, w + 1)
    delayed = np.interp(t - delay_s, t, avg, left=avg[0])
    return np.maximum(gain * delayed + offset_l_per_h, 0.0)
