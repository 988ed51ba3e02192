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

import dataclasses
import os
from collections.abc import Callable

import jax
import numpy as np

from cmsweep.errors import InputError
from cmsweep.model.params import Params, stack
from cmsweep.model.trace import Trace, unstack_trace

@dataclasses.dataclass(frozen=True)
class Backend:
    """One way to run instances of the closed loop. run(body, setup, plist, tangent, keys,
    options) -> (batched Trace, seconds spent compiling), where plist is a list of Params, keys
    their body fields (model.body_fields.keys, None: all the body as compiled) and options the
    keyword options of `simulate` that this backend takes (its `options`; the others' are
    ignored, so that one caller can pass a sweep's options to whichever backend runs it)."""

    run: Callable
    jax: bool = False                  # the JAX loop of engine.mjx: batched, compiled per shape
    options: tuple = ()
    impl: str = ""                     # a JAX backend's MJX implementation: "jax" or "warp"


def _jax(impl):
    def run(body, setup, plist, tangent, keys, options):
        from cmsweep.engine.mjx import make_rollout
        pad = max(0, (options.get("pad_to") or 0) - len(plist))
        rollout = make_rollout(body, setup, tangent, impl=impl)
        trace = rollout(stack(plist + [plist[-1]] * pad), keys and keys + [keys[-1]] * pad)
        return jax.tree_util.tree_map(lambda x: x[: len(plist)] if x.ndim else x, trace), rollout.compile_s
    return run


def _mujoco(body, setup, plist, tangent, keys, options):
    from cmsweep.engine.mujoco_batch import run_batch
    return run_batch(body, setup, plist, tangent, options.get("nthread") or os.cpu_count(), keys), 0.0


def _reference(body, setup, plist, tangent, keys, options):
    from cmsweep.engine.reference import run_reference
    return run_reference(body, setup, plist, tangent, options.get("on_substep"), keys), 0.0


# The backends by name (module docstring). pad_to: pad the batch to this many instances, so that
# chunks of a sweep share one compiled shape; nthread: MuJoCo C's threads (default all cores);
# on_substep: called as on_substep(mjData, k) after every physics step of the first instance.
BACKEND_TABLE = {"mjx": Backend(_jax("jax"), jax=True, options=("pad_to",), impl="jax"),
                 "warp": Backend(_jax("warp"), jax=True, options=("pad_to",), impl="warp"),
                 "mujoco": Backend(_mujoco, options=("nthread",)),
                 "reference": Backend(_reference, options=("on_substep",))}
BACKENDS = tuple(BACKEND_TABLE)
JAX_BACKENDS = tuple(name for name, b in BACKEND_TABLE.items() if b.jax)


def resolve_backend(backend, model=None):
    """A backend name as the user gave it -> one of BACKENDS. "auto": the fastest that `bench`
    measured for this body on this kind of device (engine.fastest), else mjx on a GPU or TPU and
    mujoco on a CPU."""
    if backend == "auto":
        from cmsweep.engine import fastest
        return fastest.choose(model)
    if backend == "cpu":
        raise InputError("backend 'cpu' is two backends: 'mujoco' (MuJoCo C on all cores, batched) "
                         "or 'reference' (one instance at a time, float64)")
    if backend not in BACKENDS:
        raise InputError(f"unknown backend {backend!r}; expected auto, {', '.join(BACKENDS)}")
    return backend


def compiled_batches(body, setup, backend, tangent=False):
    """The batch sizes (padding included) this process has compiled `backend`'s rollout for on
    this body and setup: empty for a backend that does not compile per shape."""
    backend = resolve_backend(backend)
    if not BACKEND_TABLE[backend].jax:
        return frozenset()
    from cmsweep.engine.mjx import COMPILED_BATCHES
    return frozenset(COMPILED_BATCHES.get((body, setup, tangent, BACKEND_TABLE[backend].impl), ()))


def compiled_setups(body, backend, tangent=False):
    """The setups this process has compiled `backend`'s rollout for on this body (any batch size):
    none for a backend that does not compile."""
    backend = resolve_backend(backend)
    if not BACKEND_TABLE[backend].jax:
        return []
    from cmsweep.engine.mjx import COMPILED_BATCHES
    impl = BACKEND_TABLE[backend].impl
    return [s for (b, s, t, i) in COMPILED_BATCHES if b is body and t == tangent and i == impl]


def simulate(body, setup, params, backend="mjx", tangent=False, *, pad_to=None, timings=None,
             on_substep=None, nthread=None):
    """Run instances of the closed loop.

    body: a Body (model.body.load_body) or None for setup.model's; setup: Setup; params: one
    Params (returns that instance's Trace) or a sequence of them (returns a Trace with a leading
    instance axis), each with its own body fields (Params.body, checked here: InputError for a
    bad name or value). tangent: also the whole system's maximal exponent (lyap_true). Options of
    one backend (BACKEND_TABLE): pad_to (mjx, warp), nthread (mujoco), on_substep (reference);
    each backend ignores the others'.
    timings, if a dict, gets compile_s added (the seconds this call spent compiling)."""
    from cmsweep.model import body_fields, union
    from cmsweep.model.body import load_body
    from cmsweep.model.params import READINGS, variants
    body = body or load_body(setup.model, setup.tc)
    single = isinstance(params, Params)
    plist = [params] if single else list(params)
    if not plist:
        raise InputError("simulate needs at least one instance")
    for _, _, reading in variants(setup):
        if reading not in READINGS:
            raise InputError(f"unknown reading {reading!r}; expected one of {', '.join(READINGS)}")
    backend = resolve_backend(backend, body.name)
    if setup.members:                            # a union body: each instance its loop's member
        union.check_members(body, setup)
    if setup.variants:
        if not 0 <= min(p.loop for p in plist) <= max(p.loop for p in plist) < len(setup.variants):
            raise InputError(f"an instance's loop is outside the merged setup's {len(setup.variants)} loops")
        if tangent:
            raise InputError("the whole system's exponent runs one loop at a time: simulate each of a merged "
                             "setup's loops apart")
        if not BACKEND_TABLE[backend].jax:       # one batch per loop: these backends gain nothing by merging
            return _per_loop(body, setup, plist, backend, single, timings=timings, pad_to=pad_to,
                             on_substep=on_substep, nthread=nthread)
    if setup.members:
        plist = union.as_members(body, setup, plist)
    elif any("union.member" in p.body for p in plist):
        raise InputError("body field union.member is set from a union setup's loops (model.union); "
                         "to run a member body, name it as the model")
    keys = body_fields.keys(body, plist)
    keys = keys if any(keys) else None           # None: every instance is the body as compiled
    chosen = BACKEND_TABLE[backend]
    given = {"pad_to": pad_to, "on_substep": on_substep, "nthread": nthread}
    trace, compile_s = chosen.run(body, setup, plist, tangent, keys, {k: given[k] for k in chosen.options})
    if timings is not None:
        timings["compile_s"] = timings.get("compile_s", 0.0) + compile_s
    return unstack_trace(trace, 0) if single else trace


def _per_loop(body, setup, plist, backend, single, **options):
    """A merged setup's instances on a backend that runs one loop at a time: each loop's
    instances as their own Setup, the traces put back in the instances' order."""
    from cmsweep.model.params import Setup
    from cmsweep.model.trace import concat_traces
    order, parts = [], []
    for k, (rule, sensor, reading) in enumerate(setup.variants):
        idx = [i for i, p in enumerate(plist) if p.loop == k]
        if idx:
            one = Setup(setup.model, rule, sensor, setup.n_steps, setup.tc, reading,
                        members=setup.members[k:k + 1])
            parts.append(simulate(body, one, [dataclasses.replace(plist[i], loop=0) for i in idx], backend,
                                  **options))
            order += idx
    trace = concat_traces(parts)
    back = np.argsort(order)
    trace = jax.tree_util.tree_map(lambda x: x[back] if np.ndim(x) else x, trace)
    return unstack_trace(trace, 0) if single else trace


__all__ = ["BACKENDS", "BACKEND_TABLE", "Backend", "JAX_BACKENDS", "Trace", "compiled_batches", "compiled_setups",
           "resolve_backend", "simulate"]
