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


@pytest.mark.parametrize(
    "old, new, match",
    [
        ('logger_file = "base-1.mf4"', 'logger_file = "../elsewhere/base-1.mf4"',
         r"sessions\.0\.logger_file.*leaves the campaign folder"),
        ('fuel_sheet = "fuel_sheet.csv"', 'fuel_sheet = "/etc/passwd"', "fuel_sheet.*absolute"),
        ("engine_speed_rad_per_s =", "engine_sped_rad_per_s =", "did you mean engine_speed_rad_per_s"),
        ("test_mass_kg = 6600.0", 'test_mass_kg = "heavy"', r"dyno\.test_mass_kg"),
    ],
    ids=["path-outside-campaign", "absolute-path", "misspelt-signal-suggests", "wrong-type-names-field"],
)
def test_bad_manifest_names_the_field(tmp_path, old, new, match):
    assert old in GOOD  # the edit must apply, or the test would check the good manifest
    with pytest.raises(ManifestError, match=match):
        load_manifest(_write(tmp_path, GOOD.replace(old, new)))


def test_duplicate_session_ids(tmp_path):
    text = GOOD + GOOD[GOOD.index("[[sessions]]"):]
    with pytest.raises(ManifestError, match="duplicate session id 'base-1'"):
        load_manifest(_write(tmp_path, text))


def test_schema_version(tmp_path):
    with pytest.raises(ManifestError, match="schema_version"):
        load_manifest(_write(tmp_path, GOOD.replace("schema_version = 1", "schema_version = 7")))
