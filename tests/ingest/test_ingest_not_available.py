"""J1939 'not available': a signal never sent is absent (with a flag), a partly sent one is masked."""

from __future__ import annotations

from pathlib import Path

import can
import minicampaign as mc
import numpy as np
import pytest
from asammdf import MDF, Signal

from hhvalid.check import check_campaign
from hhvalid.ingest import read_logger
from hhvalid.ingest.session import ingest_session
from hhvalid.manifest import load_manifest
from hhvalid.vehicle import load_vehicle

# CCVS1 SPN 597 brake switch (byte 4 bits 5-6) and SPN 598 clutch switch (byte 4 bits 7-8), J1939-71
SWITCHES = (' SG_ BrakeSwitch : 28|2@1+ (1,0) [0|3] "" Vector__XXX\n'
            ' SG_ ClutchSwitch : 30|2@1+ (1,0) [0|3] "" Vector__XXX\n')
CCVS1 = 0x18FEF100


def _with_switches(out: Path) -> None:
    """The mini campaign's CCVS1 leaves byte 4 at 0xFF: both switches 'not available' (3) on every frame.
    Map them, and make the brake switch of session hyb1 available (0/1) on its first half of frames."""
    dbc = out / "j1939.dbc"
    text = dbc.read_text()
    anchor = "BO_ 2566844672 CCVS1: 8 Brakes\n"
    dbc.write_text(text.replace(anchor, anchor + SWITCHES))
    man = out / "campaign.toml"
    m = man.read_text().replace(
        "[[sessions]]",
        'clutch_engaged = { source = "can", name = "CCVS1.ClutchSwitch" }\n'
        'brake = { source = "can", name = "CCVS1.BrakeSwitch" }\n\n[[sessions]]', 1)
    m = m.replace("[[sessions]]", 'pto_engaged = { source = "logger", name = "PtoSwitch" }\n\n[[sessions]]', 1)
    man.write_text(m)
    # base1's logger file gains a PTO switch whose MDF4 invalidation bit is set on every sample
    src = out / "base1.mf4"
    with MDF(str(src)) as mdf:
        t = mdf.get("RollerSpeed").timestamps
        mdf.append([Signal(np.zeros(t.size), t, name="PtoSwitch", unit="",
                           invalidation_bits=np.ones(t.size, bool))], acq_name="switches")
        mdf.save(str(out / "tmp.mf4"), overwrite=True)
    (out / "tmp.mf4").replace(src)
    log = out / "hyb1.blf"
    msgs = list(can.BLFReader(str(log)))
    cc = [k for k, x in enumerate(msgs) if x.arbitration_id == CCVS1]
    for j, k in enumerate(cc[: len(cc) // 2]):
        d = bytearray(msgs[k].data)
        d[3] = (d[3] & 0b11001111) | ((j // 50 % 2) << 4)      # brake 0/1 alternating every 5 s
        msgs[k] = can.Message(timestamp=msgs[k].timestamp, arbitration_id=CCVS1, is_extended_id=True,
                              data=bytes(d), channel=0)
    log.unlink()
    mc.write_can_log(log, np.array([]), np.array([], np.uint32), np.zeros((0, 8), np.uint8), extra=msgs)


@pytest.fixture(scope="module")
def campaign(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("na") / "mini"
    mc.build(out, n_cycles=1, warmup=False)
    _with_switches(out)
    return out


def _session(campaign: Path, i: int, tmp: Path):
    return ingest_session(campaign, load_manifest(campaign), i, cache_root=tmp / "cache",
                          reference_torque_nm=load_vehicle("paper-truck").engine.reference_torque_nm)[0]


def test_never_available_signal_is_absent_with_a_flag(campaign: Path, tmp_path: Path) -> None:
    s = _session(campaign, 0, tmp_path)      # base1: both switches NA on every frame
    for sig in ("clutch_engaged", "brake", "pto_engaged"):
        assert sig not in s.frame.columns
        assert s.flags[f"{sig}:never_available"].all()
        assert any(n.startswith(f"{sig}: J1939 not available on every sample") for n in s.notes)
    # control: the signals that are sent stay, with no such flag
    assert s.frame["wheel_speed_can_m_per_s"].notna().mean() > 0.95
    assert not any(c.endswith(":never_available") for c in s.flags.columns
                   if c.split(":")[0] not in ("clutch_engaged", "brake", "pto_engaged"))


def test_partly_available_signal_is_masked_not_zero(campaign: Path, tmp_path: Path) -> None:
    s = _session(campaign, 1, tmp_path)      # hyb1: brake sent on the first half, clutch never
    assert "clutch_engaged" not in s.frame.columns
    b = s.frame["brake"]
    na = s.flags["brake:not_available"]
    assert 0.4 < na.mean() < 0.6
    # masked: NaN, not 0 ("released"), where the truck sent "not available" (the flag also covers the
    # raster point at the boundary, whose held value is still a sent one); every NaN is flagged
    assert b[na].isna().mean() > 0.99
    assert not b[na].eq(0.0).iloc[1:].any()
    flagged = s.flags[[c for c in s.flags.columns if c.startswith("brake:")]].any(axis=1)
    assert (~b.isna() | flagged).all()
    known = b[~na].dropna()
    assert set(np.unique(known)) == {0.0, 1.0} and known.size > 0.3 * len(b)
    assert "brake:never_available" not in s.flags.columns


def test_check_shows_the_absent_signal(campaign: Path, tmp_path: Path) -> None:
    chk = check_campaign(campaign, cache_dir=tmp_path / "cache")
    base = chk["sessions"]["base1"]
    assert "clutch_engaged" not in base["signals"]
    assert base["flags"]["clutch_engaged:never_available"] == len(_session(campaign, 0, tmp_path).frame)
    assert any("base1: clutch_engaged: J1939 not available on every sample" in w for w in chk["warnings"])


def test_logger_channel_invalid_on_every_sample(tmp_path: Path) -> None:
    """MDF4 invalidation bits: every sample of a channel counted not available (the session then leaves
    it out, as pto_engaged above); a partly invalid channel is masked where invalid."""
    t = np.arange(0, 30, 0.01)
    mdf = MDF(version="4.10")
    mdf.header.start_time = mc.START
    mdf.append([Signal(t * 0 + 20.0, t, name="Speed", unit="km/h"),
                Signal(t * 0 + 1.0, t, name="Brake", unit="", invalidation_bits=np.ones(t.size, bool)),
                Signal(np.floor(t / 10), t, name="Gear", unit="", invalidation_bits=t > 20)],
               acq_name="g")
    f = tmp_path / "inv.mf4"
    mdf.save(str(f), overwrite=True)
    mdf.close()
    fr, fl, meta = read_logger(f, {"vehicle_speed_m_per_s": "Speed", "brake": "Brake", "gear": "Gear"},
                               cache_dir=tmp_path / "c")
    # the reader keeps the raw column (the session drops it): every raw sample is counted not available
    assert meta["raw_counts"]["brake"]["not_available"] == meta["n_raw"]["brake"] == t.size
    assert 0 < meta["raw_counts"]["gear"]["not_available"] < meta["n_raw"]["gear"]
    # partly invalid (after 20 s): masked there, kept before
    assert fr["gear"].loc[20.05:].isna().all() and fr["gear"].loc[:19.9].notna().all()
    assert fl["gear:not_available"].loc[20.05:].all()
