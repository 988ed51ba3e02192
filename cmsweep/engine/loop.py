"""The closed loop, defined once: the order of one chaos step, and the twin-trajectory Benettin
exponent of the NumPy backends.

One chaos step of the paper's system (section 2, eqs (3)-(10)), whatever runs the physics:
  1. scripted events due in this step move their mocap bodies (the environment changes, Fig. 12);
  2. the element states u become outputs u_out (7) and motor commands m (8);
  3. a goal controller, where the body has one, sets its weight servo and leg locks, and the
     frozen legs get no command (section 3.2.3, `model.goal`);
  4. the physics runs for Tc with the command held (zero-order hold), saturated to the
     actuators' control range;
  5. every element reads its own sensor, normalised by the body description (per instance, where
     a sweep changes the body: `model.body_fields`) and eqs (9)-(10);
  6. every element updates by the rule, eqs (4)-(6) (`model.chaos`), from this reading, or, with
     Setup.reading = "older", rules A and C from the previous step's (the loop carries it). A
     merged Setup (model.params.merged) computes 5-6 for each of its loops and every instance
     keeps its own loop's (Params.loop); on a union body a loop updates its member body's
     elements alone (model.union).
The trace of step n holds the global variable and the global body's yaw after 4, the u_out of 2
and the physics substeps spent in contact.

`chaos_step` is written once against a physics adapter, which owns the body-facing stages on its
own kind of state; each backend is one adapter plus the driver that repeats the step:
  engine.mjx           mjx.Data, functional, under jit(vmap(lax.scan)); the jvp exponent
  engine.mujoco_batch  a batch of MuJoCo C states stepped by mujoco.rollout on all cores
  engine.reference     one mjData per instance, mj_step, float64 (the independent check)
An adapter has: `xp` (the array module), `update` (the chaos rule on the element axis),
`global_xy`, `global_yaw` (the global body's heading about z, model.goal.yaw of its xquat, read
at the instant global_xy is), `qpos` and `time` of a state, `move_mocap`, `set_goal_controls`, `hold` (Tc of
physics under a fixed control: (state, substeps in contact)), `actuator_quantity` (a per-actuator
field of the state, (..., N)), `sensor_norm` (offset and scale of a sensor kind, (N,) or per lane)
and `unstable` (a non-finite or reset state). The NumPy adapters
also have `initial_state`, `physical` ((qpos, qvel, act) per lane) and `set_twins`, which
`run_lanes` needs for the twin trajectories.
"""

import dataclasses

import numpy as np

from cmsweep.model import goal, union
from cmsweep.model.interface import GAIN_NAMES, Gains, element_output, motor_command, sensor_value
from cmsweep.model.params import variants
from cmsweep.model.trace import Trace

# Chaos steps left out of the mean of an exponent (the settling transient), for the whole-system
# exponents (jvp and twin) as for the time series.
TANGENT_SKIP = 10
# The twin trajectory's distance from the main one in the state (qpos, qvel, act, u), float64,
# renormalised back to it after every chaos step.
FLOAT64_TWIN_DISTANCE = 1e-8


# Rules that, with Setup.reading = "older", take the previous step's reading: eqs (4) and (6)
# write s_{n-1}, eq. (5) s_n.
OLDER_RULES = ("A", "C")


@dataclasses.dataclass(frozen=True)
class StepRecord:
    xy: object          # (..., 2) global variable after the step
    u_out: object       # (..., N) element outputs that drove the step
    contact: object     # (...,) physics substeps in contact
    unstable: object    # (...,) bool
    s: object = None    # (..., N) this step's sensor values: the next step's s_prev
    yaw: object = None  # (...,) the global body's heading about z after the step (rad, wrapped)


def no_reading(xp, shape):
    """s_prev before the first step: NaN, "no earlier reading" (a scan's carry needs an array)."""
    return xp.full(shape, xp.nan)


def chaos_step(phys, body, setup, params, state, u, s_prev=None):
    """One chaos step (the module docstring's order). params holds a, eps1, eps2 and gains (numbers,
    or columns over a NumPy batch). s_prev: the previous step's sensor values (StepRecord.s), or
    no_reading()/None at the first step, which then takes this step's; read only with
    setup.reading = "older". Returns (state, u_next, StepRecord)."""
    g = params.gains
    xy = phys.global_xy(state)                               # where the body is as the step begins
    for ev in body.events:
        state = phys.move_mocap(state, ev.mocap, body.event_fires(ev, phys.time(state)), ev.target(xy))
    u_out = element_output(u, g)
    command = motor_command(u, g)
    if body.goal is not None:
        target, lock = goal.commands(body.goal, phys.qpos(state), xy, phys.xp)
        state = phys.set_goal_controls(state, target, lock)
        command = command * (1.0 - lock)
    state, contact = phys.hold(state, phys.xp.clip(command, body.ctrl_low, body.ctrl_high))
    loops = variants(setup)
    readings = {kind: read_sensor(phys, body, kind, state, g) for kind in dict.fromkeys(k for _, k, _ in loops)}
    outcomes = []                           # (u_next, s) of each loop; an instance keeps its own
    for k, (rule, kind, reading) in enumerate(loops):
        s = readings[kind]
        s_rule = s
        if reading == "older" and rule in OLDER_RULES and s_prev is not None:
            s_rule = phys.xp.where(phys.xp.isnan(s_prev), s, s_prev)
        if setup.members:                   # a union body: the loop's member's elements alone
            at = body.members[setup.members[k]]
            u_k = phys.update(rule, union.gather(u, at, phys.xp), union.gather(s_rule, at, phys.xp), params.a,
                              params.eps1, params.eps2)
            outcomes.append((union.spread(u_k, at, body.n_elements, phys.xp), s))
        else:
            outcomes.append((phys.update(rule, u, s_rule, params.a, params.eps1, params.eps2), s))
    u_next, s = outcomes[-1]
    for k in range(len(outcomes) - 2, -1, -1):      # a merged Setup: each instance's Params.loop
        u_next = phys.xp.where(params.loop == k, outcomes[k][0], u_next)
        s = phys.xp.where(params.loop == k, outcomes[k][1], s)
    return state, u_next, StepRecord(phys.global_xy(state), u_out, contact, phys.unstable(state), s,
                                     phys.global_yaw(state))


def read_sensor(phys, body, kind, state, g):
    """Every element's reading s of a sensor kind, normalised (eqs (9)-(10))."""
    spec = body.sensors[kind]
    offset, scale = phys.sensor_norm(kind)
    s_raw = (phys.actuator_quantity(state, spec.quantity) - offset) / scale
    return sensor_value(s_raw, g, spec.clamp_s_in)


@dataclasses.dataclass(frozen=True)
class Columns:
    """The Params of a NumPy batch as (lanes, 1) float64 columns, so that they broadcast over the
    element axis."""

    a: np.ndarray
    eps1: np.ndarray
    eps2: np.ndarray
    gains: Gains


def columns(params_list, repeat=1):
    def col(values):
        return np.tile(np.asarray(values, np.float64)[:, None], (repeat, 1))
    return Columns(col([p.a for p in params_list]), col([p.eps1 for p in params_list]),
                   col([p.eps2 for p in params_list]),
                   Gains(**{k: col([getattr(p.gains, k) for p in params_list]) for k in GAIN_NAMES}))


def run_lanes(phys, body, setup, params_list, tangent=False):
    """The closed loop of a NumPy adapter for every instance of params_list at once. With
    tangent=True every instance gets a twin lane FLOAT64_TWIN_DISTANCE away in one random direction (fixed
    seed), renormalised after every chaos step: the mean log stretch from step TANGENT_SKIP on is
    the finite-difference Benettin estimate of the whole system's maximal exponent, an
    independent check of the MJX path's jvp exponent. With reading "older" the previous reading
    is part of the state (it drives the next update), so the twins carry and perturb it too.
    Returns a batched Trace (NumPy, float64)."""
    n, N = len(params_list), body.n_elements
    lanes = 2 * n if tangent else n
    params = columns(params_list, 2 if tangent else 1)
    u = np.stack([np.asarray(p.u0, np.float64) for p in params_list])
    older = setup.reading == "older"
    width = 2 * N if older else N               # element columns of the state: u (and s_prev)
    state = phys.initial_state(lanes)
    if tangent:
        # one direction for every instance (fixed seed), as the jvp path's: an instance's exponent
        # must not depend on where it sits in a batch or chunk
        v = np.random.default_rng(0).normal(size=(1, phys.physical(state).shape[1] + width)).repeat(n, axis=0)
        v *= FLOAT64_TWIN_DISTANCE / np.linalg.norm(v, axis=1, keepdims=True)
        state = phys.set_twins(state, n, v[:, :-width])
        u = np.concatenate([u, u + v[:, -width:][:, :N]])
        logs = []
    s_prev = no_reading(np, (lanes, N)) if older else None
    xy = np.full((n, setup.n_steps, 2), np.nan)
    yaw = np.full((n, setup.n_steps), np.nan)
    u_out = np.full((n, setup.n_steps, N), np.nan)
    contact = np.zeros((n, setup.n_steps), np.int32)
    first_bad = np.full(lanes, setup.n_steps)
    for step in range(setup.n_steps):
        with np.errstate(invalid="ignore", over="ignore"):     # a diverged lane is flagged, not fatal
            state, u, rec = chaos_step(phys, body, setup, params, state, u, s_prev)
        if older:
            s_prev = np.array(rec.s)
        first_bad = np.where(rec.unstable & (first_bad == setup.n_steps), step, first_bad)
        xy[:, step], u_out[:, step], contact[:, step] = rec.xy[:n], rec.u_out[:n], rec.contact[:n]
        yaw[:, step] = rec.yaw[:n]
        if tangent:
            z = phys.physical(state)
            elements = np.concatenate([u, s_prev], axis=1) if older else u
            dz = np.concatenate([z[n:] - z[:n], elements[n:] - elements[:n]], axis=1)
            dist = np.linalg.norm(dz, axis=1)
            with np.errstate(divide="ignore", invalid="ignore"):
                logs.append(np.log(dist / FLOAT64_TWIN_DISTANCE))
            dz *= (FLOAT64_TWIN_DISTANCE / np.maximum(dist, 1e-300))[:, None]
            state = phys.set_twins(state, n, dz[:, :-width])
            elements[n:] = elements[:n] + dz[:, -width:]
            if older:
                u, s_prev = elements[:, :N], elements[:, N:]
    first_bad = np.minimum(first_bad[:n], first_bad[n:]) if tangent else first_bad
    diverged = first_bad < setup.n_steps
    after = np.arange(setup.n_steps)[None, :] >= first_bad[:, None]
    xy[after], yaw[after] = np.nan, np.nan
    lam = np.mean(logs[TANGENT_SKIP:], axis=0) if tangent and len(logs) > TANGENT_SKIP else np.full(n, np.nan)
    stretch = np.stack(logs, axis=1) if tangent else None
    return Trace(xy=xy, u_out=u_out, contact=contact, diverged=diverged, lyap_true=np.where(diverged, np.nan, lam),
                 yaw=yaw, stretch=stretch)
