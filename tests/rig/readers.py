"""Minimal readers for rig tests: the third-party libraries directly, not hhvalid.ingest."""

from __future__ import annotations

import csv
from functools import lru_cache
from pathlib import Path

import numpy as np


def mdf_channel(path: Path, name: str) -> tuple[np.ndarray, np.ndarray, str]:
    from asammdf import MDF

    with MDF(str(path)) as m:
        s = m.get(name)
        return np.asarray(s.timestamps, float), np.asarray(s.samples, float), str(s.unit)


def fuel_sheet(folder: Path) -> dict[tuple[str, int], dict[str, float]]:
    with (folder / "fuel_sheet.csv").open(newline="") as f:
        return {(r["session"], int(r["cycle"])): {"start_s": float(r["start_s"]), "end_s": float(r["end_s"]),
                                                    "dispensed_g": float(r["dispensed_g"])}
                for r in csv.DictReader(f)}


@lru_cache(maxsize=64)
def _decoded(log: Path, dbc: Path, message: str) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    import can
    import cantools

    db = cantools.database.load_file(str(dbc), frame_id_mask=0x03FFFF00)
    msg = db.get_message_by_name(message)
    reader = can.ASCReader(str(log), relative_timestamp=False) if log.suffix == ".asc" else can.BLFReader(str(log))
    t, rows = [], []
    for m in reader:
        if (m.arbitration_id & 0x03FFFF00) == (msg.frame_id & 0x03FFFF00):
            t.append(m.timestamp)
            rows.append(msg.decode(bytes(m.data), decode_choices=False))
    return np.asarray(t), {s.name: np.asarray([r[s.name] for r in rows], float) for s in msg.signals}


def can_signals(log: Path, dbc: Path, message: str, signal: str, epoch_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Decode one signal from a BLF/ASC log with python-can + cantools; time from the logger's start."""
    t, sig = _decoded(Path(log), Path(dbc), message)
    return t - epoch_s, sig[signal]


def session_epoch(truth: dict, sid: str) -> float:
    from datetime import datetime

    return datetime.fromisoformat(truth["sessions"][sid]["start_time_utc"]).timestamp()


def window_mean(t: np.ndarray, x: np.ndarray, a: float, b: float) -> float:
    sel = (t >= a) & (t <= b)
    return float(np.mean(x[sel]))


def integrate(t: np.ndarray, x: np.ndarray, a: float, b: float) -> float:
    sel = (t >= a) & (t <= b)
    return float(np.trapezoid(x[sel], t[sel]))
