"""Body and interface quantities a sweep can vary per instance: the one table of them (FIELDS), and
the checks of a set of values against a body (what model.instance_models then builds).

A set of values is a dict name -> number, `Params.body` (e.g. {"damping": 0.2,
"sensor.length.zero": 0.0}); on the command line --body.NAME, in a spec body.NAME, as columns
body.NAME. A field not given keeps the body's own value. Each field acts at one stage:

  spec    geometry: the body's MJCF is compiled again with the value (MjSpec), so every
          compile-time quantity, the actuator length ranges MuJoCo computes by simulating the
          joint's range included, is what an XML with that value compiles to;
  model   a copy of the body's compiled MjModel with the value written in, then mj_setConst
          (body_subtreemass, dof_M0, dof/body/tendon_invweight0, actuator_acc0: MuJoCo scales an
          auto-sized muscle F0 from actuator_acc0 at run time, so that follows too) and the
          compiler's stat.meaninertia and stat.meanmass, which mj_setConst leaves stale (the
          solver scales its tolerance by meaninertia). Length ranges are kept: they depend on
          geometry only (MuJoCo's range simulation runs without passive forces and gravity; a
          mass change moves its result by 1 ulp);
  sensor  the description's normalisation of one sensor kind, s_raw = (q - offset) / scale,
          resolved again from the instance's model (a length range or F0 that a field changed).

The insect's legs (leg.*) and torso (torso.*) are fields of any body whose elements are motors on
hinge joints, each joint's body one capsule (the leg) hanging from one common body with one
cylinder geom (the torso): mjcf/insect.xml and insect_goal.xml, whose legs are the same included
file. Their spring constant K and damping are the generic `stiffness` and `damping` (the hips are
the joints the elements move). Geometry and masses recompile the MJCF, so the capsule's inertia,
its contact with the floor and the dof inertias are the compiler's; the collision set does not
change (the same geoms of the same types with the same contype/conaffinity), so MJX takes them as
batched leaves like any other.

What the bodies cannot express is refused (InputError): muscle.* on bodies without muscles (the
insect's hips are torque motors), fibre.* on bodies without tendon fibres, leg.* and torso.* on
bodies without such legs, sensor.KIND.zero on a sensor that is not a muscle length; on mjx, a field
whose model differs in a static (structure-selecting) leaf of mjx.Model (engine.mjx_models.variation).
Not offered: per-element values (every field sets all elements alike), friction and contact
parameters, the leg capsules' radius.
"""

import dataclasses
import functools
import math

import mujoco
import numpy as np

from cmsweep.errors import InputError


@dataclasses.dataclass(frozen=True)
class Field:
    name: str        # KIND stands for a sensor kind of the body (tension, length, angle)
    meaning: str
    maps_to: str     # what it writes, in MjModel / MJCF terms
    stage: str       # "spec", "model" or "sensor" (module docstring)
    valid: str       # the valid range, as text
    ok: object       # value -> bool


def _pos(v):
    return v > 0


LEG_GEOMETRY = "geom fromto of the leg capsules: end = start + (L sin(splay), 0, -L cos(splay)) in the leg frame; " \
    "the torso's starting height (body pos z) moves by the change of the deepest foot's depth, so the feet keep " \
    "the body's clearance above the floor"


FIELDS = {f.name: f for f in (
    Field("damping", "viscous damping of the joints the elements move (N m s/rad)",
          "dof_damping of those joints' dofs (muscle_joint: its two hinges; insect: the hips)", "model", ">= 0",
          lambda v: v >= 0),
    Field("stiffness", "spring stiffness of those joints (N m/rad)", "jnt_stiffness of those joints", "model",
          ">= 0", lambda v: v >= 0),
    Field("mass_scale", "factor on every body's mass and rotational inertia (the same shapes, denser)",
          "body_mass, body_inertia", "model", "> 0", _pos),
    Field("inertia_scale", "factor on every body's rotational inertia, masses kept", "body_inertia", "model",
          "> 0", _pos),
    Field("gravity", "gravitational acceleration along -z (m/s^2; muscle_joint 0, insect 9.81)",
          "opt.gravity = (0, 0, -g)", "model", "any", lambda v: True),
    Field("muscle.force", "peak isometric force F0 of the element muscles (N)",
          "actuator_gainprm[:, 2], actuator_biasprm[:, 2]", "model", "> 0", _pos),
    Field("muscle.range_lo", "lower end of the muscles' operating range of normalised length",
          "actuator_gainprm[:, 0], actuator_biasprm[:, 0]", "model", "> 0, < range_hi", _pos),
    Field("muscle.range_hi", "upper end of that operating range", "actuator_gainprm[:, 1], actuator_biasprm[:, 1]",
          "model", "> range_lo", _pos),
    Field("muscle.lmin", "shortest normalised length with active force", "actuator_gainprm[:, 4], biasprm[:, 4]",
          "model", "(0, 1)", lambda v: 0 < v < 1),
    Field("muscle.lmax", "longest normalised length with active force", "actuator_gainprm[:, 5], biasprm[:, 5]",
          "model", "> 1", lambda v: v > 1),
    Field("muscle.vmax", "shortening velocity at which the force vanishes (optimal lengths per s)",
          "actuator_gainprm[:, 6], biasprm[:, 6]", "model", "> 0", _pos),
    Field("muscle.tau_act", "activation time constant (s)", "actuator_dynprm[:, 0]", "model", "> 0", _pos),
    Field("muscle.tau_deact", "deactivation time constant (s)", "actuator_dynprm[:, 1]", "model", "> 0", _pos),
    Field("fibre.radius", "distance of the fibres' upper attachments (each element tendon's last site) from the "
          "joint axis (m; muscle_joint 0.145)", "site_pos x, y of those sites, azimuth kept; length ranges "
          "recomputed", "spec", "> 0", _pos),
    Field("fibre.height", "height of those attachments in their link's frame (m; muscle_joint 0.251)",
          "site_pos z of those sites; length ranges recomputed", "spec", "> 0", _pos),
    Field("leg.length", "length of each leg capsule, hip to foot centre (m; insect 0.15)", LEG_GEOMETRY, "spec",
          "> 0", _pos),
    Field("leg.splay", "outward tilt of each leg from the vertical at hip angle 0, in the plane of the hip's "
          "swing (rad; insect 0.18)", LEG_GEOMETRY, "spec", "(-pi/2, pi/2)", lambda v: abs(v) < math.pi / 2),
    Field("leg.mass", "mass of each leg capsule (kg; insect 0.067)", "geom mass of the leg capsules; their "
          "inertia compiled", "spec", "> 0", _pos),
    Field("leg.axis_angle", "direction of the hip hinge axis in the horizontal plane of the leg frame, measured "
          "from the rim tangent toward the radial direction (rad; insect 0: axis tangent, the leg swings radially; "
          "pi/2: axis radial, the leg swings along the rim)", "jnt_axis of the hips = (sin a, cos a, 0) in the "
          "leg frame (local x radial out, y along the rim)", "spec", "any", lambda v: True),
    Field("leg.armature", "armature (rotor inertia) of the hip joints (kg m^2; insect 0.0025)",
          "dof_armature of the hips' dofs", "model", ">= 0", lambda v: v >= 0),
    Field("leg.limit", "joint limit theta_lim: each hip turns within +-theta_lim (rad; Table 3: 0.8)",
          "jnt_range of the hips = (-v, v)", "model", "(0, pi]", lambda v: 0 < v <= math.pi),
    Field("leg.gear", "gear of the element motors: hip torque = gear x command (N m per unit; insect 1). Their "
          "actuator length, which the insect's angle sensor reads, is then gear x hip angle",
          "actuator_gear[:, 0] of the element motors", "model", "> 0", _pos),
    Field("torso.mass", "mass of the torso disc (kg; insect 0.47)", "geom mass of the torso's geom; inertia "
          "compiled", "spec", "> 0", _pos),
    Field("torso.radius", "radius of the torso disc; the hips stay on its rim at their azimuths (m; insect 0.2)",
          "geom size[0] of the torso's cylinder; body pos x, y of the legs scaled to the radius, azimuth kept",
          "spec", "> 0", _pos),
    Field("goal.weight_mass", "mass of the goal robot's weight, the sphere on its hinge (kg; insect_goal 1.5)",
          "geom mass of that sphere", "spec", "> 0", _pos),
    Field("goal.weight_arm", "distance of the weight from its hinge axis, direction kept (m; insect_goal 0.12)",
          "geom pos of the sphere; the end of the rod (a capsule from the hinge) follows", "spec", "> 0", _pos),
    Field("goal.lock_kp", "stiffness of the locks that freeze the goal robot's legs (N m/rad; insect_goal 8)",
          "actuator_gainprm[:, 1] = -kp of the lock actuators", "model", ">= 0", lambda v: v >= 0),
    Field("goal.lock_kd", "damping of those locks (N m s/rad; insect_goal 0.16)",
          "actuator_gainprm[:, 2] = -kd of the lock actuators", "model", ">= 0", lambda v: v >= 0),
    Field("union.member", "which member of a union body (its [union] members, from 0) the instance is: the "
          "fibres that member lacks give no force (model.union; set by the engine from the instance's loop)",
          "actuator_gainprm[:, 2], actuator_biasprm[:, 2] = 0 (F0) of the other members' muscles", "model",
          "a member's index", lambda v: v >= 0 and v == int(v)),
    Field("sensor.KIND.offset", "the number in the description's offset of sensor KIND: the offset, or its factor "
          "on the named quantity (1 for offset = \"lmax\")", "none (normalisation)", "sensor", "any",
          lambda v: True),
    Field("sensor.KIND.scale", "the number in the description's scale (-0.4 for scale = \"-0.4 * force\")",
          "none (normalisation)", "sensor", "!= 0", lambda v: v != 0),
    Field("sensor.KIND.zero", "where in the length range s_raw = 0: offset = zero lmax + (1 - zero) lmin. 1: lmax, "
          "the description's, s_raw in [-1, 0]; 0: lmin, [0, 1]; 0.5: the midpoint, [-0.5, 0.5] ([-1, 1] with "
          "scale 0.5, i.e. lspan / 2)", "none (normalisation)", "sensor", "[0, 1]", lambda v: 0 <= v <= 1),
)}


def template(name):
    """The FIELDS entry of a concrete name (sensor.length.zero -> sensor.KIND.zero), or None."""
    parts = name.split(".")
    if len(parts) == 3 and parts[0] == "sensor":
        name = f"sensor.KIND.{parts[2]}"
    return FIELDS.get(name)


def names(sensor_kinds):
    """Every concrete field name for bodies with these sensor kinds."""
    out = []
    for name in FIELDS:
        out += [name.replace("KIND", k) for k in sensor_kinds] if "KIND" in name else [name]
    return out


# --- what each field acts on, per body ---------------------------------------------------------

@functools.lru_cache(maxsize=None)
def element_targets(body):
    """Index arrays of a body: element joints and dofs, element muscles, upper fibre sites."""
    m = body.mj_model
    joints = set()
    sites = []
    for a in body.actuator_ids:
        if m.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT:
            joints.add(int(m.actuator_trnid[a, 0]))
        elif m.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_TENDON:
            t = m.actuator_trnid[a, 0]
            adr, num = m.tendon_adr[t], m.tendon_num[t]
            wsites = [m.wrap_objid[w] for w in range(adr, adr + num) if m.wrap_type[w] == mujoco.mjtWrap.mjWRAP_SITE]
            for s in wsites:     # the joints a fibre spans: those of the bodies its ends are on
                joints.update(j for j in range(m.njnt) if m.jnt_bodyid[j] == m.site_bodyid[s])
            if wsites:
                sites.append(int(wsites[-1]))
    joints = sorted(j for j in joints if m.jnt_type[j] != mujoco.mjtJoint.mjJNT_FREE)
    ndof = {int(mujoco.mjtJoint.mjJNT_BALL): 3, int(mujoco.mjtJoint.mjJNT_HINGE): 1, int(mujoco.mjtJoint.mjJNT_SLIDE): 1}
    dofs = [int(m.jnt_dofadr[j]) + k for j in joints for k in range(ndof[int(m.jnt_type[j])])]
    muscles = [int(a) for a in body.actuator_ids if m.actuator_gaintype[a] == mujoco.mjtGain.mjGAIN_MUSCLE]
    return {"joints": np.array(joints, int), "dofs": np.array(dofs, int), "muscles": np.array(muscles, int),
            "sites": tuple(mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_SITE, s) for s in sites)}


@functools.lru_cache(maxsize=None)
def insect_legs(body):
    """The insect's legs, or None when the body has none (module docstring): names of the element
    joints (hips), their bodies and capsule geoms, the torso body and its cylinder geom, and the
    MJCF's own values that the leg fields start from: per leg the capsule's fromto, its length
    and splay, the body's pos; the torso's starting pos."""
    m = body.mj_model
    if not all(m.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT for a in body.actuator_ids):
        return None
    joints = [int(m.actuator_trnid[a, 0]) for a in body.actuator_ids]
    if not all(m.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE for j in joints):
        return None
    bodies = [int(m.jnt_bodyid[j]) for j in joints]
    geoms = []
    for b in bodies:
        own = [g for g in range(m.ngeom) if m.geom_bodyid[g] == b]
        if len(own) != 1 or m.geom_type[own[0]] != mujoco.mjtGeom.mjGEOM_CAPSULE:
            return None
        geoms.append(own[0])
    parents = {int(m.body_parentid[b]) for b in bodies}
    if len(parents) != 1 or 0 in parents:
        return None
    torso = parents.pop()
    torso_geoms = [g for g in range(m.ngeom) if m.geom_bodyid[g] == torso]
    if len(torso_geoms) != 1 or m.geom_type[torso_geoms[0]] != mujoco.mjtGeom.mjGEOM_CYLINDER:
        return None

    def name(kind, i):
        return mujoco.mj_id2name(m, kind, i)

    spec = mujoco.MjSpec.from_file(body.mjcf_path)
    geom_names = tuple(name(mujoco.mjtObj.mjOBJ_GEOM, g) for g in geoms)
    fromto = tuple(tuple(float(x) for x in spec.geom(g).fromto) for g in geom_names)
    if not all(len(f) == 6 and all(math.isfinite(x) for x in f) for f in fromto):
        return None                  # a capsule given by pos and size: no fromto to edit
    shape = tuple((math.hypot(f[3] - f[0], f[4] - f[1], f[5] - f[2]), math.atan2(f[3] - f[0], f[2] - f[5]))
                  for f in fromto)
    body_names = tuple(name(mujoco.mjtObj.mjOBJ_BODY, b) for b in bodies)
    torso_name = name(mujoco.mjtObj.mjOBJ_BODY, torso)
    return {"joints": tuple(name(mujoco.mjtObj.mjOBJ_JOINT, j) for j in joints), "bodies": body_names,
            "geoms": geom_names, "fromto": fromto, "shape": shape,
            "pos": tuple(tuple(float(x) for x in spec.body(b).pos) for b in body_names),
            "torso": torso_name, "torso_geom": name(mujoco.mjtObj.mjOBJ_GEOM, torso_geoms[0]),
            "torso_pos": tuple(float(x) for x in spec.body(torso_name).pos)}


@functools.lru_cache(maxsize=None)
def goal_parts(body):
    """The goal robot's own parts (section 3.2.3; its locks are body.goal.locks), or None when the
    body has no [goal]: the weight's sphere geom (the one sphere on the body the weight hinge turns),
    its MJCF pos, and the rod from the hinge to it (a capsule geom with a fromto on the same body,
    or None)."""
    if body.goal is None:
        return None
    m = body.mj_model
    hinge = int(m.actuator_trnid[body.goal.servo, 0])
    arm = int(m.jnt_bodyid[hinge])
    own = [g for g in range(m.ngeom) if m.geom_bodyid[g] == arm]
    spheres = [g for g in own if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_SPHERE]
    if len(spheres) != 1:
        return None
    spec = mujoco.MjSpec.from_file(body.mjcf_path)

    def name(g):
        return mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g)

    rods = [name(g) for g in own if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_CAPSULE
            and all(math.isfinite(x) for x in spec.geom(name(g)).fromto)]
    return {"weight": name(spheres[0]),
            "weight_pos": tuple(float(x) for x in spec.geom(name(spheres[0])).pos),
            "rod": rods[0] if len(rods) == 1 else None}


# --- checking a set of values ------------------------------------------------------------------

def check(body, values):
    """A validated, hashable key of a value dict: sorted (name, float) pairs, with the body's own
    choices (Body.chosen, its description's [body] table) for the fields not given, so that a key
    always says the whole instance relative to the MJCF as written. InputError (one line) for an
    unknown name, a value out of range, or a field this body cannot express."""
    values = dict(values)
    key = [(n, v) for n, v in body.chosen if n not in values and n not in _replaced_by(values)]
    for name, v in values.items():
        field = template(name)
        try:
            v = float(v)
        except (TypeError, ValueError):
            raise InputError(f"body field {name}: {v!r} is not a number") from None
        if field is None:
            raise InputError(f"unknown body field {name!r}; fields: {', '.join(names(sorted(body.sensors)))}")
        if not math.isfinite(v) or not field.ok(v):
            raise InputError(f"body field {name} = {v}: outside its range ({field.valid})")
        _applies(body, name, field)
        key.append((name, v))
    key = tuple(sorted(key))
    _check_together(body, dict(key))
    return key


def _replaced_by(values):
    """The fields that given values supersede besides their own: a sensor's zero and offset both
    set its offset."""
    out = set()
    for n in values:
        parts = n.split(".")
        if len(parts) == 3 and parts[0] == "sensor" and parts[2] in ("zero", "offset"):
            out.add(f"sensor.{parts[1]}.{'offset' if parts[2] == 'zero' else 'zero'}")
    return out


def _applies(body, name, field):
    t = element_targets(body)
    if name.startswith("muscle.") and not len(t["muscles"]):
        raise InputError(f"body field {name}: model {body.name} has no muscles among its elements")
    if name.startswith("fibre.") and not t["sites"]:
        raise InputError(f"body field {name}: model {body.name} has no tendon fibres among its elements")
    if name.split(".")[0] in ("leg", "torso") and insect_legs(body) is None:
        raise InputError(f"body field {name}: model {body.name} has no insect legs (element motors on hinges of "
                         f"capsule legs hanging from one cylinder torso)")
    if name.startswith("goal.") and goal_parts(body) is None:
        raise InputError(f"body field {name}: model {body.name} is no goal-directed robot (a [goal] with a weight "
                         f"sphere on its hinge)")
    if name == "union.member" and not body.members:
        raise InputError(f"body field {name}: model {body.name} is no union body (a [union] of members)")
    if name in ("damping", "stiffness") and not len(t["joints"]):
        raise InputError(f"body field {name}: model {body.name}'s elements move no joint")
    if field.stage == "sensor":
        kind, attr = name.split(".")[1:]
        if kind not in body.sensors:
            raise InputError(f"body field {name}: model {body.name} has no sensor {kind!r}; it has "
                             f"{', '.join(body.sensors)}")
        lr = body.mj_model.actuator_lengthrange[body.actuator_ids]
        if attr == "zero" and (body.sensors[kind].quantity != "actuator_length" or not np.all(lr[:, 1] > lr[:, 0])):
            raise InputError(f"body field {name}: sensor {kind} of {body.name} reads no length with a length range")


def _check_together(body, values):
    if "union.member" in values and values["union.member"] >= len(body.members):
        raise InputError(f"body field union.member = {values['union.member']}: model {body.name} has "
                         f"{len(body.members)} members")
    kinds = {n.split(".")[1] for n in values if n.startswith("sensor.")}
    for kind in kinds:
        if f"sensor.{kind}.zero" in values and f"sensor.{kind}.offset" in values:
            raise InputError(f"body fields sensor.{kind}.zero and sensor.{kind}.offset both set the offset; give one")
    muscles = element_targets(body)["muscles"]
    if len(muscles):
        prm = body.mj_model.actuator_gainprm[muscles[0]]
        lo, hi = values.get("muscle.range_lo", prm[0]), values.get("muscle.range_hi", prm[1])
        if not lo < hi:
            raise InputError(f"body fields muscle.range_lo = {lo} must be below muscle.range_hi = {hi}")


def keys(body, params_list):
    """The validated key of every instance's Params.body."""
    cache = {}
    out = []
    for p in params_list:
        raw = tuple(sorted(p.body.items()))
        if raw not in cache:
            cache[raw] = check(body, p.body) if raw else ()
        out.append(cache[raw])
    return out


def physical(key):
    """The part of a key that changes the model (spec and model stages)."""
    return tuple((n, v) for n, v in key if template(n).stage != "sensor")


def spec_stage(key):
    """The part of a key that the MJCF's compile takes (spec stage)."""
    return tuple((n, v) for n, v in key if template(n).stage == "spec")
