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
        ('name = "EEC1.EngSpeed" }', 'name = "EEC1.EngSpeed", basis = "ideal" }', "only pm_torque_nm has one"),
        ('name = "EEC1.EngSpeed" }', 'name = "EEC1.EngSpeed" }\npm_torque_nm = { source = "logger", name = "T", '
         'basis = "estimated" }', r"channels\.pm_torque_nm\.basis"),
    ],
    ids=["path-outside-campaign", "absolute-path", "misspelt-signal-suggests", "wrong-type-names-field",
         "basis-on-another-signal", "unknown-torque-basis"],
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


def _with_session(tmp_path: Path, extra: str) -> Path:
    text = GOOD.replace('can_file = "base-1.blf"\n', extra)
    return _write(tmp_path, text)


def test_can_file_may_be_a_list_or_a_glob_and_can_bus_names_the_bus(tmp_path: Path) -> None:
    from hhvalid.manifest import resolve_can_files

    d = _with_session(tmp_path, 'can_file = ["can/00000002.MF4", "can/00000001.MF4"]\ncan_bus = 2\n')
    (d / "can").mkdir()
    for k in (1, 2, 3):
        (d / "can" / f"0000000{k}.MF4").write_bytes(b"x")
    m = load_manifest(d)
    s = m.sessions[0]
    assert s.can_bus == 2 and s.can_file == ("can/00000002.MF4", "can/00000001.MF4")
    # the manifest's order is kept here; the reader joins the parts by the time of their first frame
    assert [p.name for p in resolve_can_files(d, s, 0)] == ["00000002.MF4", "00000001.MF4"]
    (tmp_path / "g").mkdir()
    gd = _with_session(tmp_path / "g", 'can_file = "can/*.MF4"\n')
    (gd / "can").mkdir()
    for k in (3, 1, 2):
        (gd / "can" / f"0000000{k}.MF4").write_bytes(b"x")
    g = load_manifest(gd)
    assert g.sessions[0].can_bus is None
    assert [p.name for p in resolve_can_files(gd, g.sessions[0], 0)] == [
        "00000001.MF4", "00000002.MF4", "00000003.MF4"]


@pytest.mark.parametrize("extra, match, field", [
    ('can_file = "can/*.MF4"\n', "matches no file", "sessions.0.can_file"),
    ('can_file = "../*.MF4"\n', "leaves the campaign folder", "sessions.0.can_file"),
    ("can_file = []\n", "empty list", "sessions"),
    ('can_file = "a.blf"\ncan_bus = -1\n', "greater than or equal to 0", "sessions.0.can_bus"),
])
def test_bad_can_file_or_bus_names_the_field(tmp_path: Path, extra: str, match: str, field: str) -> None:
    from hhvalid.manifest import resolve_can_files

    d = _with_session(tmp_path, extra)
    with pytest.raises(ManifestError, match=match) as e:
        m = load_manifest(d)
        resolve_can_files(d, m.sessions[0], 0)
    assert e.value.field == field
