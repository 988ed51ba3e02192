"""The coupled rollout in MJX: a `lax.scan` over chaos steps, each holding the motor command for
Tc/dt physics substeps, then reading the sensors and updating the elements.

`make_rollout` returns the one jit(vmap(...)) of the package: it maps over a batch of `Params`
(leading axis) with the MJX model shared. Calling it again with new values of the same shapes
reuses the compiled code. With tangent=True the same scan also pushes a tangent vector through
every chaos step (`tangent.benettin`), giving the system's true maximal exponent per instance.

Instances with body fields (Params.body) batch the leaves of their own models (engine.mjx_models);
the executables are compiled ahead of time and kept per process (engine.executables). This module
holds the physics adapter (MjxPhysics), the rollout and, by jvp, the chaos-step map's Jacobian.
"""

import contextlib
import dataclasses
import functools
import sys

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from cmsweep.engine import mjx_physics as physics
from cmsweep.engine._mjx import mjx
from cmsweep.engine.executables import executable, shard_over_devices
from cmsweep.engine.loop import TANGENT_SKIP, chaos_step, no_reading
from cmsweep.engine.tangent import benettin, twin
from cmsweep.errors import InputError
from cmsweep.engine.mjx_models import put_model, variation, with_leaves
from cmsweep.model import body_fields, chaos, goal
from cmsweep.model.params import sensor_kinds, variants
from cmsweep.model.trace import Trace


IMPLS = ("jax", "warp")
# MuJoCo Warp keeps the contacts of all instances of a batch in one pool (each tagged with its
# instance's world id) and the constraint rows per instance: room for this many per instance.
WARP_CONTACTS, WARP_ROWS = 48, 256


def warp_sizes(batch):
    """make_data / put_data's sizes for MuJoCo Warp with `batch` instances per call."""
    return {"naconmax": WARP_CONTACTS * max(batch, 1), "njmax": WARP_ROWS}


@dataclasses.dataclass(frozen=True)
class Impl:
    """Which MJX implementation steps the physics: "jax" (MJX's own, differentiable; the muscle
    term of engine.mjx_physics) or "warp" (MuJoCo Warp's kernels through MJX, for bodies with
    contacts; not differentiable). batch: worlds per call, the instances and, with the exponent,
    their twins (warp sizes its contact pool by it)."""

    name: str = "jax"
    batch: int = 0


_CONTACT_ROWS = tuple(int(c) for c in (mujoco.mjtConstraint.mjCNSTR_CONTACT_FRICTIONLESS,
                                        mujoco.mjtConstraint.mjCNSTR_CONTACT_PYRAMIDAL,
                                        mujoco.mjtConstraint.mjCNSTR_CONTACT_ELLIPTIC))


def in_contact(d, impl):
    """Whether any contact of this instance penetrates (dist < 0); False for bodies without
    contacts. Warp pools the whole batch's contacts (a lane would have to search all of them), but
    its constraint rows are per instance: a contact's rows carry its distance in efc_pos (the
    normal row's, for elliptic cones), so a penetrating contact is a live contact row with
    efc_pos < 0."""
    if impl.name == "warp":
        w = d._impl
        live = jnp.arange(w.efc__pos.shape[0]) < w.nefc
        rows = jnp.isin(w.efc__type, jnp.array(_CONTACT_ROWS))
        return jnp.any(live & rows & (w.efc__pos < 0))
    dist = d._impl.contact.dist
    return jnp.any(dist < 0) if dist.size else jnp.array(False)


def physics_step(mx, d, impl):
    return mjx.step(mx, d) if impl.name == "warp" else physics.step(mx, d)


def physics_chaos_step(mx, body, d, ctrl, impl=Impl()):
    """Hold ctrl for body.substeps MJX steps (zero-order hold). Returns (data, substeps in contact)."""
    ctrl = jnp.clip(ctrl, body.ctrl_low, body.ctrl_high)
    d = d.replace(ctrl=d.ctrl.at[body.actuator_ids].set(ctrl))

    def substep(d, _):
        d = physics_step(mx, d, impl)
        return d, in_contact(d, impl)

    d, touching = jax.lax.scan(substep, d, None, length=body.substeps)
    return d, jnp.sum(touching, dtype=jnp.int32)


def warp_call_wide(d):
    """A pytree of bools like warp's Data d: True for the fields that are one for the whole call
    (the contact pool, index tables), not one per world; the rule MJX's own Data.where merges by."""
    from mujoco.mjx._src.types import tree_path_to_attr_str
    from mujoco.mjx.warp import types as warp_types
    per_world = warp_types._BATCH_DIM["Data"]      # noqa: SLF001 (MJX keeps the table private)
    return jax.tree_util.tree_map_with_path(lambda path, _: not per_world.get(tree_path_to_attr_str(path), True), d)


def initial_data(mx, impl=Impl(), mj_model=None):
    """The model's reference pose, at rest, with float32 leaves (no weak types). Warp's Data is
    made from the MjModel (mj_model) and sized for the batch, then given this instance's reference
    pose and mocap places from mx (body fields move them: a longer leg lifts the torso)."""
    if impl.name == "warp":
        d = mjx.make_data(mj_model, impl="warp", **warp_sizes(impl.batch))
        d = d.replace(qpos=jnp.asarray(mx.qpos0, jnp.float32))
        if mj_model.nmocap:               # as MuJoCo C and MJX's make_data: the mocap bodies' own places
            bodies = np.flatnonzero(mj_model.body_mocapid >= 0)
            order = bodies[np.argsort(mj_model.body_mocapid[bodies])]
            d = d.replace(mocap_pos=jnp.asarray(mx.body_pos[order], jnp.float32),
                          mocap_quat=jnp.asarray(mx.body_quat[order], jnp.float32))
        return d
    d = mjx.make_data(mx)
    return jax.tree_util.tree_map(lambda x: x.astype(jnp.float32) if jnp.issubdtype(x.dtype, jnp.floating) else x, d)


class MjxPhysics:
    """The loop's physics adapter (engine.loop) on one instance's mjx.Data, functional: every
    stage returns a new Data. vmap makes it a batch. norm: this instance's {kind: (offset, scale)}
    for the sensor kinds whose norm it changes (mjx_models.variation), or None: every kind's is the
    body description's."""

    xp = jnp
    update = staticmethod(chaos.update)

    def __init__(self, mx, body, norm=None, impl=Impl()):
        self.mx, self.body, self.norm, self.impl = mx, body, norm, impl

    def sensor_norm(self, kind):
        if self.norm is not None and kind in self.norm:
            return self.norm[kind]
        spec = self.body.sensors[kind]
        return spec.offset, spec.scale

    def global_xy(self, d):
        return self.body.global_xy(d)

    def global_yaw(self, d):
        return goal.yaw(d.xquat[self.body.global_body_id], jnp)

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
        return physics_chaos_step(self.mx, self.body, d, ctrl, self.impl)

    def actuator_quantity(self, d, quantity):
        return getattr(d, quantity)[self.body.actuator_ids]

    def unstable(self, d):
        return ~jnp.all(jnp.isfinite(d.qpos)) | ~jnp.all(jnp.isfinite(d.qvel))


def rollout_one(body, setup, tangent, mx, params, varied=None, changed=(), impl=Impl()):
    """The closed loop of one instance: lax.scan of engine.loop.chaos_step. A diverging instance
    keeps running (its NaNs stay in its own lane of the batch) and is flagged. varied: this
    instance's (model leaves, sensor norm or None) from `variation`, its leaves numbered `changed`.
    With reading "older" the previous reading is carried, and is part of the tangent's state.
    The exponent is the jvp's (tangent.benettin), or on warp, which has no derivatives, the twin
    trajectory's (tangent.twin) of the same chaos map."""
    leaves, norm = varied if varied is not None else ((), None)
    base, mx = mx, with_leaves(mx, changed, leaves)
    d0 = initial_data(mx, impl, body.mj_model)
    u0 = jnp.asarray(params.u0, jnp.float32)
    s0 = no_reading(jnp, u0.shape).astype(jnp.float32)
    no_flag = jnp.array(False)
    older = any(reading == "older" for _, _, reading in variants(setup))

    def step(carry, model=mx):
        d, u, s_prev, bad = carry
        d, u_next, rec = chaos_step(MjxPhysics(model, body, norm, impl), body, setup, params, d, u,
                                    s_prev if older else None)
        return (d, u_next, rec.s if older else s_prev, bad | rec.unstable), (rec.xy, rec.u_out, rec.contact, rec.yaw)

    if not tangent:
        (_, _, _, bad), (xy, u_out, contact, yaw) = jax.lax.scan(lambda c, _: step(c), (d0, u0, s0, no_flag), None,
                                                                 length=setup.n_steps)
        return Trace(xy=xy, u_out=u_out, contact=contact, diverged=bad, lyap_true=jnp.float32(jnp.nan), yaw=yaw)

    # The state z = (qpos, qvel, act, u[, s_prev]); the rest of Data rides in aux. On warp so do
    # the instance's varied model leaves: the twin steps both trajectories as one call of twice
    # the worlds, and MuJoCo Warp gives a world its batched model fields by the world's index, so
    # each trajectory carries its instance's own (closed over, they would not be paired).
    own = leaves if impl.name == "warp" else ()

    def chaos_map(aux, z):
        d_prev, s_same, bad, own = aux
        qpos, qvel, act, u = z[:4]
        s_prev = z[4] if older else s_same
        (d1, u1, s1, bad1), record = step((d_prev.replace(qpos=qpos, qvel=qvel, act=act), u, s_prev, bad),
                                          with_leaves(base, changed, own) if own else mx)
        return (d1.qpos, d1.qvel, d1.act, u1) + ((s1,) if older else ()), ((d1, s1, bad1, own), record)

    z0 = (d0.qpos, d0.qvel, d0.act, u0) + ((s0,) if older else ())
    exponent = twin if impl.name == "warp" else benettin
    kw = {"shared": lambda aux: (warp_call_wide(aux[0]), False, False, [False] * len(aux[3]))} if impl.name == "warp" \
        else {}
    lam, (_, _, bad, _), (xy, u_out, contact, yaw) = exponent(chaos_map, (d0, s0, no_flag, own), z0, setup.n_steps,
                                                              TANGENT_SKIP, **kw)
    return Trace(xy=xy, u_out=u_out, contact=contact, diverged=bad, lyap_true=jnp.where(bad, jnp.nan, lam), yaw=yaw)



@functools.lru_cache(maxsize=None)
def _compiled(body, setup, tangent, changed=(), impl=Impl()):
    one = functools.partial(rollout_one, body, setup, tangent, changed=changed, impl=impl)
    return full_precision_jit(jax.vmap(one, in_axes=(None, 0, 0)))


def full_precision_jit(fn):
    """jit of fn with full float32 matrix products: on GPUs JAX's default lets XLA use TF32 (10-bit
    mantissa), which put one chaos step of MJX 1.8e-4 away from MuJoCo C on an H100."""
    def run(*args):
        with jax.default_matmul_precision("highest"):
            return fn(*args)
    return jax.jit(run)


# The batch sizes this process has compiled a rollout for, per (body, setup, tangent, impl): a
# caller that pads its batches (experiments.evaluate.padded_size) reuses one of them.
COMPILED_BATCHES = {}


def make_rollout(body, setup, tangent=False, devices=None, impl="jax"):
    """A Rollout: run(batch_params, keys=None) -> Trace (NumPy arrays), compiled once per (body,
    setup, tangent), batch shape and set of varied model leaves. keys: each instance's body
    fields (model.body_fields.keys), None for the body as compiled.

    The batch is split over all local devices (or `devices`), so a machine with several GPUs uses
    all of them with no change to the caller; each instance's lane is independent, so the result
    does not depend on the split beyond float32 rounding of differently fused kernels.

    impl "warp" steps the physics with MuJoCo Warp (Impl), on one device; body fields batch the
    differing leaves of its mjx.Model as on the jax implementation (MJX's warp vmap takes batched
    model fields: measured the same bits as one instance at a time)."""
    if impl not in IMPLS:
        raise InputError(f"unknown MJX implementation {impl!r}; expected one of {', '.join(IMPLS)}")
    if tangent and setup.variants:        # the state would carry the other loops' readings too
        raise InputError("the whole system's exponent runs one loop at a time, not a merged setup")
    devices = list(devices or jax.local_devices())
    if impl == "warp":
        _require_warp()
        devices = devices[:1]
    return Rollout(body, setup, tangent, tuple(devices), impl, put_model(body.mj_model, impl))


@dataclasses.dataclass(eq=False)
class Rollout:
    """make_rollout's callable. compile_s adds up the seconds its calls spent compiling;
    memory_bytes is the device memory of the last call's executable (executables.memory_bytes)."""

    body: object
    setup: object
    tangent: bool
    devices: tuple
    impl: str
    mx: object                          # the body's mjx.Model, shared by every instance
    compile_s: float = 0.0
    memory_bytes: float = float("nan")

    def __call__(self, batch, keys=None):
        changed, varied = variation(self.body, sensor_kinds(self.setup), keys, self.impl) if keys and any(keys) \
            else ((), ((), None))
        args = jax.tree_util.tree_map(np.asarray, (batch, varied))
        if len(self.devices) == 1:
            with gil_handover(WARP_SWITCH_S) if self.impl == "warp" else contextlib.nullcontext():
                out = self._run(changed, jax.device_put(self.mx, self.devices[0]),
                                jax.device_put(args, self.devices[0]))
                return jax.tree_util.tree_map(np.asarray, out)
        sharded, pad, replicated = shard_over_devices(args, self.devices)
        out = self._run(changed, jax.device_put(self.mx, replicated), sharded)
        size = len(jax.tree_util.tree_leaves(batch)[0])
        return jax.tree_util.tree_map(lambda x: np.asarray(x)[:size] if np.ndim(x) else np.asarray(x), out)

    def _run(self, changed, mx, args):
        shapes = tuple((x.shape, str(x.dtype)) for x in jax.tree_util.tree_leaves(args))
        key = (self.body, self.setup, self.tangent, changed, shapes, tuple(str(d) for d in self.devices), self.impl)
        worlds = len(jax.tree_util.tree_leaves(args[0])[0]) * (2 if self.tangent else 1)   # warp's twin: one call of both
        how = Impl(self.impl, worlds if self.impl == "warp" else 0)
        exe, self.memory_bytes, seconds = executable(_compiled(self.body, self.setup, self.tangent, changed, how), key,
                                                     mx, *args, exportable=self.impl == "jax" and len(self.devices) == 1)
        COMPILED_BATCHES.setdefault((self.body, self.setup, self.tangent, self.impl), set()).add(
            len(jax.tree_util.tree_leaves(args[0])[0]))
        self.compile_s += seconds
        return exe(mx, *args)


# MuJoCo Warp's kernels are launched (on a GPU: a captured CUDA graph replayed) from a Python
# callback that XLA calls for every physics step, so every step takes the GIL. Where another of the
# process's threads holds it (a search's pool threads pickling tasks and results beside the calls),
# the callback waits up to Python's switch interval, 5 ms, a step. While a warp rollout runs the
# interval is this short: on the 2-core CPU, beside a thread that counts in pure Python, 0.1 ms took
# a physics step from 99 ms to 28 ms (13-15 ms alone).
WARP_SWITCH_S = 1e-4


@contextlib.contextmanager
def gil_handover(seconds):
    """Python's thread switch interval set to `seconds` inside the block (then restored)."""
    before = sys.getswitchinterval()
    sys.setswitchinterval(seconds)
    try:
        yield
    finally:
        sys.setswitchinterval(before)


def warp_missing():
    """Why MuJoCo Warp cannot run in this process (warp-lang, the warp extra, missing), or None."""
    try:
        import warp  # noqa: F401
        from mujoco.mjx.third_party import mujoco_warp  # noqa: F401
    except Exception as err:
        return str(err)
    return None


def _require_warp():
    """InputError (one line) where MuJoCo Warp cannot run."""
    why = warp_missing()
    if why:
        raise InputError(f"the warp backend needs warp-lang (pip install -e \".[warp]\"): {why}")


# The chaos-step map of engine.step_map, differentiated (`stability --jacobian jvp`,
# experiments.stability): the same state layout and autonomous step that MuJoCo C runs there,
# on this module's physics adapter and per-instance models.

def step_map_jacobian(body, setup, params_list, z, k=1):
    """The chaos-step map of engine.step_map on MJX: F^k at states z (n, dim), in step_map's
    layout (dq, qvel, act, u[, s]; autonomous: every step at time 0 with the solver cold), and
    its Jacobian by forward-mode autodiff (jax.jacfwd: one jvp per coordinate, all of them and
    all instances one batch), float32. Returns (J (n, dim, dim), F^k(z) (n, dim)) as float64
    NumPy. The positions must be a vector space (nq == nv: hinges and slides), so that dq is
    qpos - qpos0; bodies with ball or free joints take the central differences of
    measures.stability."""
    from cmsweep.engine.step_map import Layout
    from cmsweep.model.params import stack
    m = body.mj_model
    if m.nq != m.nv:
        raise InputError(f"the jvp Jacobian needs a body of hinge and slide joints; {body.name} has ball or "
                         f"free joints: use the central differences (--jacobian fd)")
    layout = Layout(m.nv, m.na, body.n_elements, setup.reading == "older")
    z = np.asarray(z, np.float32)
    if z.shape != (len(params_list), layout.dim):
        raise InputError(f"states of shape {z.shape}; expected ({len(params_list)}, {layout.dim})")
    keys = body_fields.keys(body, params_list)
    changed, varied = variation(body, sensor_kinds(setup), keys) if any(keys) else ((), ((), None))
    fn = _step_map_jacobian(body, setup, k, layout, changed)
    J, fz = fn(put_model(m), jax.tree_util.tree_map(np.asarray, stack(params_list)),
               jax.tree_util.tree_map(np.asarray, varied), z)
    return np.asarray(J, np.float64), np.asarray(fz, np.float64)


@functools.lru_cache(maxsize=None)
def _step_map_jacobian(body, setup, k, layout, changed):
    older = layout.older
    parts = [layout.part(name) for name in ("dq", "qvel", "act", "u", "s")]

    def one(mx, params, varied, z):
        leaves, norm = varied
        mx = with_leaves(mx, changed, leaves)
        phys = MjxPhysics(mx, body, norm)
        d0 = initial_data(mx, Impl(), body.mj_model)

        def F(z):
            for _ in range(k):
                dq, qvel, act, u, s = (z[p] for p in parts)
                d = d0.replace(qpos=d0.qpos + dq, qvel=qvel, act=act)    # d0: time 0, cold solver
                d, u, rec = chaos_step(phys, body, setup, params, d, u, s if older else None)
                z = jnp.concatenate([d.qpos - d0.qpos, d.qvel, d.act, u] + ([rec.s] if older else []))
            return z

        return jax.jacfwd(F)(z), F(z)

    return full_precision_jit(jax.vmap(one, in_axes=(None, 0, 0, 0)))
