"""Lag between two traces by FFT cross-correlation, refined to a sub-sample lag by a parabola.

Used for the CAN-vs-logger clock offset (ingest) and for the driver's lag behind the demand (align).
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import uniform_filter1d


def highpass(x: np.ndarray, smooth_n: int) -> np.ndarray:
    y = np.gradient(uniform_filter1d(x, max(smooth_n, 1), mode="nearest"))
    return (y - y.mean()) / (y.std() or 1.0)


def xcorr_peak(a: np.ndarray, b: np.ndarray, max_lag: int) -> tuple[float, float]:
    """Lag L (samples, sub-sample) maximising Σ a[i]·b[i+L], and the peak-to-next-peak ratio."""
    n = a.size
    nfft = 1 << int(np.ceil(np.log2(2 * n)))
    xc = np.fft.irfft(np.conj(np.fft.rfft(a, nfft)) * np.fft.rfft(b, nfft), nfft)
    lags = np.r_[np.arange(0, max_lag + 1), np.arange(-max_lag, 0)]
    vals = xc[lags % nfft]
    k = int(np.argmax(vals))
    lag = float(lags[k])
    if 0 < k < vals.size - 1 and abs(lags[k]) < max_lag:
        km, kp = (k - 1) % vals.size, (k + 1) % vals.size
        y0, y1, y2 = vals[km], vals[k], vals[kp]
        den = y0 - 2 * y1 + y2
        if den < 0:
            lag += 0.5 * (y0 - y2) / den
    # quality: main peak over the highest *other* local maximum (a side lobe or a competing alignment)
    order = np.argsort(lags)
    v = vals[order]
    peaks = np.flatnonzero((v[1:-1] > v[:-2]) & (v[1:-1] >= v[2:])) + 1
    others = v[peaks[np.abs(lags[order][peaks] - lags[k]) > 1]]
    second = float(others.max()) if others.size else 0.0
    ratio = float(vals[k] / second) if second > 0 else float("inf")
    return lag, ratio
