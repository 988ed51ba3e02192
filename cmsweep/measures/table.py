"""Every per-instance measure of a batch of runs, as columns: what a row of instances.parquet
holds besides the parameters.

  lyap_x, lyap_y, lyap_max, lyap_singular, ordered   the paper's time-series measure (order.py)
  lyap_true                                          tangent-space exponent of the full system
  true_ordered                                       lyap_true <= order.DELTA
  order_class, order_onset_s                         Table 2 class by the stated rule (order.py)
  n_patterns, n_switches, mean_dwell_s               the rhythmic stretches: distinct patterns,
                                                     changes of pattern, mean duration (s)
  period_steps, axis_deg, rotation                   the main pattern: period (chaos steps), axis
                                                     of swing (degrees), sense of turning (+1, -1;
                                                     0 for a swing); NaN / 0 without rhythm
  rhythmicity, rhythm_period_steps                   of (x, y) over steps 150.. (rhythm.py; the
                                                     second half for runs under 300 steps)
  still                                              the body is at rest over those steps: x and
                                                     y move less than motion.STILL peak to peak
  n_clusters                                         element clusters at the end (clusters.py)
  max_bend_rad                                       bodies with a pivoting link (the muscle
                                                     joint): its largest bend (motion.max_bend)
  diverged                                           a non-finite state appeared; measures NaN
Mobile bodies (a free-floating global body: the insect) add locomotion.COLUMNS and legs.COLUMNS
(with the trace's yaw, where it has one, for the direction of travel in the torso frame),
goal-directed bodies also locomotion.GOAL_COLUMNS and legs.GOAL_COLUMNS; `columns(body)` lists what
a body's rows hold.
"""

import numpy as np

from cmsweep.measures import batch, legs, locomotion
from cmsweep.measures.batch import map_runs
from cmsweep.measures.clusters import count_clusters
from cmsweep.measures.motion import STILL, bend_lever, max_bend
from cmsweep.measures.order import DELTA, describe_batch, paper_measure_start, run_patterns
from cmsweep.measures.rhythm import FIRST, WINDOW, rhythm_peak, rhythm_peak_start, rhythm_windows_start

# The measures need windows of 40 steps and >= 33 samples for k = 30 neighbours after the first
# 10 steps; below this the analysis is not meaningful and a sweep refuses to run.
MIN_STEPS = 60

ORDER_COLUMNS = ("order_class", "order_onset_s", "n_patterns", "n_switches", "mean_dwell_s", "period_steps",
                 "axis_deg", "rotation")
COLUMNS = ("lyap_x", "lyap_y", "lyap_max", "lyap_singular", "ordered", "lyap_true", "true_ordered",
           *ORDER_COLUMNS, "rhythmicity", "rhythm_period_steps", "still", "n_clusters", "diverged")


def is_mobile(body):
    """Whether the global body moves freely on the plane (its tree hangs from a free joint)."""
    from cmsweep.model.body import free_root
    return free_root(body) is not None


def columns(body):
    cols = COLUMNS
    if body is not None and bend_lever(body) is not None:
        cols += ("max_bend_rad",)
    if body is not None and is_mobile(body):
        cols += locomotion.COLUMNS + legs.COLUMNS
    if body is not None and body.goal is not None:
        cols += locomotion.GOAL_COLUMNS + legs.GOAL_COLUMNS
    return cols


def is_still(xy):
    """At rest over the late steps (those of `rhythmicity`): x and y move less than STILL peak to
    peak. Class C by the rule (no rhythm), but a fixed point, not chaos: this tells them apart."""
    late = min(150, xy.shape[-2] // 2)
    return np.ptp(xy[..., late:, :], axis=-2).max(axis=-1) < STILL


def judge(xy, tc):
    """The order of one trace xy (n_steps, 2), as `python -m cmsweep classify` prints it: the class
    and the columns of instances.parquet that describe it, and its patterns."""
    xy = np.asarray(xy, np.float64)
    if not np.isfinite(xy).all():
        raise ValueError("the trace has non-finite values")
    d = {k: v[0].item() for k, v in describe_batch(xy[None], tc).items()}
    pats = run_patterns(xy[None])[0]
    return {"class": d.pop("order_class"), "still": bool(is_still(xy)), "onset_s": d.pop("order_onset_s"),
            "period_steps": d.pop("period_steps"), "switches": d.pop("n_switches"), **d,
            "patterns": [{"start_s": p.start * tc, "end_s": p.end * tc, "period_steps": p.period,
                          "axis_deg": p.axis, "rotation": p.sense, "amplitude": p.amplitude} for p in pats]}


def _late(n_steps):
    return min(150, n_steps // 2)          # the late window of rhythm.py, shortened for short runs


def _host_columns(xy, u_out, bad, tc, window_rhythm=None, late_rhythm=None):
    """The NumPy columns of a chunk of runs: classes, rhythm, rest, clusters. window_rhythm,
    late_rhythm: the rhythm of the windows and of the late steps of clean (below), where already
    computed (analyse computes them for the whole batch at once, on the JAX device)."""
    clean = np.where(bad[:, None, None], 0.0, xy)
    out = describe_batch(np.where(bad[:, None, None], np.nan, xy), tc, rhythm=window_rhythm)
    r, period = late_rhythm if late_rhythm is not None else rhythm_peak(clean, _late(xy.shape[1]))
    out["rhythmicity"], out["rhythm_period_steps"] = np.where(bad, np.nan, r), np.where(bad, np.nan, period)
    out["still"] = ~bad & is_still(clean)
    out["n_clusters"] = np.where(bad, -1, count_clusters(u_out))
    return out


def device_start(clean):
    """The measures analyse runs on the JAX device, dispatched asynchronously: the rhythm first
    (the host's columns wait for it; the late steps' single block before the windows, so that
    the host's first chunks need only the windows' first device chunk), then the Lyapunov
    estimates, which a GPU computes while the host works. clean: (B, steps, 2) without NaNs.
    Returns (windows, late, lyap): waiters (batch.start_in_chunks; windows None for runs too
    short for a window)."""
    late = rhythm_peak_start(clean, _late(clean.shape[1]))
    windows = rhythm_windows_start(clean) if clean.shape[1] >= WINDOW + FIRST else None
    return windows, late, paper_measure_start(clean)


def host_columns(xy, u_out, bad, tc, windows, late):
    """The host's columns of every run (_host_columns over chunks on the worker threads or
    processes of batch.map_runs), given the rhythm waiters of device_start: each chunk waits only
    for its own runs' rhythm, so the host starts while the device is still on the later runs."""
    def inputs(rows):
        return tc, (tuple(windows(rows)[1:]) if windows else None), late(rows)

    return map_runs(_host_columns, [xy, u_out, bad], inputs=inputs, allow_processes=True)


def start_host_workers():
    """Start the worker processes of host_columns ahead of the first analyse (batch.start_workers;
    nothing where its workers are threads)."""
    batch.start_workers(__name__)


def analyse(trace, tc, body=None):
    """trace: a batched Trace (NumPy). Returns a dict of (B,) arrays, one per entry of
    columns(body) (COLUMNS when no body is given)."""
    xy = np.asarray(trace.xy, np.float64)
    bad = np.asarray(trace.diverged, bool) | ~np.isfinite(xy).all(axis=(1, 2))
    clean = np.where(bad[:, None, None], 0.0, xy)           # keep NaNs out of the batched estimators
    windows, late, lyap = device_start(clean)
    u_out = np.asarray(trace.u_out)
    out = host_columns(xy, u_out, bad, tc, windows, late)
    out |= lyap()
    for key in ("lyap_x", "lyap_y", "lyap_max"):
        out[key] = np.where(bad, np.nan, out[key])
    out["lyap_singular"] = out["lyap_singular"] & ~bad
    out["ordered"] = out["ordered"] & ~bad
    lam = np.broadcast_to(np.asarray(trace.lyap_true, np.float64), bad.shape)
    out["lyap_true"] = np.where(bad, np.nan, lam)
    out["true_ordered"] = out["lyap_true"] <= DELTA
    out["diverged"] = bad
    lever = bend_lever(body) if body is not None else None
    if lever is not None:
        out["max_bend_rad"] = np.where(bad, np.nan, max_bend(clean, *lever))
    if body is not None and is_mobile(body):
        out |= locomotion.analyse_locomotion(xy, u_out, tc, bad)
        yaw = getattr(trace, "yaw", None)        # None in traces saved before it was recorded
        out |= legs.analyse_legs(xy, np.asarray(trace.u_out), tc, legs.leg_azimuth(body), bad,
                                 yaw=None if yaw is None else np.asarray(yaw, np.float64))
    if body is not None and body.goal is not None:
        out |= locomotion.analyse_goal(body.goal, np.where(bad[:, None, None], np.nan, xy), tc)
        out |= legs.analyse_heading(body.goal, np.where(bad[:, None, None], np.nan, xy), tc)
    return {k: out[k] for k in columns(body)}
