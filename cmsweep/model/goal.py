"""Goal-directedness without destroying emergence (section 3.2.3, Fig. 15).

Once per chaos step the robot senses the direction of the goal and
  1. turns a weight on a hinge above its centre to the side opposite the goal (a position servo),
  2. freezes the legs most nearly perpendicular to the goal direction (lock actuators: a PD pull
     of the hip to 0, switched on by ctrl 1), and zeroes their motor torque; `freeze` can instead
     name the legs nearest the goal ("goal_side") or farthest from it ("away_side"), to steer a
     body whose legs all swing along one axis, as one side's legs steer a differential drive
     (which side turns it toward the goal was measured, not derived: docs/reproduction.md, the goal-directed robot);
the other legs run the chaos rule unchanged, and every element, frozen or not, keeps iterating on
its own sensor. The functions take the array module `xp` (jax.numpy or numpy) and any leading
batch axes, so the MJX rollout (one instance under vmap), the exact path (one instance) and the
CPU batch (all instances at once, NumPy) share them.
"""

import dataclasses
import math

import numpy as np


@dataclasses.dataclass(frozen=True, eq=False)
class Goal:
    xy: tuple                 # goal position on the plane (m)
    radius: float             # reached = body centre within this distance (m)
    servo: int                # actuator id of the weight hinge's position servo
    hinge_qpos: int           # qpos address of the weight hinge
    torso_qpos: int           # qpos address of the torso's free joint (quaternion at +3)
    locks: np.ndarray         # (N,) lock actuator ids, in element order
    leg_azimuth: np.ndarray   # (N,) direction of each element's leg in the torso frame (rad)
    n_frozen: int
    freeze: str = "perpendicular"   # which legs: a key of FREEZE_KEY


# Which legs freeze: the n_frozen smallest keys, from toward = cos(leg azimuth - goal direction)
# (1 = the leg points at the goal). "perpendicular" is the paper's rule.
FREEZE_KEY = {"perpendicular": lambda toward, xp: xp.abs(toward),
              "goal_side": lambda toward, xp: -toward,
              "away_side": lambda toward, xp: toward}
FREEZE_RULES = tuple(FREEZE_KEY)


def yaw(quat, xp):
    """Heading of a body about z from its quaternion (..., 4) = (w, x, y, z)."""
    w, x, y, z = quat[..., 0], quat[..., 1], quat[..., 2], quat[..., 3]
    return xp.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def _wrap(angle, xp):
    return xp.arctan2(xp.sin(angle), xp.cos(angle))


def commands(goal, qpos, xy, xp):
    """(servo target angle (...), lock (..., N) in {0, 1}) for states qpos (..., nq) at xy (..., 2).

    The goal direction is taken in the torso frame; the weight goes to the opposite azimuth, the
    servo target chosen nearest the hinge's current angle (the hinge turns without limit)."""
    heading = yaw(qpos[..., goal.torso_qpos + 3: goal.torso_qpos + 7], xp)
    lock, to_goal = frozen_legs(goal, heading, xy, xp)
    hinge = qpos[..., goal.hinge_qpos]
    target = hinge + _wrap(to_goal + math.pi - hinge, xp)
    return target, lock.astype(qpos.dtype)


def frozen_legs(goal, heading, xy, xp):
    """(frozen (..., N) bool: the goal.n_frozen legs that FREEZE_KEY picks, the goal direction in
    the torso frame (...)) for a torso of heading `heading` (...) at xy (..., 2)."""
    to_goal = xp.arctan2(goal.xy[1] - xy[..., 1], goal.xy[0] - xy[..., 0]) - heading
    toward = xp.cos(xp.asarray(goal.leg_azimuth) - to_goal[..., None])
    key = FREEZE_KEY[goal.freeze](toward, xp)
    rank = xp.argsort(xp.argsort(key, axis=-1), axis=-1)
    return rank < goal.n_frozen, to_goal


def distance_to_goal(goal, xy):
    """Distance of (..., 2) positions to the goal (NumPy)."""
    return np.hypot(xy[..., 0] - goal.xy[0], xy[..., 1] - goal.xy[1])
