"""The exact single-run path: MuJoCo C (`mj_step`) in float64 and the NumPy float64 chaos twin.

It runs the same closed loop as `rollout` one instance at a time, for checking the batched MJX
engine and for runs that must not depend on float32.
"""

import mujoco
import numpy as np

from cmsweep.model import chaos_np
from cmsweep.model import goal
from cmsweep.model.interface import element_output, motor_command, sensor_value
from cmsweep.engine.mjx import Trace


def new_data(body):
    data = mujoco.MjData(body.mj_model)
    mujoco.mj_forward(body.mj_model, data)
    return data


def in_contact(data):
    return any(data.contact[i].dist < 0 for i in range(data.ncon))


def physics_chaos_step(body, data, ctrl, on_substep=None):
    """Hold ctrl for one chaos period (body.substeps physics steps) on CPU MuJoCo, in place.
    Returns the number of substeps that ended in contact (penetration). on_substep(data, k), if
    given, is called after each physics step (the renderer takes frames there)."""
    data.ctrl[body.actuator_ids] = np.clip(ctrl, body.ctrl_low, body.ctrl_high)
    touching = 0
    for k in range(body.substeps):
        mujoco.mj_step(body.mj_model, data)
        touching += in_contact(data)
        if on_substep is not None:
            on_substep(data, k)
    return touching


def _unstable(data):
    # MuJoCo C resets the state when the integration blows up and counts it as a warning.
    return data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number > 0 or not np.all(np.isfinite(data.qpos))


# Finite-difference Benettin on the exact path: a twin trajectory 1e-8 away (in the state
# (qpos, qvel, act, u), float64), renormalised back to that distance after every chaos step.
TWIN_DISTANCE = 1e-8
TANGENT_SKIP = 10


def _state(data, u):
    return np.concatenate([data.qpos, data.qvel, data.act, u])


def _set_state(body, data, z):
    m = body.mj_model
    data.qpos[:] = z[: m.nq]
    data.qvel[:] = z[m.nq: m.nq + m.nv]
    data.act[:] = z[m.nq + m.nv: m.nq + m.nv + m.na]
    return z[m.nq + m.nv + m.na:].copy()


def apply_events(body, data):
    for ev in body.events:
        if body.event_fires(ev, data.time):
            data.mocap_pos[ev.mocap] = ev.target(body.global_xy(data))


def apply_goal(body, data, command):
    """As rollout.apply_goal, in place on mjData; returns the motor command."""
    if body.goal is None:
        return command
    target, lock = goal.commands(body.goal, data.qpos, body.global_xy(data), np)
    data.ctrl[body.goal.servo] = target
    data.ctrl[body.goal.locks] = lock
    return command * (1.0 - lock)


def _chaos_step(body, setup, params, data, u, on_substep=None):
    """Advance one instance by one chaos step in place; returns (u_next, xy, unstable, contact)."""
    g = params.gains
    apply_events(body, data)
    contact = physics_chaos_step(body, data, apply_goal(body, data, motor_command(u, g)), on_substep)
    if _unstable(data):
        return u, np.full(2, np.nan), True, contact
    s = sensor_value(body.sensor_raw(data, setup.sensor), g, body.sensors[setup.sensor].clamp_s_in)
    u_next = chaos_np.update(setup.rule, u, s, params.a, params.eps1, params.eps2)
    return u_next, body.global_xy(data), False, contact


def run_exact(body, setup, params, tangent=False, on_substep=None):
    """One instance, float64. Returns a Trace with the same fields as the batched rollout;
    with tangent=True, lyap_true is the finite-difference (twin trajectory) Benettin estimate,
    an independent check of the batched engine's jvp exponent. on_substep: see
    physics_chaos_step (called for the main trajectory only)."""
    g = params.gains
    data = new_data(body)
    u = np.asarray(params.u0, dtype=np.float64)
    if tangent:
        twin = new_data(body)
        v = np.random.default_rng(0).normal(size=len(_state(data, u)))
        z = _state(data, u) + TWIN_DISTANCE * v / np.linalg.norm(v)
        u_twin = _set_state(body, twin, z)
        mujoco_normalize(body, twin)
        logs = []
    xy = np.full((setup.n_steps, 2), np.nan)
    u_out = np.full((setup.n_steps, body.n_elements), np.nan)
    contact = np.zeros(setup.n_steps, np.int32)
    diverged = False
    for n in range(setup.n_steps):
        u_out[n] = element_output(u, g)
        u_next, xy[n], diverged, contact[n] = _chaos_step(body, setup, params, data, u, on_substep)
        if tangent and not diverged:
            twin.qacc_warmstart[:] = data.qacc_warmstart   # the warm start is not part of the state
            u_twin, _, bad, _ = _chaos_step(body, setup, params, twin, u_twin)
            diverged |= bad
            dz = _state(twin, u_twin) - _state(data, u_next)
            dist = np.linalg.norm(dz)
            logs.append(np.log(dist / TWIN_DISTANCE))
            u_twin = _set_state(body, twin, _state(data, u_next) + dz * (TWIN_DISTANCE / dist))
            mujoco_normalize(body, twin)
        if diverged:
            break
        u = u_next
    lam = np.mean(logs[TANGENT_SKIP:]) if tangent and not diverged and len(logs) > TANGENT_SKIP else np.nan
    return Trace(xy=xy, u_out=u_out, contact=contact, diverged=np.bool_(diverged), lyap_true=np.float64(lam))


def mujoco_normalize(body, data):
    """Re-normalise quaternions after setting qpos by hand (the twin's perturbed state)."""
    mujoco.mj_normalizeQuat(body.mj_model, data.qpos)
    mujoco.mj_forward(body.mj_model, data)
