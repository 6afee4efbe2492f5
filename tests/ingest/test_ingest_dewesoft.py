"""Dewesoft: the real .d7d drive through the child-process reader, truncated files, and CSV exports."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hhvalid.errors import ChannelError, IngestError
from hhvalid.ingest import read_logger

D7D = Path(__file__).parents[1] / "data" / "real_dewesoft" / "Example_Drive01.d7d"


def test_real_d7d_reads_through_the_worker(tmp_path: Path) -> None:
    before = D7D.read_bytes()
    fr, fl, meta = read_logger(D7D, {"vehicle_speed_m_per_s": "GPSvel", "wheel_speed_can_m_per_s": ("Velocity", "km/h")},
                               cache_dir=tmp_path, raster_s=0.1)
    # the recording: 95.8 s at 100 Hz (dwdatareader's file info); GPSvel is in kph
    assert fr.index[-1] == pytest.approx(95.8, abs=0.1)
    assert meta["units"]["vehicle_speed_m_per_s"] == "kph"
    assert meta["nominal_rate_hz"]["vehicle_speed_m_per_s"] == pytest.approx(100.0, rel=1e-6)
    v = fr["vehicle_speed_m_per_s"].to_numpy() * 3.6
    # mid-recording GPSvel sample is 75.96 kph (read directly with dwdatareader when the file was added)
    assert np.nanmedian(v) == pytest.approx(76, abs=15)
    # the GPS velocity (async, ~20 Hz) agrees with the synchronous GPSvel channel
    both = np.isfinite(fr["wheel_speed_can_m_per_s"]) & np.isfinite(fr["vehicle_speed_m_per_s"])
    diff = (fr["wheel_speed_can_m_per_s"] - fr["vehicle_speed_m_per_s"])[both] * 3.6
    assert np.median(np.abs(diff)) < 2.0
    assert meta["start_time_utc"].startswith("2003-10-09")
    assert D7D.read_bytes() == before


def test_dewesoft_can_channel_is_refused_with_advice(tmp_path: Path) -> None:
    with pytest.raises(ChannelError, match="Dewesoft-decoded CAN channel") as e:
        read_logger(D7D, {"engine_speed_rad_per_s": ("ENG_RPM", "rpm")}, cache_dir=tmp_path)
    assert e.value.field == "channels.engine_speed_rad_per_s.name"


def test_misspelt_dewesoft_channel(tmp_path: Path) -> None:
    with pytest.raises(ChannelError, match="did you mean 'GPSvel'"):
        read_logger(D7D, {"vehicle_speed_m_per_s": "GPSvell"}, cache_dir=tmp_path)


@pytest.mark.parametrize("frac", [0.05, 0.5])
def test_truncated_d7d_crash_becomes_a_corrupt_file_error(tmp_path: Path, frac: float) -> None:
    cut = tmp_path / "cut.d7d"
    cut.write_bytes(D7D.read_bytes()[: int(D7D.stat().st_size * frac)])
    # dwdatareader segfaults on truncated files (formats.md §2.1); the run must survive it
    with pytest.raises(IngestError, match="corrupt") as e:
        read_logger(cut, {"vehicle_speed_m_per_s": "GPSvel"}, cache_dir=tmp_path / "c", timeout_s=60)
    assert e.value.file is not None and e.value.file.endswith("cut.d7d")


def test_reader_timeout_is_reported(tmp_path: Path) -> None:
    with pytest.raises(IngestError, match="longer than"):
        read_logger(D7D, {"vehicle_speed_m_per_s": "GPSvel"}, cache_dir=tmp_path, timeout_s=0.001)


def test_dewesoft_csv_export_with_comma_decimal(tmp_path: Path) -> None:
    t = np.arange(0, 20, 0.05)
    rows = ["Time;Roller speed;Gear", "s;km/h;-"]
    rows += [f"{a:.2f};{36 + a:.3f};{int(a // 5)}".replace(".", ",") for a in t]
    f = tmp_path / "export.csv"
    f.write_text("\n".join(rows) + "\n")
    # the manifest's [csv] defaults: names in row 1, units in row 2
    fr, _, meta = read_logger(f, {"vehicle_speed_m_per_s": "Roller speed", "gear": "Gear"}, cache_dir=tmp_path / "c",
                              csv={"delimiter": ";", "decimal": ",", "header_rows": 1, "unit_row": 2})
    assert fr.loc[10.0, "vehicle_speed_m_per_s"] == pytest.approx(46 / 3.6)
    assert fr.loc[10.0, "gear"] == 2.0
    assert meta["units"]["vehicle_speed_m_per_s"] == "km/h"
    with pytest.raises(IngestError, match="delimiter"):
        read_logger(f, {"vehicle_speed_m_per_s": "Roller speed"}, cache_dir=tmp_path / "c2",
                    csv={"delimiter": ",", "decimal": ".", "header_rows": 2, "unit_row": 2})
