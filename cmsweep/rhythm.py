"""Rhythmicity of the global variable of a run.

Rhythmicity of (x, y) over a window of chaos steps is the largest normalised autocorrelation at
lags 2..max_lag, with x and y weighted by their variances (so the axis that moves dominates).
A periodic swing scores 1; the bare logistic map at a = 1.6 scores about 0.5 at lag 2, so the
threshold for "rhythmic" is 0.8 by default (see README: how "rhythmic" was measured).
Lag 1 is excluded because a slowly drifting signal is trivially correlated with itself at lag 1.
All functions take NumPy arrays with any leading batch axes.
"""

import numpy as np

RHYTHMIC = 0.8


def autocorrelation(v, max_lag):
    """Normalised autocorrelation of v (..., T) at lags 0..max_lag (biased estimator)."""
    v = v - v.mean(axis=-1, keepdims=True)
    var = (v * v).mean(axis=-1)
    T = v.shape[-1]
    ac = np.stack([(v[..., : T - k] * v[..., k:]).sum(axis=-1) / T for k in range(max_lag + 1)], axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return ac / var[..., None], var


def rhythmicity(xy, start=150, stop=None, max_lag=60):
    """Largest variance-weighted autocorrelation of (x, y) at lags 2..max_lag in steps [start, stop).

    xy: (..., n_steps, 2). Returns (...,) in [-1, 1]; NaN where the window is constant (no motion)
    or non-finite.
    """
    w = np.moveaxis(np.asarray(xy, dtype=np.float64)[..., start:stop, :], -1, -2)  # (..., 2, T)
    max_lag = min(max_lag, w.shape[-1] - 2)
    ac, var = autocorrelation(w, max_lag)
    with np.errstate(invalid="ignore", divide="ignore"):
        weighted = (ac * var[..., None]).sum(axis=-2) / var.sum(axis=-1)[..., None]
    tail = weighted[..., 2:]
    if tail.shape[-1] == 0:                      # window too short for lag 2
        return np.full(tail.shape[:-1], np.nan)
    best = np.max(np.where(np.isfinite(tail), tail, -np.inf), axis=-1)
    return np.where(np.isfinite(best), best, np.nan)


def sliding_rhythmicity(xy, window=40, hop=10, start=10, max_lag=20):
    """Rhythmicity of (x, y) in windows [t, t + window) for t = start, start + hop, ...
    Returns (starts, values)."""
    n = np.asarray(xy).shape[-2]
    starts = np.arange(start, n - window + 1, hop)
    vals = np.stack([rhythmicity(xy, t, t + window, max_lag) for t in starts], axis=-1)
    return starts, vals


def rhythm_onset(xy, threshold=RHYTHMIC, **window_args):
    """First chaos step from which every sliding window is rhythmic to the end of the run, or -1.
    For one run: xy (n_steps, 2)."""
    starts, vals = sliding_rhythmicity(xy, **window_args)
    ok = np.nan_to_num(vals, nan=0.0) > threshold
    if not ok[-1]:
        return -1
    last_bad = np.flatnonzero(~ok)
    return int(starts[0] if len(last_bad) == 0 else starts[last_bad[-1] + 1])
