"""Stage results keyed on the content of their inputs, cached on disk beside the ingest cache.

A stage's key hashes everything its result depends on: the SHA-256 of every file of the campaign folder,
the hhvalid sources and data (a code change is an input change) and the stage's options. A re-run whose
key is unchanged reads the result instead of recomputing it; a changed input (a dropped-in session, an
edited manifest) changes the key of every stage that reads it. File digests are memoised by (path, size,
mtime), so an unchanged campaign is not re-read to learn that it is unchanged.
"""

from __future__ import annotations

import hashlib
import json
import os
import pickle
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import hhvalid
from hhvalid.paths import atomic_write_bytes, atomic_write_text

#: bump when the layout of the cached objects changes
CACHE_FORMAT = 1
#: cached results kept per stage (the latest ones: switching back and forth between two states stays fast)
KEEP_PER_STAGE = 3


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def file_digests(folder: Path, memo_path: Path | None = None) -> dict[str, str]:
    """{file name: SHA-256} for every file in ``folder`` (recursively), memoised by (size, mtime)."""
    memo: dict[str, Any] = {}
    if memo_path is not None and memo_path.is_file():
        try:
            memo = json.loads(memo_path.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            memo = {}
    out: dict[str, str] = {}
    fresh: dict[str, Any] = {}
    for p in sorted(Path(folder).rglob("*")):
        if not p.is_file():
            continue
        rel = p.relative_to(folder).as_posix()
        st = p.stat()
        stamp = [st.st_size, st.st_mtime_ns]
        hit = memo.get(rel)
        digest = hit[2] if isinstance(hit, list) and hit[:2] == stamp else _sha256(p)
        out[rel] = digest
        fresh[rel] = [*stamp, digest]
    if memo_path is not None and fresh != memo:
        atomic_write_text(memo_path, json.dumps(fresh))
    return out


_CODE_DIGESTS: dict[bool, str] = {}


def code_digest(*, with_report: bool = True) -> str:
    """Digest of the installed hhvalid package (sources and data files), computed once per process.

    ``with_report=False`` leaves out ``hhvalid/report/``: the stages' results do not depend on how the
    report draws them, so a change of a page's layout re-renders the pages without recomputing stages.
    """
    if with_report not in _CODE_DIGESTS:
        h = hashlib.sha256(f"{hhvalid.__version__}:{CACHE_FORMAT}".encode())
        root = Path(hhvalid.__file__).parent
        for p in sorted(root.rglob("*")):
            rel = p.relative_to(root)
            if not p.is_file() or "__pycache__" in rel.parts or p.suffix in (".pyc", ".nbi", ".nbc"):
                continue
            if not with_report and rel.parts[0] == "report":
                continue
            h.update(rel.as_posix().encode())
            h.update(p.read_bytes())
        _CODE_DIGESTS[with_report] = h.hexdigest()
    return _CODE_DIGESTS[with_report]


def stage_key(stage: str, inputs: Mapping[str, Any]) -> str:
    blob = json.dumps({"stage": stage, "inputs": inputs}, sort_keys=True, default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:32]


class StageCache:
    """Pickled stage results under ``folder``; a result that cannot be pickled is simply not cached."""

    def __init__(self, folder: Path) -> None:
        self.folder = Path(folder)

    def _path(self, stage: str, key: str) -> Path:
        return self.folder / f"{stage}-{key}.pkl"

    def get(self, stage: str, key: str) -> tuple[bool, Any]:
        p = self._path(stage, key)
        if not p.is_file():
            return False, None
        try:
            with open(p, "rb") as f:
                return True, pickle.load(f)
        except Exception:  # a truncated or stale file is a miss, recomputed and replaced
            return False, None

    def put(self, stage: str, key: str, value: Any) -> None:
        try:
            data = pickle.dumps(value, protocol=pickle.HIGHEST_PROTOCOL)
        except Exception:  # e.g. a result holding a compiled function: recomputed next time
            return
        atomic_write_bytes(self._path(stage, key), data)
        self._prune(stage)

    def _prune(self, stage: str) -> None:
        old = sorted(self.folder.glob(f"{stage}-*.pkl"), key=lambda p: p.stat().st_mtime, reverse=True)
        for p in old[KEEP_PER_STAGE:]:
            try:
                os.unlink(p)
            except FileNotFoundError:
                pass
