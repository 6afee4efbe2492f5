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
from hhvalid.ingest.kernels import channel_flags
from hhvalid.signals import SIGNALS

#: more than this fraction of out-of-range samples means a wrong unit, not a few bad samples
WRONG_UNIT_FRACTION = 0.5


@dataclass
class RawChannel:
    """Samples of one canonical signal as read, with per-sample masks.

    ``values`` stay in the source unit and dtype (a 5 kHz float32 channel is not copied); SI is
    ``values · factor + offset``, applied to the few resampled points (and to the plausibility limits,
    mapped the other way), never to 10⁷ raw samples.
    """

    signal: str
    t_s: np.ndarray
    values: np.ndarray
    source_name: str
    unit: str
    masks: dict[str, np.ndarray] = field(default_factory=dict)
    factor: float = 1.0
    offset: float = 0.0

    def limits_in_source_unit(self) -> tuple[float, float]:
        spec = SIGNALS[self.signal]
        lo, hi = (spec.lo - self.offset) / self.factor, (spec.hi - self.offset) / self.factor
        return (lo, hi) if lo <= hi else (hi, lo)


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


def si_conversion(signal: str, unit: str, *, file: str, source_name: str,
                  reference_torque_nm: float | None = None) -> tuple[float, float]:
    """(factor, offset) with ``si = value · factor + offset``, obtained through :func:`hhvalid.units.to_si`."""
    spec = SIGNALS[signal]
    where = f"channels.{signal}"
    probe = np.array([0.0, 1.0])
    if signal == "engine_torque_nm" and u.dimension_of(unit) == u.FRACTION:
        # J1939 percent torque → N·m via the engine reference torque (SPN 544)
        if reference_torque_nm is None:
            raise ChannelError("engine torque is logged in percent but no reference torque is known",
                               file=file, field=where, hint="set engine.reference_torque_nm in the vehicle")
        si = u.to_si(probe, unit, u.FRACTION, where=where) * reference_torque_nm
    else:
        try:
            si = u.to_si(probe, unit, spec.dimension, where=where)
        except ChannelError as exc:
            raise ChannelError(f"{source_name!r}: {exc.message}", file=file, field=where, hint=exc.hint) from None
    return float(si[1] - si[0]), float(si[0])


def check_plausible(ch: RawChannel, *, file: str) -> None:
    """Refuse a unit that puts most samples outside the signal's plausibility range (psi logged, bar stated)."""
    v = ch.values[:: max(1, ch.values.size // 20_000)]      # a spread sample is enough to judge the unit
    finite = np.isfinite(v)
    if finite.sum() < 10:
        return
    lo, hi = ch.limits_in_source_unit()
    bad = fl.out_of_range(v, lo, hi)
    if bad.sum() > WRONG_UNIT_FRACTION * finite.sum():
        spec = SIGNALS[ch.signal]
        med = float(np.nanmedian(v))
        raise ChannelError(
            f"{ch.source_name!r} in {ch.unit or 'no unit'!r} gives {bad.sum() / finite.sum():.0%} of samples outside "
            f"the plausible range {spec.lo:g}..{spec.hi:g} (SI) of {ch.signal} (median raw value {med:g})",
            file=file, field=f"channels.{ch.signal}.unit",
            hint="the stated unit is probably wrong (e.g. psi logged, bar stated)")


@dataclass
class TimeBase:
    """What depends only on a channel's timestamps, computed once per timebase (channels of one MDF
    group share theirs): is time strictly increasing, which samples break it, the nominal step."""

    increasing: bool
    duplicate: np.ndarray | None
    non_monotonic: np.ndarray | None
    keep: slice | np.ndarray
    step_s: float
    # id(grid) → (grid, searchsorted(t, grid, "right")); the grid is kept so its id cannot be reused
    right: dict[int, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)


_TIMEBASES: dict[int, tuple[np.ndarray, TimeBase]] = {}


def timebase(t_s: np.ndarray) -> TimeBase:
    hit = _TIMEBASES.get(id(t_s))
    if hit is not None and hit[0] is t_s:
        return hit[1]
    d = np.diff(t_s)
    increasing = bool((d > 0).all())
    if increasing:
        tb = TimeBase(True, None, None, slice(None), _median_step(d))
    else:
        tb = TimeBase(False, fl.duplicate_time(t_s), fl.non_monotonic(t_s), monotone_subset(t_s),
                      _median_step(d[d > 0]))
    _TIMEBASES[id(t_s)] = (t_s, tb)
    return tb


def clear_timebases() -> None:
    _TIMEBASES.clear()


def _median_step(d: np.ndarray) -> float:
    if d.size == 0:
        return float("nan")
    # a median over ≤ 200 000 evenly spread steps: the nominal period without sorting 10⁷ values
    return float(np.median(d[:: max(1, d.size // 200_000)]))


def raw_masks(ch: RawChannel, raster_s: float, *, check_stale: bool) -> None:
    """Fill ``ch.masks`` with the per-sample flags that depend only on the raw samples."""
    spec = SIGNALS[ch.signal]
    t, v = ch.t_s, ch.values
    tb = timebase(t)
    if not tb.increasing:
        assert tb.duplicate is not None and tb.non_monotonic is not None
        ch.masks.setdefault("duplicate_time", tb.duplicate)
        ch.masks.setdefault("non_monotonic", tb.non_monotonic)
    na = ch.masks.get("not_available")
    ch.masks["nan"] = ~np.isfinite(v) if na is None else ~np.isfinite(v) & ~na
    ch.masks["out_of_range"] = fl.out_of_range(v, *ch.limits_in_source_unit())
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
    tb = timebase(ch.t_s)
    keep = tb.keep
    t, v = ch.t_s[keep], ch.values[keep]
    hit = tb.right.get(id(t_grid)) if tb.increasing else None
    if hit is not None and hit[0] is t_grid:
        right = hit[1]
    else:
        right = np.searchsorted(t, t_grid, "right")
        if tb.increasing:   # one binary search per timebase and raster, shared by its channels
            tb.right[id(t_grid)] = (t_grid, right)
    out = np.full(t_grid.size, np.nan)
    if t.size:
        if held:
            i = right - 1
            ok = i >= 0
            out[ok] = v[i[ok]]
        elif t.size == 1:
            out[np.abs(t_grid - t[0]) <= raster_s / 2] = v[0]
        else:
            out = _interp(t_grid, t, v, right)
    out = out * ch.factor + ch.offset
    step = tb.step_s
    min_gap = max(fl.GAP_FACTOR * step, raster_s) if np.isfinite(step) else raster_s
    masks: dict[str, np.ndarray] = {"gap": fl.gap_on_raster(t, t_grid, min_gap, right)}
    for reason, m in ch.masks.items():
        if not m.any():
            continue
        if reason in ("duplicate_time", "non_monotonic"):
            # these samples were left out of the interpolation; mark where they sat in time
            masks[reason] = fl.raster_flags(np.sort(ch.t_s), m[np.argsort(ch.t_s, kind="stable")], t_grid, raster_s)
        else:
            masks[reason] = fl.raster_flags(t, m[keep], t_grid, raster_s)
    masks["nan"] = masks.get("nan", np.zeros(t_grid.size, bool)) | (~np.isfinite(out) & ~masks["gap"]
                                                                    & ~masks.get("not_available", False))
    return out, masks


def resample_fast(ch: RawChannel, t_grid: np.ndarray, raster_s: float, *, check_stale: bool
                  ) -> tuple[np.ndarray, dict[str, np.ndarray], dict[str, int]]:
    """:func:`raw_masks` + :func:`resample` in one compiled pass, for channels with increasing time.

    Thread-safe for distinct channels (the compiled pass releases the GIL)."""

    lo, hi = ch.limits_in_source_unit()
    stale_on = check_stale and not SIGNALS[ch.signal].held
    f_nan, f_oor, f_stale, n_nan, n_oor, n_stale = channel_flags(
        ch.t_s, ch.values, lo, hi, fl.STALE_S, raster_s, t_grid.size, stale_on)
    ch = RawChannel(ch.signal, ch.t_s, ch.values, ch.source_name, ch.unit, {}, ch.factor, ch.offset)
    out, masks = resample(ch, t_grid, raster_s)
    masks["nan"] = masks["nan"] | f_nan
    masks["out_of_range"] = f_oor
    masks["stale"] = f_stale
    counts = {r: int(c) for r, c in (("nan", n_nan), ("out_of_range", n_oor), ("stale", n_stale)) if c}
    return out, masks, counts


def _interp(x: np.ndarray, xp: np.ndarray, fp: np.ndarray, right: np.ndarray) -> np.ndarray:
    """Linear interpolation gathering only the bracketing samples (np.interp would copy ``fp`` to float64);
    NaN outside ``xp``. ``right`` is ``searchsorted(xp, x, "right")``."""
    n = xp.size
    i1 = np.clip(right, 1, n - 1)
    i0 = i1 - 1
    x0, x1 = xp[i0], xp[i1]
    y0, y1 = fp[i0].astype(float), fp[i1].astype(float)
    w = (x - x0) / (x1 - x0)
    out = y0 + w * (y1 - y0)
    out[(x < xp[0]) | (x > xp[-1])] = np.nan
    return out


def grid(t_end_s: float, raster_s: float) -> np.ndarray:
    """The raster ``0, raster_s, …`` up to ``t_end_s`` (built from integers so it does not drift)."""
    n = int(np.floor(t_end_s / raster_s + 1e-9)) + 1
    return np.arange(max(n, 0)) * raster_s
