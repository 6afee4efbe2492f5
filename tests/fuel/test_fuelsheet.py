"""The fuel sheet: units, clock times, temperature-corrected density, and every error case."""

from __future__ import annotations

from pathlib import Path

import pytest

from hhvalid.errors import FuelSheetError
from hhvalid.fuelsheet import read_fuel_sheet
from hhvalid.manifest import Manifest

BASE = {
    "schema_version": 1, "campaign": "c", "fuel_sheet": "fuel.csv",
    "dyno": {"f0_n": 505.0, "f2_n_per_m2_per_s2": 2.18, "test_mass_kg": 6600.0},
    "logger": {"nominal_power_w": 300.0},
    "channels": {"vehicle_speed_m_per_s": {"source": "logger", "name": "v"}},
    "sessions": [{"id": "s1", "configuration": "baseline", "logger_file": "a.mf4", "cycles": 1}],
}


def _manifest(**fuel: float) -> Manifest:
    return Manifest.model_validate({**BASE, "fuel": fuel} if fuel else BASE)


def _sheet(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "fuel.csv"
    p.write_text(text)
    return p


def test_grams_and_logger_times(tmp_path: Path) -> None:
    p = _sheet(tmp_path, "# weighed\nsession,cycle,start_s,end_s,dispensed_g\ns1,0,20,785,471\ns1,1,815,1580,470.5\n")
    fs = read_fuel_sheet(p, _manifest(), strict=True)
    assert fs.entries[("s1", 1)].dispensed_kg == pytest.approx(0.4705)
    assert fs.times("s1") == {0: (20.0, 785.0), 1: (815.0, 1580.0)}


def test_millilitres_with_temperature_corrected_density(tmp_path: Path) -> None:
    p = _sheet(tmp_path, "session,cycle,start_s,end_s,dispensed_ml,fuel_temp_c\ns1,0,0,700,560,15\ns1,1,800,1500,560,35\n")
    m = _manifest(density_kg_per_m3=832.0, density_temp_coeff_kg_per_m3_per_k=-0.7, reference_temp_k=288.15)
    fs = read_fuel_sheet(p, m, strict=True)
    # 560 ml at the reference 15 °C: 0.56 l × 0.832 kg/l; at 35 °C the density is 832 − 0.7·20 = 818 kg/m³
    assert fs.entries[("s1", 0)].dispensed_kg == pytest.approx(0.56 * 0.832, rel=1e-9)
    assert fs.entries[("s1", 1)].dispensed_kg == pytest.approx(0.56 * 0.818, rel=1e-9)


def test_clock_times_converted_to_logger_time(tmp_path: Path) -> None:
    p = _sheet(tmp_path, "session,cycle,start_time,end_time,dispensed_g\n"
                         "s1,0,2026-06-01T09:00:20+00:00,2026-06-01T09:13:05+00:00,471\n"
                         "s1,1,2026-06-01T09:13:35+00:00,2026-06-01T09:26:20+00:00,470\n")
    fs = read_fuel_sheet(p, _manifest(), {"s1": "2026-06-01T09:00:00+00:00"}, strict=True)
    assert fs.times("s1")[0] == (20.0, 785.0)
    with pytest.raises(FuelSheetError, match="start time"):
        read_fuel_sheet(p, _manifest(), {"s1": None}, strict=True)


@pytest.mark.parametrize("text, match, field", [
    ("session,cycle,start_s,end_s,dispensed_g\ns1,0,20,785,471\n", "no fuel-sheet row for cycle 1", "cycle"),
    ("session,cycle,start_s,end_s,dispensed_g\ns1,0,20,785,471\ns1,1,815,1580,-3\n", "not positive", "dispensed_g"),
    ("session,cycle,start_s,end_s,dispensed_kg\ns1,0,20,785,0.471\ns1,1,815,1580,0.47\n", "unit must be g or ml",
     "dispensed_kg"),
    ("session,cycle,start_s,end_s,dispensed_g\ns1,0,20,785,471\ns1,1,815,1580,470\nsX,1,0,1,1\n",
     "unknown session 'sX'", "session"),
])
def test_errors_name_file_and_field(tmp_path: Path, text: str, match: str, field: str) -> None:
    p = _sheet(tmp_path, text)
    with pytest.raises(FuelSheetError, match=match) as e:
        read_fuel_sheet(p, _manifest(), strict=True)
    assert e.value.file == str(p) and e.value.field == field


def test_lenient_mode_collects_row_problems(tmp_path: Path) -> None:
    p = _sheet(tmp_path, "session,cycle,start_s,end_s,dispensed_g\ns1,0,20,785,471\ns1,1,815,1580,-3\n")
    fs = read_fuel_sheet(p, _manifest())
    assert ("s1", 0) in fs.entries and ("s1", 1) not in fs.entries
    assert fs.problems[0][0] == "s1#1" and "not positive" in fs.problems[0][1]


@pytest.mark.parametrize("row, what, reason, field", [
    ("s1,1,815,1580,4x7", "s1#1", "line 3: dispensed_g '4x7' is not a number", "dispensed_g"),
    ("s1,1,815,1580,nan", "s1#1", "line 3: dispensed_g 'nan' is not a finite number", "dispensed_g"),
    ("s1,1,8l5,1580,470", "s1#1", "line 3: start_s '8l5' is not a number", "start_s"),
    ("s1,one,815,1580,470", "s1 line 3", "line 3: cycle 'one' is not a number", "cycle"),
    ("s1,1.5,815,1580,470", "s1 line 3", "line 3: cycle '1.5' is not a cycle number", "cycle"),
])
def test_a_bad_cell_quarantines_its_row_and_the_rest_is_used(tmp_path: Path, row: str, what: str, reason: str,
                                                              field: str) -> None:
    text = f"session,cycle,start_s,end_s,dispensed_g\ns1,0,20,785,471\n{row}\n"
    p = _sheet(tmp_path, text)
    fs = read_fuel_sheet(p, _manifest())
    assert list(fs.entries) == [("s1", 0)] and fs.entries[("s1", 0)].dispensed_kg == pytest.approx(0.471)
    assert (what, reason) in [(w, r[: len(reason)]) for w, r in fs.problems]
    with pytest.raises(FuelSheetError, match=reason.split(": ", 1)[1].replace("'", ".")) as e:
        read_fuel_sheet(p, _manifest(), strict=True)
    assert e.value.field == field and e.value.file == str(p)


def test_bad_clock_time_quarantines_its_row(tmp_path: Path) -> None:
    p = _sheet(tmp_path, "session,cycle,start_time,end_time,dispensed_g\n"
                         "s1,0,2026-06-01T09:00:20+00:00,2026-06-01T09:13:05+00:00,471\n"
                         "s1,1,2026-06-01T09:13:35+00:00,09:26 in the afternoon,470\n")
    fs = read_fuel_sheet(p, _manifest(), {"s1": "2026-06-01T09:00:00+00:00"})
    assert list(fs.entries) == [("s1", 0)]
    assert fs.problems[0][0] == "s1#1" and fs.problems[0][1].startswith("line 3: ") and "ISO clock time" in fs.problems[0][1]


def test_clean_sheet_has_no_problems(tmp_path: Path) -> None:
    p = _sheet(tmp_path, "session,cycle,start_s,end_s,dispensed_g\ns1,0,20,785,471\ns1,1,815,1580,470\n")
    assert read_fuel_sheet(p, _manifest()).problems == ()
