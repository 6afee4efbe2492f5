"""The rig's files open in the real libraries and decode to the truth within sensor resolution."""

from __future__ import annotations

import hashlib
from datetime import UTC, datetime
from pathlib import Path

import numpy as np
import pytest

from hhvalid.errors import HhvalidError
from hhvalid.manifest import load_manifest
from hhvalid.rig import synth_campaign
from hhvalid.rig.canbus import CAN_CHANNELS
from hhvalid.vehicle import load_vehicle
from tests.rig import readers as rd

KMH = 1 / 3.6
DENSITY = 832.0  # paper-truck engine.fuel_density_kg_per_m3


def test_manifest_and_vehicle_load(rig_clean):
    folder, truth = rig_clean
    m = load_manifest(folder)
    assert [s.id for s in m.sessions] == ["baseline-1", "hybrid-1"]
    assert all(s.cycles == 2 for s in m.sessions)
    # the written vehicle file keeps the nominal values the test team believes
    written = load_vehicle("vehicle.toml", base=folder).model_dump(exclude={"base_dir"})
    nominal = load_vehicle("paper-truck").model_dump(exclude={"base_dir"})
    assert written == nominal
    assert not any(p.suffix == ".json" for p in folder.iterdir())  # the truth lives outside


def test_every_mapped_channel_exists(rig_clean):
    import cantools
    from asammdf import MDF

    folder, _ = rig_clean
    m = load_manifest(folder)
    db = cantools.database.load_file(str(folder / m.dbc))
    for s in m.sessions:
        with MDF(str(folder / s.logger_file)) as mdf:
            names = set(mdf.channels_db)
        for canon, ref in m.channels.items():
            if ref.source == "logger":
                assert ref.name in names, (s.logger_file, canon)
            else:
                msg, sig = ref.name.split(".")
                assert db.get_message_by_name(msg).get_signal_by_name(sig) is not None
    assert set(CAN_CHANNELS) <= set(m.channels)


def test_mdf_layout_units_and_start(rig_clean):
    from asammdf import MDF

    folder, truth = rig_clean
    with MDF(str(folder / "hybrid-1.mf4")) as mdf:
        assert mdf.header.start_time == datetime(2026, 6, 1, 12, 0, tzinfo=UTC)  # 09:00 + 3 h per session
        rates = sorted({round(1 / float(np.median(np.diff(mdf.get_master(i))))) for i in range(len(mdf.groups))})
        units = {n: mdf.get(n).unit for n in ("P_HP", "Roller_Speed", "DDPM_Speed", "Logger_I", "Oil_Temp")}
    assert rates == [10, 50]  # fast + dyno groups at the 50 Hz test rate, slow group at 10 Hz
    assert units == {"P_HP": "bar", "Roller_Speed": "km/h", "DDPM_Speed": "rpm", "Logger_I": "A", "Oil_Temp": "degC"}


def test_roller_distance_and_pressure_match_truth(rig_clean):
    folder, truth = rig_clean
    for sid in ("baseline-1", "hybrid-1"):
        t, v_kmh, _ = rd.mdf_channel(folder / f"{sid}.mf4", "Roller_Speed")
        tp, p_bar, _ = rd.mdf_channel(folder / f"{sid}.mf4", "P_HP")
        for c in truth["sessions"][sid]["cycles"]:
            dist = rd.integrate(t, v_kmh * KMH, c["t_start_s"], c["t_end_s"])
            # encoder noise 0.02 km/h and 0.01 km/h steps average out; 50 Hz trapezoid vs the plant's Euler sum
            assert dist == pytest.approx(c["distance_m"], rel=2e-3)
            p0 = np.interp(c["t_start_s"], tp, p_bar) * 1e5
            # transmitter offset σ 0.25 bar + noise σ 0.15 bar: 1.5 bar is > 4σ
            assert abs(p0 - c["pressure_start_pa"]) < 1.5e5


def test_can_wheel_speed_tracks_roller(rig_clean):
    folder, truth = rig_clean
    epoch = rd.session_epoch(truth, "hybrid-1")
    tc, v_can = rd.can_signals(folder / "hybrid-1.blf", folder / "j1939.dbc", "CCVS1", "WheelBasedVehicleSpeed",
                               epoch)
    t, v_kmh, _ = rd.mdf_channel(folder / "hybrid-1.mf4", "Roller_Speed")
    assert np.all(np.diff(tc) > 0)
    diff = v_can - np.interp(tc, t, v_kmh)
    # 1/256 km/h CAN steps, roller noise σ 0.02 km/h, ≤ 1 ms frame jitter: rms well under 0.05 km/h
    assert np.sqrt(np.mean(diff**2)) < 0.05
    assert v_can.min() >= 0.0


def test_can_fuel_integral_is_gain_times_truth(rig_clean):
    folder, truth = rig_clean
    meas = truth["measurement"]
    for sid in ("baseline-1", "hybrid-1"):
        tc, q_lph = rd.can_signals(folder / f"{sid}.blf", folder / "j1939.dbc", "LFE1", "EngFuelRate",
                                   rd.session_epoch(truth, sid))
        for c in truth["sessions"][sid]["cycles"]:
            can_kg = rd.integrate(tc, q_lph, c["t_start_s"], c["t_end_s"]) / 3600 * 1e-3 * DENSITY
            dur = c["t_end_s"] - c["t_start_s"]
            expect = meas["can_fuel_gain"] * c["fuel_kg"] + meas["can_fuel_offset_m3_per_s"] * DENSITY * dur
            # 0.05 l/h steps at 10 Hz average out; the ECU's 0.2 s smoothing and ≤ 0.35 s delay shift a few
            # grams across the window edges at most (the truck idles there)
            assert can_kg == pytest.approx(expect, rel=5e-3)
        assert 0.97 <= meas["can_fuel_gain"] <= 1.03


def test_engine_speed_and_gear_ranges(rig_clean):
    folder, truth = rig_clean
    veh = load_vehicle("paper-truck")
    epoch = rd.session_epoch(truth, "baseline-1")
    _, rpm = rd.can_signals(folder / "baseline-1.blf", folder / "j1939.dbc", "EEC1", "EngSpeed", epoch)
    _, gear = rd.can_signals(folder / "baseline-1.blf", folder / "j1939.dbc", "ETC2", "TransCurrentGear", epoch)
    w = rpm * 2 * np.pi / 60
    assert w.min() > 0.85 * veh.engine.idle_speed_rad_per_s  # the engine never stalls (no stop-start)
    assert w.max() < veh.engine.max_speed_rad_per_s
    assert set(np.unique(gear)) <= set(range(1, len(veh.driveline.gear_ratios) + 1))
    assert gear.max() >= 4  # the cycle reaches 45 km/h


def test_fuel_sheet_matches_truth(rig_clean):
    folder, truth = rig_clean
    sheet = rd.fuel_sheet(folder)
    assert len(sheet) == 6  # 2 sessions × (warm-up + 2 cycles)
    for sid, s in truth["sessions"].items():
        for c in s["cycles"]:
            row = sheet[(sid, c["index"])]
            assert row["start_s"] == pytest.approx(c["t_start_s"], abs=0.01)
            # ±3 ml (σ) of diesel is 2.5 g; 4σ + the 1 g scale step
            assert abs(row["dispensed_g"] - c["fuel_kg"] * 1e3) < 11.0


def _digest(folder: Path) -> dict[str, str]:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(folder.iterdir())}


@pytest.mark.parametrize("can_format", ["blf", "asc", "mf4"])
def test_same_seed_same_bytes(tmp_path, can_format):
    kw = dict(seed=3, sessions=("hybrid",), cycles=1, rate_hz=20, step_s=0.01, can_format=can_format,
              effects={"downshift_fuelling": {"fuel_g": 0.5}})
    a = synth_campaign(tmp_path / "a" / "camp", **kw)
    b = synth_campaign(tmp_path / "b" / "camp", **kw)
    assert _digest(a) == _digest(b)
    assert (tmp_path / "a" / "camp.truth.json").read_bytes() == (tmp_path / "b" / "camp.truth.json").read_bytes()
    c = synth_campaign(tmp_path / "c" / "camp", **{**kw, "seed": 4})
    assert _digest(c)["hybrid-1.mf4"] != _digest(a)["hybrid-1.mf4"]
    if can_format == "asc":
        import can

        first = next(iter(can.ASCReader(str(a / "hybrid-1.asc"), relative_timestamp=False)))
        start = datetime(2026, 6, 1, 9, 0, tzinfo=UTC).timestamp()
        assert 0.0 <= first.timestamp - start < 0.01  # absolute times survive the ASC header
    elif can_format == "mf4":
        from asammdf import MDF

        with MDF(str(a / "hybrid-1.mf4")) as m:
            dec = m.extract_bus_logging({"CAN": [(str(a / "j1939.dbc"), 0)]})
            rpm = dec.get("EngSpeed").samples
        assert 600 < float(np.median(rpm)) < 2500


@pytest.mark.parametrize("kw, field", [
    ({"effects": {"downshift_fueling": {}}}, "effects"),
    ({"effects": {"downshift_fuelling": {"grams": 1.0}}}, "downshift_fuelling.grams"),
    ({"effects": {"accumulator_heat_loss": {"tau_s": -5.0}}}, "accumulator_heat_loss.tau_s"),
    ({"can_format": "trc"}, "can_format"),
    ({"step_s": 0.05}, "step_s"),
    ({"sessions": ("diesel",)}, "sessions"),
])
def test_bad_arguments_name_the_field(tmp_path, kw, field):
    with pytest.raises(HhvalidError) as err:
        synth_campaign(tmp_path / "x", **kw)
    assert err.value.field == field


def test_truth_may_not_live_in_the_campaign(tmp_path):
    with pytest.raises(HhvalidError, match="truth"):
        synth_campaign(tmp_path / "x", truth_path=tmp_path / "x" / "truth.json")


def test_dewesoft_csv_export(tmp_path):
    import pandas as pd

    folder = synth_campaign(tmp_path / "camp", seed=1, sessions=("baseline",), cycles=1, rate_hz=20, step_s=0.01,
                            logger_format="csv")
    truth = __import__("json").loads((tmp_path / "camp.truth.json").read_text())
    m = load_manifest(folder)
    assert m.sessions[0].logger_file == "baseline-1.csv" and m.csv.decimal == ","
    head = pd.read_csv(folder / "baseline-1.csv", sep=";", header=None, nrows=2, dtype=str)
    body = pd.read_csv(folder / "baseline-1.csv", sep=";", decimal=",", header=None, skiprows=2)
    body.columns = head.iloc[0].tolist()
    assert dict(zip(head.iloc[0], head.iloc[1]))["Roller_Speed"] == "km/h"
    t, v = body["Time"].to_numpy(), body["Roller_Speed"].to_numpy()
    assert np.median(np.diff(t)) == pytest.approx(0.05)  # one common export rate (20 Hz here)
    for c in truth["sessions"]["baseline-1"]["cycles"]:
        assert rd.integrate(t, v * KMH, c["t_start_s"], c["t_end_s"]) == pytest.approx(c["distance_m"], rel=3e-3)
    with pytest.raises(HhvalidError):
        synth_campaign(tmp_path / "bad", logger_format="csv", can_format="mf4")
