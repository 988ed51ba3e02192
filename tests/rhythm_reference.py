"""The rhythm measure of cmsweep.measures.rhythm in NumPy float64 by another route: prefix sums
over the whole run instead of direct block differences. The tests' reference for the float32 JAX
implementation the engine uses (same definitions, same constants)."""

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from cmsweep.measures.batch import map_runs
from cmsweep.measures.rhythm import MAX_LAG, MOTION_FLOOR, PERIOD_TOL, RHYTHMIC, WINDOW, HOP, FIRST, window_starts



def _prefix(series):
    """Prefix sums (..., T + 1) of series (..., T), for sums over any block in O(1)."""
    return np.concatenate([np.zeros(series.shape[:-1] + (1,)), np.cumsum(series, axis=-1)], axis=-1)


def _block_sums(prefix, starts, length):
    """Sums over [s, s + length) for each s of starts (any shape) from prefix sums (B, T + 1);
    NaN where the block leaves the series."""
    T = prefix.shape[-1] - 1
    ok = (starts >= 0) & (starts + length <= T)
    s = np.clip(starts, 0, max(T - length, 0))
    e = np.clip(s + length, 0, T)
    return np.where(ok, prefix[:, e] - prefix[:, s], np.nan)


def lag_scores(xy, starts, length, max_lag=MAX_LAG):
    """Scores (..., W, max_lag + 1) of lags 0..max_lag for the blocks [s, s + length) of xy
    (..., T, 2), the better of the forward and backward comparison; NaN where neither fits in the
    run or the block does not move (lags 0 and 1 are NaN: a period is at least 2 steps)."""
    xy = np.asarray(xy, np.float64)
    flat = xy.reshape(-1, *xy.shape[-2:])
    (scores,) = map_runs(lambda c: (_lag_scores(c, np.asarray(starts), length, max_lag),), [flat])
    return scores.reshape(xy.shape[:-2] + scores.shape[1:])


def _lag_scores(xy, starts, L, max_lag):
    """lag_scores of a chunk of runs xy (b, T, 2), all lags at once."""
    b, T = xy.shape[:2]
    K = min(max_lag, T - 1)                              # longer lags do not fit in the run
    x, y = xy[..., 0], xy[..., 1]
    px, py, psq = _prefix(x), _prefix(y), _prefix(x * x + y * y)

    def sq_and_var(block_starts):     # sum of |p|^2 and the pooled variance of the blocks
        sq = _block_sums(psq, block_starts, L)
        mx, my = _block_sums(px, block_starts, L) / L, _block_sums(py, block_starts, L) / L
        return sq, sq / L - mx * mx - my * my

    own, var_a = sq_and_var(starts)
    moving = var_a >= MOTION_FLOOR ** 2
    scores = np.full((b, len(starts), max_lag + 1), np.nan)
    if K >= 1:
        # p(t) . p(t + k) for every lag k = 1..K, (b, T, K), zero past the run's end (t >= T - k):
        # the prefix sums up to T - k, the only ones a block of lag k reads, are those of the
        # products of that lag alone
        lags = np.arange(1, K + 1)
        ahead = lambda v: sliding_window_view(np.concatenate([v, np.zeros((b, K))], axis=1), K + 1, axis=1)[:, :T, 1:]
        prods = np.multiply(x[:, :, None], ahead(x))
        prods += np.multiply(y[:, :, None], ahead(y))
        pprod = np.empty((b, T + 1, K))                                          # its prefix sums
        pprod[:, 0] = 0.0
        np.cumsum(prods, axis=1, out=pprod[:, 1:])
        best = []
        for direction in (1, -1):
            other, var_b = sq_and_var(starts[:, None] + direction * lags)         # (b, W, K)
            first = starts[:, None] - (lags if direction == -1 else 0)            # of the products
            ok = (first >= 0) & (first + L <= T - lags)
            s = np.clip(first, 0, T)
            e = np.clip(first + L, 0, T)
            cross = np.where(ok, pprod[:, e, lags - 1] - pprod[:, s, lags - 1], np.nan)
            with np.errstate(invalid="ignore", divide="ignore"):
                d = np.full((b, len(starts), max_lag), np.nan)
                d[..., :K] = (own[..., None] + other - 2.0 * cross) / L / (var_a[..., None] + var_b)
                cmnd = d * np.arange(1, max_lag + 1) / np.cumsum(d, axis=-1)
                best.append(1.0 - np.fmax(d, cmnd))          # NaN-safe max: both must be small
        scores[..., 1:] = np.fmax(best[0], best[1])
    scores[..., :2] = np.nan
    return np.where(moving[..., None], scores, np.nan)


def _spectral_period(blocks, max_lag):
    """Period (in steps) of the largest peak of the pooled periodogram of blocks (..., L, 2),
    periods in [2, max_lag]; Hann window, zero padding, a parabola through the peak (log power)."""
    L = blocks.shape[-2]
    n_fft = 256                     # with the parabola, periods to well under 1 %
    c = blocks - blocks.mean(axis=-2, keepdims=True)
    power = (np.abs(np.fft.rfft(c * np.hanning(L)[:, None], n=n_fft, axis=-2)) ** 2).sum(axis=-1)
    freq = np.fft.rfftfreq(n_fft)
    allowed = (freq >= 1.0 / max_lag) & (freq <= 0.5)
    power = np.where(allowed, power, 0.0)
    i = np.clip(np.argmax(power, axis=-1), 1, n_fft // 2 - 1)
    lp = np.log(np.maximum(power, 1e-300))
    y0, y1, y2 = (np.take_along_axis(lp, (i + o)[..., None], axis=-1)[..., 0] for o in (-1, 0, 1))
    with np.errstate(invalid="ignore", divide="ignore"):
        off = np.clip(0.5 * (y0 - y2) / (y0 - 2 * y1 + y2), -0.5, 0.5)
    f = (i + np.nan_to_num(off)) / n_fft
    return 1.0 / np.maximum(f, 1.0 / max_lag)


def best_lag(scores, threshold=RHYTHMIC):
    """(rhythmicity, lag) from lag_scores (..., K + 1): the best score (at least 0; NaN where the
    block does not move), and the first lag that is a local best scoring >= threshold, refined by
    a parabola (NaN where none)."""
    r = np.nanmax(np.where(np.isnan(scores), -np.inf, scores), axis=-1)
    r = np.where(np.isfinite(r), np.maximum(r, 0.0), np.nan)     # 0: no recurrence at any lag
    K = scores.shape[-1] - 1
    s = np.nan_to_num(scores, nan=-np.inf)
    left = np.concatenate([np.full(s.shape[:-1] + (1,), -np.inf), s[..., :-1]], axis=-1)
    right = np.concatenate([s[..., 1:], np.full(s.shape[:-1] + (1,), -np.inf)], axis=-1)
    peak = (s >= threshold) & (s >= left) & (s >= right)
    has = peak.any(axis=-1)
    k = np.argmax(peak, axis=-1)
    y0, y1, y2 = (np.take_along_axis(s, np.clip(k + o, 0, K)[..., None], axis=-1)[..., 0] for o in (-1, 0, 1))
    with np.errstate(invalid="ignore", divide="ignore"):
        off = 0.5 * (y0 - y2) / (y0 - 2 * y1 + y2)
    off = np.where(np.isfinite(off), np.clip(off, -0.5, 0.5), 0.0)
    return r, np.where(has, k + off, np.nan)


def period_from_lag(lag, blocks, max_lag=MAX_LAG):
    """The period of a block whose motion recurs at `lag` (..., may be NaN): lag / m, m the
    nearest whole number of the block's spectral periods in the lag when that agrees within
    PERIOD_TOL, else 1. The spectrum is taken only where there is a lag."""
    lag = np.asarray(lag, np.float64)
    period = lag.copy()
    has = np.isfinite(lag)
    if has.any():
        p_spec = _spectral_period(blocks[has], max_lag)
        m = np.maximum(np.round(lag[has] / p_spec), 1.0)
        agree = np.abs(lag[has] / m - p_spec) <= PERIOD_TOL * p_spec
        period[has] = np.where(agree, lag[has] / m, lag[has])
    return period


def rhythm_windows(xy, window=WINDOW, hop=HOP, first=FIRST, max_lag=MAX_LAG, threshold=RHYTHMIC):
    """Per window of a run, xy (..., n_steps, 2): (starts (W,), rhythmicity (..., W), period in
    chaos steps (..., W), NaN where not rhythmic)."""
    xy = np.asarray(xy, np.float64)
    starts = window_starts(xy.shape[-2], window, hop, first)
    scores = lag_scores(xy, starts, window, max_lag)
    r, lag = best_lag(scores, threshold)
    blocks = xy[..., starts[:, None] + np.arange(window), :]       # (..., W, window, 2)
    period = period_from_lag(lag, blocks, max_lag)
    return starts, r, np.where(r >= threshold, period, np.nan)


def rhythm_peak(xy, start=150, stop=None, max_lag=MAX_LAG):
    """(rhythmicity, period in chaos steps) of the motion in steps [start, stop) taken as one
    block, compared with itself at lags up to max_lag within the stretch: xy (..., n_steps, 2) ->
    two (...,) arrays; NaN where the stretch is too short (fewer than 2 lags) or does not move."""
    w = np.asarray(xy, np.float64)[..., start:stop, :]
    T = w.shape[-2]
    max_lag = min(max_lag, T // 2)
    if max_lag < 2:
        nan = np.full(w.shape[:-2], np.nan)
        return nan, nan
    length = T - max_lag                      # every lag compares `length` steps with their shift
    scores = lag_scores(w, np.array([0]), length, max_lag)[..., 0, :]
    r, lag = best_lag(scores)
    period = period_from_lag(lag, w[..., :length, :], max_lag)
    return r, np.where(r >= RHYTHMIC, period, np.nan)

