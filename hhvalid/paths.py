"""Where derived files go. The pipeline never writes under ``raw_logs/``."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path


def reports_root(campaign_dir: str | Path, root: str | Path | None = None) -> Path:
    """``reports/`` beside ``raw_logs/`` (or ``root`` when given, or ``$HHVALID_REPORTS``).

    A campaign folder outside ``raw_logs/`` reports to ``./reports``, or to ``reports/`` beside the
    campaign folder when run from inside it (the cache and the reports may not be inside the campaign).
    """
    if root is not None:
        return Path(root)
    env = os.environ.get("HHVALID_REPORTS")
    if env:
        return Path(env)
    campaign_dir = Path(campaign_dir).resolve()
    if campaign_dir.parent.name == "raw_logs":
        return campaign_dir.parent.parent / "reports"
    cwd = Path.cwd().resolve()
    if cwd == campaign_dir or campaign_dir in cwd.parents:
        # run from inside the campaign folder (``hhvalid report .``): reports never go inside it
        return campaign_dir.parent / "reports"
    return cwd / "reports"


def campaign_reports_dir(campaign_dir: str | Path, root: str | Path | None = None) -> Path:
    return reports_root(campaign_dir, root) / Path(campaign_dir).resolve().name


def cache_dir(campaign_dir: str | Path, root: str | Path | None = None) -> Path:
    """Decoded-session cache (Parquet), outside the campaign folder."""
    env = os.environ.get("HHVALID_CACHE")
    if env:
        return Path(env) / Path(campaign_dir).resolve().name
    return reports_root(campaign_dir, root) / ".cache" / Path(campaign_dir).resolve().name


def _umask_mode() -> int:
    """The mode a plain ``open()`` would give a new file (mkstemp's 0600 would hide reports from others)."""
    try:  # Linux: read the umask without changing it (os.umask is process-wide, racy under threads)
        with open("/proc/self/status", encoding="ascii") as f:
            mask = next(int(ln.split()[1], 8) for ln in f if ln.startswith("Umask:"))
    except (OSError, StopIteration, ValueError):
        mask = os.umask(0o022)
        os.umask(mask)
    return 0o666 & ~mask


def atomic_write_text(path: Path, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` so that a killed run leaves the previous file intact."""
    atomic_write_bytes(path, text.encode("utf-8"))


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to a temporary file beside ``path``, then rename it over ``path``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.chmod(tmp, _umask_mode())
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


def assert_not_under_raw(path: Path) -> None:
    """Guard for writers: refuse any path inside a ``raw_logs`` folder."""
    if "raw_logs" in Path(path).resolve().parts:
        raise PermissionError(f"{path}: hhvalid never writes under raw_logs/")
