"""Orderliness of a run: the paper's Lyapunov measure and a stated rule for Table 2's classes.

Paper's measure (section 3.1.3): lambda_x, lambda_y = largest time-series exponents (TISEAN
lyap_spec, m = 2, k = 30) of x and y sampled every chaos step, steps 10..309 (300 samples);
lambda_max = max(lambda_x, lambda_y); ordered = lambda_max <= DELTA. The paper says "zero or
negative"; an estimate is never exactly zero, so DELTA is a small positive tolerance. A singular
local fit (exactly periodic data: TISEAN stops with exit code 19) gives that series NaN
exponents and lyap_singular = True; a singular series counts as ordered, since only (near-)
exactly repeating data make the fit singular, so lambda_max is the other series' exponent and
NaN only when both are singular (then ordered).

Orderliness class (Table 2), by its words, from the rhythm of the (x, y) trajectory in sliding
windows (measures.rhythm: WINDOW steps every HOP, from step FIRST on). A rhythmic window has a
pattern: its period, the principal axis of the swing (degrees mod 180) or, for a round motion
(minor / major axis ratio above Rule.round_), its sense of rotation, and its amplitude. Two
patterns are the same when the periods agree within Rule.period_match (relative), the axes within
Rule.angle_tol (or both turn the same way round) and the amplitudes within a factor
Rule.amp_ratio. Consecutive rhythmic windows of one pattern form a stretch; stretches of one
pattern separated by at most Rule.max_gap steps of disorder are one stretch (a window's noise is
no change of behaviour), and a stretch shorter than Rule.min_stretch steps is a glimpse, not a
pattern. Then
  A  one pattern that, once it appears, lasts to the end of the run: a single stretch, reaching
     the last window, of at least Rule.min_lasting steps (order_onset = its start);
  B  rhythm that later turns into disorder or into another pattern, any number of times: any
     other set of stretches (order_onset = the first one's start);
  C  no rhythm: no stretch (order_onset = NaN).
A body at rest has no rhythm (class C) and its own column `still` (measures.table).
The patterns of a run, with start, end and dwell time, are `patterns(...)`; switches count the
changes of pattern from one stretch to the next.
"""

import dataclasses

import numpy as np

from cmsweep.measures.batch import row_sums
from cmsweep.measures.lyapunov import lyap_spec_start
from cmsweep.measures.rhythm import FIRST, HOP, MAX_LAG, RHYTHMIC, WINDOW, rhythm_windows, window_starts

DELTA = 0.02
LYAP_START, LYAP_STOP = 10, 310


def paper_measure(xy, m=2, k=30, delta=DELTA, start=LYAP_START, stop=LYAP_STOP):
    """xy (B, n_steps, 2) -> dict of (B,) arrays: lyap_x, lyap_y, lyap_max, lyap_singular, ordered."""
    return paper_measure_start(xy, m, k, delta, start, stop)()


def paper_measure_start(xy, m=2, k=30, delta=DELTA, start=LYAP_START, stop=LYAP_STOP):
    """paper_measure, dispatched (lyapunov.lyap_spec_start): a function that waits for it."""
    xy = np.asarray(xy)
    wait_x = lyap_spec_start(xy[:, start:stop, 0], m, k)
    wait_y = lyap_spec_start(xy[:, start:stop, 1], m, k)
    finite = np.isfinite(xy[:, start:stop]).all(axis=(1, 2))

    def result():
        (lx, sx), (ly, sy) = wait_x(), wait_y()
        lam_max = np.fmax(lx[:, 0], ly[:, 0])          # a singular series is NaN: the other one decides
        ordered = finite & ((sx & sy) | (lam_max <= delta))
        return {"lyap_x": lx[:, 0], "lyap_y": ly[:, 0], "lyap_max": lam_max,
                "lyap_singular": (sx | sy) & finite, "ordered": ordered}

    return result


@dataclasses.dataclass(frozen=True)
class Rule:
    """Table 2's rule: the rhythm threshold, the tolerances of "the same pattern" and the
    durations (chaos steps). RULE is the one in use; every function takes another as `rule`."""

    threshold: float = RHYTHMIC        # rhythmicity of a rhythmic window (measures.rhythm)
    period_match: float = 0.15         # relative difference of periods
    angle_tol: float = 20.0            # degrees between axes of swing
    round_: float = 0.5                # minor / major axis ratio above which a motion turns round
    amp_ratio: float = 2.0             # ratio of amplitudes
    min_stretch: int = 30              # 6.3 s at Tc = 0.21 s: shorter rhythm is a glimpse
    max_gap: int = 10                  # disorder bridged between stretches of one pattern (one hop)
    min_lasting: int = 60              # 12.6 s: the rhythm of an A run "lasts" to the run's end


RULE = Rule()


@dataclasses.dataclass(frozen=True)
class WindowFeatures:
    """Per window, arrays (..., W): the rhythm and the shape of the motion."""

    starts: np.ndarray       # (W,) first chaos step of each window
    rhythmicity: np.ndarray
    period: np.ndarray       # chaos steps; NaN where not rhythmic
    axis: np.ndarray         # principal axis, degrees in [0, 180)
    roundness: np.ndarray    # minor / major standard deviation
    sense: np.ndarray        # +1 anticlockwise, -1 clockwise (sign of the swept area)
    amplitude: np.ndarray    # sqrt(2 var) along the major axis (a sine's amplitude), metres


def window_features(xy, rule=None, window=WINDOW, hop=HOP, first=FIRST, max_lag=MAX_LAG, rhythm=None):
    """Features of (x, y) (..., n_steps, 2) in sliding windows; any batch axes. rhythm: the
    windows' (rhythmicity, period) of these xy by rhythm_windows with this rule's threshold, where
    already computed."""
    rule = rule or RULE
    xy = np.asarray(xy, np.float64)
    if rhythm is None:
        starts, r, period = rhythm_windows(xy, window, hop, first, max_lag, rule.threshold)
    else:
        starts, (r, period) = window_starts(xy.shape[-2], window, hop, first), rhythm
    W = xy[..., starts[:, None] + np.arange(window), :]               # (..., W, window, 2)
    c = W - W.mean(axis=-2, keepdims=True)
    cx, cy = c[..., 0], c[..., 1]
    minor, major, axis = principal_axes((cx * cx).mean(axis=-1), (cx * cy).mean(axis=-1), (cy * cy).mean(axis=-1))
    with np.errstate(invalid="ignore", divide="ignore"):
        roundness = np.sqrt(np.maximum(minor, 0) / major)
    area = (cx[..., :-1] * cy[..., 1:] - cy[..., :-1] * cx[..., 1:]).mean(axis=-1)
    return WindowFeatures(starts, r, period, axis, np.nan_to_num(roundness, nan=1.0), np.sign(area),
                          np.sqrt(2.0 * np.maximum(major, 0.0)))


def principal_axes(sxx, sxy, syy):
    """The eigenvalues (minor, major) of the covariance [[sxx, sxy], [sxy, syy]] and the major
    axis's direction in degrees [0, 180), in closed form, elementwise: for a batch of windows several
    times faster than einsum and np.linalg.eigh, and as exact (within 1e-15 of the major
    eigenvalue). A circle (sxx = syy, sxy = 0) has axis 0."""
    mid, half = (sxx + syy) / 2, np.hypot((sxx - syy) / 2, sxy)
    return mid - half, mid + half, np.degrees(np.arctan2(2 * sxy, sxx - syy) / 2) % 180.0


@dataclasses.dataclass(frozen=True)
class Pattern:
    """A rhythmic stretch of one run: chaos steps [start, end) and its pattern."""

    start: int
    end: int
    to_end: bool             # its last window is the run's last
    period: float            # chaos steps (median over its windows)
    axis: float              # degrees in [0, 180) (the windows' mean axis); NaN for a rotation
    sense: int               # rotation: +1 anticlockwise, -1 clockwise; a swing: 0
    amplitude: float         # metres

    @property
    def steps(self):
        return self.end - self.start


@dataclasses.dataclass(frozen=True)
class Stretches:
    """The patterns of a batch of runs as arrays (B, S), run b's first count[b] entries valid (in
    order of time), the rest padding; the fields of Pattern."""

    count: np.ndarray        # (B,) int
    start: np.ndarray
    end: np.ndarray
    to_end: np.ndarray
    period: np.ndarray
    axis: np.ndarray
    sense: np.ndarray
    amplitude: np.ndarray

    @property
    def steps(self):
        return self.end - self.start

    def at(self, j):
        """Stretch j of every run, as one pattern whose fields are (B,) arrays."""
        return dataclasses.replace(self, **{k: getattr(self, k)[:, j] for k in _FIELDS})

    def lists(self):
        """One list of Pattern per run."""
        cols = [getattr(self, k).tolist() for k in _FIELDS]
        return [[Pattern(*(c[b][j] for c in cols)) for j in range(n)] for b, n in enumerate(self.count.tolist())]


_FIELDS = ("start", "end", "to_end", "period", "axis", "sense", "amplitude")


def angle_between(d1, d2):
    """Difference of two axis directions (degrees mod 180), in [0, 90]; arrays elementwise."""
    d = np.abs(d1 - d2) % 180.0
    return np.minimum(d, 180.0 - d)


def same_pattern(p, q, rule=None):
    """Whether two patterns are the same: Pattern objects (a bool), or batches of patterns whose
    fields are arrays (an array, elementwise)."""
    rule = rule or RULE
    period = ~(np.abs(p.period - q.period) > rule.period_match * np.maximum(p.period, q.period))
    swing = ~((p.sense == 0) & (angle_between(p.axis, q.axis) >= rule.angle_tol))
    amplitude = np.maximum(p.amplitude, q.amplitude) <= rule.amp_ratio * np.maximum(np.minimum(p.amplitude, q.amplitude), 1e-12)
    same = period & (p.sense == q.sense) & swing & amplitude
    return bool(same) if np.ndim(same) == 0 else same


def _median(values, mask, n):
    """Median over the masked entries of the last axis (n of them, n > 0 where used), as
    np.median computes it: the middle value, or the mean of the two middle values."""
    s = np.sort(np.where(mask, values, np.inf), axis=-1)
    lo = np.take_along_axis(s, np.maximum((n - 1) // 2, 0)[..., None], axis=-1)[..., 0]
    hi = np.take_along_axis(s, np.maximum(n // 2, 0)[..., None], axis=-1)[..., 0]
    with np.errstate(invalid="ignore"):
        return np.where(n % 2 == 1, lo, (lo + hi) / 2)


def _mean(values, mask, n):
    """Mean over the masked entries of the last axis, to the bit as np.mean of those entries alone."""
    order = np.argsort(~mask, axis=-1, kind="stable")             # the masked entries first, in order
    packed = np.take_along_axis(values, order, axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return (row_sums(packed.reshape(-1, packed.shape[-1]), n.ravel()) / n.ravel()).reshape(n.shape)


def stretches(f, rule=None, window=WINDOW):
    """The rhythmic stretches of a batch of runs from their WindowFeatures f (arrays (B, W)): a
    stretch spans its windows, from the first one's start to the last one's end. Consecutive
    rhythmic windows of the pattern of a group's first window form a group; a group joins the
    previous stretch when at most rule.max_gap steps of disorder part them and its first window's
    pattern is that stretch's first one. One pass over the windows, all runs at once."""
    rule = rule or RULE
    B, W = f.period.shape
    ends = f.starts + window
    rhythmic = np.isfinite(f.period)
    rotating = f.roundness > rule.round_
    here = Pattern(None, None, None, f.period, np.where(rotating, np.nan, f.axis),
                   np.where(rotating, f.sense, 0.0), f.amplitude)
    window_pattern = lambda i: Pattern(None, None, None, *(getattr(here, k)[:, i] for k in _FIELDS[3:]))
    label = np.full((B, W), -1)                  # stretch of each rhythmic window
    n = np.zeros(B, int)
    last_end = np.zeros(B, int)                  # end of the last rhythmic window so far
    group = stretch = None                       # first windows' patterns of the current group, stretch
    for i in range(W):
        r, p = rhythmic[:, i], window_pattern(i)
        if group is None:
            new = r
            joins = np.zeros(B, bool)
        else:
            new = r & ~(rhythmic[:, i - 1] & same_pattern(group, p, rule))
            joins = new & (n > 0) & (f.starts[i] - last_end <= rule.max_gap) & same_pattern(stretch, p, rule)
        fresh = new & ~joins
        pick = lambda mask, old: p if old is None else Pattern(
            None, None, None, *(np.where(mask, getattr(p, k), getattr(old, k)) for k in _FIELDS[3:]))
        group, stretch = pick(new, group), pick(fresh, stretch)
        n += fresh
        label[:, i] = np.where(r, n - 1, -1)
        last_end = np.where(r, ends[i], last_end)
    S = max(int(n.max(initial=0)), 1)
    member = label[:, None, :] == np.arange(S)[None, :, None]   # (B, S, W)
    k = member.sum(axis=-1)
    first = np.argmax(member, axis=-1)
    last = W - 1 - np.argmax(member[..., ::-1], axis=-1)
    start, end = f.starts[first], ends[last]
    keep = (np.arange(S) < n[:, None]) & (end - start >= rule.min_stretch)
    rot = _median(f.roundness[:, None, :], member, k) > rule.round_
    doubled = np.broadcast_to(np.radians(2.0 * f.axis)[:, None, :], member.shape)   # axes are mod 180:
    axis = np.degrees(np.arctan2(_mean(np.sin(doubled), member, k),                  # average the doubled
                                 _mean(np.cos(doubled), member, k))) / 2.0 % 180.0   # angles
    sense = np.where(rot, np.sign(np.where(member, f.sense[:, None, :], 0.0).sum(axis=-1)), 0.0)
    fields = dict(start=start, end=end, to_end=last == W - 1, period=_median(f.period[:, None, :], member, k),
                  axis=np.where(rot, np.nan, axis), sense=sense.astype(int),
                  amplitude=_median(f.amplitude[:, None, :], member, k))
    order = np.argsort(~keep, axis=-1, kind="stable")           # drop glimpses, keep the order
    count = keep.sum(axis=-1)
    valid = np.arange(S) < count[:, None]                       # padding 0: no arithmetic on inf
    return Stretches(count, **{k_: np.where(valid, np.take_along_axis(v, order, axis=-1), 0).astype(v.dtype)
                               for k_, v in fields.items()})


def patterns(f, rule=None, window=WINDOW):
    """The rhythmic stretches of one run from its WindowFeatures f (arrays (W,)): a list of Pattern."""
    one = WindowFeatures(f.starts, *(np.asarray(getattr(f, k))[None] for k in _FEATURES))
    return stretches(one, rule, window).lists()[0]


def order_of(pats, tc, rule=None):
    """(class, onset in s, number of switches) of a run from its patterns."""
    d = _describe(_as_stretches(pats), tc, rule)
    return str(d["order_class"][0]), float(d["order_onset_s"][0]), int(d["n_switches"][0])


def _as_stretches(pats):
    S = max(len(pats), 1)
    types = dict(start=int, end=int, to_end=bool, period=np.float64, axis=np.float64, sense=int, amplitude=np.float64)
    return Stretches(np.array([len(pats)]), **{k: np.array([[getattr(p, k) for p in pats] + [0] * (S - len(pats))], t)
                                               for k, t in types.items()})


_FEATURES = ("rhythmicity", "period", "axis", "roundness", "sense", "amplitude")


def _instance(f, b):
    return WindowFeatures(f.starts, *(getattr(f, k)[b] for k in _FEATURES))


def classify(xy, tc, rule=None):
    """Orderliness class 'A', 'B' or 'C' and order onset in seconds (NaN for C) of one run."""
    cls, onset = classify_batch(np.asarray(xy)[None], tc, rule)
    return str(cls[0]), float(onset[0])


def batch_stretches(xy, rule=None, rhythm=None):
    """The Stretches of each run of a batch xy (B, n_steps, 2); none where a run is not finite
    or shorter than one window. rhythm: as for window_features (of xy with its non-finite runs
    set to 0)."""
    xy = np.asarray(xy, np.float64)
    finite = np.isfinite(xy).all(axis=(1, 2))
    if xy.shape[1] < WINDOW + FIRST:          # shorter than one window: no rhythm can be seen
        z = np.zeros((len(xy), 1))
        return Stretches(np.zeros(len(xy), int), z.astype(int), z.astype(int), z.astype(bool), z, z, z.astype(int), z)
    s = stretches(window_features(np.where(finite[:, None, None], xy, 0.0), rule, rhythm=rhythm), rule)
    return dataclasses.replace(s, count=np.where(finite, s.count, 0))


def run_patterns(xy, rule=None):
    """The patterns of each run of a batch xy (B, n_steps, 2): a list of lists of Pattern (an
    empty list where a run is not finite)."""
    return batch_stretches(xy, rule).lists()


def _describe(s, tc, rule=None):
    """describe_batch's columns from Stretches."""
    rule = rule or RULE
    B, S = s.start.shape
    valid = np.arange(S) < s.count[:, None]
    changes = np.zeros(B, int)
    distinct = np.zeros((B, S), bool)            # the first stretch of each distinct pattern
    for j in range(S):
        pj = s.at(j)
        if j:
            changes += valid[:, j] & ~same_pattern(s.at(j - 1), pj, rule)
        seen = np.zeros(B, bool)
        for i in range(j):
            seen |= distinct[:, i] & same_pattern(pj, s.at(i), rule)
        distinct[:, j] = valid[:, j] & ~seen
    steps = np.where(valid, s.steps, -1)
    main = np.argmax(steps, axis=-1)[:, None]                   # the first longest stretch
    has = s.count > 0
    lasting = (s.count == 1) & s.to_end[:, 0] & (s.steps[:, 0] >= rule.min_lasting)
    cls = np.where(~has, "C", np.where(lasting, "A", "B"))
    with np.errstate(invalid="ignore", divide="ignore"):
        dwell = np.where(valid, s.steps, 0).sum(axis=-1).astype(np.float64) / s.count * tc
    take = lambda v: np.take_along_axis(v, main, axis=-1)[:, 0]
    return {"order_class": cls, "order_onset_s": np.where(has, s.start[:, 0] * tc, np.nan),
            "n_patterns": distinct.sum(axis=-1).astype(np.int64), "n_switches": np.where(lasting, 0, changes).astype(np.int64),
            "mean_dwell_s": np.where(has, dwell, np.nan), "period_steps": np.where(has, take(s.period), np.nan),
            "axis_deg": np.where(has, take(s.axis), np.nan), "rotation": np.where(has, take(s.sense), 0).astype(np.int64)}


def describe_batch(xy, tc, rule=None, rhythm=None):
    """Table 2 and the patterns of a batch xy (B, n_steps, 2) as columns (B,): order_class,
    order_onset_s, n_patterns (distinct), n_switches, mean_dwell_s, and period_steps, axis_deg,
    rotation of the main pattern (the longest stretch: for an A run its only one). rhythm: as for
    batch_stretches."""
    return _describe(batch_stretches(xy, rule, rhythm), tc, rule)


def classify_batch(xy, tc, rule=None):
    """classify for a batch xy (B, n_steps, 2). Returns (classes (B,) str, onsets (B,) float)."""
    d = describe_batch(xy, tc, rule)
    return d["order_class"], np.asarray(d["order_onset_s"], np.float64)
