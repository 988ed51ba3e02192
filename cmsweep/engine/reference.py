"""The reference backend: one mjData per instance stepped by MuJoCo C's mj_step in float64, and
the element-by-element NumPy chaos rules of `model.chaos_np`.

It runs the closed loop of engine.loop one instance at a time, independently of the batched
paths (its own physics calls, the solver warm started as MuJoCo does, its own chaos arithmetic),
for checking them and for runs that must not depend on float32; the renderer takes its frames
here (`on_substep`).
"""

import dataclasses

import mujoco
import numpy as np

from cmsweep.engine.loop import run_lanes
from cmsweep.model import chaos_np, goal, instance_models


def new_data(body, model=None):
    model = body.mj_model if model is None else model
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return data


def in_contact(data):
    return any(data.contact[i].dist < 0 for i in range(data.ncon))


def physics_chaos_step(body, data, ctrl, on_substep=None, model=None):
    """Hold ctrl for one chaos period (body.substeps physics steps) on CPU MuJoCo, in place.
    Returns the number of substeps that ended in contact (penetration). on_substep(data, k), if
    given, is called after each physics step (the renderer takes frames there). model: the
    instance's MjModel (default the body's)."""
    model = body.mj_model if model is None else model
    data.ctrl[body.actuator_ids] = np.clip(ctrl, body.ctrl_low, body.ctrl_high)
    touching = 0
    for k in range(body.substeps):
        mujoco.mj_step(model, data)
        touching += in_contact(data)
        if on_substep is not None:
            on_substep(data, k)
    return touching


def _unstable(data):
    # MuJoCo C resets the state when the integration blows up and counts it as a warning.
    return data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number > 0 or not np.all(np.isfinite(data.qpos))


@dataclasses.dataclass
class Lanes:
    datas: list            # one mjData per lane
    n_main: int            # lanes n_main.. are the twins of lanes ..n_main (tangent runs)


class ReferencePhysics:
    """The loop's physics adapter (engine.loop) over a list of mjData, stepped one by one. keys:
    each instance's body fields (model.body_fields.keys; None: the body as compiled), which give
    its lane (and its twin's) its own MjModel and sensor normalisation."""

    xp = np

    def __init__(self, body, on_substep=None, keys=None):
        self.body, self.on_substep, self.keys = body, on_substep, keys

    @staticmethod
    def update(rule, u, s, a, eps1, eps2):
        return np.stack([chaos_np.update(rule, u[i], s[i], a[i, 0], eps1[i, 0], eps2[i, 0]) for i in range(len(u))])

    def initial_state(self, lanes):
        keys = list(self.keys or [()] * lanes)
        self.lane_keys = keys * (lanes // len(keys))          # twins (lanes n..) repeat their instances
        self._norms = {}                                      # sensor kind -> this batch's (offset, scale)
        self.models = [instance_models.instance_model(self.body, k) for k in self.lane_keys]
        return Lanes([new_data(self.body, m) for m in self.models], lanes)

    def sensor_norm(self, kind):
        # the same every chaos step: resolved once per batch (it reads every lane's model)
        if kind not in self._norms:
            self._norms[kind] = instance_models.lane_norms(self.body, kind, self.lane_keys)
        return self._norms[kind]

    def global_xy(self, s):
        return np.stack([self.body.global_xy(d) for d in s.datas])

    def global_yaw(self, s):
        return goal.yaw(np.stack([d.xquat[self.body.global_body_id] for d in s.datas]), np)

    def qpos(self, s):
        return np.stack([d.qpos for d in s.datas])

    def time(self, s):
        return np.array([d.time for d in s.datas])

    def move_mocap(self, s, mocap, fire, target):
        target = np.broadcast_to(np.stack(np.broadcast_arrays(*target), axis=-1), (len(s.datas), 3))
        for d, f, t in zip(s.datas, fire, target):
            if f:
                d.mocap_pos[mocap] = t
        return s

    def set_goal_controls(self, s, target, lock):
        for d, t, k in zip(s.datas, target, lock):
            d.ctrl[self.body.goal.servo] = t
            d.ctrl[self.body.goal.locks] = k
        return s

    def hold(self, s, ctrl):
        contact = np.zeros(len(s.datas), np.int32)
        for i, d in enumerate(s.datas):
            if i >= s.n_main:      # a twin starts from its trajectory's warm start (not part of the state)
                d.qacc_warmstart[:] = s.datas[i - s.n_main].qacc_warmstart
            contact[i] = physics_chaos_step(self.body, d, ctrl[i], self.on_substep if i == 0 else None, self.models[i])
        return s, contact

    def actuator_quantity(self, s, quantity):
        return np.stack([getattr(d, quantity)[self.body.actuator_ids] for d in s.datas])

    def unstable(self, s):
        return np.array([_unstable(d) for d in s.datas])

    def physical(self, s):
        return np.stack([np.concatenate([d.qpos, d.qvel, d.act]) for d in s.datas])

    def set_twins(self, s, n, dz):
        """Lanes n.. become lanes ..n moved by dz in (qpos, qvel, act), quaternions kept unit length."""
        s.n_main = n
        for i in range(n):
            m = self.models[n + i]
            z = np.concatenate([s.datas[i].qpos, s.datas[i].qvel, s.datas[i].act]) + dz[i]
            twin = s.datas[n + i]
            twin.qpos[:], twin.qvel[:], twin.act[:] = z[: m.nq], z[m.nq: m.nq + m.nv], z[m.nq + m.nv:]
            mujoco.mj_normalizeQuat(m, twin.qpos)
            mujoco.mj_forward(m, twin)
        return s


def run_reference(body, setup, params_list, tangent=False, on_substep=None, keys=None):
    """Every instance of params_list, one after another; a batched Trace (NumPy, float64). With
    tangent=True, lyap_true is the twin-trajectory estimate (engine.loop). on_substep: see
    physics_chaos_step (called for the first instance's trajectory only). keys: the instances'
    body fields (ReferencePhysics)."""
    return run_lanes(ReferencePhysics(body, on_substep, keys), body, setup, params_list, tangent)
