from pathlib import Path

import pytest

from hhvalid.errors import ManifestError
from hhvalid.manifest import load_manifest

GOOD = """
schema_version = 1
campaign = "demo"
vehicle = "paper-truck"
cycle = "je05-midtown"
dbc = "j1939.dbc"
fuel_sheet = "fuel_sheet.csv"

[dyno]
f0_n = 480.0
f1_n_per_m_per_s = 0.0
f2_n_per_m2_per_s2 = 2.1
test_mass_kg = 6600.0

[logger]
nominal_power_w = 300.0

[channels]
vehicle_speed_m_per_s = { source = "logger", name = "RollerSpeed", unit = "km/h" }
engine_speed_rad_per_s = { source = "can", name = "EEC1.EngSpeed" }

[[sessions]]
id = "base-1"
configuration = "baseline"
logger_file = "base-1.mf4"
can_file = "base-1.blf"
cycles = 3
"""


def _write(tmp_path: Path, text: str) -> Path:
    d = tmp_path / "demo"
    d.mkdir()
    (d / "campaign.toml").write_text(text)
    return d


def test_good_manifest(tmp_path):
    m = load_manifest(_write(tmp_path, GOOD))
    assert m.campaign == "demo"
    assert m.sessions[0].cycles == 3
    assert m.channels["engine_speed_rad_per_s"].source == "can"


def test_missing_manifest(tmp_path):
    with pytest.raises(ManifestError, match="no campaign manifest"):
        load_manifest(tmp_path)


def test_path_outside_campaign(tmp_path):
    text = GOOD.replace('logger_file = "base-1.mf4"', 'logger_file = "../elsewhere/base-1.mf4"')
    with pytest.raises(ManifestError, match=r"sessions\.0\.logger_file.*leaves the campaign folder"):
        load_manifest(_write(tmp_path, text))


def test_absolute_path(tmp_path):
    text = GOOD.replace('fuel_sheet = "fuel_sheet.csv"', 'fuel_sheet = "/etc/passwd"')
    with pytest.raises(ManifestError, match="fuel_sheet.*absolute"):
        load_manifest(_write(tmp_path, text))


def test_duplicate_session_ids(tmp_path):
    text = GOOD + GOOD[GOOD.index("[[sessions]]"):]
    with pytest.raises(ManifestError, match="duplicate session id 'base-1'"):
        load_manifest(_write(tmp_path, text))


def test_misspelt_canonical_signal_suggests(tmp_path):
    text = GOOD.replace("engine_speed_rad_per_s =", "engine_sped_rad_per_s =")
    with pytest.raises(ManifestError, match="did you mean engine_speed_rad_per_s"):
        load_manifest(_write(tmp_path, text))


def test_wrong_type_names_field(tmp_path):
    text = GOOD.replace("test_mass_kg = 6600.0", 'test_mass_kg = "heavy"')
    with pytest.raises(ManifestError, match=r"dyno\.test_mass_kg"):
        load_manifest(_write(tmp_path, text))


def test_schema_version(tmp_path):
    with pytest.raises(ManifestError, match="schema_version"):
        load_manifest(_write(tmp_path, GOOD.replace("schema_version = 1", "schema_version = 7")))
