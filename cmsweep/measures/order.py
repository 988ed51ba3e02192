"""Orderliness of a run: the paper's Lyapunov measure and a stated rule for Table 2's classes.

Paper's measure (section 3.1.3): lambda_x, lambda_y = largest time-series exponents (TISEAN
lyap_spec, m = 2, k = 30) of x and y sampled every chaos step, steps 10..309 (300 samples);
lambda_max = max(lambda_x, lambda_y); ordered = lambda_max <= DELTA. The paper says "zero or
negative"; an estimate is never exactly zero, so DELTA is a small positive tolerance. A singular
local fit (exactly periodic data: TISEAN stops with exit code 19) gives that series NaN
exponents and lyap_singular = True; a singular series counts as ordered, since only (near-)
exactly repeating data make the fit singular, so lambda_max is the other series' exponent and
NaN only when both are singular (then ordered).

Orderliness class (Table 2), from sliding windows of the (x, y) trajectory (window WINDOW chaos
steps, hop HOP). In each window: rhythmicity r (cmsweep.measures.rhythm), the dominant period (lag of
the autocorrelation peak) and the direction of oscillation (principal axis of (x, y), degrees
mod 180). A window is rhythmic if r > RHYTHMIC; two rhythmic windows carry the same pattern if
their periods are equal and their directions differ by less than ANGLE_TOL (the
direction is not compared when the motion is nearly circular, axis ratio > ROUND). Then
  A  a rhythmic pattern appears and persists: from some window on, every window to the end is
     rhythmic with one unchanged pattern (order_onset = that window's start);
  B  some run of >= MIN_RUN consecutive rhythmic windows exists, but not A (the rhythm breaks
     into disorder or switches pattern; order_onset = start of the first run);
  C  no such run (order_onset = NaN).
All thresholds are parameters of `classify`.
"""

import dataclasses

import numpy as np

from cmsweep.measures.lyapunov import lyap_spec_batch
from cmsweep.measures.rhythm import RHYTHMIC, first_peak, pooled_autocorrelation

DELTA = 0.02
LYAP_START, LYAP_STOP = 10, 310
WINDOW, HOP, MIN_RUN = 40, 10, 2
ANGLE_TOL, ROUND = 20.0, 0.5


def paper_measure(xy, m=2, k=30, delta=DELTA, start=LYAP_START, stop=LYAP_STOP):
    """xy (B, n_steps, 2) -> dict of (B,) arrays: lyap_x, lyap_y, lyap_max, lyap_singular, ordered."""
    xy = np.asarray(xy)
    lx, sx = lyap_spec_batch(xy[:, start:stop, 0], m, k)
    ly, sy = lyap_spec_batch(xy[:, start:stop, 1], m, k)
    lam_max = np.fmax(lx[:, 0], ly[:, 0])          # a singular series is NaN: the other one decides
    finite = np.isfinite(xy[:, start:stop]).all(axis=(1, 2))
    ordered = finite & ((sx & sy) | (lam_max <= delta))
    return {"lyap_x": lx[:, 0], "lyap_y": ly[:, 0], "lyap_max": lam_max,
            "lyap_singular": (sx | sy) & finite, "ordered": ordered}


@dataclasses.dataclass(frozen=True)
class WindowFeatures:
    starts: np.ndarray       # (W,) first chaos step of each window
    rhythmicity: np.ndarray  # (W,)
    period: np.ndarray       # (W,) lag of the autocorrelation peak (chaos steps)
    direction: np.ndarray    # (W,) principal axis, degrees in [0, 180)
    roundness: np.ndarray    # (W,) minor / major axis std ratio


def window_features(xy, window=WINDOW, hop=HOP, start=10, max_lag=20):
    """Features of (x, y) (..., n_steps, 2) in sliding windows: arrays (..., W), any batch axes."""
    xy = np.asarray(xy, np.float64)
    starts = np.arange(start, xy.shape[-2] - window + 1, hop)
    W = xy[..., starts[:, None] + np.arange(window), :]               # (..., W, window, 2)
    r, period = first_peak(pooled_autocorrelation(np.swapaxes(W, -1, -2), max_lag))   # (..., W)
    c = W - W.mean(axis=-2, keepdims=True)
    cov = np.einsum("...ti,...tj->...ij", c, c) / window
    evals, evecs = np.linalg.eigh(cov)
    major = evecs[..., :, 1]
    direction = np.degrees(np.arctan2(major[..., 1], major[..., 0])) % 180.0
    with np.errstate(invalid="ignore", divide="ignore"):
        roundness = np.sqrt(np.maximum(evals[..., 0], 0) / evals[..., 1])
    return WindowFeatures(starts, r, period, direction, np.nan_to_num(roundness, nan=1.0))


def _instance(f, b):
    return WindowFeatures(f.starts, f.rhythmicity[b], f.period[b], f.direction[b], f.roundness[b])


def _same_pattern(f, i, j, angle_tol, round_):
    if f.period[i] != f.period[j]:
        return False
    if f.roundness[i] > round_ or f.roundness[j] > round_:
        return True
    d = abs(f.direction[i] - f.direction[j]) % 180.0
    return min(d, 180.0 - d) < angle_tol


def classify(xy, tc, threshold=RHYTHMIC, window=WINDOW, hop=HOP, min_run=MIN_RUN,
             angle_tol=ANGLE_TOL, round_=ROUND):
    """Orderliness class 'A', 'B' or 'C' and order onset in seconds (NaN for C) of one run."""
    if not np.all(np.isfinite(xy)):
        return "C", float("nan")
    return _classify_features(window_features(xy, window, hop), tc, threshold, min_run, angle_tol, round_)


def classify_batch(xy, tc, threshold=RHYTHMIC, window=WINDOW, hop=HOP, min_run=MIN_RUN,
                   angle_tol=ANGLE_TOL, round_=ROUND):
    """classify for a batch xy (B, n_steps, 2), with the window features computed at once.
    Returns (classes (B,) str, onsets (B,) float)."""
    xy = np.asarray(xy, np.float64)
    finite = np.isfinite(xy).all(axis=(1, 2))
    f = window_features(np.where(finite[:, None, None], xy, 0.0), window, hop)
    out = [_classify_features(_instance(f, b), tc, threshold, min_run, angle_tol, round_) if finite[b]
           else ("C", float("nan")) for b in range(len(xy))]
    return np.array([c for c, _ in out]), np.array([o for _, o in out], np.float64)


def _classify_features(f, tc, threshold, min_run, angle_tol, round_):
    rhythmic = np.nan_to_num(f.rhythmicity, nan=0.0) > threshold
    W = len(rhythmic)
    if W == 0:              # shorter than one window after the first 10 steps: no rhythm can be seen
        return "C", float("nan")
    # A: the longest tail of rhythmic windows with the pattern of the last window (compared with
    # the last window, not the neighbour, so that a gradual drift across a switch still counts)
    if rhythmic[-1]:
        i = W - 1
        while i > 0 and rhythmic[i - 1] and _same_pattern(f, i - 1, W - 1, angle_tol, round_):
            i -= 1
        if W - i >= min_run:
            # the rhythm must have started there and not just be the last stretch of a B run
            if i == 0 or not rhythmic[i - 1]:
                return "A", float(f.starts[i] * tc)
    runs, k = [], 0
    while k < W:
        if rhythmic[k]:
            j = k
            while j + 1 < W and rhythmic[j + 1]:
                j += 1
            if j - k + 1 >= min_run:
                runs.append(k)
            k = j + 1
        else:
            k += 1
    if runs:
        return "B", float(f.starts[runs[0]] * tc)
    return "C", float("nan")
