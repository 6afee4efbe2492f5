"""Export of aligned cycles: Parquet and CSV round trips, flags kept, raw_logs refused."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest

from hhvalid.export import FLAG_PREFIX, export_prepared
from tests.report.fixtures import prepared_campaign


def test_parquet_and_csv_round_trip(tmp_path: Path) -> None:
    prep = prepared_campaign()
    summary = export_prepared(prep, tmp_path)
    assert summary["n_cycles"] == len(prep.cycles) and summary["n_usable"] == 3
    c = prep.cycles[4]  # hyb1#1
    pq_df = pd.read_parquet(tmp_path / "hyb1_cycle1.parquet")
    csv_df = pd.read_csv(tmp_path / "hyb1_cycle1.csv")
    for col in c.frame.columns:
        np.testing.assert_array_equal(pq_df[col].to_numpy(), c.frame[col].to_numpy())  # Parquet is exact
        np.testing.assert_allclose(csv_df[col].to_numpy(), c.frame[col].to_numpy(), rtol=1e-8)  # %.9g text
    np.testing.assert_array_equal(pq_df["time_s"].to_numpy(), c.frame.index.to_numpy())
    flag = f"{FLAG_PREFIX}vehicle_speed_m_per_s:gap"
    assert pq_df[flag].dtype == bool and int(pq_df[flag].sum()) == 10  # marked, not removed
    assert len(pq_df) == len(c.frame)
    meta = pq.read_schema(tmp_path / "hyb1_cycle1.parquet").metadata
    assert meta[b"hhvalid.session"] == b"hyb1" and meta[b"hhvalid.configuration"] == b"hybrid"


def test_cycle_index_lists_status(tmp_path: Path) -> None:
    export_prepared(prepared_campaign(), tmp_path)
    idx = pd.read_csv(tmp_path / "cycles.csv", keep_default_na=False)
    row = idx.set_index("key").loc["hyb1#2"]
    assert row["quarantined"] == "speed outside tolerance" and not bool(row["usable"])
    assert float(idx.set_index("key").loc["base1#1", "j2951_ER"]) == pytest.approx(1.5)


def test_refuses_raw_logs(tmp_path: Path) -> None:
    with pytest.raises(PermissionError, match="raw_logs"):
        export_prepared(prepared_campaign(), tmp_path / "raw_logs" / "x")


@pytest.mark.slow
def test_export_sample_campaign(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Through the real ingest path: every cycle of the shipped sample, SI values in physical ranges."""
    from typer.testing import CliRunner

    from hhvalid.cli import app
    from hhvalid.rig.testing import cache_root
    from hhvalid.signals import SIGNALS

    sample = Path(__file__).resolve().parents[1] / "raw_logs" / "sample-je05-midtown"
    if not (sample / "campaign.toml").is_file():
        pytest.skip("the sample campaign is not in this checkout")
    monkeypatch.setenv("HHVALID_CACHE", str(cache_root() / "ingest"))
    res = CliRunner().invoke(app, ["export", str(sample), "--out", str(tmp_path), "--json"])
    assert res.exit_code == 0, res.stderr
    idx = pd.read_csv(tmp_path / "cycles.csv", keep_default_na=False)
    assert len(idx) == 8 and idx["usable"].sum() == 6  # 2 sessions × (warm-up + 3 cycles)
    df = pd.read_parquet(tmp_path / "hybrid-1_cycle1.parquet")
    assert 700.0 < df["time_s"].iloc[-1] < 800.0  # the 765 s JE05-midtown cycle, time from its start
    for col in ("vehicle_speed_m_per_s", "hp_pressure_pa", "engine_speed_rad_per_s"):
        spec = SIGNALS[col]
        ok = df[col].dropna()
        assert ok.between(spec.lo, spec.hi).all(), col  # SI: a value in bar or rpm would fall outside
    assert df["hp_pressure_pa"].max() > 1.0e7  # > 100 bar: pascals, not bar
