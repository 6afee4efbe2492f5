import pytest

from hhvalid.pipeline import prepare_campaign


@pytest.fixture(scope="session")
def clean_prep(rig_clean, tmp_path_factory):
    """The clean rig campaign through the real ingest path: (PreparedCampaign, truth)."""
    folder, truth = rig_clean
    return prepare_campaign(folder, cache_dir=tmp_path_factory.mktemp("val-cache")), truth
