"""SAE J2951 indices against the reference sketch's numbers (formats.md §4.3) and analytic cases."""

from __future__ import annotations

import numpy as np
import pytest

from hhvalid.align.j2951 import j2951, trace_tolerance

# formats.md §4.3 reference run: F0 180 N, F1 2 N/(m/s), F2 0.55 N/(m/s)², ETW 3500 kg
RL = {"f0_n": 180.0, "f1_n_per_m_per_s": 2.0, "f2_n_per_m2_per_s2": 0.55, "mass_kg": 3500.0}


def _cycle() -> tuple[np.ndarray, np.ndarray]:
    """The reference sketch's 4-hill 1 Hz schedule (km/h)."""
    pts: list[float] = []
    for vmax in (30, 50, 70, 40):
        pts += [0] * 10 + list(np.linspace(0, vmax, 15)) + [vmax] * 30 + list(np.linspace(vmax, 0, 12))
    v = np.array(pts + [0] * 10, float)
    return np.arange(v.size, dtype=float), v


def test_identical_traces_score_zero() -> None:
    t, v = _cycle()
    m = j2951(t, v / 3.6, v / 3.6, **RL)
    for k in ("ER_pct", "DR_pct", "EER_pct", "ASCR_pct", "IWR_pct", "RMSSE_kmh"):
        assert abs(m[k]) < 1e-9


def test_two_percent_faster_matches_reference_table() -> None:
    t, v = _cycle()
    m = j2951(t, v / 3.6, 1.02 * v / 3.6, **RL)
    # formats.md §4.3 table, "×1.02 speed": ER 3.91, DR 2.00, EER 1.84, ASCR 2.00, IWR 4.04, RMSSE 0.75
    assert m["DR_pct"] == pytest.approx(2.00, abs=0.01)
    assert m["ASCR_pct"] == pytest.approx(2.00, abs=0.01)
    assert m["ER_pct"] == pytest.approx(3.91, abs=0.02)
    assert m["EER_pct"] == pytest.approx(1.84, abs=0.02)
    assert m["IWR_pct"] == pytest.approx(4.04, abs=0.02)
    assert m["RMSSE_kmh"] == pytest.approx(0.75, abs=0.01)
    assert m["distance_target_m"] == pytest.approx(2300, rel=0.05)   # "2.3 km"


def test_lag_inside_wltp_band_but_long_excursion_outside() -> None:
    t, v = _cycle()
    lagged = np.interp(t - 0.8, t, v)
    assert trace_tolerance(t, v / 3.6, lagged / 3.6)["n_excursions"] == 0
    high = v + 2.5 * ((t > 100) & (t < 103))
    r = trace_tolerance(t, v / 3.6, high / 3.6)
    assert r["n_excursions"] >= 1 and r["longest_excursion_s"] > 1.0
