"""Per-instance MJX models: instances with body fields (Params.body) get their own model as brax's
domain randomisation does (DomainRandomizationVmapWrapper; mujoco_playground's randomize +
tree_replace). Each distinct set of values is built on the CPU as an MjModel with its derived
constants recomputed (model.instance_models), put on the device, and only the mjx.Model leaves
that differ from the body's are batched (`variation`); every other leaf stays shared (vmap's
in_axes None). The instances' sensor normalisation is batched the same way when it differs.
"""

import collections
import functools

import jax
import mujoco
import numpy as np

from cmsweep.engine._mjx import mjx
from cmsweep.errors import InputError
from cmsweep.model import body_fields, instance_models


# (body, physical key, impl) -> (leaves, tree) of the instance's mjx.Model, least recently used
# first, as many as instance_models keeps of the MjModels they come from.
_LEAVES = collections.OrderedDict()


def model_leaves(body, key, impl="jax"):
    """(leaves as NumPy arrays, tree structure) of the mjx.Model (of MJX implementation `impl`) of
    an instance's physical key. Cached (build_missing fills the cache from worker processes)."""
    if (body, key, impl) in _LEAVES:
        _LEAVES.move_to_end((body, key, impl))
        return _LEAVES[body, key, impl]
    return _keep(body, key, impl, _leaves_of(body, instance_models.instance_model(body, key), key, impl,
                                               body.mj_model.signature))


def _keep(body, key, impl, leaves):
    _LEAVES[body, key, impl] = leaves
    while len(_LEAVES) > instance_models.MAX_MODELS:
        _LEAVES.popitem(last=False)
    return leaves


# MuJoCo Warp's solver prints a line from inside its kernels (wp.printf) for every instance and
# physics step that ends at a solver or line-search iteration cap. The bodies' MJCFs set those caps
# on purpose (muscle_joint.xml: 4 and 8, insect.xml: line search 20; measured to converge or to
# leave the answers as they are), so those two lines are switched off: on a GPU a batch of
# thousands prints them every step. The warnings of a full pool (contacts, constraint rows), which
# do change answers, stay on.
WARP_SILENT = ("ITERATIONS", "LS_ITERATIONS")


def put_model(m, impl="jax", graph_mode=None):
    """mjx.put_model of MjModel m for MJX implementation `impl`, on warp without WARP_SILENT's
    warnings and in `graph_mode` (default: mjx's for this process's device, warp_graph_mode).
    Every mjx.Model of the package comes from here, so the static fields agree."""
    if impl != "warp":
        return mjx.put_model(m, impl=impl)
    mx = mjx.put_model(m, impl=impl, graph_mode=warp_graph_mode() if graph_mode is None else graph_mode)
    from mujoco.mjx.third_party.mujoco_warp._src.types import OverflowType
    opt = mx.opt._impl
    silent = sum(int(OverflowType[name]) for name in WARP_SILENT)
    return mx.replace(opt=mx.opt.replace(_impl=opt.replace(warn_overflow=int(opt.warn_overflow) & ~silent)))


def warp_graph_mode():
    """The CUDA graph mode mjx.put_model gives a warp model on this process's default device (a
    static field of the model): JAX's on a CPU, warp's own capture on a GPU. Worker processes run
    on the CPU, so they build their parent's (build_tasks)."""
    from mujoco.mjx.warp.types import GraphMode
    return GraphMode.JAX if jax.default_backend() == "cpu" else GraphMode.WARP


def _leaves_of(body, m, key, impl, signature, graph_mode=None):
    mx = put_model(m, impl, graph_mode)
    # the body's signature (the hash of its structure): an MjModel that crossed a process boundary
    # has signature 0 (pickling does not keep it), and whether an instance keeps the structure is
    # checked by the other static fields (variation)
    mx = mx.replace(signature=signature)
    field, reads = UNREAD_STATIC[impl]
    if key and not reads(body.mj_model):
        mx = mx.replace(_impl=mx._impl.replace(**{field: _own_static(body, impl)}))
    flat, tree = jax.tree_util.tree_flatten(mx)
    return tuple(np.asarray(x) for x in flat), tree


def build_missing(requests, map_fn=None, tasks_per_call=1, impl="jax"):
    """Build the instance models that requests ([(body, keys)], keys as model.body_fields.keys
    gives them) need on MJX implementation `impl` and the caches lack: the MjModel
    (instance_models) and its mjx.Model leaves, both in the task of map_fn(fn, tasks) that builds
    it (processes.map_spread over worker processes; default here), about tasks_per_call tasks."""
    tasks = build_tasks(requests, tasks_per_call, impl)
    if tasks:
        keep_built(tasks, (map_fn or (lambda fn, items: [fn(t) for t in items]))(build_task, tasks))


def build_tasks(requests, tasks_per_call=1, impl="jax"):
    """build_missing's tasks, about tasks_per_call of them: each is run by build_task (in any
    process) and its result handed back to keep_built, so a caller can run them beside other work.
    A warp model's leaves are built in this process's graph mode (warp_graph_mode): a worker's
    own, on its CPU, would be another static field."""
    todo = []
    for body, keys in requests:
        own = body_fields.physical(body.chosen)
        todo += [(body, k) for k in dict.fromkeys(map(body_fields.physical, keys))
                 if k and k != own and (body, k, impl) not in _LEAVES]
    # keys that share a spec stage (one MJCF compile: a union body's members of one candidate) side
    # by side, so that one task compiles it once and derives the rest (instance_models.build)
    todo = sorted(dict.fromkeys(todo), key=lambda bk: (bk[0].name, body_fields.spec_stage(bk[1])))
    if not todo:
        return []
    graph_mode = warp_graph_mode() if impl == "warp" else None
    size = -(-len(todo) // max(1, tasks_per_call))
    tasks = []
    for i in range(0, len(todo), size):
        part = todo[i:i + size]
        for body in dict.fromkeys(b for b, _ in part):          # one task per body in each part
            tasks.append((body, [k for b, k in part if b is body], body.mj_model.signature, impl, graph_mode))
    return tasks


def keep_built(tasks, results):
    """Cache what build_task returned for each of build_tasks' tasks: the MjModels, and the leaves
    where their tree is this process's own (else model_leaves builds them here when asked)."""
    for (body, keys, _, impl, _), built in zip(tasks, results):
        tree = model_leaves(body, (), impl)[1]
        for k, (m, leaves) in zip(keys, built):
            instance_models.keep(body, k, m)
            if leaves is not None and _same_tree(leaves[1], tree):
                _keep(body, k, impl, leaves)


def build_task(task):
    """[(MjModel, mjx.Model leaves and tree)] of a build_tasks task. A warp model whose leaves a
    host worker cannot build (warp's CPU device missing from its build) comes back with None
    for them, and keep_built leaves those to model_leaves in the process that runs them."""
    body, keys, signature, impl, graph_mode = task
    if impl == "warp":
        _without_warp_greeting()
    out = []
    for k in keys:
        m = instance_models.instance_model(body, k)
        try:
            leaves = _leaves_of(body, m, k, impl, signature, graph_mode)
        except Exception:  # noqa: BLE001 -- only warp's: the jax implementation builds on any host
            if impl == "jax":
                raise
            leaves = None
        out.append((m, leaves))
    return out


def _without_warp_greeting():
    """warp's start-up greeting (its version, devices and cache, five lines) off in a process
    where warp has not started: each host worker of a search would print it."""
    import warp
    if warp._src.context.runtime is None:
        warp.config.log_level = warp.LOG_WARNING


def _same_tree(a, b):
    try:
        return a == b
    except ValueError:                        # static NumPy fields that differ compare ambiguously
        return False


@functools.lru_cache(maxsize=None)
def _own_static(body, impl):
    """The body's own copy of UNREAD_STATIC's field (put once per body, not once per instance)."""
    return getattr(put_model(body.mj_model, impl)._impl, UNREAD_STATIC[impl][0])


def _has_hfield(m):
    return bool(np.any(m.geom_type == int(mujoco.mjtGeom.mjGEOM_HFIELD)))


def _sleeps(m):
    return bool(m.opt.enableflags & int(mujoco.mjtEnableBit.mjENBL_SLEEP))


# Static (structure-selecting) copies that an implementation keeps of quantities a geometry field
# (leg.length, torso.radius) changes, each read only by a feature these bodies may lack: where the
# body lacks it, the body's own copy stands in, so that the field stays a batched leaf (the traced
# quantity itself is the instance's). impl -> (field of mjx.Model._impl, whether a body reads it).
#   jax   geom_rbound_hfield (the geoms' bounding radii), sizing a heightfield collision's grid
#   warp  dof_length, weighing velocities when bodies may sleep (mjENBL_SLEEP)
UNREAD_STATIC = {"jax": ("geom_rbound_hfield", _has_hfield), "warp": ("dof_length", _sleeps)}


def _same(a, b):
    return a.shape == b.shape and a.dtype == b.dtype and a.tobytes() == b.tobytes()


def variation(body, kinds, keys, impl="jax"):
    """What differs between the instances of `keys` (model.body_fields.keys): (changed: numbers of
    the mjx.Model leaves that differ from the body's, varied: (those leaves per instance, the
    sensor norms per instance, {kind: (offset, scale)} for each sensor kind of `kinds` whose norm
    some instance changes, or None when every instance has the body's)). A field that changes the
    model's structure (a static field of mjx.Model, which selects code) is refused."""
    base, tree = model_leaves(body, (), impl)
    number = {k: i for i, k in enumerate(dict.fromkeys(keys))}
    distinct = list(number)
    index = np.array([number[k] for k in keys])
    per = []
    for k in distinct:
        leaves, t = model_leaves(body, body_fields.physical(k), impl)
        if not _same_tree(t, tree):
            raise InputError(f"body fields {dict(k)} change a static field of the MJX model; sweep them on "
                             f"the mujoco or reference backend")
        per.append(leaves)
    changed = tuple(j for j in range(len(base)) if any(not _same(p[j], base[j]) for p in per))
    leaves = tuple(np.stack([p[j] for p in per])[index] for j in changed)
    norm = {}
    for kind in dict.fromkeys(kinds):
        norms = [instance_models.sensor_norm(body, kind, k) for k in distinct]
        spec = body.sensors[kind]
        if any(not (np.array_equal(o, spec.offset) and np.array_equal(c, spec.scale)) for o, c in norms):
            norm[kind] = tuple(np.stack([n[i] for n in norms])[index].astype(np.float32) for i in (0, 1))
    return changed, (leaves, norm or None)


def with_leaves(mx, changed, leaves):
    """mx with its leaves number `changed` (in tree_flatten order) replaced by `leaves`."""
    if not changed:
        return mx
    flat, tree = jax.tree_util.tree_flatten(mx)
    for j, leaf in zip(changed, leaves):
        flat[j] = leaf
    return jax.tree_util.tree_unflatten(tree, flat)
