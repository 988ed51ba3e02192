"""Locomotion measures of a mobile body (the insect robot, section 3.2), per instance, from the
body's (x, y) at every chaos step and the elements' outputs u_out.

  displacement       net distance from the first to the last chaos step (m)
  speed              net speed over the second half of the run (m/s): |xy_end - xy_mid| / time
  heading_deg        direction of that net motion (degrees, counter-clockwise from +x)
  heading_stability  1 - circular variance of the direction of motion over the second half:
                     mean resultant length of the unit displacements over LAG chaos steps
                     (1 = a straight line, 0 = no preferred direction)
  locomotion_onset_s the start of steady locomotion: the earliest time from which every window of
                     WINDOW chaos steps moves at >= MIN_SPEED with heading stability >= MIN_STABILITY,
                     to the end of the run and for at least MIN_STEADY_S, if the direction of that
                     whole stretch is stable too (its heading stability, the directions of all of
                     it pooled, >= MIN_STABILITY: the paper's "in a stable direction"; a robot
                     circling slowly passes every window, not this); NaN otherwise. A window's speed is its net displacement over its span, so a
                     window that walks only in its last part can pass: the onset can precede the
                     start of a walk by up to (1 - MIN_SPEED / speed) of a window (4 s for a walk
                     at 0.1 m/s)
  n_leg_groups,      legs whose outputs move together over the last SYNC_STEPS steps (Pearson
  largest_leg_group  correlation >= SYNC_CORR, linked transitively); the paper saw 3-4 hind legs
                     kick together
Goal-directed bodies add (goal.py): final and minimum distance to the goal, the time it was first
within the goal radius, and path efficiency (distance gained / path length until then).
"""

import numpy as np

from cmsweep.measures.batch import row_sums
from cmsweep.measures.clusters import components

LAG = 5               # chaos steps between the positions whose difference is a "direction of motion"
WINDOW = 30           # chaos steps (5.1 s at Tc = 0.17 s) of the onset windows
HOP = 5
MIN_SPEED = 0.02      # m/s: 5 % of the 0.4 m body diameter per second
MIN_STABILITY = 0.8
MIN_STEADY_S = 15.0   # a walk, not a lucky straight stretch of a random struggle
SYNC_STEPS = 100
SYNC_CORR = 0.9

COLUMNS = ("displacement", "speed", "heading_deg", "heading_stability", "locomotion_onset_s",
           "n_leg_groups", "largest_leg_group")
GOAL_COLUMNS = ("goal_distance_end", "goal_distance_min", "goal_reached_s", "path_efficiency")


def _stability(d):
    """Mean resultant length of the directions of displacement vectors d (..., K, 2)."""
    norm = np.linalg.norm(d, axis=-1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        unit = np.where(norm > 1e-12, d / norm, np.nan)
    n = np.isfinite(unit[..., 0]).sum(axis=-1)[..., None]
    with np.errstate(invalid="ignore", divide="ignore"):     # no motion at all: NaN, no warning
        return np.linalg.norm(np.nansum(unit, axis=-2) / np.where(n > 0, n, np.nan), axis=-1)


def window_motion(xy, tc, window=WINDOW, hop=HOP):
    """Speed (m/s) and heading stability in sliding windows of xy (B, T, 2): arrays (B, W), starts."""
    starts = np.arange(0, xy.shape[1] - window + 1, hop)
    idx = starts[:, None] + np.arange(window)
    W = xy[:, idx]                                              # (B, W, window, 2)
    speed = np.linalg.norm(W[:, :, -1] - W[:, :, 0], axis=-1) / ((window - 1) * tc)
    stability = _stability(W[:, :, LAG:] - W[:, :, :-LAG])
    return speed, stability, starts


def locomotion_onset(speed, stability, starts, tc, xy=None):
    """Time of the first window from which every later window is steady (NaN if the last is not);
    xy (B, T, 2), if given: the motion from that first window's start to the end of the run must
    also keep its direction (stability_from >= MIN_STABILITY). (Not from a later window: the
    stretch from a later start is shorter and straighter, and a slow circle would pass.)"""
    steady = (speed >= MIN_SPEED) & (stability >= MIN_STABILITY)
    # index of the first window of the final all-steady run
    tail = np.flip(np.cumprod(np.flip(steady, axis=1), axis=1), axis=1).astype(bool)
    first = np.argmax(tail, axis=1)
    onset = starts[first] * tc
    end = (starts[-1] + WINDOW) * tc
    ok = tail[:, -1] & (end - onset >= MIN_STEADY_S)
    if xy is not None:
        ok &= stability_from(xy, starts[first]) >= MIN_STABILITY
    return np.where(ok, onset, np.nan)


def stability_from(xy, start):
    """Heading stability of each instance's motion from chaos step start (B,) to the end of the
    run: _stability of its displacements over LAG steps from there on, pooled (NaN where none moves)."""
    d = np.asarray(xy[:, LAG:] - xy[:, :-LAG], np.float64)
    before = np.arange(d.shape[1])[None, :] < np.asarray(start)[:, None]
    return _stability(np.where(before[..., None], np.nan, d))


def stretch_stability(xy, starts):
    """stability_from for every start of `starts` (the same for all instances): (B, len(starts))."""
    return np.stack([stability_from(xy, np.full(len(xy), s)) for s in starts], axis=1)


def leg_labels(u_out, steps=SYNC_STEPS, corr=SYNC_CORR):
    """Synchronised legs of a batch u_out (B, T, N): each leg's group as its smallest leg (B, N).
    A leg whose output is constant over the window forms a group with the other constant legs of
    the same value (frozen together), else stands alone."""
    x = np.asarray(u_out, np.float64)[:, -steps:]
    centred = x - x.mean(axis=1, keepdims=True)
    sd = np.sqrt((centred ** 2).mean(axis=1))
    moving = sd > 1e-9
    with np.errstate(invalid="ignore", divide="ignore"):     # runs shorter than steps too
        c = (centred.transpose(0, 2, 1) @ centred) / x.shape[1] / (sd[:, :, None] * sd[:, None, :])
    both = moving[:, :, None] & moving[:, None, :]
    linked = np.where(both, c >= corr, False)
    still = ~moving
    linked |= still[:, :, None] & still[:, None, :] & (np.abs(x[:, -1, :, None] - x[:, -1, None, :]) < 1e-6)
    return components(linked)[0]


def leg_groups(u_out, steps=SYNC_STEPS, corr=SYNC_CORR):
    """Groups of synchronised legs from u_out (T, N): a list of sorted index tuples, largest first."""
    label = leg_labels(np.asarray(u_out)[None], steps, corr)[0]
    groups = [tuple(np.flatnonzero(label == g)) for g in np.unique(label)]
    return sorted(groups, key=lambda g: (-len(g), g))


def analyse_locomotion(xy, u_out, tc, bad):
    """Columns of COLUMNS for a batch: xy (B, T, 2), u_out (B, T, N), bad (B,) diverged."""
    xy = np.where(bad[:, None, None], np.nan, np.asarray(xy, np.float64))
    T = xy.shape[1]
    mid = T // 2
    net = xy[:, -1] - xy[:, mid]
    out = {"displacement": np.linalg.norm(xy[:, -1] - xy[:, 0], axis=-1),
           "speed": np.linalg.norm(net, axis=-1) / ((T - 1 - mid) * tc),
           "heading_deg": np.degrees(np.arctan2(net[:, 1], net[:, 0])) % 360.0,
           "heading_stability": _stability(xy[:, mid + LAG:] - xy[:, mid:-LAG])}
    if T >= WINDOW:
        speed, stability, starts = window_motion(xy, tc)
        out["locomotion_onset_s"] = locomotion_onset(speed, stability, starts, tc, xy)
    else:
        out["locomotion_onset_s"] = np.full(len(xy), np.nan)
    label = leg_labels(u_out)
    n = label.shape[1]
    sizes = (label[:, :, None] == np.arange(n)).sum(axis=1)                 # (B, N): legs per group
    out["n_leg_groups"] = np.where(bad, -1, (sizes > 0).sum(axis=1))
    out["largest_leg_group"] = np.where(bad, -1, sizes.max(axis=1))
    return out


def analyse_goal(goal, xy, tc):
    """Columns of GOAL_COLUMNS: xy (B, T, 2) of a goal-directed run starting near (0, 0)."""
    xy = np.asarray(xy, np.float64)
    dist = np.hypot(xy[..., 0] - goal.xy[0], xy[..., 1] - goal.xy[1])         # (B, T)
    inside = dist <= goal.radius
    reached = inside.any(axis=1)
    first = np.argmax(inside, axis=1)
    end = np.where(reached, first, xy.shape[1] - 1)
    step_len = np.linalg.norm(np.diff(xy, axis=1), axis=-1)
    path = row_sums(step_len, end)
    gained = dist[:, 0] - dist[np.arange(len(xy)), end]
    with np.errstate(invalid="ignore", divide="ignore"):
        efficiency = np.where(path > 0, gained / path, np.nan)
    return {"goal_distance_end": dist[:, -1], "goal_distance_min": np.nanmin(dist, axis=1),
            "goal_reached_s": np.where(reached, (first + 1) * tc, np.nan), "path_efficiency": efficiency}
