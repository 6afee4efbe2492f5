"""Compile the model while the campaign is ingested: the first report on a fresh install.

numba compiles the model core and the cooling fit the first time they run and caches the machine code on
disk (``cache=True``; hhvalid keys the cache folder on its sources). On a fresh install that compilation
is most of the first report's time and it runs on one core, after ingest. :func:`compile_in_background`
starts a second Python process that runs the same functions on a short trace of the same types, so
their cache is written while the report's own process decodes the logs; the report joins it before
``validate``, whose first call then loads the cached code. With the cache already warm nothing starts.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from hhvalid.cycles import load_cycle
from hhvalid.model.simulate import simulate
from hhvalid.validate.cooling import gas_temperature_k
from hhvalid.vehicle import load_vehicle

#: the jitted entry points the validate stage reaches (module stem and function, as numba names them)
ENTRY_POINTS = ("core.run_core", "cooling._reconstruct")


def numba_cache_folder() -> Path | None:
    folder = os.environ.get("NUMBA_CACHE_DIR")
    return Path(folder) if folder else None


def compile_needed() -> bool:
    """True when an entry point has no cached machine code yet (a fresh install or changed sources)."""
    folder = numba_cache_folder()
    if folder is None or not folder.is_dir():
        return folder is not None
    names = {p.name for p in folder.rglob("*.nbi")}
    return not all(any(n.startswith(e + "-") for n in names) for e in ENTRY_POINTS)


class Warmup:
    """A running compile process; :meth:`join` waits for it (its failure only costs the overlap)."""

    def __init__(self, proc: subprocess.Popen[bytes] | None) -> None:
        self.proc = proc

    def join(self, timeout_s: float = 600.0) -> bool:
        if self.proc is None:
            return False
        try:
            return self.proc.wait(timeout=timeout_s) == 0
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
            return False


def compile_in_background() -> Warmup | None:
    """Start compiling in a second process when the cache is cold; None when there is nothing to do."""
    if not compile_needed():
        return None
    try:
        proc = subprocess.Popen([sys.executable, "-m", "hhvalid.report.warmup"], stdin=subprocess.DEVNULL,
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=dict(os.environ))
    except OSError:
        return None
    return Warmup(proc)


def compile_model() -> None:
    """Run the model core and the cooling fit once on a short trace: numba compiles and caches them."""
    import numpy as np


    veh = load_vehicle("paper-truck")
    cyc = load_cycle("je05-midtown")
    t = np.asarray(cyc.time_s, float)[:120]
    v = np.asarray(cyc.speed_m_per_s, float)[:120]
    simulate(veh, t, v)
    tt = np.arange(0.0, 20.0, 1.0)
    gas_temperature_k(tt, np.linspace(300e5, 298e5, tt.size), 600.0, 303.15, 200e5, 303.15)


if __name__ == "__main__":
    compile_model()
