"""Driveline state from J1939 signals as trucks send them: engaged gear, shifts, clutch, PTO position.

Pure functions over arrays (SI, NaN = unknown); a base module, it imports nothing above numpy.

- An AMT's ETC2 *current gear* (SPN 523) reads 0 (neutral) through every shift: 3 → 0 → 2 is one
  downshift timed at the neutral onset, 2 → 0 → 3 one upshift. :func:`engaged_gear` bridges such
  neutral phases by holding the last engaged gear; :func:`shift_events` finds the shifts.
- A J1939 state that is "not available" on every sample (SPN 598 clutch switch on many trucks) is not
  a signal at all; :func:`usable_bool` says so (None) instead of reading NaN as 0. Partly-NA samples are
  masked, never filled.
- Without a usable clutch switch the clutch state follows from slip: engine speed against the gearbox
  input speed implied by the roller speed and the engaged gear (:func:`clutch_engaged_from_slip`).
- The PTO position shows in the logs: a PTO on the gearbox input turns with the engine (a constant
  PM/engine speed ratio whatever the gear), one on the output with the propshaft (a constant
  PM/output speed ratio) (:func:`pto_position_from_speeds`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal, cast

import numpy as np

#: no AMT shift holds neutral longer than this [s] (torque interruption 0.3-1.5 s; a slow
#: double-declutch downshift under 2.5 s); a longer neutral is a stop or a coast in neutral, not a shift
MAX_SHIFT_NEUTRAL_S = 3.0
#: the vehicle stands below this roller speed [m/s] (as the discovery traces' standstill: 0.3 km/h)
STANDSTILL_M_PER_S = 0.1
#: clutch engaged when |ω_e − ω_in| / max(ω_e, ω_in) is below this. Budget of a *locked* clutch's apparent
#: slip: dynamic rolling radius against the roller ±3 %, tyre slip on the roller ≤ 2 % at launch torque,
#: CAN engine speed latency (100 ms broadcast) and the logger/CAN clock residual during a shift's speed
#: change up to ~5 %: ~10 % worst case; 0.15 keeps a margin and still calls a launch slipping until its
#: last sixth
SLIP_THRESHOLD = 0.15
#: below this gearbox-input speed [rad/s] (~95 rpm) with the engine turning the clutch must be open
MIN_INPUT_SPEED_RAD_PER_S = 10.0
#: below this engine speed [rad/s] (~190 rpm, under any cranking speed) the engine is off: slip is moot
MIN_ENGINE_SPEED_RAD_PER_S = 20.0
#: PTO position: samples with the PM shaft and the output both turning faster than this [rad/s]
PTO_MIN_SPEED_RAD_PER_S = 5.0
#: a fixed gear mesh gives a constant speed ratio: its median relative deviation stays within speed
#: sensor noise and the raster's interpolation (~1-2 %) plus shift transients; 5 % accepts a position
PTO_FIT_RESIDUAL = 0.05
#: and the other position must fit at least this many times worse (with gear changes it is ~0.2-0.5)
PTO_RESIDUAL_RATIO = 3.0
#: fewer such samples than this and the position is not judged
PTO_MIN_SAMPLES = 50


def _rounded(gear: Any) -> np.ndarray:
    g = np.asarray(gear, dtype=float)
    return np.where(np.isfinite(g), np.rint(g), np.nan)


def _neutral_runs(g: np.ndarray) -> list[tuple[int, int, int, int]]:
    """(first, end, i_before, i_after) of each run of neutral/NaN samples lying between two engaged
    samples and holding at least one neutral (``end`` exclusive; ``i_*`` the engaged samples around it)."""
    engaged = np.flatnonzero(np.isfinite(g) & (g != 0))
    out = []
    for a, b in zip(engaged[:-1], engaged[1:]):
        if b - a > 1 and np.any(g[a + 1:b] == 0):
            out.append((int(a + 1), int(b), int(a), int(b)))
    return out


def _is_shift_bridge(first: int, end: int, time_s: np.ndarray | None, speed: np.ndarray | None,
                     max_neutral_s: float) -> bool:
    """A neutral run is a shift (to be bridged) unless it lasts too long or the vehicle stands in it."""
    if time_s is not None and time_s[end] - time_s[first] > max_neutral_s:
        return False
    if speed is not None:
        v = speed[first:end]
        if np.any(np.isfinite(v) & (v < STANDSTILL_M_PER_S)):
            return False
    return True


def engaged_gear(gear: Any, time_s: Any = None, speed_m_per_s: Any = None, *,
                 max_neutral_s: float = MAX_SHIFT_NEUTRAL_S) -> np.ndarray:
    """The engaged gear: neutral (0) between two engaged gears bridged by the last engaged gear.

    ``gear``: the logged current gear (0 = neutral, −1 reverse, NaN unknown). With ``time_s`` a neutral
    longer than ``max_neutral_s`` is not bridged; with ``speed_m_per_s`` neither is one the vehicle
    stands in (a stop). NaN samples stay NaN; leading and trailing neutral stays 0.
    """
    g = _rounded(gear)
    t = None if time_s is None else np.asarray(time_s, float)
    v = None if speed_m_per_s is None else np.asarray(speed_m_per_s, float)
    out = g.copy()
    for first, end, i_before, _ in _neutral_runs(g):
        if _is_shift_bridge(first, end, t, v, max_neutral_s):
            seg = out[first:end]
            seg[seg == 0] = g[i_before]
    return out


@dataclass(frozen=True)
class ShiftEvents:
    """Shifts between forward gears: onset sample, onset time, gear before and after."""

    downshift_index: np.ndarray
    downshift_s: np.ndarray
    downshift_gears: np.ndarray   # (n, 2): before, after
    upshift_index: np.ndarray
    upshift_s: np.ndarray
    upshift_gears: np.ndarray

    @property
    def n_downshifts(self) -> int:
        return int(self.downshift_index.size)

    @property
    def n_upshifts(self) -> int:
        return int(self.upshift_index.size)


def shift_events(time_s: Any, gear: Any, speed_m_per_s: Any = None, *,
                 max_neutral_s: float = MAX_SHIFT_NEUTRAL_S) -> ShiftEvents:
    """Downshifts and upshifts of the logged current gear, neutral phases bridged.

    A downshift is an engaged gear after below the engaged gear before, timed at the neutral onset
    (3 → 0 → 2), or at the first sample of the new gear for a direct change (3 → 2, or across unknown
    samples). A neutral the vehicle stands in (``speed_m_per_s`` given) or longer than ``max_neutral_s``
    is a stop or a coast, not a shift; with ``speed_m_per_s`` a change at standstill (a gear preselected
    for the launch) is not a shift either. Only changes between forward gears (≥ 1) count.
    """
    t = np.asarray(time_s, float)
    g = _rounded(gear)
    if t.shape != g.shape:
        raise ValueError(f"time_s and gear differ in length ({t.size} and {g.size})")
    v = None if speed_m_per_s is None else np.asarray(speed_m_per_s, float)
    bridged = {first: (i_b, i_a) for first, end, i_b, i_a in _neutral_runs(g)
               if _is_shift_bridge(first, end, t, v, max_neutral_s)}
    neutral_after = {i_b for first, end, i_b, i_a in _neutral_runs(g)}
    onsets: list[int] = []
    pairs: list[tuple[float, float]] = []
    engaged = np.flatnonzero(np.isfinite(g) & (g != 0))
    for a, b in zip(engaged[:-1], engaged[1:]):
        if g[a] == g[b] or g[a] < 1 or g[b] < 1:
            continue
        if a + 1 in bridged:
            onset = int(a + 1)
        elif a in neutral_after:
            continue          # a stop or a long neutral between them: not a shift
        else:
            onset = int(b)       # direct change, or across unknown samples: the first sample of the new gear
            if v is not None and np.isfinite(v[onset]) and v[onset] < STANDSTILL_M_PER_S:
                continue
        onsets.append(onset)
        pairs.append((float(g[a]), float(g[b])))
    idx = np.asarray(onsets, dtype=int)
    gears = np.asarray(pairs, dtype=float).reshape(-1, 2)
    down = gears[:, 1] < gears[:, 0]
    return ShiftEvents(idx[down], t[idx[down]], gears[down], idx[~down], t[idx[~down]], gears[~down])


def usable_bool(column: Any, invalid: Any = None) -> np.ma.MaskedArray | None:
    """A J1939 on/off state as a masked boolean array, or None when no sample is known.

    NaN ("not available"), values other than 0/1 (J1939 "error" = 2) and samples where ``invalid`` is
    true are masked, never read as 0: ``.filled(x)`` makes the caller choose what an unknown sample means.
    """
    x = np.asarray(column, dtype=float)
    r = np.rint(x)
    known = np.isfinite(x) & ((r == 0) | (r == 1))
    if invalid is not None:
        known &= ~np.asarray(invalid, dtype=bool)
    if not known.any():
        return None
    return np.ma.MaskedArray(np.where(known, r == 1, False), mask=~known)


def gearbox_input_speed_rad_per_s(speed_m_per_s: Any, gear: Any, gear_ratios: Any, final_drive_ratio: float,
                                  wheel_radius_m: float) -> np.ndarray:
    """Gearbox input speed implied by the roller speed in the engaged gear: v / r · i_fd · i_gear.

    NaN where no forward gear is engaged (neutral, reverse, unknown) or above the top gear.
    """
    v = np.asarray(speed_m_per_s, float)
    g = _rounded(gear)
    ratios = np.asarray(gear_ratios, float)
    ok = np.isfinite(g) & (g >= 1) & (g <= ratios.size)
    i_gear = np.full(g.shape, np.nan)
    i_gear[ok] = ratios[g[ok].astype(int) - 1]
    return v / wheel_radius_m * final_drive_ratio * i_gear


def clutch_engaged_from_slip(engine_speed_rad_per_s: Any, gearbox_input_speed_rad_per_s: Any, *,
                             slip_threshold: float = SLIP_THRESHOLD) -> np.ma.MaskedArray:
    """Clutch engaged where the engine turns with the gearbox input (relative slip < ``slip_threshold``).

    Known disengaged where the engine runs and the input stands (below ``MIN_INPUT_SPEED_RAD_PER_S``);
    masked where either speed is unknown (NaN: neutral, no gear) or the engine is off.
    """
    w_e = np.asarray(engine_speed_rad_per_s, float)
    w_in = np.abs(np.asarray(gearbox_input_speed_rad_per_s, float))
    known = np.isfinite(w_e) & np.isfinite(w_in) & (w_e >= MIN_ENGINE_SPEED_RAD_PER_S)
    with np.errstate(divide="ignore", invalid="ignore"):
        slip = np.abs(w_e - w_in) / np.maximum(w_e, w_in)
    engaged = known & (w_in >= MIN_INPUT_SPEED_RAD_PER_S) & (slip < slip_threshold)
    return np.ma.MaskedArray(engaged, mask=~known)


@dataclass(frozen=True)
class ClutchState:
    engaged: np.ma.MaskedArray
    source: Literal["switch", "slip"]


def clutch_engaged(logged_engaged: Any = None, engine_speed_rad_per_s: Any = None,
                   gearbox_input_speed_rad_per_s: Any = None, *, switch_invalid: Any = None,
                   clutch_switch_pressed: Any = None, slip_threshold: float = SLIP_THRESHOLD) -> ClutchState | None:
    """The clutch state: a logged state when one is usable (:func:`usable_bool`), else from slip.

    ``logged_engaged``: the canonical ``clutch_engaged`` (1 = engaged); ``clutch_switch_pressed``: the
    J1939 clutch switch as sent (CCVS1 SPN 598, 1 = pedal pressed = disengaged), taken when the first is
    not usable. None when no logged state is usable and one of the two speeds is missing.
    """
    if logged_engaged is not None:
        sw = usable_bool(logged_engaged, switch_invalid)
        if sw is not None:
            return ClutchState(sw, "switch")
    if clutch_switch_pressed is not None:
        pressed = usable_bool(clutch_switch_pressed, switch_invalid)
        if pressed is not None:
            return ClutchState(~pressed, "switch")
    if engine_speed_rad_per_s is None or gearbox_input_speed_rad_per_s is None:
        return None
    return ClutchState(clutch_engaged_from_slip(engine_speed_rad_per_s, gearbox_input_speed_rad_per_s,
                                                slip_threshold=slip_threshold), "slip")


def output_speed_rad_per_s(speed_m_per_s: Any, final_drive_ratio: float, wheel_radius_m: float) -> np.ndarray:
    """Gearbox output (propshaft) speed from the roller speed: v / r · i_fd."""
    return np.asarray(speed_m_per_s, float) / wheel_radius_m * final_drive_ratio


@dataclass(frozen=True)
class PtoPosition:
    """The PTO position the logs show, with the fit of each candidate."""

    position: Literal["gearbox_input", "gearbox_output"] | None
    evidence: dict[str, Any] = field(default_factory=dict)
    reason: str = ""


def _ratio_fit(pm: np.ndarray, ref: np.ndarray) -> dict[str, float]:
    """Constant speed ratio pm = k · ref: k (median), median relative deviation, Pearson r."""
    r = pm / ref
    k = float(np.median(r))
    resid = float(np.median(np.abs(r / k - 1.0))) if k > 0 else float("inf")
    corr = float(np.corrcoef(pm, ref)[0, 1]) if pm.size > 2 and np.std(ref) > 0 and np.std(pm) > 0 else float("nan")
    return {"ratio": k, "residual": resid, "correlation": corr}


def pto_position_from_speeds(pm_shaft_speed_rad_per_s: Any, engine_speed_rad_per_s: Any,
                             output_speed_rad_per_s: Any, *, fit_residual: float = PTO_FIT_RESIDUAL,
                             residual_ratio: float = PTO_RESIDUAL_RATIO,
                             min_samples: int = PTO_MIN_SAMPLES) -> PtoPosition:
    """Which shaft the PM turns with: ``"gearbox_input"`` (PM/engine speed constant), ``"gearbox_output"``
    (PM/output speed constant) or None (neither clearly, or too few samples).

    ``output_speed_rad_per_s``: logged, or :func:`output_speed_rad_per_s` from the roller. Judged on
    samples where the PM shaft, the engine and the output all turn; ``evidence`` gives each candidate's
    ratio, median relative deviation (``residual``) and correlation. An input PTO sees the gearbox
    input, not the engine, while the clutch is open; the median keeps those few shift samples out.
    """
    pm = np.asarray(pm_shaft_speed_rad_per_s, float)
    w_e = np.asarray(engine_speed_rad_per_s, float)
    w_o = np.asarray(output_speed_rad_per_s, float)
    ok = (np.isfinite(pm) & np.isfinite(w_e) & np.isfinite(w_o) & (pm > PTO_MIN_SPEED_RAD_PER_S)
          & (w_e > PTO_MIN_SPEED_RAD_PER_S) & (w_o > PTO_MIN_SPEED_RAD_PER_S))
    n = int(ok.sum())
    ev: dict[str, Any] = {"n_samples": n}
    if n < min_samples:
        return PtoPosition(None, ev, f"only {n} samples with the PM shaft, engine and output turning "
                                     f"(need {min_samples})")
    fin, fout = _ratio_fit(pm[ok], w_e[ok]), _ratio_fit(pm[ok], w_o[ok])
    ev["gearbox_input"], ev["gearbox_output"] = fin, fout
    best, other = ("gearbox_input", "gearbox_output") if fin["residual"] <= fout["residual"] else (
        "gearbox_output", "gearbox_input")
    rb, ro = ev[best]["residual"], ev[other]["residual"]
    if rb > fit_residual:
        return PtoPosition(None, ev, f"no constant speed ratio (best median deviation {rb:.1%} on {best}, "
                                     f"limit {fit_residual:.0%})")
    if ro < residual_ratio * rb:
        return PtoPosition(None, ev, f"both positions fit alike ({rb:.1%} on {best}, {ro:.1%} on {other}): "
                                     "the gear did not change enough to tell")
    pos = cast(Literal["gearbox_input", "gearbox_output"], best)
    return PtoPosition(pos, ev, f"PM/{'engine' if pos == 'gearbox_input' else 'output'} speed ratio "
                                f"{ev[pos]['ratio']:.3f} within {rb:.1%} (the other position {ro:.1%})")
