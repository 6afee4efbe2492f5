"""Shared fixtures: small cached rig campaigns (hhvalid.rig.testing), built once per key."""

from __future__ import annotations

import pytest

from hhvalid.pipeline import prepare_campaign
from hhvalid.rig.testing import cached_campaign


@pytest.fixture(scope="session")
def rig_clean():
    """A clean campaign (baseline + hybrid, warm-up + 2 cycles, 50 Hz, BLF): (folder, truth)."""
    return cached_campaign()


@pytest.fixture(scope="session")
def rig_campaign():
    """Factory: ``rig_campaign(effects, seed=0, **synth_kw) -> (folder, truth)``, cached."""
    return cached_campaign


@pytest.fixture(scope="session")
def ingest_cache(tmp_path_factory):
    """One decoded-session cache for the prepared fixtures and the commands ($HHVALID_CACHE layout)."""
    # one folder for every test package, so a campaign is decoded once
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
