"""MDF4 logger files through the worker: resampling, units, flags, and every bad-input case."""

from __future__ import annotations

from pathlib import Path

import minicampaign as mc
import numpy as np
import pytest

from hhvalid.errors import ChannelError, IngestError
from hhvalid.ingest import read_logger

BAD = Path(__file__).parents[1] / "data" / "bad"


def _mf4(path: Path, t: np.ndarray, chans: dict[str, tuple[np.ndarray, str]]) -> Path:
    mc.write_mf4(path, [(t, chans)])
    return path


def _ramp(tmp_path: Path) -> Path:
    t = np.arange(0, 60, 0.01)
    return _mf4(tmp_path / "r.mf4", t, {"Speed": (t * 1.0, "km/h"), "Gear": (np.floor(t / 10), ""),
                                        "P": (200 + 0 * t + 0.01 * np.sin(t * 7), "bar")})


def test_resampling_interpolates_physical_and_holds_gears(tmp_path: Path) -> None:
    f = _ramp(tmp_path)
    before = f.read_bytes()
    fr, fl, meta = read_logger(f, {"vehicle_speed_m_per_s": "Speed", "gear": "Gear", "hp_pressure_pa": "P"},
                               cache_dir=tmp_path / "c", raster_s=0.25)
    assert fr.index[1] - fr.index[0] == pytest.approx(0.25)
    # speed = t km/h → t/3.6 m/s, linear interpolation is exact on a ramp
    np.testing.assert_allclose(fr["vehicle_speed_m_per_s"].iloc[:-2], fr.index[:-2] / 3.6, atol=1e-9)
    # gear steps at 10 s: held (zero-order), never 0.5 between gears
    assert set(np.unique(fr["gear"].dropna())) <= {0.0, 1.0, 2.0, 3.0, 4.0, 5.0}
    assert fr.loc[9.75, "gear"] == 0.0 and fr.loc[10.0, "gear"] == 1.0
    assert fr["hp_pressure_pa"].median() == pytest.approx(200e5, rel=1e-4)
    assert meta["units"]["vehicle_speed_m_per_s"] == "km/h"
    assert f.read_bytes() == before


def test_misspelt_channel_suggests_closest_names(tmp_path: Path) -> None:
    f = _ramp(tmp_path)
    with pytest.raises(ChannelError, match="did you mean 'Speed'") as e:
        read_logger(f, {"vehicle_speed_m_per_s": "Sped"}, cache_dir=tmp_path / "c")
    assert e.value.file is not None and e.value.file.endswith("r.mf4")
    assert e.value.field == "channels.vehicle_speed_m_per_s.name"


def test_missing_channel_is_an_error_unless_optional(tmp_path: Path) -> None:
    f = _ramp(tmp_path)
    with pytest.raises(ChannelError, match="'Oil' not found"):
        read_logger(f, {"oil_temp_k": "Oil", "vehicle_speed_m_per_s": "Speed"}, cache_dir=tmp_path / "c")
    fr, _, meta = read_logger(f, {"oil_temp_k": "Oil", "vehicle_speed_m_per_s": "Speed"}, cache_dir=tmp_path / "c",
                              optional=("oil_temp_k",))
    assert "oil_temp_k" not in fr and "oil_temp_k" in meta["missing"]


def test_psi_logged_but_bar_stated_is_caught(tmp_path: Path) -> None:
    t = np.arange(0, 30, 0.01)
    f = _mf4(tmp_path / "p.mf4", t, {"P": (3600 + 50 * np.sin(t), "")})   # 3600 psi ≈ 248 bar, no unit in file
    with pytest.raises(ChannelError, match="outside the plausible range") as e:
        read_logger(f, {"hp_pressure_pa": ("P", "bar")}, cache_dir=tmp_path / "c")
    assert e.value.field == "channels.hp_pressure_pa.unit"
    fr, _, _ = read_logger(f, {"hp_pressure_pa": ("P", "psi")}, cache_dir=tmp_path / "c")
    # 3600 psi = 248.2 bar (1 psi = 6894.757 Pa, exact definition)
    assert fr["hp_pressure_pa"].median() == pytest.approx(3600 * 6894.757293168, rel=0.02)


def test_file_unit_disagreeing_with_manifest_unit(tmp_path: Path) -> None:
    f = _ramp(tmp_path)
    with pytest.raises(ChannelError, match="file says 'bar'.*states 'psi'"):
        read_logger(f, {"hp_pressure_pa": ("P", "psi")}, cache_dir=tmp_path / "c")


def test_broken_time_axis_and_nan_bursts_are_flagged_not_dropped(tmp_path: Path) -> None:
    t = np.arange(0, 100, 0.01)
    t = np.concatenate([t[:2000], t[2000:] + 5.0])          # a 5 s time jump at 20 s
    t[3000] = t[2999]                                        # a duplicate timestamp
    t[4000], t[4001] = t[4001], t[4000]                      # two samples swapped (non-monotonic)
    v = 36.0 + np.sin(t)
    v[6000:6150] = np.nan                                    # a 1.5 s NaN burst
    f = _mf4(tmp_path / "t.mf4", t, {"Speed": (v, "km/h")})
    before = f.read_bytes()
    fr, fl, meta = read_logger(f, {"vehicle_speed_m_per_s": "Speed"}, cache_dir=tmp_path / "c", raster_s=0.1)
    c = meta["raw_counts"]["vehicle_speed_m_per_s"]
    assert c["duplicate_time"] == 1 and c["non_monotonic"] == 1 and c["nan"] == 150
    gap = fl["vehicle_speed_m_per_s:gap"]
    assert gap[(fl.index > 20.1) & (fl.index < 24.9)].all() and not gap[fl.index < 19.9].any()
    assert fl["vehicle_speed_m_per_s:nan"].sum() == pytest.approx(15, abs=2)
    assert fl["vehicle_speed_m_per_s:duplicate_time"].any() and fl["vehicle_speed_m_per_s:non_monotonic"].any()
    assert len(fr) == len(fl) and len(fr) == pytest.approx(105 / 0.1, abs=2)   # nothing dropped
    assert f.read_bytes() == before


def test_truncated_mdf_is_a_clean_corrupt_error(tmp_path: Path) -> None:
    good = _ramp(tmp_path)
    for frac in (0.3, 0.999):
        cut = tmp_path / f"cut{frac}.mf4"
        cut.write_bytes(good.read_bytes()[: int(good.stat().st_size * frac)])
        with pytest.raises(IngestError, match="truncated, corrupt or not an MDF") as e:
            read_logger(cut, {"vehicle_speed_m_per_s": "Speed"}, cache_dir=tmp_path / "c")
        assert e.value.file is not None and e.value.file.endswith(cut.name) and e.value.field == "logger_file"


def test_not_mdf_and_empty_file(tmp_path: Path) -> None:
    with pytest.raises(IngestError, match="not an MDF") as e:
        read_logger(BAD / "not_mdf.mf4", {"vehicle_speed_m_per_s": "Speed"}, cache_dir=tmp_path / "c")
    assert e.value.file is not None and e.value.file.endswith("not_mdf.mf4")
    empty = tmp_path / "empty.mf4"
    empty.write_bytes(b"")
    with pytest.raises(IngestError, match="empty") as e2:
        read_logger(empty, {"vehicle_speed_m_per_s": "Speed"}, cache_dir=tmp_path / "c")
    assert e2.value.field == "logger_file"


def test_percent_torque_uses_the_reference_torque(tmp_path: Path) -> None:
    t = np.arange(0, 30, 0.1)
    f = _mf4(tmp_path / "q.mf4", t, {"Tq": (50 + 0 * t, "%")})
    fr, _, _ = read_logger(f, {"engine_torque_nm": "Tq"}, cache_dir=tmp_path / "c", reference_torque_nm=430.0)
    assert fr["engine_torque_nm"].median() == pytest.approx(215.0)
    with pytest.raises(ChannelError, match="reference torque"):
        read_logger(f, {"engine_torque_nm": "Tq"}, cache_dir=tmp_path / "c2")


def test_cache_hit_is_reused_and_a_touched_file_is_read_again(tmp_path: Path) -> None:
    import os

    from hhvalid.ingest.cache import cached_read

    f = _ramp(tmp_path)
    job = {"kind": "logger", "path": str(f), "field": "logger_file", "raster_s": 0.1, "csv": {},
           "refs": {"vehicle_speed_m_per_s": {"name": "Speed", "unit": None, "scale": 1.0}}}
    m1, e1, hit1 = cached_read(job, tmp_path / "c")
    m2, e2, hit2 = cached_read(job, tmp_path / "c")
    assert (hit1, hit2) == (False, True) and e1 == e2 and m1["file"]["sha256"] == m2["file"]["sha256"]
    import hashlib
    assert m1["file"]["sha256"] == hashlib.sha256(f.read_bytes()).hexdigest()
    st = f.stat()
    os.utime(f, ns=(st.st_atime_ns, st.st_mtime_ns + 1_000_000_000))
    _, e3, hit3 = cached_read(job, tmp_path / "c")
    assert not hit3 and e3 != e1
