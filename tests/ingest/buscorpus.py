"""A corpus of CAN log layouts as real loggers write them, made by the tests themselves.

MF4 files are written with asammdf as ASAM MDF4 bus logging, group for group the way CSS Electronics'
CANedge loggers lay them out (see tests/data/real_can/css_j1939_idle.MF4: one ``CAN_DataFrame`` group per
bus and frame kind, many of them empty, ``CAN_ErrorFrame``/``CAN_RemoteFrame`` groups, LIN groups, FD
members ``EDL``/``BRS``/``ESI``, timestamps relative to the header start time); BLF and ASC files with
python-can. Each builder returns the file(s) it wrote; the tests read them with hhvalid and with
python-can's readers (the reference) and compare frame by frame.
"""

from __future__ import annotations

from datetime import UTC, datetime
from pathlib import Path

import numpy as np

START = datetime(2026, 3, 12, 9, 0, 0, tzinfo=UTC)
EEC1 = 0x0CF00400          # J1939 EEC1 from SA 0x00 (engine speed, bytes 4-5, 0.125 rpm/bit)
CCVS1 = 0x18FEF100         # J1939 CCVS1 from SA 0x00 (wheel speed, bytes 2-3, 1/256 km/h/bit)
FD_ID = 0x18FF1000         # a proprietary 64-byte CAN FD message of the test DBC
#: CAN FD data length per DLC code (ISO 11898-1:2015 table), codes 9..15
FD_DLC = {12: 9, 16: 10, 20: 11, 24: 12, 32: 13, 48: 14, 64: 15}

DBC = """VERSION ""
BS_:
BU_: E
BO_ 2364539904 EEC1: 8 E
 SG_ EngSpeed : 24|16@1+ (0.125,0) [0|8031.875] "rpm" Vector__XXX
BO_ 2566844672 CCVS1: 8 E
 SG_ WheelBasedVehicleSpeed : 8|16@1+ (0.00390625,0) [0|250.996] "km/h" Vector__XXX
BO_ 2566852608 FDDIAG: 64 E
 SG_ LowWord : 0|16@1+ (1,0) [0|65535] "" Vector__XXX
 SG_ Pressure : 80|16@1+ (0.1,0) [0|6553.5] "bar" Vector__XXX
 SG_ Tail : 496|16@1+ (1,0) [0|65535] "" Vector__XXX
BA_DEF_ "ProtocolType" STRING ;
BA_ "ProtocolType" "J1939";
"""

DATA_FIELDS = [("BusChannel", "<u1"), ("ID", "<u4"), ("IDE", "<u1"), ("DLC", "<u1"), ("DataLength", "<u1")]


def _source(bus_type: str = "CAN"):  # noqa: ANN202 - asammdf Source
    from asammdf import Source

    bt = Source.BUS_TYPE_CAN if bus_type == "CAN" else Source.BUS_TYPE_LIN
    return Source(name=bus_type, path=bus_type, comment="", source_type=Source.SOURCE_BUS, bus_type=bt)


def data_group(bus: int | np.ndarray, ids: np.ndarray, payloads: list[bytes], *, width: int = 8,
               fd: bool = False) -> np.ndarray:
    """``CAN_DataFrame`` records: DataBytes (width,) zero-padded, DataLength the payload's length, DLC its code."""
    fields = [(f"CAN_DataFrame.{n}", t) for n, t in DATA_FIELDS] + [("CAN_DataFrame.DataBytes", f"({width},)u1"),
                                                                   ("CAN_DataFrame.Dir", "<u1")]
    if fd:
        fields += [("CAN_DataFrame.EDL", "<u1"), ("CAN_DataFrame.BRS", "<u1"), ("CAN_DataFrame.ESI", "<u1")]
    n = len(payloads)
    a = np.zeros(n, dtype=fields)
    a["CAN_DataFrame.BusChannel"] = bus
    a["CAN_DataFrame.ID"] = ids
    a["CAN_DataFrame.IDE"] = (np.asarray(ids) > 0x7FF).astype(np.uint8)
    lengths = np.array([len(p) for p in payloads], np.uint8)
    a["CAN_DataFrame.DataLength"] = lengths
    a["CAN_DataFrame.DLC"] = [FD_DLC.get(int(k), int(k)) for k in lengths]
    for i, p in enumerate(payloads):
        a["CAN_DataFrame.DataBytes"][i, : len(p)] = np.frombuffer(p, np.uint8)
    if fd:
        a["CAN_DataFrame.EDL"] = 1
        a["CAN_DataFrame.BRS"] = 1
    return a


def remote_group(bus: int | np.ndarray, ids: np.ndarray) -> np.ndarray:
    fields = [(f"CAN_RemoteFrame.{n}", t) for n, t in DATA_FIELDS] + [("CAN_RemoteFrame.Dir", "<u1")]
    a = np.zeros(len(ids), dtype=fields)
    a["CAN_RemoteFrame.BusChannel"] = bus
    a["CAN_RemoteFrame.ID"] = ids
    a["CAN_RemoteFrame.IDE"] = 1
    a["CAN_RemoteFrame.DLC"] = 8
    return a


def error_group(bus: int | np.ndarray, n: int) -> np.ndarray:
    a = np.zeros(n, dtype=[("CAN_ErrorFrame.BusChannel", "<u1"), ("CAN_ErrorFrame.ErrorType", "<u1")])
    a["CAN_ErrorFrame.BusChannel"] = bus
    a["CAN_ErrorFrame.ErrorType"] = 3     # form error (CANedge ErrorType codes)
    return a


def lin_group(n: int) -> np.ndarray:
    a = np.zeros(n, dtype=[("LIN_Frame.BusChannel", "<u1"), ("LIN_Frame.ID", "<u1"),
                           ("LIN_Frame.ReceivedDataByteCount", "<u1"), ("LIN_Frame.DataBytes", "(8,)u1")])
    a["LIN_Frame.BusChannel"] = 1
    a["LIN_Frame.ID"] = 0x21
    a["LIN_Frame.ReceivedDataByteCount"] = 8
    a["LIN_Frame.DataBytes"] = 0x55
    return a


def write_mf4(path: Path, groups: list[tuple[str, np.ndarray, np.ndarray]], *, start: datetime = START) -> Path:
    """One channel group per entry ``(structure name, records, time since start [s])``, in this order."""
    from asammdf import MDF, Signal

    mdf = MDF(version="4.11")
    mdf.header.start_time = start
    for name, records, t in groups:
        bus_type = "LIN" if name.startswith("LIN_") else "CAN"
        mdf.append(Signal(samples=records, timestamps=np.asarray(t, float), name=name, source=_source(bus_type)),
                   acq_name=name)
    written = Path(mdf.save(str(path), overwrite=True, compression=2))
    mdf.close()
    if written != path:   # asammdf writes ".mf4"; CANedge names its files ".MF4"
        written.replace(path)
    return path


def eec1(rpm: np.ndarray) -> list[bytes]:
    raw = np.round(np.asarray(rpm) / 0.125).astype(np.uint16)
    return [bytes([0xF0, 0x7D, 0x7D, int(r) & 0xFF, int(r) >> 8, 0xFF, 0xFF, 0xFF]) for r in raw]


def ccvs1(kmh: np.ndarray) -> list[bytes]:
    raw = np.round(np.asarray(kmh) * 256).astype(np.uint16)
    return [bytes([0x00, int(r) & 0xFF, int(r) >> 8, 0, 0, 0, 0, 0]) for r in raw]


def fd_diag(pressure_bar: np.ndarray, lengths: np.ndarray) -> list[bytes]:
    """FDDIAG payloads: Pressure at bytes 10-11 (0.1 bar/bit), cut to each frame's data length."""
    out = []
    for p, n in zip(pressure_bar, lengths):
        b = bytearray(range(64))
        raw = int(round(p / 0.1))
        b[10], b[11] = raw & 0xFF, raw >> 8
        out.append(bytes(b[: int(n)]))
    return out


def _empty(name: str, width: int = 8, fd: bool = False) -> tuple[str, np.ndarray, np.ndarray]:
    if name == "CAN_DataFrame":
        return name, data_group(1, np.zeros(0, np.uint32), [], width=width, fd=fd), np.zeros(0)
    if name == "CAN_RemoteFrame":
        return name, remote_group(1, np.zeros(0, np.uint32)), np.zeros(0)
    if name == "CAN_ErrorFrame":
        return name, error_group(1, 0), np.zeros(0)
    return name, lin_group(0), np.zeros(0)


def canedge_empty_groups(path: Path, n: int = 500) -> Path:
    """A CANedge file with dozens of groups, nearly all empty: one classic data group holds the frames."""
    t = np.arange(n) * 0.02
    groups = [_empty("CAN_DataFrame", 64, True) for _ in range(6)]
    groups.append(("CAN_DataFrame", data_group(1, np.full(n, EEC1, np.uint32), eec1(650 + 0 * t)), t))
    groups += [_empty("CAN_DataFrame") for _ in range(6)]
    groups += [_empty("CAN_ErrorFrame"), _empty("CAN_RemoteFrame")] + [_empty("LIN_Frame") for _ in range(5)]
    return write_mf4(path, groups)


def fd_groups(path: Path, n: int = 300) -> tuple[Path, np.ndarray]:
    """Classic EEC1 frames in one group, CAN FD frames (12 to 64 data bytes) in another, interleaved in time.

    Returns the file and the pressure [bar] each FD frame carries.
    """
    rng = np.random.default_rng(5)
    t = np.arange(n) * 0.01
    tf = np.arange(n // 2) * 0.02 + 0.005
    lengths = rng.choice(np.array([12, 16, 20, 24, 32, 48, 64, 64, 64]), tf.size)
    bar = rng.uniform(50, 350, tf.size).round(1)
    groups = [_empty("CAN_DataFrame"),
              ("CAN_DataFrame", data_group(1, np.full(n, EEC1, np.uint32), eec1(800 + 2 * t)), t),
              ("CAN_DataFrame", data_group(1, np.full(tf.size, FD_ID, np.uint32), fd_diag(bar, lengths), width=64,
                                           fd=True), tf),
              _empty("CAN_DataFrame", 64, True)]
    return write_mf4(path, groups), bar


def two_buses(path: Path, n: int = 400) -> Path:
    """Bus 1 and bus 2 carry the same identifiers (EEC1, CCVS1) with different contents, in one group as
    CANedge writes two channels: bus 1 at 1000 rpm / 50 km/h, bus 2 at 2000 rpm / 20 km/h."""
    t = np.arange(n) * 0.01
    bus = np.where(np.arange(n) % 2 == 0, 1, 2).astype(np.uint8)
    ids = np.where(np.arange(n) % 4 < 2, EEC1, CCVS1).astype(np.uint32)
    pay = [eec1(np.array([1000.0 if b == 1 else 2000.0]))[0] if i == EEC1 else
           ccvs1(np.array([50.0 if b == 1 else 20.0]))[0] for b, i in zip(bus, ids)]
    return write_mf4(path, [("CAN_DataFrame", data_group(bus, ids, pay), t), _empty("CAN_ErrorFrame")])


def remote_and_error(path: Path, n: int = 200) -> tuple[Path, dict[int, int], dict[int, int]]:
    """Data frames plus remote frames (3 on bus 1, 2 on bus 2) and error frames (4 on bus 1, 7 on bus 2)."""
    t = np.arange(n) * 0.02
    groups = [("CAN_DataFrame", data_group(1, np.full(n, EEC1, np.uint32), eec1(700 + 0 * t)), t),
              ("CAN_ErrorFrame", error_group(np.array([1] * 4 + [2] * 7, np.uint8), 11), np.linspace(0.1, 3.0, 11)),
              ("CAN_RemoteFrame", remote_group(np.array([1, 1, 1, 2, 2], np.uint8),
                                               np.full(5, 0x18EA00F9, np.uint32)), np.linspace(0.2, 2.0, 5))]
    return write_mf4(path, groups), {1: 4, 2: 7}, {1: 3, 2: 2}


def with_lin(path: Path, n: int = 200) -> Path:
    t = np.arange(n) * 0.02
    return write_mf4(path, [("CAN_DataFrame", data_group(1, np.full(n, EEC1, np.uint32), eec1(900 + 0 * t)), t),
                            ("LIN_Frame", lin_group(50), np.arange(50) * 0.1)])


def python_can_writer(path: Path) -> Path:
    """python-can's own MF4Writer: 64-byte DataBytes for every frame, classic and FD, remote and error."""
    import can

    t0 = START.timestamp()
    with can.MF4Writer(str(path)) as w:
        for k in range(120):
            w.on_message_received(can.Message(timestamp=t0 + 0.01 * k, arbitration_id=EEC1, is_extended_id=True,
                                              data=eec1(np.array([600.0 + k]))[0], channel=1))
            if k % 10 == 0:
                w.on_message_received(can.Message(timestamp=t0 + 0.01 * k + 0.001, arbitration_id=FD_ID,
                                                  is_extended_id=True, is_fd=True, channel=2,
                                                  data=fd_diag(np.array([100.0 + k]), np.array([32]))[0]))
        w.on_message_received(can.Message(timestamp=t0 + 0.5, arbitration_id=0x18EA00F9, is_remote_frame=True,
                                          dlc=3, is_extended_id=True, channel=1))
        w.on_message_received(can.Message(timestamp=t0 + 0.6, is_error_frame=True, channel=2))
    return path


def split_parts(folder: Path, *, n_parts: int = 3, per_part_s: float = 20.0, gap_after: int | None = None,
                gap_s: float = 5.0) -> list[Path]:
    """One recording split into CANedge-style parts (``00000001.MF4`` ...), each with its own header start
    time; ``gap_after`` drops ``gap_s`` of frames after that part (a logger that lost data between files)."""
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    t_next = 0.0
    for k in range(n_parts):
        t = t_next + np.arange(0, per_part_s, 0.02)
        t_next = float(t[-1]) + 0.02 + (gap_s if gap_after == k else 0.0)
        start = START.timestamp() + float(t[0])
        rel = t - t[0]
        groups = [_empty("CAN_DataFrame", 64, True),
                  ("CAN_DataFrame", data_group(1, np.full(t.size, EEC1, np.uint32), eec1(1000 + 10 * t)), rel),
                  _empty("CAN_ErrorFrame")]
        paths.append(write_mf4(folder / f"{k + 1:08d}.MF4", groups,
                               start=datetime.fromtimestamp(start, tz=UTC)))
    return paths


def several_channels(path: Path) -> Path:
    """A BLF or ASC log (by suffix) of two channels with colliding identifiers, CAN FD, remote and error frames."""
    import can

    t0 = START.timestamp()
    msgs = []
    for k in range(100):
        msgs.append(can.Message(timestamp=t0 + 0.02 * k, arbitration_id=EEC1, is_extended_id=True,
                                data=eec1(np.array([1000.0]))[0], channel=0))
        msgs.append(can.Message(timestamp=t0 + 0.02 * k + 0.005, arbitration_id=EEC1, is_extended_id=True,
                                data=eec1(np.array([2000.0]))[0], channel=1))
        if k % 5 == 0:
            msgs.append(can.Message(timestamp=t0 + 0.02 * k + 0.01, arbitration_id=FD_ID, is_extended_id=True,
                                    is_fd=True, bitrate_switch=True, channel=1,
                                    data=fd_diag(np.array([200.0 + k]), np.array([64]))[0]))
    msgs.append(can.Message(timestamp=t0 + 0.3, arbitration_id=0x18EA00F9, is_extended_id=True,
                            is_remote_frame=True, dlc=3, channel=0))
    msgs += [can.Message(timestamp=t0 + 0.4 + 0.01 * k, is_error_frame=True, channel=1) for k in range(3)]
    msgs.sort(key=lambda m: m.timestamp)
    with can.Logger(str(path)) as w:
        for m in msgs:
            w.on_message_received(m)
    return path
