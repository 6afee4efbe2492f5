"""Fixtures for the ingest tests: a small campaign in the real formats, built once per test session."""

from __future__ import annotations

import hashlib
import shutil
from pathlib import Path

import pytest

import minicampaign as mc


def tree_digest(folder: Path) -> dict[str, str]:
    """SHA-256 of every file under ``folder`` (raw files must be byte-identical after any run)."""
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.fixture(scope="session")
def mini_campaign(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, mc.Truth]:
    """Two sessions (baseline, hybrid), warm-up + 2 cycles each, CAN clock 0.37 s late, CAN fuel gain 1.06."""
    root = tmp_path_factory.mktemp("mini") / "raw_logs" / "mini"
    truth = mc.build(root, can_offset_s=0.37, can_fuel_gain=1.06)
    return root, truth


@pytest.fixture
def campaign_copy(mini_campaign: tuple[Path, mc.Truth], tmp_path: Path) -> Path:
    """A private copy of the mini campaign a test may break."""
    dst = tmp_path / "raw_logs" / "mini"
    shutil.copytree(mini_campaign[0], dst)
    return dst
