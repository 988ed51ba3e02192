"""One physics step in MJX that matches MuJoCo C's implicitfast integrator for muscle bodies.

MuJoCo C's implicitfast treats the velocity dependence of muscle force (the force-velocity curve)
implicitly: mjd_actuator_vel adds moment^T diag(act * d gain / d velocity) moment to qDeriv.
MJX 3.17's JAX implementation adds only affine actuator terms, so with muscles its implicitfast
step is in effect semi-implicit Euler, and a muscle-joint trajectory leaves MuJoCo C's within one
step (measured: qvel (15.1, -22.5, 0.2) vs (2.4, -3.4, 0.0) rad/s after three 0.01 s steps
from rest under random activations). `step` below adds the
missing term, taking d gain / d velocity by autodiff of MJX's own muscle gain function, and
otherwise does what mjx.step does. It relies on MJX internals, hence the exact mujoco-mjx pin.
"""

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from cmsweep.engine._mjx import derivative, mjx, mjx_forward, support

_muscle_gain_dvel = jax.vmap(jax.grad(support.muscle_gain, argnums=1))


def muscle_velocity_derivative(m, d):
    """d qfrc_actuator / d qvel from the muscles' force-velocity curves, (nv, nv)."""
    is_muscle = jnp.asarray(m.actuator_gaintype == mujoco.mjtGain.mjGAIN_MUSCLE)
    dgain = _muscle_gain_dvel(d.actuator_length, d._impl.actuator_velocity, m.actuator_lengthrange,
                              m.actuator_acc0, m.actuator_gainprm)
    # muscles act through their activation state (the last act of each actuator)
    act = d.act[m.actuator_actadr + m.actuator_actnum - 1]
    ctrl_act = jnp.where(m.actuator_actadr == -1, d.ctrl, act)
    dforce = jnp.where(is_muscle, dgain * ctrl_act, 0.0)
    moment = d._impl.actuator_moment
    return moment.T @ (dforce[:, None] * moment)


def step(m, d):
    """mjx.step, with muscle force-velocity terms in the implicitfast integrator."""
    # actuator_gaintype is a static (NumPy) field of mjx.Model: this test selects code at trace time
    has_muscle = bool(np.any(np.asarray(m.actuator_gaintype) == mujoco.mjtGain.mjGAIN_MUSCLE))
    if m.opt.integrator != mujoco.mjtIntegrator.mjINT_IMPLICITFAST or not has_muscle:
        return mjx.step(m, d)
    d = mjx.forward(m, d)
    qderiv = derivative.deriv_smooth_vel(m, d) + muscle_velocity_derivative(m, d)
    qm = support.full_m(m, d) if support.is_sparse(m) else d._impl.M
    qm = qm - m.opt.timestep * qderiv
    factor = jax.scipy.linalg.cho_factor(qm)
    qacc = jax.scipy.linalg.cho_solve(factor, d.qfrc_smooth + d.qfrc_constraint)
    return mjx_forward._advance(m, d, d.act_dot, qacc)
