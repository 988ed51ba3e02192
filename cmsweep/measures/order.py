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

from cmsweep.measures.lyapunov import lyap_spec_batch
from cmsweep.measures.rhythm import FIRST, HOP, MAX_LAG, RHYTHMIC, WINDOW, rhythm_windows

DELTA = 0.02
LYAP_START, LYAP_STOP = 10, 310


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


def window_features(xy, rule=None, window=WINDOW, hop=HOP, first=FIRST, max_lag=MAX_LAG):
    """Features of (x, y) (..., n_steps, 2) in sliding windows; any batch axes."""
    rule = rule or RULE
    xy = np.asarray(xy, np.float64)
    starts, r, period = rhythm_windows(xy, window, hop, first, max_lag, rule.threshold)
    W = xy[..., starts[:, None] + np.arange(window), :]               # (..., W, window, 2)
    c = W - W.mean(axis=-2, keepdims=True)
    cov = np.einsum("...ti,...tj->...ij", c, c) / window
    evals, evecs = np.linalg.eigh(cov)
    major = evecs[..., :, 1]
    axis = np.degrees(np.arctan2(major[..., 1], major[..., 0])) % 180.0
    with np.errstate(invalid="ignore", divide="ignore"):
        roundness = np.sqrt(np.maximum(evals[..., 0], 0) / evals[..., 1])
    area = (c[..., :-1, 0] * c[..., 1:, 1] - c[..., :-1, 1] * c[..., 1:, 0]).mean(axis=-1)
    return WindowFeatures(starts, r, period, axis, np.nan_to_num(roundness, nan=1.0), np.sign(area),
                          np.sqrt(2.0 * np.maximum(evals[..., 1], 0.0)))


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


def angle_between(d1, d2):
    """Difference of two axis directions (degrees mod 180), in [0, 90]."""
    d = abs(d1 - d2) % 180.0
    return min(d, 180.0 - d)


def same_pattern(p, q, rule=None):
    """Whether two patterns (Pattern, or one window's features as a Pattern) are the same."""
    rule = rule or RULE
    if abs(p.period - q.period) > rule.period_match * max(p.period, q.period):
        return False
    if p.sense != q.sense:
        return False
    if p.sense == 0 and angle_between(p.axis, q.axis) >= rule.angle_tol:
        return False
    lo, hi = sorted((p.amplitude, q.amplitude))
    return hi <= rule.amp_ratio * max(lo, 1e-12)


def _window_pattern(f, i, end, round_):
    rotating = f.roundness[i] > round_
    return Pattern(int(f.starts[i]), end, False, float(f.period[i]), float("nan") if rotating else float(f.axis[i]),
                   int(f.sense[i]) if rotating else 0, float(f.amplitude[i]))


def _summary(f, idx, start, end, to_end, round_):
    """The Pattern of windows idx, spanning chaos steps [start, end)."""
    rotating = np.median(f.roundness[idx]) > round_
    doubled = np.radians(2.0 * f.axis[idx])          # axes are mod 180: average the doubled angles
    axis = float(np.degrees(np.arctan2(np.sin(doubled).mean(), np.cos(doubled).mean())) / 2.0 % 180.0)
    sense = int(np.sign(np.sum(f.sense[idx]))) if rotating else 0
    return Pattern(int(start), int(end), bool(to_end), float(np.median(f.period[idx])),
                   float("nan") if rotating else axis, sense, float(np.median(f.amplitude[idx])))


def patterns(f, rule=None, window=WINDOW):
    """The rhythmic stretches of one run from its WindowFeatures f (arrays (W,)): a stretch spans
    its windows, from the first one's start to the last one's end."""
    rule = rule or RULE
    W = len(f.starts)
    ends = f.starts + window
    rhythmic = np.isfinite(f.period)
    groups = []                                   # [first window, last window, reference Pattern]
    for i in range(W):
        if not rhythmic[i]:
            continue
        here = _window_pattern(f, i, int(ends[i]), rule.round_)
        if groups and groups[-1][1] == i - 1 and same_pattern(groups[-1][2], here, rule):
            groups[-1][1] = i
        else:
            groups.append([i, i, here])
    merged = []                                   # bridge short gaps between stretches of one pattern
    for g in groups:
        if merged and f.starts[g[0]] - ends[merged[-1][1]] <= rule.max_gap and same_pattern(merged[-1][2], g[2], rule):
            merged[-1][1] = g[1]
        else:
            merged.append(list(g))
    out = []
    for first, last, _ in merged:
        start, end = int(f.starts[first]), int(ends[last])
        if end - start >= rule.min_stretch:
            idx = np.flatnonzero(rhythmic[first:last + 1]) + first
            out.append(_summary(f, idx, start, end, last == W - 1, rule.round_))
    return out


def order_of(pats, tc, rule=None):
    """(class, onset in s, number of switches) of a run from its patterns."""
    rule = rule or RULE
    switches = sum(not same_pattern(p, q, rule) for p, q in zip(pats, pats[1:]))
    if not pats:
        return "C", float("nan"), 0
    if len(pats) == 1 and pats[0].to_end and pats[0].steps >= rule.min_lasting:
        return "A", pats[0].start * tc, 0
    return "B", pats[0].start * tc, switches


def _instance(f, b):
    return WindowFeatures(f.starts, *(getattr(f, k)[b] for k in ("rhythmicity", "period", "axis", "roundness",
                                                                  "sense", "amplitude")))


def classify(xy, tc, rule=None):
    """Orderliness class 'A', 'B' or 'C' and order onset in seconds (NaN for C) of one run."""
    cls, onset = classify_batch(np.asarray(xy)[None], tc, rule)
    return str(cls[0]), float(onset[0])


def run_patterns(xy, rule=None):
    """The patterns of each run of a batch xy (B, n_steps, 2): a list of lists of Pattern (an
    empty list where a run is not finite)."""
    xy = np.asarray(xy, np.float64)
    finite = np.isfinite(xy).all(axis=(1, 2))
    if xy.shape[1] < WINDOW + FIRST:          # shorter than one window: no rhythm can be seen
        return [[] for _ in range(len(xy))]
    f = window_features(np.where(finite[:, None, None], xy, 0.0), rule)
    return [patterns(_instance(f, b), rule) if finite[b] else [] for b in range(len(xy))]


def describe_batch(xy, tc, rule=None):
    """Table 2 and the patterns of a batch xy (B, n_steps, 2) as columns (B,): order_class,
    order_onset_s, n_patterns (distinct), n_switches, mean_dwell_s, and period_steps, axis_deg,
    rotation of the main pattern (the longest stretch: for an A run its only one)."""
    cols = {k: [] for k in ("order_class", "order_onset_s", "n_patterns", "n_switches", "mean_dwell_s",
                            "period_steps", "axis_deg", "rotation")}
    for pats in run_patterns(xy, rule):
        cls, onset, switches = order_of(pats, tc, rule)
        distinct = []
        for p in pats:
            if not any(same_pattern(p, q, rule) for q in distinct):
                distinct.append(p)
        main = max(pats, key=lambda p: p.steps) if pats else None
        cols["order_class"].append(cls)
        cols["order_onset_s"].append(onset)
        cols["n_patterns"].append(len(distinct))
        cols["n_switches"].append(switches)
        cols["mean_dwell_s"].append(np.mean([p.steps for p in pats]) * tc if pats else np.nan)
        cols["period_steps"].append(main.period if main else np.nan)
        cols["axis_deg"].append(main.axis if main else np.nan)
        cols["rotation"].append(main.sense if main else 0)
    return {k: np.array(v, dtype=np.int64 if k in ("n_patterns", "n_switches", "rotation") else None)
            for k, v in cols.items()}


def classify_batch(xy, tc, rule=None):
    """classify for a batch xy (B, n_steps, 2). Returns (classes (B,) str, onsets (B,) float)."""
    d = describe_batch(xy, tc, rule)
    return d["order_class"], np.asarray(d["order_onset_s"], np.float64)
