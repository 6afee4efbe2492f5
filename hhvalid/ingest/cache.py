"""Parquet cache of decoded files, looked up by path + size + mtime (+ the decoding settings).

An entry is a folder ``<cache>/files/<key>/`` holding what the worker wrote (``logger.parquet`` or
``can.parquet`` and ``meta.json``, which records the file's SHA-256 for provenance). A changed file
(size or mtime), channel map, DBC or raster gives a new key, so a stale entry is never read.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

from hhvalid.ingest.worker import DEFAULT_TIMEOUT_S, run_in_worker
from hhvalid.paths import assert_not_under_raw

#: bump when the decoded layout changes, so old entries are not reused
CACHE_VERSION = 1


def _stat_key(path: Path) -> dict[str, Any]:
    st = path.stat()
    return {"path": str(path.resolve()), "size": st.st_size, "mtime_ns": st.st_mtime_ns}


def entry_key(job: dict[str, Any]) -> str:
    spec = {k: v for k, v in job.items() if k not in ("out_dir",)}
    spec["file"] = _stat_key(Path(job["path"]))
    if job.get("dbc"):
        spec["dbc_file"] = _stat_key(Path(job["dbc"]))
    spec["version"] = CACHE_VERSION
    return hashlib.sha256(json.dumps(spec, sort_keys=True, default=str).encode()).hexdigest()[:24]


def check_cache_dir(cache_root: Path, campaign_dir: Path) -> None:
    """The cache lives outside the campaign folder and outside raw_logs/."""
    assert_not_under_raw(cache_root)
    c, r = cache_root.resolve(), campaign_dir.resolve()
    if c == r or r in c.parents:
        raise PermissionError(f"{cache_root}: the cache may not be inside the campaign folder {campaign_dir}")


def cached_read(job: dict[str, Any], cache_root: Path, timeout_s: float = DEFAULT_TIMEOUT_S
                ) -> tuple[dict[str, Any], Path, bool]:
    """Return (meta, entry folder, from_cache); decode in a worker when the entry is missing."""
    key = entry_key(job)
    entry = cache_root / "files" / key
    meta_path = entry / "meta.json"
    if meta_path.is_file():
        return json.loads(meta_path.read_text(encoding="utf-8")), entry, True
    job = dict(job, out_dir=str(entry))
    meta = run_in_worker(job, cache_root / "tmp" / f"{key}.result.json", timeout_s)
    return meta, entry, False
