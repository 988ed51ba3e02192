"""Running the closed loop: `simulate` is the one way to run an ensemble, on any backend.

Backends (the closed loop itself, the order of a chaos step, is engine.loop's):
  mjx        MJX on the default JAX device(s), float32, jit(vmap(lax.scan)); the whole system's
             exponent by jvp (engine.mjx)
  warp       the same loop with MuJoCo Warp stepping the physics (engine.mjx, impl "warp"; the
             warp extra), for bodies with contacts; float32, one device, twin-trajectory exponent
  mujoco     MuJoCo C on all cores through mujoco.rollout, float64; twin-trajectory exponent
             (engine.mujoco_batch)
  reference  one mjData per instance, mj_step, element-by-element NumPy float64 (engine.reference):
             the independent check of the other two
"""

import os

from cmsweep.errors import InputError
from cmsweep.model.params import Params, stack
from cmsweep.model.trace import Trace, unstack_trace

BACKENDS = ("mjx", "warp", "mujoco", "reference")
JAX_BACKENDS = ("mjx", "warp")       # the JAX loop of engine.mjx: batched, compiled per shape


def resolve_backend(backend, model=None):
    """A backend name as the user gave it -> one of BACKENDS. "auto": the fastest that `bench`
    measured for this body on this kind of device (engine.fastest), else mjx on a GPU or TPU and
    mujoco on a CPU."""
    if backend == "auto":
        from cmsweep.engine import fastest
        return fastest.choose(model)
    if backend == "cpu":
        raise InputError("backend 'cpu' is now two: 'mujoco' (MuJoCo C on all cores, batched) "
                         "or 'reference' (one instance at a time, float64)")
    if backend not in BACKENDS:
        raise InputError(f"unknown backend {backend!r}; expected auto, {', '.join(BACKENDS)}")
    return backend


def simulate(body, setup, params, backend="mjx", tangent=False, *, pad_to=None, timings=None,
             on_substep=None, nthread=None):
    """Run instances of the closed loop.

    body: a Body (model.body.load_body) or None for setup.model's; setup: Setup; params: one
    Params (returns that instance's Trace) or a sequence of them (returns a Trace with a leading
    instance axis), each with its own body fields (Params.body, checked here: InputError for a
    bad name or value). tangent: also the whole system's maximal exponent (lyap_true). Options of
    one backend: pad_to (mjx: pad the batch to this many instances, so that chunks of a sweep
    share one compiled shape), on_substep (reference: called as on_substep(mjData, k) after every
    physics step of the first instance), nthread (mujoco: threads, default all cores).
    timings, if a dict, gets compile_s added (the seconds this call spent compiling)."""
    from cmsweep.model import body_fields
    from cmsweep.model.body import load_body
    from cmsweep.model.params import READINGS
    body = body or load_body(setup.model, setup.tc)
    single = isinstance(params, Params)
    plist = [params] if single else list(params)
    if not plist:
        raise InputError("simulate needs at least one instance")
    if setup.reading not in READINGS:
        raise InputError(f"unknown reading {setup.reading!r}; expected one of {', '.join(READINGS)}")
    backend = resolve_backend(backend, body.name)
    keys = body_fields.keys(body, plist)
    keys = keys if any(keys) else None           # None: every instance is the body as compiled
    compile_s = 0.0
    if backend in JAX_BACKENDS:
        import jax
        from cmsweep.engine.mjx import make_rollout
        pad = max(0, (pad_to or 0) - len(plist))
        run = make_rollout(body, setup, tangent, impl="warp" if backend == "warp" else "jax")
        trace = run(stack(plist + [plist[-1]] * pad), keys and keys + [keys[-1]] * pad)
        trace = jax.tree_util.tree_map(lambda x: x[: len(plist)] if x.ndim else x, trace)
        compile_s = run.compile_s
    elif backend == "mujoco":
        from cmsweep.engine.mujoco_batch import run_batch
        trace = run_batch(body, setup, plist, tangent, nthread or os.cpu_count(), keys)
    else:
        from cmsweep.engine.reference import run_reference
        trace = run_reference(body, setup, plist, tangent, on_substep, keys)
    if timings is not None:
        timings["compile_s"] = timings.get("compile_s", 0.0) + compile_s
    return unstack_trace(trace, 0) if single else trace


__all__ = ["BACKENDS", "JAX_BACKENDS", "Trace", "resolve_backend", "simulate"]
