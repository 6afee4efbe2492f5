"""CAN logs as real loggers write them: every layout of the corpus read frame by frame as python-can does.

python-can's ``MF4Reader``/``BLFReader``/``ASCReader`` are the reference: for each file the data frames
hhvalid reads (time, identifier, extended flag, bus, payload cut to its data length, in order) must equal
python-can's, and the remote and error frames it counts per bus must equal python-can's per channel.
"""

from __future__ import annotations

from pathlib import Path

import buscorpus as bc
import can
import cantools
import numpy as np
import pytest

from hhvalid.errors import IngestError
from hhvalid.ingest.can import CanFrames, bus_summary, decode, load_dbc, read_can_log
from hhvalid.ingest.decode import PART_GAP_S, join_parts, read_can_frames
from hhvalid.ingest.mdf import read_mdf_can_frames

REAL = Path(__file__).parents[1] / "data" / "real_can" / "css_j1939_idle.MF4"


def _reference(path: Path) -> list[can.Message]:
    if path.suffix.lower() == ".asc":
        return list(can.ASCReader(str(path), relative_timestamp=False))
    if path.suffix.lower() == ".blf":
        return list(can.BLFReader(str(path)))
    reader = can.MF4Reader(str(path))
    try:
        return list(reader)
    finally:
        reader.stop()


def assert_same_frames(ours: CanFrames, ref: list[can.Message], *, bus_of=lambda ch: ch) -> None:  # noqa: ANN001
    """Frame-by-frame equality with python-can; ``bus_of`` maps python-can's channel to the file's bus."""
    assert ours.bus is not None and ours.length is not None
    data = [m for m in ref if not (m.is_error_frame or m.is_remote_frame)]
    assert ours.ids.size == len(data)
    np.testing.assert_array_equal(ours.t_abs_s, [m.timestamp for m in data])     # same float sums: exact
    np.testing.assert_array_equal(ours.ids, [m.arbitration_id for m in data])
    np.testing.assert_array_equal(ours.extended, [m.is_extended_id for m in data])
    np.testing.assert_array_equal(ours.bus, [bus_of(m.channel) for m in data])
    np.testing.assert_array_equal(ours.length, [len(m.data) for m in data])
    for i, m in enumerate(data):
        assert bytes(ours.data[i, : ours.length[i]]) == bytes(m.data), f"frame {i}"
        assert not ours.data[i, ours.length[i]:].any()                       # padding is zero, never stale
    err: dict[int, int] = {}
    rtr: dict[int, int] = {}
    for m in ref:
        if m.is_error_frame:
            err[bus_of(m.channel)] = err.get(bus_of(m.channel), 0) + 1
        elif m.is_remote_frame:
            rtr[bus_of(m.channel)] = rtr.get(bus_of(m.channel), 0) + 1
    assert ours.error_by_bus == err and ours.remote_by_bus == rtr


MF4_LAYOUTS = {
    "canedge_empty_groups": lambda d: bc.canedge_empty_groups(d / "empty.MF4"),
    "fd_groups": lambda d: bc.fd_groups(d / "fd.MF4")[0],
    "two_buses": lambda d: bc.two_buses(d / "two.MF4"),
    "remote_and_error": lambda d: bc.remote_and_error(d / "rtr.MF4")[0],
    "lin_group": lambda d: bc.with_lin(d / "lin.MF4"),
    "python_can_writer": lambda d: bc.python_can_writer(d / "pycan.mf4"),
    "real_canedge": lambda d: REAL,
}


@pytest.mark.parametrize("layout", sorted(MF4_LAYOUTS))
def test_mf4_layout_reads_as_python_can(layout: str, tmp_path: Path) -> None:
    path = MF4_LAYOUTS[layout](tmp_path)
    assert_same_frames(read_mdf_can_frames(path), _reference(path))


def test_empty_groups_are_skipped_not_fatal(tmp_path: Path) -> None:
    f = read_mdf_can_frames(bc.canedge_empty_groups(tmp_path / "e.MF4", n=500))
    assert f.ids.size == 500 and f.notes == []          # empty LIN groups: nothing ignored, nothing to say


def test_a_file_of_only_empty_groups_says_so(tmp_path: Path) -> None:
    p = bc.write_mf4(tmp_path / "none.MF4", [bc._empty("CAN_DataFrame"), bc._empty("CAN_ErrorFrame")])
    with pytest.raises(IngestError, match="hold no frames") as e:
        read_mdf_can_frames(p)
    assert e.value.file == str(p)


def test_real_file_keeps_both_buses(tmp_path: Path) -> None:
    f = read_mdf_can_frames(REAL)
    # bus counts of the shipped CANedge file, as python-can's MF4Reader gives them (channel 1: 45 571,
    # channel 2: 12 278; checked with the reference reader in test_mf4_layout_reads_as_python_can)
    assert f.buses() == [1, 2]
    assert int((f.bus == 1).sum()) == 45571 and int((f.bus == 2).sum()) == 12278


def test_lin_group_is_ignored_with_a_note(tmp_path: Path) -> None:
    f = read_mdf_can_frames(bc.with_lin(tmp_path / "lin.MF4"))
    assert f.ids.size == 200 and len(f.notes) == 1
    assert "LIN bus logging ignored (50 frames" in f.notes[0]


def test_fd_payloads_kept_and_decoded_past_8_bytes(tmp_path: Path) -> None:
    path, bar = bc.fd_groups(tmp_path / "fd.MF4")
    (tmp_path / "fd.dbc").write_text(bc.DBC)
    db = load_dbc(tmp_path / "fd.dbc")
    frames = read_mdf_can_frames(path)
    assert frames.data.shape[1] == 64
    out, rep = decode(frames, db, {"hp_pressure_pa": "FDDIAG.Pressure", "gear": "FDDIAG.Tail"},
                      can_file=str(path), dbc_file="fd.dbc")
    np.testing.assert_allclose(out["hp_pressure_pa"].values, bar, atol=1e-9)   # bytes 10-11: in every FD frame (≥ 12 bytes)
    # Tail sits in bytes 62-63: present only in the 64-byte frames, "not available" (NaN) in shorter ones
    sel = frames.ids == bc.FD_ID
    full = frames.length[sel] == 64
    assert 0 < full.sum() < full.size
    assert not np.isnan(out["gear"].values[full]).any() and np.isnan(out["gear"].values[~full]).all()
    assert out["gear"].not_available.tolist() == (~full).tolist()
    # cantools on the same bytes agrees where the frame holds the signal
    ref = cantools.database.load_file(str(tmp_path / "fd.dbc"))
    fd_rows = frames.data[sel]
    for k in np.flatnonzero(full)[:5]:
        dec = ref.decode_message(bc.FD_ID, bytes(fd_rows[k]))
        assert dec["Tail"] == out["gear"].values[k] and dec["Pressure"] == pytest.approx(bar[k], abs=1e-9)
    assert rep.matched == {"EEC1": 300, "FDDIAG": 150}


def _decode_speed(frames: CanFrames, db, bus: int | None) -> np.ndarray:  # noqa: ANN001
    out, _ = decode(frames, db, {"engine_speed_rad_per_s": "EEC1.EngSpeed"}, can_file="x.MF4", dbc_file="j.dbc",
                    bus=bus, bus_field="sessions.0.can_bus")
    return out["engine_speed_rad_per_s"].values


def test_two_buses_with_colliding_ids_need_the_bus_named(tmp_path: Path) -> None:
    (tmp_path / "j.dbc").write_text(bc.DBC)
    db = load_dbc(tmp_path / "j.dbc")
    frames = read_mdf_can_frames(bc.two_buses(tmp_path / "two.MF4"))
    summary = bus_summary(frames, db)
    assert {b: v["matched"] for b, v in summary.items()} == {1: 200, 2: 200}
    with pytest.raises(IngestError, match=r"several buses: bus 1 \(200 of 200 frames matched\), bus 2 \(200") as e:
        _decode_speed(frames, db, None)
    assert e.value.field == "sessions.0.can_bus" and "can_bus = 1" in (e.value.hint or "")
    assert set(_decode_speed(frames, db, 1)) == {1000.0}            # never a mix of the two engines
    assert set(_decode_speed(frames, db, 2)) == {2000.0}
    with pytest.raises(IngestError, match="can_bus = 3, but the log has no frames on that bus"):
        _decode_speed(frames, db, 3)


def test_default_bus_is_the_only_one_with_the_dbc_messages() -> None:
    # the real CANedge file: bus 1 carries EEC1/CCVS1, bus 2 only identifiers the demo DBC does not know
    dbc = REAL.parent / "CSS-Electronics-SAE-J1939-DEMO.dbc"
    frames = read_mdf_can_frames(REAL)
    out, rep = decode(frames, load_dbc(dbc), {"engine_speed_rad_per_s": "EEC1.EngineSpeed"}, can_file=str(REAL),
                      dbc_file=str(dbc))
    assert rep.bus == 1 and rep.buses[2]["matched"] == 0 and rep.buses[1]["messages"]["EEC1"] == 12719
    assert rep.n_frames == 45571 and out["engine_speed_rad_per_s"].values.size == 12719


def test_remote_and_error_frames_counted_per_bus(tmp_path: Path) -> None:
    path, err, rtr = bc.remote_and_error(tmp_path / "r.MF4")
    f = read_mdf_can_frames(path)
    assert f.error_by_bus == err and f.remote_by_bus == rtr
    assert f.n_error_frames == 11 and f.n_remote_frames == 5


@pytest.mark.parametrize("suffix", [".blf", ".asc"])
def test_blf_asc_with_several_channels(suffix: str, tmp_path: Path) -> None:
    path = bc.several_channels(tmp_path / f"multi{suffix}")
    frames = read_can_log(path)
    # BLF/ASC number channels from 1 in the file; python-can's Message.channel counts from 0
    assert_same_frames(frames, _reference(path), bus_of=lambda ch: ch + 1)
    assert frames.data.shape[1] == 64 and frames.error_by_bus == {2: 3} and frames.remote_by_bus == {1: 1}
    (tmp_path / "j.dbc").write_text(bc.DBC)
    db = load_dbc(tmp_path / "j.dbc")
    with pytest.raises(IngestError, match="several buses"):
        _decode_speed(frames, db, None)
    assert set(_decode_speed(frames, db, 1)) == {1000.0} and set(_decode_speed(frames, db, 2)) == {2000.0}


def test_split_log_joined_in_time_order_as_python_can_reads_the_parts(tmp_path: Path) -> None:
    parts = bc.split_parts(tmp_path / "parts", n_parts=3)
    ref = [m for p in parts for m in _reference(p)]
    frames, info, gaps = join_parts(list(reversed(parts)))         # the order given does not matter
    assert_same_frames(frames, ref)
    assert [Path(i["path"]).name for i in info] == [p.name for p in parts] and gaps == []
    assert np.all(np.diff(frames.t_abs_s) > 0)


def test_split_log_gap_is_flagged(tmp_path: Path) -> None:
    parts = bc.split_parts(tmp_path / "parts", n_parts=3, gap_after=0, gap_s=5.0)
    _, _, gaps = join_parts(parts)
    assert len(gaps) == 1 and gaps[0]["after"] == parts[0].name and gaps[0]["before"] == parts[1].name
    # 5 s dropped plus the 20 ms frame period; the control (no gap) above finds none
    assert gaps[0]["gap_s"] == pytest.approx(5.02, abs=1e-6) and gaps[0]["gap_s"] > PART_GAP_S


@pytest.mark.parametrize("fmt", ["mf4", "blf", "asc"])
def test_rig_files_still_read(fmt: str, tmp_path: Path) -> None:
    """The rig's own writers (CAN inside its MF4, BLF, ASC) read through the same path as python-can."""
    from hhvalid.rig import canbus, logger

    epoch = bc.START.timestamp()
    t = np.arange(50) * 0.02
    ids = np.full(50, bc.EEC1, np.uint32)
    data = np.frombuffer(b"".join(bc.eec1(np.full(50, 750.0))), np.uint8).reshape(50, 8)
    path = tmp_path / f"rig.{fmt}"
    if fmt == "mf4":
        t_plant = np.arange(0, 2, 0.01)
        logger.write_mdf(path, bc.START, t_plant, {}, 10.0, np.random.default_rng(0), comment="rig",
                         can_frames=canbus.mdf_bus_frames(t, ids, data), can_times_s=t)
    else:
        (canbus.write_blf if fmt == "blf" else canbus.write_asc)(path, epoch, t, ids, data)
    frames = read_can_frames(path)
    assert_same_frames(frames, _reference(path), bus_of=(lambda ch: ch) if fmt == "mf4" else (lambda ch: ch + 1))
    assert frames.buses() == [1] and frames.ids.size == 50
