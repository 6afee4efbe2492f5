import pytest

from hhvalid.pipeline import prepare_campaign


@pytest.fixture(scope="session")
def ingest_cache(tmp_path_factory):
    """One decoded-session cache for the prepared fixtures and the commands ($HHVALID_CACHE layout)."""
    # one folder for both test packages (validate and calibrate), so a campaign is decoded once
    path = tmp_path_factory.getbasetemp() / "hhvalid-ingest-cache"
    path.mkdir(exist_ok=True)
    return path


@pytest.fixture(scope="session")
def clean_prep(rig_clean, ingest_cache):
    """The clean rig campaign through the real ingest path: (PreparedCampaign, truth)."""
    folder, truth = rig_clean
    return prepare_campaign(folder, cache_dir=ingest_cache / folder.name), truth


@pytest.fixture
def shared_cache(ingest_cache, monkeypatch):
    """Commands (which find their cache through $HHVALID_CACHE) reuse the fixtures' decoded sessions."""
    monkeypatch.setenv("HHVALID_CACHE", str(ingest_cache))
    return ingest_cache
