"""Descriptors of the kind of motion of one run, for the claims of sections 3.1.2-3.1.5.

All take the (x, y) trace of one run (n_steps, 2), sampled every chaos step.

  direction(xy)        principal axis of (x, y) in degrees [0, 180): the direction of oscillation
  straightness(xy)     1 - minor/major standard deviation: 1 for a straight swing, 0 for a circle
  direction_switches   how often the rhythmic pattern (order.patterns) changes from one stretch to
                       the next: Fig. 6's change of oscillating direction
  rotation(xy)         mean of sin(turn) of (x, y) about the joint axis per chaos step (the
                       signed area swept, so a swing through the axis scores 0), and the share of
                       steps turning the majority way: orderly rotation
  lean(xy)             |mean (x, y)| / rms distance from the mean: a link held off-centre
  motion_type(xy)      one of "rotation", "leaning", "alternating", "oscillation", "aperiodic",
                       "still", by the rule in its docstring
  max_bend(xy, lever)  the largest bend of a link that pivots below its centre of mass (the
                       muscle joint's upper link): arcsin of the largest |(x, y)| over the lever
"""

import numpy as np

from cmsweep.errors import InputError

from cmsweep.measures import order
from cmsweep.measures.order import run_patterns
from cmsweep.measures.rhythm import rhythmicity

STILL = 1e-3          # m: a peak-to-peak swing below 1 mm is no motion
ROTATING = 0.8        # share of steps turning the same way
LEANING = 1.0         # offset larger than the spread


def bend_lever(body):
    """(pivot (x, y) on the base plane, lever in m) of a body whose global body pivots on joints
    below its centre of mass (its first joint's anchor, the centre of mass straight above it at
    rest: the muscle joint's upper link), or None (no joint, a free one, or not above the pivot)."""
    import mujoco
    m = body.mj_model
    g = body.global_body_id
    if m.body_jntnum[g] == 0 or m.jnt_type[m.body_jntadr[g]] == mujoco.mjtJoint.mjJNT_FREE:
        return None
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)
    mujoco.mj_comPos(m, d)
    arm = d.xipos[g] - d.xanchor[m.body_jntadr[g]]
    if arm[2] <= 0 or np.hypot(arm[0], arm[1]) > 1e-9 * arm[2]:
        return None
    return d.xanchor[m.body_jntadr[g], :2] - body.global_origin, float(arm[2])


def max_bend(xy, pivot, lever):
    """Largest angle (rad) between the link's axis (pivot to centre of mass) and the vertical over
    the run, from the global variable alone: |(x, y) - pivot| = lever * sin(bend). xy (..., n, 2)."""
    r = np.hypot(xy[..., 0] - pivot[0], xy[..., 1] - pivot[1]).max(axis=-1)
    return np.arcsin(np.clip(r / lever, 0.0, 1.0))


def direction(xy):
    c = xy - xy.mean(axis=0)
    evals, evecs = np.linalg.eigh(c.T @ c / len(c))
    major = evecs[:, 1]
    return float(np.degrees(np.arctan2(major[1], major[0])) % 180.0)


def straightness(xy):
    c = xy - xy.mean(axis=0)
    evals = np.linalg.eigvalsh(c.T @ c / len(c))
    return float(1.0 - np.sqrt(max(evals[0], 0.0) / max(evals[1], 1e-30)))


def changes_direction(p, q, rule=None):
    """Whether the motion's direction changes from pattern p to q: a swing along another axis
    (at least the rule's angle tolerance apart), a swing becoming a rotation or back, or the
    sense of rotation reversing. A change of period or amplitude alone is not one."""
    rule = rule or order.RULE
    if p.sense != q.sense:
        return True
    return p.sense == 0 and order.angle_between(p.axis, q.axis) >= rule.angle_tol


def direction_switches(xy, start=10):
    """Number of changes of direction (changes_direction) from one rhythmic stretch of the run to
    the next, counting those whose later stretch starts at chaos step `start` or after."""
    pats = run_patterns(np.asarray(xy)[None])[0]
    return sum(changes_direction(p, q) for p, q in zip(pats, pats[1:]) if q.start >= start)


def rotation(xy):
    if len(xy) < 2:
        return 0.0, 0.0
    a, b = xy[:-1], xy[1:]
    cross = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]          # |a||b| sin(turn)
    norm = np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1)
    sin_turn = cross / np.maximum(norm, 1e-12)
    rate = float(np.mean(sin_turn))
    same = float(np.mean(np.sign(sin_turn) == np.sign(rate))) if rate != 0 else 0.0
    return rate, same


def lean(xy):
    m = xy.mean(axis=0)
    spread = np.sqrt(np.mean(np.sum((xy - m) ** 2, axis=1)))
    return float(np.linalg.norm(m) / max(spread, 1e-12))


def motion_type(xy, start=150):
    """Rule (applied to steps start..end):
    still        peak-to-peak swing below STILL;
    rotation     the centre of mass turns the same way round the axis in >= ROTATING of steps,
                 mean sin(turn) above 0.1;
    leaning      its mean offset exceeds LEANING times its spread (held to one side, small swing);
    alternating  rhythmic windows with at least one direction switch;
    oscillation  rhythmic (rhythmicity >= the rule's threshold over the window) without switches;
    aperiodic    anything else;
    diverged     the state became non-finite in the window (no motion type)."""
    w = xy[start:]
    if len(w) < 2:
        raise InputError(f"the motion type reads chaos steps {start} on; this run has {len(xy)}")
    if not np.all(np.isfinite(w)):
        return "diverged"
    if np.ptp(w, axis=0).max() < STILL:
        return "still"
    rate, same = rotation(w)
    if same >= ROTATING and abs(rate) > 0.1:
        return "rotation"
    if lean(w) > LEANING:
        return "leaning"
    if direction_switches(xy, start=start) > 0:
        return "alternating"
    if rhythmicity(xy, start) >= order.RULE.threshold:
        return "oscillation"
    return "aperiodic"
