"""The coupled rollout in MJX: a `lax.scan` over chaos steps, each holding the motor command for
Tc/dt physics substeps, then reading the sensors and updating the elements.

`make_rollout` returns the one jit(vmap(...)) of the package: it maps over a batch of `Params`
(leading axis) with the MJX model shared. Calling it again with new values of the same shapes
reuses the compiled code. With tangent=True the same scan also pushes a tangent vector through
every chaos step (`tangent.benettin`), giving the system's true maximal exponent per instance.
"""

import functools
import time

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding
from jax.sharding import PartitionSpec as P
from cmsweep.engine import compile_cache
from cmsweep.engine import mjx_physics as physics
from cmsweep.engine._mjx import mjx
from cmsweep.engine.loop import TANGENT_SKIP, chaos_step
from cmsweep.engine.tangent import benettin
from cmsweep.model import chaos
from cmsweep.model.trace import Trace


def in_contact(d):
    """Whether any contact penetrates (dist < 0) in this state; False for bodies without contacts."""
    dist = d._impl.contact.dist
    return jnp.any(dist < 0) if dist.size else jnp.array(False)


def physics_chaos_step(mx, body, d, ctrl):
    """Hold ctrl for body.substeps MJX steps (zero-order hold). Returns (data, substeps in contact)."""
    ctrl = jnp.clip(ctrl, body.ctrl_low, body.ctrl_high)
    d = d.replace(ctrl=d.ctrl.at[body.actuator_ids].set(ctrl))

    def substep(d, _):
        d = physics.step(mx, d)
        return d, in_contact(d)

    d, touching = jax.lax.scan(substep, d, None, length=body.substeps)
    return d, jnp.sum(touching, dtype=jnp.int32)


def initial_data(mx):
    """The model's reference pose, at rest, with float32 leaves (no weak types)."""
    d = mjx.make_data(mx)
    return jax.tree_util.tree_map(lambda x: x.astype(jnp.float32) if jnp.issubdtype(x.dtype, jnp.floating) else x, d)


class MjxPhysics:
    """The loop's physics adapter (engine.loop) on one instance's mjx.Data, functional: every
    stage returns a new Data. vmap makes it a batch."""

    xp = jnp
    update = staticmethod(chaos.update)

    def __init__(self, mx, body):
        self.mx, self.body = mx, body

    def global_xy(self, d):
        return self.body.global_xy(d)

    def qpos(self, d):
        return d.qpos

    def time(self, d):
        return d.time

    def move_mocap(self, d, mocap, fire, target):
        target = jnp.stack(target).astype(d.mocap_pos.dtype)
        return d.replace(mocap_pos=d.mocap_pos.at[mocap].set(jnp.where(fire, target, d.mocap_pos[mocap])))

    def set_goal_controls(self, d, target, lock):
        goal = self.body.goal
        return d.replace(ctrl=d.ctrl.at[goal.servo].set(target).at[goal.locks].set(lock))

    def hold(self, d, ctrl):
        return physics_chaos_step(self.mx, self.body, d, ctrl)

    def actuator_quantity(self, d, quantity):
        return getattr(d, quantity)[self.body.actuator_ids]

    def unstable(self, d):
        return ~jnp.all(jnp.isfinite(d.qpos)) | ~jnp.all(jnp.isfinite(d.qvel))


def rollout_one(body, setup, tangent, mx, params):
    """The closed loop of one instance: lax.scan of engine.loop.chaos_step. A diverging instance
    keeps running (its NaNs stay in its own lane of the batch) and is flagged."""
    phys = MjxPhysics(mx, body)
    d0 = initial_data(mx)
    u0 = jnp.asarray(params.u0, jnp.float32)
    no_flag = jnp.array(False)

    def step(carry):
        d, u, bad = carry
        d, u_next, rec = chaos_step(phys, body, setup, params, d, u)
        return (d, u_next, bad | rec.unstable), (rec.xy, rec.u_out, rec.contact)

    if not tangent:
        (_, _, bad), (xy, u_out, contact) = jax.lax.scan(lambda c, _: step(c), (d0, u0, no_flag), None,
                                                         length=setup.n_steps)
        return Trace(xy=xy, u_out=u_out, contact=contact, diverged=bad, lyap_true=jnp.float32(jnp.nan))

    def chaos_map(aux, z):   # the state z = (qpos, qvel, act, u); the rest of Data rides along in aux
        d_prev, bad = aux
        qpos, qvel, act, u = z
        (d1, u1, bad1), record = step((d_prev.replace(qpos=qpos, qvel=qvel, act=act), u, bad))
        return (d1.qpos, d1.qvel, d1.act, u1), ((d1, bad1), record)

    z0 = (d0.qpos, d0.qvel, d0.act, u0)
    lam, (_, bad), (xy, u_out, contact) = benettin(chaos_map, (d0, no_flag), z0, setup.n_steps, TANGENT_SKIP)
    return Trace(xy=xy, u_out=u_out, contact=contact, diverged=bad, lyap_true=jnp.where(bad, jnp.nan, lam))


@functools.lru_cache(maxsize=None)
def _compiled(body, setup, tangent):
    batched = jax.vmap(functools.partial(rollout_one, body, setup, tangent), in_axes=(None, 0))

    def run(mx, batch):
        # full float32 matrix products: on GPUs JAX's default lets XLA use TF32 (10-bit mantissa),
        # which put one chaos step of MJX 1.8e-4 away from MuJoCo C on an H100
        with jax.default_matmul_precision("highest"):
            return batched(mx, batch)

    return jax.jit(run)


def shard_over_devices(batch, devices):
    """Place a batch with its leading axis split over `devices` (padded with copies of the last
    instance to a multiple of their number). Returns (sharded batch, padding, replicated sharding)."""
    n_dev = len(devices)
    size = len(jax.tree_util.tree_leaves(batch)[0])
    pad = (-size) % n_dev
    if pad:
        batch = jax.tree_util.tree_map(lambda x: np.concatenate([x, np.repeat(x[-1:], pad, axis=0)]), batch)
    mesh = Mesh(np.array(devices), ("batch",))
    return jax.device_put(batch, NamedSharding(mesh, P("batch"))), pad, NamedSharding(mesh, P())


# Compiled executables, one per (body, setup, tangent, batch shapes, devices): compiled ahead of
# time so that the compile time is measured apart from the run (sweep summaries, bench).
_EXECUTABLES = {}


def _executable(fn, key, *args):
    """(executable, its device memory in bytes, seconds spent compiling it now: 0.0 when cached in
    this process). The XLA compile inside `.compile()` goes through JAX's persistent cache, set up
    here before the first one (engine.compile_cache), so another process finds it on disk; tracing
    and lowering are counted in the seconds too and are not cached."""
    if key in _EXECUTABLES:
        return *_EXECUTABLES[key], 0.0
    compile_cache.enable()
    t = time.perf_counter()
    exe = fn.lower(*args).compile()
    _EXECUTABLES[key] = exe, _memory_bytes(exe)
    return *_EXECUTABLES[key], time.perf_counter() - t


def make_rollout(body, setup, tangent=False, devices=None):
    """A function batch_params -> Trace (NumPy arrays), compiled once per (body, setup, tangent)
    and batch shape; `run.compile_s` adds up the seconds this function spent compiling.

    The batch is split over all local devices (or `devices`), so a machine with several GPUs uses
    all of them with no change to the caller; each instance's lane is independent, so the result
    does not depend on the split beyond float32 rounding of differently fused kernels."""
    devices = list(devices or jax.local_devices())
    mx = mjx.put_model(body.mj_model)
    fn = _compiled(body, setup, tangent)

    def call(mx_, batch_):
        shapes = tuple((x.shape, str(x.dtype)) for x in jax.tree_util.tree_leaves(batch_))
        key = (body, setup, tangent, shapes, tuple(str(d) for d in devices))
        exe, run.memory_bytes, seconds = _executable(fn, key, mx_, batch_)
        run.compile_s += seconds
        return exe(mx_, batch_)

    def run(batch):
        batch = jax.tree_util.tree_map(np.asarray, batch)
        if len(devices) == 1:
            out = call(jax.device_put(mx, devices[0]), jax.device_put(batch, devices[0]))
            return jax.tree_util.tree_map(np.asarray, out)
        sharded, pad, replicated = shard_over_devices(batch, devices)
        out = call(jax.device_put(mx, replicated), sharded)
        size = len(jax.tree_util.tree_leaves(batch)[0])
        return jax.tree_util.tree_map(lambda x: np.asarray(x)[:size] if np.ndim(x) else np.asarray(x), out)

    run.compile_s = 0.0
    run.memory_bytes = float("nan")     # device memory of the last call's executable (set by call)
    return run


def _memory_bytes(exe):
    """Arguments + outputs + temporaries of a compiled executable, from XLA's memory analysis (per
    device; NaN where the backend does not report it): what one call needs, unlike the process-wide
    peak counter."""
    try:
        m = exe.memory_analysis()
        return float(m.argument_size_in_bytes + m.output_size_in_bytes + m.temp_size_in_bytes)
    except Exception:                  # backends without memory analysis
        return float("nan")
