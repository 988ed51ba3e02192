"""The batched closed loop on CPU MuJoCo: `mujoco.rollout` steps every instance of a batch
through one chaos period on all cores, and the chaos update runs vectorised in NumPy (float64)
between chaos periods. The fast path of `grid --backend cpu` on machines without a GPU; the same
system as `rollout` (MJX) and `exact` (one instance at a time), checked against the latter.

mujoco.rollout returns states and sensor readings, not mjData fields, so the body's per-element
quantities (actuator force and length), the global body's centre of mass and, for bodies with
contacts, the deepest contact (a contact sensor: found, distance) are read through sensors added
to a copy of the model (sensors do not change the dynamics). MuJoCo computes sensors in the
forward pass of each step, as `exact` reads data.contact after each mj_step, so the reading of a
chaos period's last physics step is the instant `exact` and `rollout` read, and the contact
column counts the physics steps with a penetrating contact as `exact` does. Everything that
changes once per chaos step is computed here between periods, vectorised over the batch, and
passed to mujoco.rollout as its per-period control: the motor commands, a goal controller's
servo target and leg locks (goal.py), and scripted events' mocap positions (the control vector
is ctrl then mocap_pos). The state passed between chaos periods has no solver warm start, so
with contacts the solver starts cold each period (its result agrees to the solver tolerance).
With tangent=True every instance gets a twin 1e-8 away, renormalised every chaos step, as in
`exact`.
"""

import functools
import os

import mujoco
import mujoco.rollout
import numpy as np

from cmsweep.model import chaos
from cmsweep.model import goal
from cmsweep.model.interface import Gains, GAIN_NAMES, element_output, motor_command, sensor_value
from cmsweep.engine.mjx import Trace

STATE = mujoco.mjtState.mjSTATE_FULLPHYSICS   # what mujoco.rollout takes and returns (no warm start)
TWIN_DISTANCE = 1e-8
TANGENT_SKIP = 10
_SENSOR = {"actuator_force": mujoco.mjtSensor.mjSENS_ACTUATORFRC,
           "actuator_length": mujoco.mjtSensor.mjSENS_ACTUATORPOS}
_QUANTITIES = ("actuator_force", "actuator_length")


def has_contacts(model):
    return bool(np.any((model.geom_contype | model.geom_conaffinity) != 0))


@functools.lru_cache(maxsize=None)
def sensing_model(body):
    """The body's model (compiled again from its MJCF file) plus sensors: per element force, per
    element length, the global COM (3), and for bodies with contacts the deepest contact
    (found, dist) of all contacts."""
    spec = mujoco.MjSpec.from_file(body.mjcf_path)
    names = [mujoco.mj_id2name(body.mj_model, mujoco.mjtObj.mjOBJ_ACTUATOR, i) for i in body.actuator_ids]
    for kind in _QUANTITIES:
        for name in names:
            s = spec.add_sensor()
            s.type, s.objtype, s.objname = _SENSOR[kind], mujoco.mjtObj.mjOBJ_ACTUATOR, name
    s = spec.add_sensor()
    s.type, s.objtype = mujoco.mjtSensor.mjSENS_FRAMEPOS, mujoco.mjtObj.mjOBJ_BODY   # a body's COM (xipos)
    s.objname = mujoco.mj_id2name(body.mj_model, mujoco.mjtObj.mjOBJ_BODY, body.global_body_id)
    if has_contacts(body.mj_model):
        s = spec.add_sensor()
        s.type = mujoco.mjtSensor.mjSENS_CONTACT          # no object named: every contact
        s.intprm[0] = (1 << int(mujoco.mjtConDataField.mjCONDATA_FOUND)) | (1 << int(mujoco.mjtConDataField.mjCONDATA_DIST))
        s.intprm[1], s.intprm[2] = 1, 1                   # reduce to the one contact of least distance
    model = spec.compile()
    # the compiler recomputes muscle length ranges by simulation; keep the body's own
    model.actuator_lengthrange[:] = body.mj_model.actuator_lengthrange
    return model


def _physical(model):
    """The slice of the FULLPHYSICS state vector that is (qpos, qvel, act)."""
    sizes = [mujoco.mj_stateSize(model, s) for s in (mujoco.mjtState.mjSTATE_TIME, mujoco.mjtState.mjSTATE_QPOS,
                                                     mujoco.mjtState.mjSTATE_QVEL, mujoco.mjtState.mjSTATE_ACT)]
    return slice(sizes[0], sum(sizes))


def run_batch(body, setup, params_list, tangent=False, nthread=None):
    """All instances of params_list at once; returns a batched Trace (NumPy, float64)."""
    model = sensing_model(body)
    n, N = len(params_list), body.n_elements
    lanes = 2 * n if tangent else n
    nthread = nthread or os.cpu_count() or 1
    datas = [mujoco.MjData(model) for _ in range(min(nthread, lanes))]
    d0 = mujoco.MjData(model)
    mujoco.mj_forward(model, d0)
    state0 = np.empty(mujoco.mj_stateSize(model, STATE))
    mujoco.mj_getState(model, d0, state0, STATE)
    state = np.tile(state0, (lanes, 1))

    def column(values):
        v = np.asarray(values, np.float64)[:, None]
        return np.concatenate([v, v]) if tangent else v

    g = Gains(**{k: column([getattr(p.gains, k) for p in params_list]) for k in GAIN_NAMES})
    a = column([p.a for p in params_list])
    e1, e2 = column([p.eps1 for p in params_list]), column([p.eps2 for p in params_list])
    u = np.stack([np.asarray(p.u0, np.float64) for p in params_list])
    phys = _physical(model)
    if tangent:
        v = np.random.default_rng(0).normal(size=(n, phys.stop - phys.start + N))
        v *= TWIN_DISTANCE / np.linalg.norm(v, axis=1, keepdims=True)
        twin = state[:n].copy()
        twin[:, phys] += v[:, :-N]
        for i in range(n):   # keep the perturbed quaternions unit length
            mujoco.mj_normalizeQuat(model, twin[i, phys][: model.nq])
        state = np.concatenate([state[:n], twin])
        u = np.concatenate([u, u + v[:, -N:]])
        logs = []

    spec = body.sensors[setup.sensor]
    k = _QUANTITIES.index(spec.quantity)
    xy = np.full((n, setup.n_steps, 2), np.nan)
    touching = has_contacts(model)
    contact = np.zeros((n, setup.n_steps), np.int32)
    com, found, depth = 2 * N, 2 * N + 3, 2 * N + 4      # sensing_model's layout after the 2N per-element values
    u_out = np.full((n, setup.n_steps, N), np.nan)
    bad = np.zeros(lanes, bool)
    control_spec = mujoco.mjtState.mjSTATE_CTRL | mujoco.mjtState.mjSTATE_MOCAP_POS
    control = np.zeros((lanes, 1, model.nu + 3 * model.nmocap))
    control[:, 0, model.nu:] = np.asarray(d0.mocap_pos).ravel()      # mocap bodies stay until an event
    qpos_of = slice(phys.start, phys.start + model.nq)
    where = np.tile(d0.xipos[body.global_body_id, :2] - body.global_origin, (lanes, 1))   # (x, y) now
    for step in range(setup.n_steps):
        u_out[:, step] = element_output(u[:n], g if not tangent else _first(g, n))
        command = motor_command(u, g)
        for ev in body.events:           # as exact.apply_events, for every lane at once
            fire = body.event_fires(ev, state[:, 0])
            target = np.broadcast_to(np.stack(np.broadcast_arrays(*ev.target(where.T)), axis=-1), (lanes, 3))
            control[fire, 0, model.nu + 3 * ev.mocap: model.nu + 3 * ev.mocap + 3] = target[fire]
        if body.goal is not None:        # as exact.apply_goal
            target, lock = goal.commands(body.goal, state[:, qpos_of], where, np)
            control[:, 0, body.goal.servo] = target
            control[:, 0, body.goal.locks] = lock
            command = command * (1.0 - lock)
        control[:, 0, body.actuator_ids] = np.clip(command, body.ctrl_low, body.ctrl_high)
        states, sens = mujoco.rollout.rollout(model, datas, state, control, nstep=body.substeps,
                                              control_spec=control_spec)
        state, reading = states[:, -1], sens[:, -1]
        where = reading[:, com: com + 2] - body.global_origin
        if touching:                     # physics steps of this period with a penetrating contact
            contact[:, step] = ((sens[:n, :, found] > 0) & (sens[:n, :, depth] < 0)).sum(axis=1)
        bad |= ~np.isfinite(state).all(axis=1) | (state[:, 0] < state0[0] + (step + 1) * body.tc - 1e-6)
        q = reading[:, k * N:(k + 1) * N]
        s = sensor_value((q - spec.offset) / spec.scale, g, spec.clamp_s_in)
        u = chaos.update(setup.rule, u, s, a, e1, e2, xp=np)
        xy[:, step] = where[:n]
        if tangent:
            dz = np.concatenate([state[n:, phys] - state[:n, phys], u[n:] - u[:n]], axis=1)
            dist = np.linalg.norm(dz, axis=1)
            logs.append(np.log(dist / TWIN_DISTANCE))
            dz *= (TWIN_DISTANCE / np.maximum(dist, 1e-300))[:, None]
            state[n:] = state[:n]
            state[n:, phys] += dz[:, :-N]
            for i in range(n):
                mujoco.mj_normalizeQuat(model, state[n + i, phys][: model.nq])
            u[n:] = u[:n] + dz[:, -N:]
    diverged = bad[:n] | (bad[n:] if tangent else False)
    xy[diverged] = np.nan
    lam = np.mean(logs[TANGENT_SKIP:], axis=0) if tangent and len(logs) > TANGENT_SKIP else np.full(n, np.nan)
    return Trace(xy=xy, u_out=u_out, contact=contact, diverged=diverged,
                 lyap_true=np.where(diverged, np.nan, lam))


def _first(g, n):
    return Gains(**{k: getattr(g, k)[:n] for k in GAIN_NAMES})
