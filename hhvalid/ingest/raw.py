"""One source channel on its own timebase, its conversion to SI, and its resampling to the raster.

The raster is explicit: ``t_k = k · raster_s`` in logger time (seconds since the logger file start).
Held signals (gear, switches; ``hhvalid.signals`` ``held=True``) use a zero-order hold of the last sample
at or before ``t_k``; physical signals are interpolated linearly. Channels are never merged on the union
of their timestamps.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from hhvalid import units as u
from hhvalid.errors import ChannelError
from hhvalid.ingest import flags as fl
from hhvalid.signals import SIGNALS

#: more than this fraction of out-of-range samples means a wrong unit, not a few bad samples
WRONG_UNIT_FRACTION = 0.5


@dataclass
class RawChannel:
    """Samples of one canonical signal as read (converted to SI), with per-sample masks."""

    signal: str
    t_s: np.ndarray
    values: np.ndarray
    source_name: str
    unit: str
    masks: dict[str, np.ndarray] = field(default_factory=dict)


def resolve_unit(signal: str, file_unit: str | None, stated_unit: str | None, *, file: str,
                 source_name: str) -> str:
    """The unit to convert from: the file's, the manifest's, and a clear error when they disagree."""
    f = u.normalise_unit(file_unit)
    s = u.normalise_unit(stated_unit) if stated_unit is not None else None
    if s is not None and f and f != s and u.dimension_of(f) is not None:
        raise ChannelError(f"unit mismatch for {source_name!r}: the file says {file_unit!r}, the manifest "
                           f"states {stated_unit!r}", file=file, field=f"channels.{signal}.unit",
                           hint="correct the unit in the manifest (or remove it to use the file's)")
    return stated_unit if stated_unit is not None else (file_unit or "")


def to_si_checked(signal: str, values: np.ndarray, unit: str, *, file: str, source_name: str,
                  reference_torque_nm: float | None = None) -> np.ndarray:
    """Convert to SI through :func:`hhvalid.units.to_si`; refuse a unit that puts most values off range."""
    spec = SIGNALS[signal]
    where = f"channels.{signal}"
    if signal == "engine_torque_nm" and u.dimension_of(unit) == u.FRACTION:
        # J1939 percent torque → N·m via the engine reference torque (SPN 544)
        if reference_torque_nm is None:
            raise ChannelError("engine torque is logged in percent but no reference torque is known",
                               file=file, field=where, hint="set engine.reference_torque_nm in the vehicle")
        si = u.to_si(values, unit, u.FRACTION, where=where) * reference_torque_nm
    else:
        try:
            si = u.to_si(values, unit, spec.dimension, where=where)
        except ChannelError as exc:
            raise ChannelError(f"{source_name!r}: {exc.message}", file=file, field=where, hint=exc.hint) from None
    finite = np.isfinite(si)
    if finite.sum() >= 10:
        bad = fl.out_of_range(si, spec.lo, spec.hi)
        if bad.sum() > WRONG_UNIT_FRACTION * finite.sum():
            med = float(np.nanmedian(values))
            raise ChannelError(
                f"{source_name!r} in {unit or 'no unit'!r} gives {bad.sum() / finite.sum():.0%} of samples outside "
                f"the plausible range {spec.lo:g}..{spec.hi:g} (SI) of {signal} (median raw value {med:g})",
                file=file, field=f"{where}.unit", hint="the stated unit is probably wrong (e.g. psi logged, bar stated)")
    return si


def raw_masks(ch: RawChannel, raster_s: float, *, check_stale: bool) -> None:
    """Fill ``ch.masks`` with the per-sample flags that depend only on the raw samples."""
    spec = SIGNALS[ch.signal]
    t, v = ch.t_s, ch.values
    ch.masks.setdefault("duplicate_time", fl.duplicate_time(t))
    ch.masks.setdefault("non_monotonic", fl.non_monotonic(t))
    ch.masks["nan"] = ~np.isfinite(v) & ~ch.masks.get("not_available", np.zeros(v.size, dtype=bool))
    ch.masks["out_of_range"] = fl.out_of_range(v, spec.lo, spec.hi)
    if check_stale and not spec.held:
        ch.masks["stale"] = fl.stale(v, t)


def monotone_subset(t_s: np.ndarray) -> np.ndarray:
    """Index of the samples that keep time strictly increasing (the ones resampling can use)."""
    if t_s.size < 2:
        return np.arange(t_s.size)
    prev_max = np.r_[-np.inf, np.maximum.accumulate(t_s)[:-1]]
    return np.flatnonzero(t_s > prev_max)


def resample(ch: RawChannel, t_grid: np.ndarray, raster_s: float) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Values and flag masks of ``ch`` on ``t_grid`` (held → zero-order hold, physical → linear)."""
    held = SIGNALS[ch.signal].held
    keep = monotone_subset(ch.t_s)
    t, v = ch.t_s[keep], ch.values[keep]
    out = np.full(t_grid.size, np.nan)
    if t.size:
        if held:
            i = np.searchsorted(t, t_grid, "right") - 1
            ok = i >= 0
            out[ok] = v[i[ok]]
        elif t.size == 1:
            out[np.abs(t_grid - t[0]) <= raster_s / 2] = v[0]
        else:
            out = np.interp(t_grid, t, v, left=np.nan, right=np.nan)
    step = fl.nominal_step_s(t)
    min_gap = max(fl.GAP_FACTOR * step, raster_s) if np.isfinite(step) else raster_s
    masks: dict[str, np.ndarray] = {"gap": fl.gap_on_raster(t, t_grid, min_gap)}
    for reason, m in ch.masks.items():
        if reason in ("duplicate_time", "non_monotonic"):
            # these samples were left out of the interpolation; mark where they sat in time
            masks[reason] = fl.raster_flags(np.sort(ch.t_s), m[np.argsort(ch.t_s, kind="stable")], t_grid, raster_s)
        else:
            masks[reason] = fl.raster_flags(t, m[keep], t_grid, raster_s)
    masks["nan"] = masks.get("nan", np.zeros(t_grid.size, bool)) | (~np.isfinite(out) & ~masks["gap"]
                                                                    & ~masks.get("not_available", False))
    return out, masks


def grid(t_end_s: float, raster_s: float) -> np.ndarray:
    """The raster ``0, raster_s, …`` up to ``t_end_s`` (built from integers so it does not drift)."""
    n = int(np.floor(t_end_s / raster_s + 1e-9)) + 1
    return np.arange(max(n, 0)) * raster_s
