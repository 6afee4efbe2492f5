"""Build the JE05 *stand-in* speed trace (``je05_standin.csv``) deterministically.

No public time-speed table of the Japanese JE05 (ED12) cycle is available to this project, so the
built-in ``je05`` cycle is a stand-in built from JE05's published statistics:

* duration 1829 s (the official table runs 0 … 1829 s; "approximately 1800 s" on dieselnet.com),
* mean speed 26.94 km/h over the whole duration (dieselnet.com, "Japanese JE05 Cycle"),
* maximum speed 88 km/h (same source),
* an urban 'midtown' part at 644–1409 s (Proc IMechE D, doi 10.1177/09544070211026196, which drove
  only that part): stop-and-go, low speed, many stops, starting and ending at standstill.

It is *not* the official trace: fuel economy over it is indicative only. A user with the official
JE05 table passes it as a CSV (``time_s,speed_kmh``) wherever a cycle id is accepted.

The trace is made of micro-trips (idle, acceleration, cruise with gentle speed fluctuation,
deceleration), integrated at 1 s like the official 1 Hz tables. Accelerations follow a power-limited
truck shape, a(v) = a0 / (1 + v / v_c) with a0 = 1.0 m/s², so |Δv| ≤ 1 m/s per second for a 6.6 t
truck; decelerations ≤ 0.9 m/s². Trip peaks, cruise and stop times are drawn with a fixed seed; the
cruise times outside midtown are then scaled (root-find) so that the mean speed is 26.94 km/h.

Run ``python make_je05_standin.py`` to rewrite the CSV; ``tests/test_cycles.py`` checks that the
committed CSV is exactly what :func:`build` produces.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.optimize import brentq

SEED = 2005
DURATION_S = 1829
MIDTOWN_S = (644, 1409)
MEAN_KMH = 26.94
MAX_KMH = 88.0
KMH = 1.0 / 3.6          # m/s per km/h (exact; the same factor as hhvalid.units.KMH)
A0_M_PER_S2 = 1.0        # launch acceleration of a laden 6.6 t light truck
V_C_M_PER_S = 10.0       # speed at which the power limit halves the acceleration
D_MAX_M_PER_S2 = 0.9     # service-brake deceleration in traffic


@dataclass(frozen=True)
class Trip:
    peak_kmh: float
    cruise_s: float
    stop_s: float        # standstill after the trip (relative weight, see _section)
    decel_m_per_s2: float


def _accelerate(v0: float, v1: float) -> list[float]:
    """1 Hz samples from v0 up to exactly v1 (m/s), power-limited acceleration."""
    out, v = [], v0
    while v < v1:
        a = A0_M_PER_S2 / (1.0 + v / V_C_M_PER_S)
        # ease into the cruise speed over the last ~2 m/s (drivers do not hit it at full thrust)
        a = min(a, max(0.35 * (v1 - v), 0.15))
        v = min(v1, v + a)
        out.append(v)
    return out


def _decelerate(v0: float, d: float) -> list[float]:
    """1 Hz samples from v0 down to 0; the deceleration softens just before the stop."""
    out, v = [], v0
    while v > 0.0:
        v = max(0.0, v - d * min(1.0, 0.4 + v / 4.0))
        out.append(v)
    return out


def _cruise(v: float, n: int, rng: np.random.Generator) -> list[float]:
    """n samples fluctuating *below* v (so a trip's peak is exactly its nominal peak)."""
    if n <= 0:
        return []
    t = np.arange(1, n + 1, dtype=float)
    amp = 0.04 * v * rng.uniform(0.5, 1.0)
    period = rng.uniform(25.0, 60.0)
    dip = amp * 0.5 * (1.0 - np.cos(2.0 * np.pi * t / period))
    return list(v - dip)


def _section(trips: list[Trip], cruise_scale: float, length_s: int, lead_idle_s: int,
             seed: int) -> np.ndarray:
    """One section of exactly ``length_s`` samples after its first (which is 0 km/h).

    The time the trips do not use is shared among their stops in proportion to the drawn stop
    times (so no single artificial long idle appears at the end of a section).
    """
    rng = np.random.default_rng(seed)
    runs: list[list[float]] = []
    for trip in trips:
        peak = trip.peak_kmh * KMH
        run = _accelerate(0.0, peak)
        run += _cruise(peak, int(round(trip.cruise_s * cruise_scale)), rng)
        run += _decelerate(run[-1], trip.decel_m_per_s2)
        runs.append(run)
    spare = length_s - lead_idle_s - sum(len(r) for r in runs)
    drawn = np.array([t.stop_s for t in trips])
    if spare < len(trips):
        raise ValueError(f"section overruns: {length_s - spare} s of driving in {length_s} s")
    stops = np.maximum(1, np.floor(drawn / drawn.sum() * spare)).astype(int)
    stops[-1] += spare - int(stops.sum())
    v: list[float] = [0.0] * (lead_idle_s + 1)
    for run, stop in zip(runs, stops):
        v += run + [0.0] * int(stop)
    return np.asarray(v)


def _trips(rng: np.random.Generator) -> tuple[list[Trip], list[Trip], list[Trip]]:
    def trip(peak: float, cruise: tuple[float, float], stop: tuple[float, float]) -> Trip:
        return Trip(peak, rng.uniform(*cruise), rng.uniform(*stop), rng.uniform(0.6, D_MAX_M_PER_S2))

    # before midtown: urban start, arterial roads, an urban expressway stretch
    first = [trip(32, (5, 15), (12, 25)), trip(46, (10, 30), (15, 30)), trip(58, (20, 50), (10, 25)),
             trip(74, (40, 80), (15, 30)), trip(52, (20, 50), (10, 20))]
    # midtown: congested stop-and-go, queue creeping and short runs between lights
    peaks = [26, 12, 38, 18, 32, 10, 45, 28, 15, 36, 24, 12, 40, 30, 22]
    midtown = [trip(p, (3, 18), (6, 26)) for p in peaks]
    # after midtown: back onto the expressway (the cycle's 88 km/h), exit, final urban run
    last = [trip(MAX_KMH, (60, 110), (10, 20)), trip(44, (10, 30), (5, 10))]
    return first, midtown, last


def build() -> tuple[np.ndarray, np.ndarray]:
    """The stand-in: (time_s 0 … 1829 at 1 Hz, speed_kmh rounded to 0.01 km/h)."""
    first, midtown, last = _trips(np.random.default_rng(SEED))
    a_len, b_len = MIDTOWN_S[0], MIDTOWN_S[1] - MIDTOWN_S[0]
    c_len = DURATION_S - MIDTOWN_S[1]
    mid = _section(midtown, 1.0, b_len, 6, SEED + 2)

    def trace(scale: float) -> np.ndarray:
        a = _section(first, scale, a_len, 8, SEED + 1)
        c = _section(last, scale, c_len, 7, SEED + 3)
        return np.concatenate([a, mid[1:], c[1:]]) / KMH

    def mean_error(scale: float) -> float:
        v = np.round(trace(scale), 2)
        return float(np.trapezoid(v, dx=1.0) / DURATION_S - MEAN_KMH)

    # cruise times are whole seconds, so the mean is a step function of the scale: take the first
    # step at or above the target, then trim the first section's speeds (peak 74 km/h, not the
    # cycle's maximum) by a factor k <= 1 to land on the target exactly
    scale = brentq(mean_error, 0.3, 1.6, xtol=1e-7)
    while mean_error(scale) < 0.0:
        scale += 1e-4
    base = trace(scale)
    n_first = MIDTOWN_S[0]

    def trimmed(k: float) -> np.ndarray:
        v = base.copy()
        v[:n_first] *= k
        return np.round(v, 2)

    k = brentq(lambda k: float(np.trapezoid(trimmed(k), dx=1.0) / DURATION_S - MEAN_KMH), 0.9, 1.0,
               xtol=1e-9)
    return np.arange(DURATION_S + 1, dtype=float), trimmed(k)


def write(path: Path) -> None:
    t, v = build()
    lines = ["time_s,speed_kmh"] + [f"{int(ti)},{vi:.2f}" for ti, vi in zip(t, v)]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")


if __name__ == "__main__":
    out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).with_name("je05_standin.csv")
    write(out)
