"""Rhythm of the global variable: recurrence of the (x, y) motion at some lag, of any period.

Method. A stretch of motion is rhythmic when it comes back on itself: for a block A of L chaos
steps and the same block B shifted by a lag k, the normalised squared difference

    d(k) = mean_t |p(t) - p(t + k)|^2 / (var A + var B)        (p = (x, y), var pooled over x, y)

is 0 for an exact recurrence, about 1 for unrelated motion (noise, chaos past its correlation
time) and grows with k for a drift (the blocks' means differ). Slow smooth motion is also close to
itself at short lags, so, as YIN does for the pitch of sound (de Cheveigne & Kawahara, J. Acoust.
Soc. Am. 111, 1917 (2002)), d is also compared with its own mean over shorter lags,

    d'(k) = d(k) / mean_{j <= k} d(j)        (the cumulative mean normalised difference),

which stays near 1 or above at the short lags of a slow motion and dips to 0 at its period. The
score of lag k is 1 - max(d(k), d'(k)) and the rhythmicity of a block is the best score over lags
2..MAX_LAG: a periodic swing of any period up to MAX_LAG, integer or not, in a few per cent of
noise scores near 1 (a non-integer period P recurs at the integer lag nearest a multiple of P), the
logistic map and noise score near 0 or below. Rhythmic: rhythmicity >= RHYTHMIC, the same 0.8 as a
correlation of 0.8 at the lag. This is a recurrence test in the sense of recurrence plots
(Marwan et al., Phys. Rep. 438, 237 (2007)) made on whole blocks, with YIN's guard against short lags.

Windows of a run (for Table 2): blocks of WINDOW steps every HOP steps; each is compared with the
block k steps later and k steps earlier, whichever the run holds (the better of the two counts),
so a rhythm is seen from its first window to the run's last one, for lags up to MAX_LAG = 60
chaos steps (12.6 s at Tc = 0.21 s).

The period: the first lag that is a local best with a score >= RHYTHMIC, refined by a parabola
through its neighbours; that lag may be a multiple m of a non-integer period, so m is the nearest
whole number of periods of the window's spectral peak in it (accepted when within PERIOD_TOL)
and the period is lag / m.

Implementation: JAX, float32, all windows and lags of a batch of runs at once (on the GPU where
the sweep ran, in chunks of CHUNK runs); the differences are taken block against block, not from
prefix sums of the run, so float32 loses nothing to cancellation, and each run is centred (in
float64) before it is rounded. tests/rhythm_reference.py is the same measure in NumPy float64 by
the prefix-sum route, the tests' reference. Everything takes any leading batch axes.
"""

import functools

import jax
import jax.numpy as jnp
import numpy as np

from cmsweep.measures.batch import ready, start_in_chunks

RHYTHMIC = 0.9
MAX_LAG = 60
WINDOW, HOP, FIRST = 40, 10, 10          # window length, hop, first step analysed (chaos steps)
PERIOD_TOL = 0.15                        # relative agreement of the lag / m with the spectral period
# A body at rest still moves by the rounding of its integrator (x, y ranges of 1e-11 to 1e-9 m in
# the Fig. 7 grid's resting runs); that residue recurs in its own way and is no rhythm, so a block
# whose pooled standard deviation is below MOTION_FLOOR (metres) counts as motionless.
MOTION_FLOOR = 1e-6
N_FFT = 256          # spectral period: zero padding to 256, with the parabola periods to well under 1 %
CHUNK = 2048         # runs per compiled call (a run's lag differences are ~0.2 MB)


def _window_sums(x, L):
    """Sums over every window of L consecutive entries of the last axis of x (..., T) -> (...,
    T - L + 1), each a direct sum (sums of 1, 2, 4, ... entries combined by L's binary digits),
    never a difference of running sums, which float32 would lose to cancellation."""
    out, power, width, offset = None, x, 1, 0
    while width <= L:
        if L & width:
            n = x.shape[-1] - L + 1
            piece = power[..., offset:offset + n]
            out, offset = (piece if out is None else out + piece), offset + width
        power = power[..., :-width] + power[..., width:] if width * 2 <= L else power
        width *= 2
    return out


def _blocks(p, L):
    """Every block of L steps of p (T, 2): (T - L + 1, L, 2)."""
    n = p.shape[0] - L + 1
    return p[np.arange(n)[:, None] + np.arange(L)]


def _pooled_var(blocks):
    """Variance of x plus variance of y over the block axis (-2) of blocks (..., L, 2)."""
    c = blocks - blocks.mean(axis=-2, keepdims=True)
    return (c * c).sum(axis=(-2, -1)) / blocks.shape[-2]


def _lag_scores(p, starts, L, max_lag):
    """Scores (W, max_lag + 1) of lags 0..max_lag of the blocks [s, s + L) of one run p (T, 2),
    the better of the forward and backward comparison; NaN where neither fits in the run or the
    block does not move (lags 0 and 1 are NaN: a period is at least 2 steps).

    For each lag k the squared step differences D_k(t) = |p(t) - p(t + k)|^2 are summed over every
    block of L steps (S_k(u), u the block's first step); the block at s is compared with the one at
    s + k (S_k(s)) and the one at s - k (S_k(s - k))."""
    T = p.shape[0]
    K = min(max_lag, T - 1)                              # longer lags do not fit in the run
    lags = np.arange(1, K + 1)
    t = lags[:, None] + np.arange(T)
    ahead = jnp.where((t < T)[..., None], p[np.minimum(t, T - 1)], 0.0)   # (K, T, 2): p(t + k), 0 past the end
    S = _window_sums(((p[None] - ahead) ** 2).sum(axis=-1), L)          # (K, T - L + 1)
    var = _pooled_var(_blocks(p, L))                                     # (T - L + 1,) of every block
    var_a = var[starts]
    best = []
    for direction in (1, -1):
        first = starts[:, None] + direction * lags                      # (W, K) the lagged blocks
        fits = (first >= 0) & (first + L <= T)
        u = np.clip(np.minimum(starts[:, None], first), 0, T - L)       # the earlier block of the pair
        ssd = S[lags - 1, u]
        d = jnp.where(fits, ssd / L / (var_a[:, None] + var[np.clip(first, 0, T - L)]), jnp.nan)
        d = jnp.concatenate([d, jnp.full((len(starts), max_lag - K), jnp.nan)], axis=-1)
        cmnd = d * np.arange(1, max_lag + 1) / jnp.cumsum(d, axis=-1)
        best.append(1.0 - jnp.fmax(d, cmnd))             # NaN-safe max: both must be small
    scores = jnp.concatenate([jnp.full((len(starts), 2), jnp.nan), jnp.fmax(best[0], best[1])[:, 1:]], axis=-1)
    return jnp.where((var_a >= MOTION_FLOOR ** 2)[:, None], scores, jnp.nan)


def _best_lag(scores, threshold):
    """(rhythmicity, lag) from scores (..., K + 1): the best score (at least 0; NaN where the
    block does not move), and the first lag that is a local best scoring >= threshold, refined by
    a parabola (NaN where none)."""
    K = scores.shape[-1] - 1
    s = jnp.where(jnp.isnan(scores), -jnp.inf, scores)       # (jnp.nan_to_num would make -inf finite)
    r = jnp.max(s, axis=-1)
    r = jnp.where(jnp.isfinite(r), jnp.maximum(r, 0.0), jnp.nan)         # 0: no recurrence at any lag
    edge = jnp.full(s.shape[:-1] + (1,), -jnp.inf)
    left, right = jnp.concatenate([edge, s[..., :-1]], axis=-1), jnp.concatenate([s[..., 1:], edge], axis=-1)
    peak = (s >= threshold) & (s >= left) & (s >= right)
    k = jnp.argmax(peak, axis=-1)
    y0, y1, y2 = (jnp.take_along_axis(s, jnp.clip(k + o, 0, K)[..., None], axis=-1)[..., 0] for o in (-1, 0, 1))
    off = 0.5 * (y0 - y2) / (y0 - 2 * y1 + y2)
    off = jnp.where(jnp.isfinite(off), jnp.clip(off, -0.5, 0.5), 0.0)
    return r, jnp.where(peak.any(axis=-1), k + off, jnp.nan)


def _spectral_period(blocks, max_lag):
    """Period (in steps) of the largest peak of the pooled periodogram of blocks (..., L, 2),
    periods in [2, max_lag]; Hann window, zero padding to N_FFT, a parabola through the peak (log
    power). The periodogram is a product with the DFT matrix of its N_FFT / 2 + 1 frequencies."""
    L = blocks.shape[-2]
    t = np.arange(L)
    freq = np.arange(N_FFT // 2 + 1) / N_FFT
    hann = np.hanning(L)[:, None]
    basis = np.concatenate([np.cos(2 * np.pi * np.outer(t, freq)), np.sin(2 * np.pi * np.outer(t, freq))], axis=1) * hann
    c = blocks - blocks.mean(axis=-2, keepdims=True)
    proj = jnp.einsum("...ti,tf->...if", c, basis.astype(np.float32), precision="highest")   # (..., 2, 2F)
    F = len(freq)
    power = (proj[..., :F] ** 2 + proj[..., F:] ** 2).sum(axis=-2)
    allowed = (freq >= 1.0 / max_lag) & (freq <= 0.5)
    power = jnp.where(allowed, power, 0.0)
    i = jnp.clip(jnp.argmax(power, axis=-1), 1, N_FFT // 2 - 1)
    lp = jnp.log(jnp.maximum(power, 1e-30))
    y0, y1, y2 = (jnp.take_along_axis(lp, (i + o)[..., None], axis=-1)[..., 0] for o in (-1, 0, 1))
    off = jnp.clip(0.5 * (y0 - y2) / (y0 - 2 * y1 + y2), -0.5, 0.5)
    f = (i + jnp.nan_to_num(off)) / N_FFT
    return 1.0 / jnp.maximum(f, 1.0 / max_lag)


def _period_from_lag(lag, blocks, max_lag):
    """The period of a block whose motion recurs at `lag` (NaN where none): lag / m, m the
    nearest whole number of the block's spectral periods in the lag when that agrees within
    PERIOD_TOL, else the lag itself."""
    p_spec = _spectral_period(blocks, max_lag)
    m = jnp.maximum(jnp.round(lag / p_spec), 1.0)
    return jnp.where(jnp.abs(lag / m - p_spec) <= PERIOD_TOL * p_spec, lag / m, lag)


@functools.lru_cache(maxsize=None)
def _compiled(starts, L, max_lag, threshold):
    starts_np = np.asarray(starts)

    def one(p):                                   # one run (T, 2) -> (W,) rhythmicity, period
        r, lag = _best_lag(_lag_scores(p, starts_np, L, max_lag), threshold)
        period = _period_from_lag(lag, p[starts_np[:, None] + np.arange(L)], max_lag)
        return r, jnp.where(r >= threshold, period, jnp.nan)

    return jax.jit(jax.vmap(one))


def block_rhythm(xy, starts, length, max_lag=MAX_LAG, threshold=RHYTHMIC):
    """(rhythmicity, period in chaos steps; NaN where not rhythmic) of the blocks [s, s + length)
    for s in starts of xy (..., T, 2): two (..., W) float64 arrays. Each block must lie in the
    run."""
    return block_rhythm_start(xy, starts, length, max_lag, threshold)()


def block_rhythm_start(xy, starts, length, max_lag=MAX_LAG, threshold=RHYTHMIC):
    """block_rhythm, dispatched: returns at once (JAX computes asynchronously, on a GPU while the
    host does other work) a waiter (batch.start_in_chunks): wait() the result, and for xy of
    runs (B, T, 2) wait(rows) that of a slice of the runs."""
    xy = np.asarray(xy, np.float64)
    starts = tuple(int(s) for s in starts)
    T = xy.shape[-2]
    if starts and (min(starts) < 0 or max(starts) + length > T):
        raise ValueError(f"blocks of {length} steps from {starts[0]} to {starts[-1]} leave a run of {T}")
    shape = xy.shape[:-2] + (len(starts),)
    flat = xy.reshape(-1, T, 2)
    n = len(flat)
    if n == 0 or not starts:
        return ready([np.full(shape, np.nan)] * 2)
    flat = (flat - flat.mean(axis=1, keepdims=True)).astype(np.float32)      # centred, then rounded
    size = min(CHUNK, 1 << (n - 1).bit_length())             # a few compiled shapes: powers of two
    wait = start_in_chunks(_compiled(starts, int(length), int(max_lag), float(threshold)), flat, size)

    def result(rows=None):
        if rows is not None and xy.ndim != 3:
            raise ValueError("rows of a waiter are runs: xy must be (runs, steps, 2)")
        return tuple(np.asarray(v, np.float64).reshape(shape if rows is None else (-1, len(starts)))
                     for v in wait(rows))

    return result


def window_starts(n_steps, window=WINDOW, hop=HOP, first=FIRST):
    return np.arange(first, n_steps - window + 1, hop)


def rhythm_windows(xy, window=WINDOW, hop=HOP, first=FIRST, max_lag=MAX_LAG, threshold=RHYTHMIC):
    """Per window of a run, xy (..., n_steps, 2): (starts (W,), rhythmicity (..., W), period in
    chaos steps (..., W), NaN where not rhythmic)."""
    return rhythm_windows_start(xy, window, hop, first, max_lag, threshold)()


def rhythm_windows_start(xy, window=WINDOW, hop=HOP, first=FIRST, max_lag=MAX_LAG, threshold=RHYTHMIC):
    """rhythm_windows, dispatched (block_rhythm_start): a waiter for it."""
    starts = window_starts(np.shape(xy)[-2], window, hop, first)
    wait = block_rhythm_start(xy, starts, window, max_lag, threshold)
    return lambda rows=None: (starts, *wait(rows))


def rhythm_peak(xy, start=150, stop=None, max_lag=MAX_LAG):
    """(rhythmicity, period in chaos steps) of the motion in steps [start, stop) taken as one
    block, compared with itself at lags up to max_lag within the stretch: xy (..., n_steps, 2) ->
    two (...,) arrays; NaN where the stretch is too short (fewer than 2 lags) or does not move."""
    return rhythm_peak_start(xy, start, stop, max_lag)()


def rhythm_peak_start(xy, start=150, stop=None, max_lag=MAX_LAG):
    """rhythm_peak, dispatched (block_rhythm_start): a waiter for it."""
    w = np.asarray(xy, np.float64)[..., start:stop, :]
    T = w.shape[-2]
    max_lag = min(max_lag, T // 2)
    if max_lag < 2:
        return ready([np.full(w.shape[:-2], np.nan)] * 2)
    wait = block_rhythm_start(w, [0], T - max_lag, max_lag)   # every lag compares T - max_lag steps

    def result(rows=None):
        r, period = wait(rows)
        return r[..., 0], period[..., 0]

    return result


def rhythmicity(xy, start=150, stop=None, max_lag=MAX_LAG):
    """Rhythmicity of (x, y) in steps [start, stop): xy (..., n_steps, 2) -> (...,), at most 1
    (>= RHYTHMIC: rhythmic); NaN where the stretch does not move or is too short."""
    return rhythm_peak(xy, start, stop, max_lag)[0]


def rhythm_onset(xy, threshold=RHYTHMIC, **window_args):
    """First chaos step from which every window is rhythmic to the end of the run, or -1.
    For one run: xy (n_steps, 2)."""
    starts, r, _ = rhythm_windows(xy, threshold=threshold, **window_args)
    ok = np.nan_to_num(r, nan=0.0) >= threshold
    if not len(ok) or not ok[-1]:
        return -1
    last_bad = np.flatnonzero(~ok)
    return int(starts[0] if len(last_bad) == 0 else starts[last_bad[-1] + 1])
