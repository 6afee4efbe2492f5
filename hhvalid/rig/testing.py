"""Cached rig campaigns for tests: each distinct campaign is built once and reused.

``cached_campaign(effects, seed, **kw)`` keys a campaign by its arguments *and* by a hash of the
sources that make it (``hhvalid/rig``, ``hhvalid/model``, the built-in data), so a code change
rebuilds. It builds in a temporary folder beside the cache entry and renames it into place (:func:`build_once`), so
parallel test workers (pytest-xdist) never see a half-written campaign: the first rename wins and
the others discard their copy.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import tempfile
from collections.abc import Callable
from functools import lru_cache
from pathlib import Path
from typing import Any

import hhvalid
from hhvalid.rig.campaign import synth_campaign

#: small, fast test campaigns: coarse plant step, ≤ 100 Hz logging, 2 cycles after the warm-up
TEST_DEFAULTS: dict[str, Any] = {"rate_hz": 50, "step_s": 0.005, "cycles": 2}


def cache_root() -> Path:
    env = os.environ.get("HHVALID_TEST_CACHE")
    return Path(env) if env else Path.home() / ".cache" / "hhvalid-tests"


#: what makes no campaign: the discovery allowances and the data's documentation (sources, licences), so
#: their edits keep the cached campaigns
NOT_CAMPAIGN_SOURCES = ("data/model_form_allowance.toml",)


def _makes_campaigns(rel: str) -> bool:
    return rel not in NOT_CAMPAIGN_SOURCES and not rel.endswith(".md") and not rel.startswith("data/licences/")


@lru_cache(maxsize=1)
def source_hash() -> str:
    """SHA-256 over what makes a campaign: the rig's and the model's sources and the built-in data they read
    (cycles, vehicles, engine maps)."""
    root = Path(hhvalid.__file__).parent
    h = hashlib.sha256()
    for sub, pattern in (("rig", "*.py"), ("model", "*.py"), ("data", "*"), (".", "cycles.py"),
                         (".", "vehicle.py")):
        for p in sorted((root / sub).rglob(pattern) if sub != "." else (root / pattern,)):
            rel = p.relative_to(root).as_posix()
            if p.is_file() and "__pycache__" not in p.parts and _makes_campaigns(rel):
                h.update(rel.encode())
                h.update(p.read_bytes())
    return h.hexdigest()


def campaign_key(effects: dict[str, dict] | None, seed: int, kw: dict[str, Any]) -> str:
    spec = {"effects": effects or {}, "seed": seed, "kw": kw, "src": source_hash()}
    return hashlib.sha256(json.dumps(spec, sort_keys=True, default=str).encode()).hexdigest()[:20]


def build_once(final: Path, marker: str, build: Callable[[Path], object]) -> Path:
    """``final``, built by ``build(tmp)`` in a temporary folder beside it unless ``final/marker`` exists.

    The folder is renamed into place only once complete, so parallel workers never see half of it: the
    first rename wins and the others discard their copy.
    """
    if not (final / marker).is_file():
        final.parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=f".{final.name}.", dir=final.parent))
        try:
            build(tmp)
            try:
                os.rename(tmp, final)
            except OSError:
                if not (final / marker).is_file():
                    raise
        finally:
            if tmp.exists():
                shutil.rmtree(tmp, ignore_errors=True)
    return final


def cached_campaign(effects: dict[str, dict] | None = None, seed: int = 0, **kw: Any) -> tuple[Path, dict]:
    """(campaign folder, truth dict) of a rig campaign, built on first use and cached.

    ``kw`` are :func:`hhvalid.rig.synth_campaign` arguments; unset ones take :data:`TEST_DEFAULTS`.
    """

    args = {**TEST_DEFAULTS, **kw}
    key = campaign_key(effects, seed, args)
    name = f"rig-{key[:12]}"
    final = build_once(cache_root() / "rig" / key, "truth.json", lambda tmp: synth_campaign(
        tmp / name, seed=seed, effects=effects, truth_path=tmp / "truth.json", **args))
    truth = json.loads((final / "truth.json").read_text(encoding="utf-8"))
    return final / name, truth
