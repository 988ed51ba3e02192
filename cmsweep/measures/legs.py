"""Leg measures of the insect robot (section 3.2, Figs 14-16; section 4.1): which legs kick
together and where they sit relative to the direction of travel, how the legs of the symmetric
body differentiate into roles, and, for goal runs, how often the heading turns away from the goal
and how fast it turns back. Per instance, batched: inputs have a leading instance axis, every
function returns a dict of (B,) arrays; a diverged run (`bad`) gets NaN (False for `recovered`).

Inputs: xy (B, T, 2) the torso's centre of mass per chaos step, u_out (B, T, N) the elements'
outputs, tc (s per chaos step), azimuth (N,) the direction of each element's leg in the torso
frame (`leg_azimuth(body)`), optionally yaw (B, T) the torso's heading about z per chaos step.

The torso's yaw (Trace.yaw) matters: without it, "hind" would be taken relative to the direction
of travel in the world frame as if the torso kept its initial orientation, which is wrong by its
accumulated rotation (on reference-backend runs of Fig. 14, 8 ICs, the largest |yaw| was 19-78
degrees within the first 200 steps and 48-159 within 600: one to five leg spacings of 30
degrees; on the 4 walking runs the true yaw gives hind_share 1 in all four, yaw = 0 gives 0.75,
0.44, 1.0, 1.0). measures.table passes the trace's yaw; yaw None (traces saved without it) falls
back to yaw = 0.

Late window: the last LATE_STEPS = locomotion.SYNC_STEPS (100, 17 s at Tc = 0.17 s) chaos steps,
the window in which locomotion.py groups legs; shorter runs use all their steps.

COLUMNS (every mobile body):
  sync_group_size    legs in the kicking group: among the groups of >= 2 synchronised legs (below),
                     the one with the most legs in the hind half; ties go to the group whose legs
                     point most backward (the smallest sum of cos(leg direction - direction of
                     travel)). Ties matter: the hind half holds 6 of 12 legs, so a 3-leg group
                     right behind ties with the 3 flank legs of the 9-leg group opposite it.
                     0 when no two legs are synchronised.
  n_hind_sync        legs of the kicking group in the hind half: the half of the rim behind the
                     direction of travel, cos(leg direction - direction of travel) < -1e-9 (a leg
                     exactly at +-90 degrees is on neither half). The paper's "3 or 4 hind legs"
                     reads n_hind_sync in {3, 4} with hind_share 1.
  hind_share         n_hind_sync / sync_group_size (NaN when no group)
  sync_azimuth_deg   direction of the kicking group's summed leg unit vectors relative to the
                     direction of travel, 0..180 degrees: 180 = centred right behind, 0 = in front;
                     NaN when that sum is shorter than 1e-6 of the group size (a group all round
                     the rim)
    These four are NaN when the direction of travel is undefined: the late window's net speed
    below locomotion.MIN_SPEED (0.02 m/s, the threshold of locomotion_onset_s); and, with yaw
    given, when the direction of travel in the torso frame is not steady over the window (mean
    resultant length of (direction of travel - yaw) below MIN_TORSO_STEADY = 0.9, i.e. the torso
    turned by more than about 25 degrees (circular s.d.) relative to its path).
    "Synchronised": Pearson correlation of two legs' late u_out >= SYNC_CORR = 0.96, linked
    transitively (locomotion.leg_groups; legs constant over the window group by equal value).
    Why 0.96 and not locomotion's 0.9: at a = 1.47 the logistic map's attractor is two bands the
    orbit alternates between every step, so two legs that merely share the band alternation
    correlate at |r| ~ 0.86 with nothing coupling them. Measured over the last 100 steps of
    reference runs (600 steps, 8 ICs each): without feedback (insect_nofb, eps = 0) the
    largest |r| of a run's 66 pairs is 0.90-0.94, so at 0.9 several independent pairs per run
    link by chance; within the groups of the walking Fig. 14 runs r >= 0.981, across them
    r <= -0.989. 0.96 is midway. In-phase legs of different amplitudes still correlate at 1:
    amplitude enters the roles below, not this.
  n_leg_roles        number of roles: legs clustered by complete linkage of the normalised RMS
                     distance of their late u_out series, D_ij = rms_t(u_i - u_j) / s, s the RMS
                     over legs of each leg's standard deviation; a role holds legs whose every
                     pair has D_ij <= ROLE_DIST = sqrt(2 (1 - SYNC_CORR)) = 0.28. Phase, amplitude
                     and mean level all count: for equal amplitudes D = sqrt(2 (1 - r)), so the
                     threshold is the synchrony threshold; in-phase legs whose amplitudes differ
                     by more than 0.28 s split. 1 = every leg does the same; a few = the legs of
                     the symmetric body settled into distinct roles; near N = no coordination
                     (every leg its own role, as uncoupled chaos). Legs with no motion (s < 1e-9)
                     are one role.
  role_spread        how different the settled roles are: the largest D between the mean series
                     of two roles of >= 2 legs (same normalisation); 0 with fewer than two such
                     roles. About 2 for two anti-phase roles of equal amplitude, |a1 - a2| / s
                     for in-phase roles of amplitudes a1, a2.

  pattern_lock_s     when the legs' phase pattern stops changing: the pattern at step t is which
                     pairs of legs move the same way, the signs of each leg's change of u_out
                     from step t - 1 to t multiplied pairwise (a leg whose output does not change,
                     |change| < 1e-9, moves neither way); pattern_lock_s is the time (s) at which
                     the last pattern of the run first appears, measured from the first pattern
                     (step 1), so 0 for a pattern that never changes; NaN if the pattern changes
                     at the run's last step (still changing). The time before it is Fig. 14's
                     "initial chaotic period". Why the pattern and not the values: at a = 1.47
                     u_out alternates between the two bands of the logistic map's attractor every
                     step, chaotic within them; without feedback each leg keeps the band phase its
                     initial condition gave it (pattern_lock_s 0 in every run, 8 ICs), with Fig.
                     14's feedback the legs' phases reorganise over the first seconds and then
                     lock (0.3-9.0 s, 8 ICs, the `mujoco` backend).
  phase_majority     legs in the larger of the two phase groups at the run's end: the legs whose
                     u_out rose over the last step against those whose did not (the band the
                     leg is in; phase_split). 12 (N) = all legs in one phase, a hopper; 6 = an
                     even split. Without feedback at a < 1.544 an unequal split drives the disc
                     like a vibration conveyor toward the majority (analysis/results/phase_split).
  phase_minority_arc whether the smaller phase group is one contiguous arc of the rim (1.0 / 0.0;
                     NaN when all legs share a phase): adjacent legs kicking together.

The time to steady locomotion is locomotion.COLUMNS' `locomotion_onset_s` (windows of 30 steps
with speed >= 0.02 m/s and straightness >= 0.8 to the end of the run, for >= 15 s); it is not
repeated here.

GOAL_COLUMNS (goal-directed bodies, section 3.2.3 "recovers its direction after losing it"):
the direction of travel at step t is the displacement xy[t + H] - xy[t - H] (H = HEADING_SPAN / 2,
a span of 12 steps = 2.04 s: it averages over the legs' step-to-step alternation, u_out's
period-2 band structure), and
the heading error is its angle to the direction from xy[t] to the goal. Only steps where that
span moves at >= locomotion.MIN_SPEED count; slower steps neither start nor end anything (the
heading of a robot that barely moves is noise, and stalling is not turning away). Steps from the
first one within the goal radius on are left out (the direction to the goal means nothing there).
  goal_acquired_s    the time (s, end of the step) of the first step of the first stretch of
                     ACQUIRE_S = 5 s of consecutive moving steps with heading error < BACK_DEG
                     = 45 degrees: the robot has found the goal direction; losses are counted
                     only after it (the initial chaotic period is not a loss). NaN if never.
  n_heading_losses   losses after acquisition: the heading error rises above LOSS_DEG = 90
                     degrees (the robot moves with no component toward the goal: its distance
                     grows) and the episode lasts until the error is back below BACK_DEG = 45
                     degrees (hysteresis: one wobble at the threshold is one episode). Episodes
                     shorter than LOSS_MIN_S = 2 s are swerves, not losses. A loss still open at
                     the end counts. NaN if the heading was never acquired.
  mean_recovery_s    mean duration (s) of the recovered losses, from the first step above 90
                     degrees to the first step back below 45 degrees: the time to turn back.
                     NaN when no loss was recovered.
  recovered          the heading was acquired and every loss was recovered before the run ended
                     (True with no losses; False if never acquired or diverged)
  max_heading_error_deg  the largest heading error (degrees) of the moving steps after
                     acquisition (before the goal): how far off the heading got, loss or not.
                     NaN if never acquired.
"""

import math

import numpy as np
from scipy.cluster.hierarchy import fcluster, linkage
from scipy.spatial.distance import squareform

from cmsweep.measures import locomotion

LATE_STEPS = locomotion.SYNC_STEPS      # 100 chaos steps: the late window
SYNC_CORR = 0.96                        # synchronised legs (module docstring: why not 0.9)
ROLE_DIST = math.sqrt(2.0 * (1.0 - SYNC_CORR))
HIND_EPS = 1e-9                         # cos below -HIND_EPS: behind
MIN_SPEED = locomotion.MIN_SPEED        # m/s: slower, no direction of travel
MIN_TORSO_STEADY = 0.9                  # with yaw: steadiness of the travel direction in the torso frame
HEADING_SPAN = 12                       # chaos steps (2.04 s) of a direction of travel (goal runs)
LOSS_DEG = 90.0
BACK_DEG = 45.0
LOSS_MIN_S = 2.0
ACQUIRE_S = 5.0
STILL_CHANGE = 1e-9                     # |u_out| change of a leg that moves neither way

COLUMNS = ("sync_group_size", "n_hind_sync", "hind_share", "sync_azimuth_deg", "n_leg_roles", "role_spread",
           "pattern_lock_s", "phase_majority", "phase_minority_arc")
GOAL_COLUMNS = ("goal_acquired_s", "n_heading_losses", "mean_recovery_s", "recovered", "max_heading_error_deg")


def leg_azimuth(body):
    """(N,) direction (rad) of each element's leg in the torso frame: where the body of the
    actuator's joint sits on the torso (as model.goal's leg_azimuth)."""
    m = body.mj_model
    leg_body = m.jnt_bodyid[m.actuator_trnid[body.actuator_ids, 0]]
    return np.arctan2(m.body_pos[leg_body, 1], m.body_pos[leg_body, 0])


def travel_direction(xy, tc, yaw=None, steps=LATE_STEPS):
    """Direction of travel over the last `steps` of xy (B, T, 2) in the torso frame (rad, (B,)),
    NaN where it is undefined (module docstring). Without yaw the torso frame is the world frame."""
    xy = np.asarray(xy, np.float64)
    w = min(steps, xy.shape[1])
    net = xy[:, -1] - xy[:, -w]
    speed = np.linalg.norm(net, axis=-1) / (max(w - 1, 1) * tc)
    heading = np.arctan2(net[:, 1], net[:, 0])
    if yaw is not None:
        rel = np.exp(1j * (heading[:, None] - np.asarray(yaw, np.float64)[:, -w:]))
        mean = rel.mean(axis=1)
        heading = np.where(np.abs(mean) >= MIN_TORSO_STEADY, np.angle(mean), np.nan)
    with np.errstate(invalid="ignore"):
        return np.where(speed >= MIN_SPEED, heading, np.nan)


def kick_group(groups, azimuth, heading):
    """The kicking group of one run: (size, hind legs, relative azimuth in degrees) of the group
    of >= 2 legs with the most hind legs, ties to the most backward; (0, 0, NaN) without one."""
    c = np.cos(np.asarray(azimuth) - heading)
    s = np.sin(np.asarray(azimuth) - heading)
    best = None
    for g in groups:
        if len(g) < 2:
            continue
        g = list(g)
        key = (int((c[g] < -HIND_EPS).sum()), -c[g].sum())
        if best is None or key > best[0]:
            best = (key, g)
    if best is None:
        return 0, 0, np.nan
    (n_hind, _), g = best
    vx, vy = c[g].sum(), s[g].sum()
    rel = math.degrees(math.atan2(abs(vy), vx)) if math.hypot(vx, vy) > 1e-6 * len(g) else np.nan
    return len(g), n_hind, rel


def roles(u_late):
    """(n_roles, role_spread) of one run's late u_out (W, N) (module docstring)."""
    x = np.asarray(u_late, np.float64)
    scale = math.sqrt(np.mean(x.var(axis=0)))
    if scale < 1e-9:
        return 1, 0.0
    d = np.sqrt(np.mean((x[:, :, None] - x[:, None, :]) ** 2, axis=0)) / scale
    d = 0.5 * (d + d.T)
    np.fill_diagonal(d, 0.0)
    label = fcluster(linkage(squareform(d, checks=False), method="complete"), ROLE_DIST, criterion="distance")
    centres = [x[:, label == k].mean(axis=1) for k in np.unique(label) if (label == k).sum() >= 2]
    spread = max((math.sqrt(np.mean((a - b) ** 2)) / scale for i, a in enumerate(centres)
                  for b in centres[i + 1:]), default=0.0)
    return len(np.unique(label)), spread


def pattern_lock(u_out, tc):
    """pattern_lock_s (module docstring) of u_out (B, T, N): (B,) seconds."""
    d = np.diff(np.asarray(u_out, np.float64), axis=1)
    way = np.sign(np.where(np.abs(d) < STILL_CHANGE, 0.0, d))                 # (B, T - 1, N): steps 1 .. T - 1
    pattern = way[..., :, None] * way[..., None, :]
    same = (pattern[:, 1:] == pattern[:, :-1]).all(axis=(-1, -2))            # (B, T - 2): step j + 2 as j + 1
    if same.shape[1] == 0:
        return np.zeros(len(d))
    tail = np.flip(np.cumprod(np.flip(same, axis=1), axis=1), axis=1).astype(bool)
    first = np.argmax(tail, axis=1)                  # the last pattern first appears at step first + 1
    first = np.where(tail.all(axis=1), 0, first + 1)
    return np.where(tail[:, -1], first * tc, np.nan)


def phase_split(u_out):
    """The two phase groups at a run's end from u_out (T, N): (rising, a bool mask (N,) of the
    legs whose u_out rose over the last step; the minority's mask)."""
    u = np.asarray(u_out, np.float64)
    rising = u[-1] - u[-2] > 0
    return rising, (rising if rising.sum() <= (~rising).sum() else ~rising)


def phase_groups(u_out):
    """(phase_majority, phase_minority_arc) of one run's u_out (T, N), T >= 2 (module docstring)."""
    _, minority = phase_split(u_out)
    return len(minority) - int(minority.sum()), (float(one_arc(minority)) if minority.any() else np.nan)


def one_arc(mask):
    """Whether the True legs of a ring (N,) form one contiguous arc (none True: False; all: True)."""
    m = np.asarray(mask, bool)
    if not m.any() or m.all():
        return bool(m.all())
    return int(np.sum(m & ~np.roll(m, 1))) == 1          # one start of a run of True on the ring


def gallop_like(u_out, xy, tc, azimuth, yaw=None, end=None, steps=LATE_STEPS):
    """Fig. 16's "gallop-like locomotion", per instance: over the `steps` chaos steps before `end`
    (B,) (default the run's end), the legs move in two phase groups (the signs of their last change
    of u_out, legs.pattern_lock's pattern), each of at least two legs, one group ahead of the other
    along the direction of travel (the mean of cos(leg direction - direction of travel) of one
    group above 0, of the other below: a front-back lag). (B,) bool; False where the direction of
    travel is undefined (travel_direction)."""
    u_out, xy = np.asarray(u_out, np.float64), np.asarray(xy, np.float64)
    B, T, _ = xy.shape
    end = np.full(B, T) if end is None else np.asarray(end, int)
    out = np.zeros(B, bool)
    for i in range(B):
        e = int(min(max(end[i], 2), T))
        lo = max(0, e - steps)
        heading = travel_direction(xy[i:i + 1, lo:e], tc, None if yaw is None else np.asarray(yaw)[i:i + 1, lo:e], steps)[0]
        if not np.isfinite(heading):
            continue
        way = np.sign(np.where(np.abs(u_out[i, e - 1] - u_out[i, e - 2]) < STILL_CHANGE, 0.0, u_out[i, e - 1] - u_out[i, e - 2]))
        ahead = np.cos(np.asarray(azimuth) - heading)
        up, down = way > 0, way < 0
        if up.sum() >= 2 and down.sum() >= 2:
            out[i] = ahead[up].mean() * ahead[down].mean() < 0
    return out


def chaos_persists(u_out, periods=(1, 2, 3, 4), tol=1e-3, steps=LATE_STEPS, legs=None):
    """Per instance (B,) bool: over the last `steps` chaos steps at least one of `legs` (default
    all) has an output that repeats with none of `periods` (|u_out[t] - u_out[t - k]| <= tol at
    every step of the window): the elements are still chaotic, not locked into a cycle."""
    u = np.asarray(u_out, np.float64)[:, -steps:]
    if legs is not None:
        u = u[:, :, list(legs)]
    periodic = np.zeros(u.shape[::2], bool)                                  # (B, N)
    for k in periods:
        if u.shape[1] > k:
            periodic |= (np.abs(u[:, k:] - u[:, :-k]) <= tol).all(axis=1)
    return ~periodic.all(axis=1)


def analyse_legs(xy, u_out, tc, azimuth, bad, yaw=None):
    """COLUMNS for a batch: xy (B, T, 2), u_out (B, T, N), azimuth (N,) in the torso frame,
    bad (B,) diverged, yaw (B, T) the torso's heading or None (then assumed 0: module docstring)."""
    xy = np.asarray(xy, np.float64)
    u_out = np.asarray(u_out, np.float64)
    bad = np.asarray(bad, bool) | ~np.isfinite(xy).all(axis=(1, 2)) | ~np.isfinite(u_out).all(axis=(1, 2))
    if yaw is not None:
        yaw = np.asarray(yaw, np.float64)
        bad = bad | ~np.isfinite(yaw).all(axis=1)
    heading = travel_direction(np.where(bad[:, None, None], 0.0, xy), tc,
                               None if yaw is None else np.where(bad[:, None], 0.0, yaw))
    w = min(LATE_STEPS, u_out.shape[1])
    out = {k: np.full(len(xy), np.nan) for k in COLUMNS}
    out["pattern_lock_s"] = np.where(bad, np.nan, pattern_lock(np.where(bad[:, None, None], 0.0, u_out), tc))
    for i in np.flatnonzero(~bad):
        late = u_out[i, -w:]
        out["n_leg_roles"][i], out["role_spread"][i] = roles(late)
        if len(late) >= 2:
            out["phase_majority"][i], out["phase_minority_arc"][i] = phase_groups(late)
        if np.isfinite(heading[i]):
            size, n_hind, rel = kick_group(locomotion.leg_groups(late, w, SYNC_CORR), azimuth, heading[i])
            out["sync_group_size"][i], out["n_hind_sync"][i], out["sync_azimuth_deg"][i] = size, n_hind, rel
            out["hind_share"][i] = n_hind / size if size else np.nan
    return out


def heading_error(goal, xy, tc):
    """(error (B, T) in degrees, moving (B, T) bool) of the direction of travel against the
    direction to the goal; NaN and False at the H steps of each end, where no span is centred."""
    xy = np.asarray(xy, np.float64)
    B, T, _ = xy.shape
    h = HEADING_SPAN // 2
    err = np.full((B, T), np.nan)
    moving = np.zeros((B, T), bool)
    if T > 2 * h:
        d = xy[:, 2 * h:] - xy[:, :-2 * h]
        to_goal = np.asarray(goal.xy, np.float64) - xy[:, h:T - h]
        with np.errstate(invalid="ignore"):
            cross = d[..., 0] * to_goal[..., 1] - d[..., 1] * to_goal[..., 0]
            dot = (d * to_goal).sum(axis=-1)
            err[:, h:T - h] = np.degrees(np.abs(np.arctan2(cross, dot)))
            moving[:, h:T - h] = np.linalg.norm(d, axis=-1) / (2 * h * tc) >= MIN_SPEED
    return err, moving


def analyse_heading(goal, xy, tc, bad=None):
    """GOAL_COLUMNS for a batch: goal (model.goal.Goal: xy, radius), xy (B, T, 2); rows with
    non-finite xy (a diverged run, NaN from table.analyse) or bad get NaN / False."""
    xy = np.asarray(xy, np.float64)
    B, T, _ = xy.shape
    bad = ~np.isfinite(xy).all(axis=(1, 2)) | (False if bad is None else np.asarray(bad, bool))
    clean = np.where(bad[:, None, None], 0.0, xy)
    err, moving = heading_error(goal, clean, tc)
    dist = np.hypot(clean[..., 0] - goal.xy[0], clean[..., 1] - goal.xy[1])
    arrived = np.cumsum(dist <= goal.radius, axis=1) > 0
    live = moving & ~arrived & ~bad[:, None]
    with np.errstate(invalid="ignore"):
        toward = live & (err < BACK_DEG)
        away = live & (err > LOSS_DEG)
    n_acq = max(1, int(round(ACQUIRE_S / tc)))
    n_loss = LOSS_MIN_S / tc - 1e-9
    run = np.zeros(B, int)
    acquired = np.full(B, -1)
    lost_at = np.full(B, -1)                         # step the open episode began, -1 if none
    n_losses = np.zeros(B)
    total = np.zeros(B)
    n_recovered = np.zeros(B)
    for t in range(T):
        pre = acquired < 0
        run = np.where(toward[:, t], run + 1, 0)
        new = pre & (run >= n_acq)
        acquired = np.where(new, t - n_acq + 1, acquired)
        on = ~pre                                    # acquired before this step
        start = on & (lost_at < 0) & away[:, t]
        lost_at = np.where(start, t, lost_at)
        end = on & (lost_at >= 0) & toward[:, t]
        length = t - lost_at
        counted = end & (length >= n_loss)
        n_losses += counted
        n_recovered += counted
        total += np.where(counted, length * tc, 0.0)
        lost_at = np.where(end, -1, lost_at)
    # an episode still open at the end (or when the goal was reached: it stopped counting there)
    last = np.where(arrived.any(axis=1), np.argmax(arrived, axis=1) - 1, T - 1)
    open_loss = (acquired >= 0) & (lost_at >= 0) & (last - lost_at + 1 >= n_loss)
    n_losses += open_loss
    got = (acquired >= 0) & ~bad
    after = live & (np.arange(T)[None, :] > acquired[:, None]) & got[:, None]
    worst = np.max(np.where(after, err, -np.inf), axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.where(n_recovered > 0, total / n_recovered, np.nan)
    return {"goal_acquired_s": np.where(got, (acquired + 1) * tc, np.nan),
            "n_heading_losses": np.where(got, n_losses, np.nan),
            "mean_recovery_s": np.where(got, mean, np.nan),
            "recovered": got & ~open_loss,
            "max_heading_error_deg": np.where(got & np.isfinite(worst), worst, np.nan)}
