"""The per-instance MjModel and sensor normalisation a set of body values gives (the stages of
model.body_fields: "spec" recompiles the MJCF with MjSpec, "model" edits a copy of the compiled
model then mj_setConst and the compiler's statistics, "sensor" resolves the normalisation again
from the instance's model). The engine's adapters call instance_model / build / lane_norms."""

import collections
import copy
import functools
import math

import mujoco
import numpy as np

from cmsweep.errors import InputError
from cmsweep.model.normalisation import resolve_constant
from cmsweep.model.body_fields import element_targets, goal_parts, insect_legs, physical, template


def _muscle(column, prm="both"):
    def apply(body, m, v):
        ids = element_targets(body)["muscles"]
        if prm == "dyn":
            m.actuator_dynprm[ids, column] = v
        else:        # MuJoCo's muscle writes the same curve parameters to gainprm and biasprm
            m.actuator_gainprm[ids, column] = v
            m.actuator_biasprm[ids, column] = v
    return apply


def _joints(attr):
    def apply(body, m, v):
        t = element_targets(body)
        if attr == "dof_damping":
            m.dof_damping[t["dofs"]] = v
        else:
            m.jnt_stiffness[t["joints"]] = v
    return apply


def _scale_mass(body, m, v):
    m.body_mass[:] *= v
    m.body_inertia[:] *= v


def _scale_inertia(body, m, v):
    m.body_inertia[:] *= v


def _gravity(body, m, v):
    m.opt.gravity[:] = (0.0, 0.0, -v)


def _fibre(coordinate):
    def apply(body, spec, v, values):
        for name in element_targets(body)["sites"]:
            site = spec.site(name)
            x, y, z = site.pos
            if coordinate == "radius":
                r = math.hypot(x, y)
                site.pos = [x * v / r, y * v / r, z]
            else:
                site.pos = [x, y, v]
    return apply


def leg_fromto(start, length, splay):
    """A leg capsule's fromto: from `start` (the hip end), `length` long, tilted `splay` outward
    (leg-frame x) from straight down."""
    x, y, z = start
    return [x, y, z, x + length * math.sin(splay), y, z - length * math.cos(splay)]


def _leg_shape(body, spec, v, values):
    # leg.length and leg.splay write the same fromto: each call writes it from both values (the
    # MJCF's own for the one not given), so the order of the two calls does not matter
    legs = insect_legs(body)
    depth = own_depth = -math.inf
    for g, f, (length, splay) in zip(legs["geoms"], legs["fromto"], legs["shape"]):
        new = leg_fromto(f[:3], values.get("leg.length", length), values.get("leg.splay", splay))
        spec.geom(g).fromto = new
        depth, own_depth = max(depth, -new[5]), max(own_depth, -f[5])
    x, y, z = legs["torso_pos"]
    spec.body(legs["torso"]).pos = [x, y, z + (depth - own_depth)]


def _leg_mass(body, spec, v, values):
    for g in insect_legs(body)["geoms"]:
        spec.geom(g).mass = v


def _leg_axis(body, spec, v, values):
    for j in insect_legs(body)["joints"]:
        spec.joint(j).axis = [math.sin(v), math.cos(v), 0.0]


def _torso_mass(body, spec, v, values):
    spec.geom(insect_legs(body)["torso_geom"]).mass = v


def _torso_radius(body, spec, v, values):
    legs = insect_legs(body)
    geom = spec.geom(legs["torso_geom"])
    geom.size = [v, geom.size[1], geom.size[2]]
    for b, (x, y, z) in zip(legs["bodies"], legs["pos"]):
        r = math.hypot(x, y)
        spec.body(b).pos = [x * v / r, y * v / r, z]


def _leg_armature(body, m, v):
    m.dof_armature[element_targets(body)["dofs"]] = v


def _leg_limit(body, m, v):
    m.jnt_range[element_targets(body)["joints"]] = (-v, v)


def _leg_gear(body, m, v):
    m.actuator_gear[body.actuator_ids, 0] = v


def _weight_mass(body, spec, v, values):
    spec.geom(goal_parts(body)["weight"]).mass = v


def _weight_arm(body, spec, v, values):
    parts = goal_parts(body)
    x, y, z = parts["weight_pos"]
    r = math.hypot(x, y)
    pos = [x * v / r, y * v / r, z]
    spec.geom(parts["weight"]).pos = pos
    if parts["rod"] is not None:
        rod = spec.geom(parts["rod"])
        rod.fromto = list(rod.fromto[:3]) + pos


def _lock_gain(column):
    def apply(body, m, v):
        m.actuator_gainprm[body.goal.locks, column] = -v
    return apply


def _union_member(body, m, v):
    # the muscles of the union's elements that member v's body lacks: peak force F0 zero takes away
    # their active and passive force alike (MuJoCo's muscle gain and bias are both F0 times a curve)
    members = list(body.members.values())
    others = np.setdiff1d(np.arange(body.n_elements), members[int(v)])
    ids = body.actuator_ids[others]
    m.actuator_gainprm[ids, 2] = 0.0
    m.actuator_biasprm[ids, 2] = 0.0


APPLY = {"damping": _joints("dof_damping"), "stiffness": _joints("jnt_stiffness"), "mass_scale": _scale_mass,
         "inertia_scale": _scale_inertia, "gravity": _gravity, "muscle.force": _muscle(2),
         "muscle.range_lo": _muscle(0), "muscle.range_hi": _muscle(1), "muscle.lmin": _muscle(4),
         "muscle.lmax": _muscle(5), "muscle.vmax": _muscle(6), "muscle.tau_act": _muscle(0, "dyn"),
         "muscle.tau_deact": _muscle(1, "dyn"), "fibre.radius": _fibre("radius"), "fibre.height": _fibre("height"),
         "leg.length": _leg_shape, "leg.splay": _leg_shape, "leg.mass": _leg_mass, "leg.axis_angle": _leg_axis,
         "leg.armature": _leg_armature, "leg.limit": _leg_limit, "leg.gear": _leg_gear,
         "torso.mass": _torso_mass, "torso.radius": _torso_radius, "goal.weight_mass": _weight_mass,
         "goal.weight_arm": _weight_arm, "goal.lock_kp": _lock_gain(1), "goal.lock_kd": _lock_gain(2),
         "union.member": _union_member}


# Built instance models, (body, physical key) -> MjModel, least recently used first; bounded so
# that a long search does not keep every candidate's model, large enough for one generation (256
# candidates on the muscle joint's four bodies need about 1,000) to be built once and reused by
# every setup that runs it.
_MODELS = collections.OrderedDict()
MAX_MODELS = 4096


def instance_model(body, key):
    """The body's MjModel with the values of `key` (check()) applied; the body's own model when
    none changes it. Cached: treat it as read-only."""
    key = physical(key)
    if not key or key == physical(body.chosen):
        return body.mj_model
    if (body, key) in _MODELS:
        _MODELS.move_to_end((body, key))
        return _MODELS[body, key]
    return keep(body, key, build(body, key))


def keep(body, key, m):
    """Cache m as the instance model of (body, physical key): a model built elsewhere (a worker)."""
    _MODELS[body, key] = m
    while len(_MODELS) > MAX_MODELS:
        _MODELS.popitem(last=False)
    return m


def build(body, key, edit_spec=None):
    """A new MjModel of the body with `key`'s spec and model stages applied (module docstring).
    edit_spec(spec), if given, also edits the MJCF before its compile (engine.mujoco_batch adds
    its sensors); the length ranges are then given to the compiler as those of instance_model, so
    that the edit cannot move them and the compiler skips their simulation (0.13 -> 0.002 s for
    the muscle joint). An empty key is the body's own choices (Body.chosen); every key is applied
    on the MJCF as written."""
    key = key or body.chosen
    stages = {"spec": [], "model": []}
    for n, v in physical(key):
        stages[template(n).stage].append((n, v))
    if stages["spec"] and stages["model"] and not edit_spec:
        # the spec stage's compile (its muscle length ranges found by simulation: most of the
        # time) is shared by every key with those spec values, whatever their model stage
        m = copy.deepcopy(instance_model(body, tuple(stages["spec"])))
    elif stages["spec"] or edit_spec:
        spec = mujoco.MjSpec.from_file(body.mjcf_path)
        values = dict(stages["spec"])
        for n, v in stages["spec"]:
            APPLY[n](body, spec, v, values)
        if edit_spec:
            edit_spec(spec)
            ranges = instance_model(body, tuple(stages["spec"])).actuator_lengthrange
            for actuator, lr in zip(spec.actuators, ranges):    # the compiled order is the spec's
                actuator.lengthrange = lr                       # kept: MuJoCo's "useexisting"
        try:
            m = spec.compile()
        except ValueError as err:
            raise InputError(f"body fields {dict(stages['spec'])}: the model does not compile: "
                             f"{str(err).splitlines()[0]}") from None
        if edit_spec:                  # whatever the compiler's lengthrange options say
            m.actuator_lengthrange[:] = ranges
    else:
        m = copy.deepcopy(as_written(body))
    if stages["model"]:
        # union.member last: muscle.force sets every element muscle's F0, the member's own included
        for n, v in sorted(stages["model"], key=lambda nv: nv[0] == "union.member"):
            APPLY[n](body, m, v)
        mujoco.mj_setConst(m, mujoco.MjData(m))
        _set_statistics(m)
    return m


@functools.lru_cache(maxsize=None)
def as_written(body):
    """The body's MJCF compiled as written, before its own choices (Body.chosen)."""
    return body.mj_model if not body.chosen else mujoco.MjModel.from_xml_path(body.mjcf_path)


def _set_statistics(m):
    """stat.meaninertia and stat.meanmass as MuJoCo's compiler computes them (a sum in index order,
    then the mean: the same bits as a compile of the changed XML)."""
    total = 0.0
    for v in m.dof_M0:
        total += float(v)
    if m.nv:
        m.stat.meaninertia = total / m.nv
    total = 0.0
    for v in m.body_mass[1:]:
        total += float(v)
    if m.nbody > 1:
        m.stat.meanmass = total / (m.nbody - 1)


def sensor_norm(body, kind, key):
    """(offset, scale) of sensor `kind`, each (N,) float64, for an instance of `key`: the body's
    own arrays when key changes neither the model nor this sensor."""
    spec = body.sensors[kind]
    own = {n.split(".")[2]: v for n, v in key if n.startswith(f"sensor.{kind}.")}
    if not own and not physical(key):
        return spec.offset, spec.scale
    m = instance_model(body, physical(key))
    ids = body.actuator_ids
    if "zero" in own:
        lmin, lmax = m.actuator_lengthrange[ids, 0], m.actuator_lengthrange[ids, 1]
        offset = own["zero"] * lmax + (1.0 - own["zero"]) * lmin
    else:
        offset = resolve_constant(m, ids, spec.offset_expr, own.get("offset"))
    return offset, resolve_constant(m, ids, spec.scale_expr, own.get("scale"))


def lane_norms(body, kind, lane_keys):
    """(offset, scale) per lane, (lanes, N), or the body's (N,) arrays when no lane changes them."""
    if not any(lane_keys):
        spec = body.sensors[kind]
        return spec.offset, spec.scale
    norms = {k: sensor_norm(body, kind, k) for k in set(lane_keys)}
    return tuple(np.stack([norms[k][i] for k in lane_keys]) for i in (0, 1))
