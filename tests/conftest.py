"""Shared fixtures: small cached rig campaigns (hhvalid.rig.testing), built once per key."""

from __future__ import annotations

import pytest

from hhvalid.rig.testing import cached_campaign


@pytest.fixture(scope="session")
def rig_clean():
    """A clean campaign (baseline + hybrid, warm-up + 2 cycles, 50 Hz, BLF): (folder, truth)."""
    return cached_campaign()


@pytest.fixture(scope="session")
def rig_campaign():
    """Factory: ``rig_campaign(effects, seed=0, **synth_kw) -> (folder, truth)``, cached."""
    return cached_campaign
