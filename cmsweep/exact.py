"""The exact single-run path: MuJoCo C (`mj_step`) in float64 and the NumPy float64 chaos twin.

It runs the same closed loop as `rollout` one instance at a time, for checking the batched MJX
engine and for runs that must not depend on float32.
"""

import mujoco
import numpy as np

from . import chaos_np
from .interface import element_output, motor_command, sensor_value
from .rollout import Trace


def new_data(body):
    data = mujoco.MjData(body.mj_model)
    mujoco.mj_forward(body.mj_model, data)
    return data


def physics_chaos_step(body, data, ctrl):
    """Hold ctrl for one chaos period (body.substeps physics steps) on CPU MuJoCo, in place."""
    data.ctrl[body.actuator_ids] = np.clip(ctrl, body.ctrl_low, body.ctrl_high)
    for _ in range(body.substeps):
        mujoco.mj_step(body.mj_model, data)


def _unstable(data):
    # MuJoCo C resets the state when the integration blows up and counts it as a warning.
    return data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number > 0 or not np.all(np.isfinite(data.qpos))


def run_exact(body, setup, params):
    """One instance, float64. Returns a Trace with the same fields as the batched rollout."""
    g = params.gains
    spec = body.sensors[setup.sensor]
    data = new_data(body)
    u = np.asarray(params.u0, dtype=np.float64)
    xy = np.empty((setup.n_steps, 2))
    u_out = np.empty((setup.n_steps, body.n_elements))
    diverged = False
    for n in range(setup.n_steps):
        u_out[n] = element_output(u, g)
        physics_chaos_step(body, data, motor_command(u, g))
        if _unstable(data):
            diverged = True
            xy[n:] = np.nan
            u_out[n + 1:] = np.nan
            break
        xy[n] = body.global_xy(data)
        s = sensor_value(body.sensor_raw(data, setup.sensor), g, spec.clamp_s_in)
        u = chaos_np.update(setup.rule, u, s, params.a, params.eps1, params.eps2)
    return Trace(xy=xy, u_out=u_out, diverged=np.bool_(diverged))
