"""CAN decoding: real CANedge J1939 log, vectorised decoder vs cantools, J1939 not-available, bad logs."""

from __future__ import annotations

from pathlib import Path

import can
import cantools
import minicampaign as mc
import numpy as np
import pytest

from hhvalid.errors import ChannelError, IngestError
from hhvalid.ingest import read_can
from hhvalid.ingest.can import CanFrames, decode, j1939_invalid, load_dbc, read_can_log

DATA = Path(__file__).parents[1] / "data" / "real_can"
RPM = 2 * np.pi / 60


def test_real_canedge_mf4_idles_at_650_rpm(tmp_path: Path) -> None:
    mf4 = DATA / "css_j1939_idle.MF4"
    before = mf4.read_bytes()
    df, meta = read_can(mf4, DATA / "CSS-Electronics-SAE-J1939-DEMO.dbc",
                        {"engine_speed_rad_per_s": "EEC1.EngineSpeed"}, cache_dir=tmp_path)
    rpm = df.loc[df.signal == "engine_speed_rad_per_s", "value"].to_numpy() / RPM
    # CSS Electronics describe the log as an idling engine at ~650 rpm; asammdf's extract_bus_logging of
    # the same file gives a mean of 650.05 rpm over 12 719 EEC1 frames (checked when the data were added)
    assert rpm.size == 12719
    assert np.mean(rpm) == pytest.approx(650.0, abs=5.0)
    assert np.ptp(rpm) < 20.0
    assert meta["frames"]["unknown"] > 0          # ids the demo DBC does not describe are counted, not lost
    assert mf4.read_bytes() == before


def test_real_log_matches_asammdf_extract_bus_logging(tmp_path: Path) -> None:
    from asammdf import MDF

    mf4, dbc = DATA / "css_j1939_idle.MF4", DATA / "CSS-Electronics-SAE-J1939-DEMO.dbc"
    df, _ = read_can(mf4, dbc, {"engine_speed_rad_per_s": "EEC1.EngineSpeed"}, cache_dir=tmp_path)
    with MDF(str(mf4)) as m:
        ref = m.extract_bus_logging({"CAN": [(str(dbc), 0)]}).get("EEC1.EngineSpeed")
        t0 = m.header.start_time.timestamp()
    ours = df[df.signal == "engine_speed_rad_per_s"]
    np.testing.assert_allclose(ours["value"].to_numpy() / RPM, ref.samples, rtol=0, atol=1e-9)
    np.testing.assert_allclose(ours["t_abs_s"].to_numpy() - t0, ref.timestamps, atol=1e-6)


def _frames(ids: list[int], payloads: list[bytes]) -> CanFrames:
    n = len(ids)
    return CanFrames(np.arange(n, dtype=float), np.asarray(ids, np.uint32), np.ones(n, bool),
                     np.frombuffer(b"".join(payloads), np.uint8).reshape(n, 8).copy(), np.full(n, 8, np.uint8))


def test_vectorised_decode_matches_cantools_and_flags_not_available(tmp_path: Path) -> None:
    dbc = tmp_path / "j.dbc"
    dbc.write_text(mc.DBC)
    db = load_dbc(dbc)
    ref = cantools.database.load_file(str(dbc))
    rng = np.random.default_rng(3)
    payloads = [bytes(rng.integers(0, 0xFA, 8, dtype=np.uint8)) for _ in range(50)]
    payloads.append(bytes([0xF0, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF]))  # J1939 "not available"
    ids = [0x0CF00400] * 25 + [0x0CF00417] * 26        # a second source address: matched by PGN
    dec, rep = decode(_frames(ids, payloads), db, {"engine_speed_rad_per_s": "EEC1.EngSpeed",
                                                   "engine_torque_nm": "EEC1.ActualEngPercentTorque"},
                      can_file="x.blf", dbc_file=str(dbc))
    expect = np.array([ref.decode_message(0x0CF00400, p)["EngSpeed"] for p in payloads])
    got = dec["engine_speed_rad_per_s"].values
    np.testing.assert_allclose(got[:-1], expect[:-1])
    assert np.isnan(got[-1]) and dec["engine_speed_rad_per_s"].not_available[-1]
    assert expect[-1] == pytest.approx(8191.875)      # what a naive decode would have reported
    assert rep.matched == {"EEC1": 51} and rep.n_unknown_frames == 0


def test_j1939_invalid_codes() -> None:
    raw16 = np.array([0x0000, 0xFAFF, 0xFB00, 0xFE00, 0xFF00, 0xFFFF], dtype=np.uint64)
    assert j1939_invalid(raw16, 16).tolist() == [False, False, False, True, True, True]
    assert j1939_invalid(np.array([0, 1, 2, 3], np.uint64), 2).tolist() == [False, False, True, True]


def _write_log(path: Path, extra: list[can.Message]) -> None:
    t0 = mc.START.timestamp()
    t = np.arange(0, 10, 0.1)
    ts, ids, data = mc._j1939_frames(t0 + t, t, 5 + 0 * t, 1e-3 + 0 * t, 1.0)
    mc.write_can_log(path, ts, ids, data, extra=extra)


@pytest.mark.parametrize("suffix", [".blf", ".asc"])
def test_error_frames_and_unknown_ids_are_counted(tmp_path: Path, suffix: str) -> None:
    t0 = mc.START.timestamp()
    extra = [can.Message(timestamp=t0 + 1.0 + i, is_error_frame=True, channel=0) for i in range(3)]
    extra += [can.Message(timestamp=t0 + 2.0 + i, arbitration_id=0x18FFAA00, is_extended_id=True,
                          data=bytes(8), channel=0) for i in range(4)]
    log = tmp_path / f"x{suffix}"
    _write_log(log, extra)
    frames = read_can_log(log)
    assert frames.n_error_frames == 3
    # ASC keeps absolute time only with relative_timestamp=False (formats.md §0.10)
    assert frames.t_abs_s[0] == pytest.approx(t0, abs=1e-3)
    dbc = tmp_path / "j.dbc"
    dbc.write_text(mc.DBC)
    df, meta = read_can(log, dbc, {"wheel_speed_can_m_per_s": "CCVS1.WheelBasedVehicleSpeed"}, cache_dir=tmp_path / "c")
    assert meta["frames"]["error"] == 3 and meta["frames"]["unknown"] == 4
    assert "0x18FFAA00" in meta["frames"]["unknown_ids"]
    assert df["value"].median() == pytest.approx(5.0, abs=1 / 256 / 3.6)


def test_dbc_matching_no_frame_names_both_files(tmp_path: Path) -> None:
    log = tmp_path / "x.blf"
    _write_log(log, [])
    other = tmp_path / "other.dbc"
    # the same messages moved to PGNs 0xFE50..0xFE52, which the log never carries
    other.write_text(mc.DBC.replace("2364539904", str(0x98FE5000)).replace("2566844928", str(0x98FE5100))
                     .replace("2566844672", str(0x98FE5200)))
    with pytest.raises(IngestError, match="matches none of the") as e:
        read_can(log, other, {"wheel_speed_can_m_per_s": "CCVS1.WheelBasedVehicleSpeed"}, cache_dir=tmp_path / "c")
    assert e.value.file is not None and e.value.file.endswith("other.dbc") and e.value.field == "dbc"


def test_misspelt_can_signal_suggests_the_dbc_name(tmp_path: Path) -> None:
    log = tmp_path / "x.blf"
    _write_log(log, [])
    dbc = tmp_path / "j.dbc"
    dbc.write_text(mc.DBC)
    with pytest.raises(ChannelError, match="EEC1.EngSpeed") as e:
        read_can(log, dbc, {"engine_speed_rad_per_s": "EEC1.EngSped"}, cache_dir=tmp_path / "c")
    assert e.value.field == "channels.engine_speed_rad_per_s.name"


def test_empty_and_truncated_can_logs(tmp_path: Path) -> None:
    dbc = tmp_path / "j.dbc"
    dbc.write_text(mc.DBC)
    empty = tmp_path / "empty.blf"
    empty.write_bytes(b"")
    with pytest.raises(IngestError, match="empty") as e:
        read_can(empty, dbc, {"wheel_speed_can_m_per_s": "CCVS1.WheelBasedVehicleSpeed"}, cache_dir=tmp_path / "c")
    assert e.value.file is not None and e.value.file.endswith("empty.blf")
    good = tmp_path / "x.blf"
    _write_log(good, [])
    cut = tmp_path / "cut.blf"
    cut.write_bytes(good.read_bytes()[:40])
    with pytest.raises(IngestError) as e2:
        read_can(cut, dbc, {"wheel_speed_can_m_per_s": "CCVS1.WheelBasedVehicleSpeed"}, cache_dir=tmp_path / "c")
    assert e2.value.file is not None and e2.value.file.endswith("cut.blf")
