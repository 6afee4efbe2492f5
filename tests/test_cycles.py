import importlib.util
import sys
from importlib import resources
from pathlib import Path

import numpy as np
import pytest

from hhvalid import units
from hhvalid.cycles import builtin_cycle_ids, load_cycle, make_cycle, read_cycle_csv, resample, window
from hhvalid.errors import CycleError, HhvalidError

KMH = units.KMH


def test_builtin_ids():
    assert {"wltc-3b-no-xh", "je05", "je05-midtown"} <= set(builtin_cycle_ids())


def test_wltc_3b_without_extra_high_statistics():
    c = load_cycle("wltc-3b-no-xh")
    # UN GTR No. 15 Annex 1, class 3b: low + medium + high end at 1477 s; v_max of the high phase
    # 97.4 km/h; phase distances 3.095 + 4.756 + 7.162 km = 15.013 km (table rounded to 1 m per
    # phase), 15.012 km from the 1 Hz table itself (linear between samples).
    assert c.duration_s == 1477.0
    assert c.time_s.size == 1478
    assert c.distance_m == pytest.approx(15012.14, abs=0.5)
    assert c.max_speed_m_per_s / KMH == pytest.approx(97.4, abs=1e-9)
    assert not c.stand_in
    t, v = c.time_s, c.speed_m_per_s
    for (a, b), d_km, vmax_kmh in (((0, 589), 3.095, 56.5), ((589, 1022), 4.756, 76.6),
                                   ((1022, 1477), 7.162, 97.4)):   # GTR No. 15 phase table
        m = (t >= a) & (t <= b)
        assert np.trapezoid(v[m], t[m]) / 1e3 == pytest.approx(d_km, abs=0.0006)
        assert v[m].max() / KMH == pytest.approx(vmax_kmh, abs=1e-9)


def test_je05_standin_statistics():
    c = load_cycle("je05")
    assert c.stand_in and "STAND-IN" in c.description
    # published JE05 statistics (dieselnet.com "Japanese JE05 Cycle"): 1829 s, 26.94 km/h, 88 km/h;
    # the generator lands on them to the 0.01 km/h rounding of the table
    assert c.duration_s == 1829.0
    assert c.mean_speed_m_per_s / KMH == pytest.approx(26.94, abs=0.01)
    assert c.max_speed_m_per_s / KMH == pytest.approx(88.0, abs=0.01)
    # a laden 6.6 t truck: |dv/dt| ≤ 1 m/s² at the 1 Hz raster of the table
    a = np.diff(c.speed_m_per_s) / np.diff(c.time_s)
    assert a.max() <= 1.0 + 1e-9 and a.min() >= -1.0 - 1e-9
    assert c.speed_m_per_s[0] == 0.0 and c.speed_m_per_s[-1] == 0.0


def _n_stops(v_m_per_s):
    moving = v_m_per_s > 0.5
    return int(np.sum(moving[:-1] & ~moving[1:]))


def test_je05_midtown_is_the_urban_window():
    full, mid = load_cycle("je05"), load_cycle("je05-midtown")
    assert mid.stand_in and mid.id == "je05-midtown"
    assert mid.duration_s == 765.0          # 1409 − 644 s (doi 10.1177/09544070211026196)
    m = (full.time_s >= 644) & (full.time_s <= 1409)
    np.testing.assert_array_equal(mid.speed_m_per_s, full.speed_m_per_s[m])
    # stop-and-go: starts and ends at rest, many stops, low speed, slower than the rest of JE05
    assert mid.speed_m_per_s[0] == 0.0 and mid.speed_m_per_s[-1] == 0.0
    assert _n_stops(mid.speed_m_per_s) >= 10
    assert mid.max_speed_m_per_s / KMH <= 50.0
    rest_mean = (full.distance_m - mid.distance_m) / (full.duration_s - mid.duration_s)
    assert mid.mean_speed_m_per_s < 0.6 * rest_mean
    assert 8.0 < mid.mean_speed_m_per_s / KMH < 20.0


def test_committed_standin_is_what_the_script_builds():
    folder = resources.files("hhvalid") / "data" / "cycles"
    spec = importlib.util.spec_from_file_location("make_je05", str(folder / "make_je05_standin.py"))
    mod = importlib.util.module_from_spec(spec)
    sys.modules["make_je05"] = mod     # dataclasses look the module up while it executes
    try:
        spec.loader.exec_module(mod)
    finally:
        del sys.modules["make_je05"]
    t, v_kmh = mod.build()
    c = load_cycle("je05")
    np.testing.assert_array_equal(c.time_s, t)
    # to one 0.01 km/h rounding step: a root-finder's last digit may differ between scipy versions,
    # an edit of the script changes far more
    np.testing.assert_allclose(c.speed_m_per_s / KMH, v_kmh, atol=0.01 + 1e-9)
    assert np.mean(np.abs(c.speed_m_per_s / KMH - v_kmh) > 1e-9) < 0.01


def test_window_rebased_and_interpolated():
    c = make_cycle("ramp", np.arange(11.0), np.arange(11.0))
    w = window(c, 2.5, 7.0)
    assert w.time_s[0] == 0.0 and w.duration_s == 4.5
    assert w.speed_m_per_s[0] == pytest.approx(2.5) and w.speed_m_per_s[-1] == pytest.approx(7.0)
    assert w.distance_m == pytest.approx((7.0**2 - 2.5**2) / 2)   # ∫ t dt
    with pytest.raises(CycleError, match="outside"):
        window(c, 5.0, 12.0)


def test_resample_keeps_distance_of_linear_trace():
    c = load_cycle("je05-midtown")
    r = resample(c, 0.1)
    assert r.time_s.size == 7651
    assert np.allclose(np.diff(r.time_s), 0.1)
    # linear interpolation between the 1 Hz samples keeps the trapezoidal distance exactly
    assert r.distance_m == pytest.approx(c.distance_m, rel=1e-12)


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "user_cycle.csv"
    p.write_text(text, encoding="utf-8")
    return p


def test_user_csv_loaded_with_comments(tmp_path):
    p = _write(tmp_path, "# my cycle\ntime_s,speed_kmh\n0,0\n1,3.6\n2,7.2\n3,0\n")
    c = load_cycle(p)
    assert c.id == "user_cycle" and not c.stand_in
    np.testing.assert_allclose(c.speed_m_per_s, [0, 1, 2, 0])
    assert c.distance_m == pytest.approx(3.0)


@pytest.mark.parametrize(
    "body, field, match",
    [
        ("time_s,speed_kmh\n0,0\n2,10\n1,5\n", "time_s", r"row 3 \(line 4\).*does not increase"),
        ("time_s,speed_kmh\n0,0\n1,1\n1,2\n", "time_s", r"row 3.*does not increase"),
        ("time_s,speed_kmh\n0,0\n1,nan\n2,3\n", "speed_kmh", r"row 2 \(line 3\).*not a finite"),
        ("time_s,speed_kmh\n0,0\n1,\n2,3\n", "speed_kmh", r"row 2.*not a finite"),
        ("time_s,speed_kmh\n0,0\n1,151\n", "speed_kmh", r"row 2.*151 km/h outside"),
        ("time_s,speed_kmh\n0,0\n1,-2\n", "speed_kmh", r"row 2.*outside"),
        ("time_s,speed_kmh\n0,0\n1,3 km/h\n", "speed_kmh", r"row 2 \(line 3\).*not a number"),
        ("time,speed\n0,0\n1,2\n", "time_s", r"missing column"),
        ("time_s,speed_kmh\n0,0\n", None, r"fewer than 2"),
        ("", None, r"empty"),
    ],
)
def test_user_csv_errors_name_file_and_row(tmp_path, body, field, match):
    p = _write(tmp_path, body)
    with pytest.raises(CycleError, match=match) as exc:
        read_cycle_csv(p)
    assert exc.value.file == str(p)
    assert exc.value.field == field
    assert "user_cycle.csv" in str(exc.value)
    assert isinstance(exc.value, HhvalidError)


def test_unknown_id_and_missing_file(tmp_path):
    with pytest.raises(CycleError, match="unknown cycle 'je06'.*je05-midtown"):
        load_cycle("je06")
    with pytest.raises(CycleError, match="not found"):
        load_cycle(tmp_path / "nope.csv")


def test_cycle_arrays_are_read_only():
    c = load_cycle("je05-midtown")
    with pytest.raises(ValueError):
        c.speed_m_per_s[0] = 1.0
