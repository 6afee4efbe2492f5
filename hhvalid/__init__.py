"""hhvalid: rolling-road test logs of a parallel hydraulic hybrid light truck turned into validated answers."""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

__version__ = "0.1.0"


def _source_digest() -> str:
    """Digest of the package's Python sources.

    numba's on-disk cache is keyed on the file that holds the compiled function only; a jitted core
    that inlines helpers from other modules would silently keep running the old helpers after an edit
    or an upgrade. Keying the cache folder on every source file that uses numba makes any change to
    compiled code recompile (a function numba inlines is itself compiled, so its file names numba; the
    unit factors compiled functions freeze as constants are in units.py), while an edit to the report or
    to discovery keeps the compiled model.
    """
    h = hashlib.sha256(__version__.encode())
    root = Path(__file__).parent
    for p in sorted(root.rglob("*.py")):
        text = p.read_bytes()
        if b"numba" in text or p.name == "units.py":
            h.update(str(p.relative_to(root)).encode())
            h.update(text)
    return h.hexdigest()[:16]


def _configure_numba_cache() -> None:
    if "NUMBA_CACHE_DIR" in os.environ:
        return  # the user's choice wins
    base = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "hhvalid" / "numba"
    try:
        folder = base / _source_digest()
        folder.mkdir(parents=True, exist_ok=True)
    except OSError:
        return  # read-only home: numba falls back to __pycache__
    os.environ["NUMBA_CACHE_DIR"] = str(folder)


_configure_numba_cache()
