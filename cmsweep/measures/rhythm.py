"""Rhythmicity of the global variable of a run.

Rhythmicity of (x, y) over a window of T chaos steps is the largest autocorrelation at lags
2..max_lag that follow a dip below zero, with x and y pooled by their variances (so the axis that
moves dominates and a motionless axis adds nothing).
- The estimator is the biased one (lag k summed over its T - k products, divided by T): it keeps
  the noise of the long lags down, at the price of a ceiling: a perfectly periodic swing of
  period P scores (T - P) / T. In the 40-step windows of the orderliness class that admits
  periods up to 7 chaos steps as rhythmic (1.5 s at Tc = 0.21; the swings of these bodies have
  periods of 2-4 steps), in the 160 late steps of `rhythmicity` periods up to 31.
- Only lags after the first one with autocorrelation <= 0 count: an oscillation swings through
  its mean within half a period, while a slow drift (a ramp, a random walk, a body that creeps)
  stays correlated with itself at every short lag and would otherwise score near 1. A window
  whose autocorrelation does not cross zero by max_lag scores 0 (no oscillation).
The bare logistic map at a = 1.6 scores about 0.5 at lag 2 and noise 0.1-0.4, so the threshold
for "rhythmic" is 0.8 (docs/measurements.md, "Rhythmicity").
All functions take NumPy arrays with any leading batch axes.
"""

import numpy as np

RHYTHMIC = 0.8
# A body at rest still moves by the rounding of its integrator (x, y ranges of 1e-11 to 1e-9 m in
# the Fig. 7 grid's resting runs); that residue has an autocorrelation of its own and is no
# rhythm, so a window whose pooled standard deviation is below MOTION_FLOOR (in the units of xy,
# metres) counts as motionless.
MOTION_FLOOR = 1e-6


def pooled_autocorrelation(w, max_lag):
    """w (..., axes, T) -> autocorrelation at lags 0..max_lag (..., max_lag + 1), pooled over the
    axes: sum of the axes' autocovariances (biased: lag k's products summed and divided by T)
    divided by the sum of their variances. NaN where the motion is below MOTION_FLOOR (a constant
    window included) or a value is not finite."""
    v = w - w.mean(axis=-1, keepdims=True)
    T = v.shape[-1]
    cov = np.stack([(v[..., : T - k] * v[..., k:]).sum(axis=-1) / T for k in range(max_lag + 1)], axis=-1)
    var = cov[..., 0].sum(axis=-1)
    var = np.where(var < MOTION_FLOOR ** 2, np.nan, var)
    with np.errstate(invalid="ignore", divide="ignore"):
        return cov.sum(axis=-2) / var[..., None]


def first_peak(ac):
    """ac (..., lags) from pooled_autocorrelation -> (height, lag) of the largest value at lags
    >= 2 that follow the first lag with ac <= 0 (the lag is the dominant period), at least 0.
    Height 0 and lag 0 where ac does not cross zero (drift); NaN and lag 0 where ac is NaN (no
    motion)."""
    lags = np.arange(ac.shape[-1])
    crossed = np.cumsum(np.nan_to_num(ac, nan=1.0) <= 0, axis=-1) > 0
    allowed = crossed & (lags >= 2)
    masked = np.where(allowed & np.isfinite(ac), ac, -np.inf)
    lag = np.argmax(masked, axis=-1)
    height = np.take_along_axis(masked, lag[..., None], axis=-1)[..., 0]
    none = ~np.isfinite(height)
    height = np.where(none, 0.0, np.maximum(height, 0.0))   # a peak below zero is no oscillation
    lag = np.where(none, 0, lag)
    still = np.isnan(ac[..., 0])
    return np.where(still, np.nan, height), np.where(still, 0, lag)


def rhythm_peak(xy, start=150, stop=None, max_lag=60):
    """(rhythmicity, dominant period in chaos steps) of (x, y) in steps [start, stop):
    xy (..., n_steps, 2) -> two (...,) arrays; NaN and 0 where the window is too short for lag 2."""
    w = np.moveaxis(np.asarray(xy, dtype=np.float64)[..., start:stop, :], -1, -2)  # (..., 2, T)
    max_lag = min(max_lag, w.shape[-1] - 2)
    if max_lag < 2:
        return np.full(w.shape[:-2], np.nan), np.zeros(w.shape[:-2], int)
    return first_peak(pooled_autocorrelation(w, max_lag))


def rhythmicity(xy, start=150, stop=None, max_lag=60):
    """Rhythmicity of (x, y) in steps [start, stop): xy (..., n_steps, 2) -> (...,) in [0, 1]
    (0: no oscillation); NaN where the window is constant (no motion) or non-finite."""
    return rhythm_peak(xy, start, stop, max_lag)[0]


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
