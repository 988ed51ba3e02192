"""Bodies: an MJCF model plus a short TOML description of what the chaos elements drive and read.

The description (mjcf/NAME.toml) names the actuators that are chaos elements (in ring order),
for each sensor kind the actuator quantity it reads and its normalisation, and the body whose
centre of mass is the global variable. `load_body` turns it into arrays of indices and
normalisation constants that both backends use, so a new body needs no new rollout code.
"""

import contextlib
import dataclasses
import functools
import os
import pathlib
import re
import shutil
import tomllib

import mujoco
import numpy as np

from cmsweep.errors import BodyError, InputError
from cmsweep.model.interface import GAIN_NAMES, Gains
from cmsweep.model import body_fields, instance_models
from cmsweep.model.normalisation import resolve_constant

def package_data(package, checkout_dir):
    """The folder of shipped data: the package `package` of an installed cmsweep (pyproject.toml
    maps mjcf/ and sweeps/ into it), else `checkout_dir` beside the package in a source checkout
    run without installing."""
    import importlib.util
    try:
        spec = importlib.util.find_spec(package)
    except ModuleNotFoundError:
        spec = None
    if spec is not None and spec.submodule_search_locations:
        return pathlib.Path(list(spec.submodule_search_locations)[0])
    return pathlib.Path(__file__).resolve().parents[2] / checkout_dir


MJCF_DIR = package_data("cmsweep.bodies", "mjcf")
# folders of a researcher's own body descriptions (NAME.toml beside its MJCF), searched before the
# shipped ones: a new body is its two files, no code
BODIES_ENV = "CMSWEEP_BODIES"
SENSOR_QUANTITIES = ("actuator_length", "actuator_force")


@dataclasses.dataclass(frozen=True)
class SensorSpec:
    quantity: str            # a per-actuator field of mjData: actuator_length or actuator_force
    offset: np.ndarray       # (N,) float64
    scale: np.ndarray        # (N,) float64
    clamp_s_in: bool         # footnote 3
    offset_expr: object = 0.0   # the description's offset and scale (a number or "[factor *] name"),
    scale_expr: object = 1.0    # resolved again on a body whose fields a sweep changes (body_fields)


@dataclasses.dataclass(frozen=True)
class Event:
    """A scripted change of the environment: at time t (s) a mocap body is moved into place.

    place = "fixed": to pos; place = "swing": opposite the side the global body leans toward at
    t, i.e. in the path of its swing back, at horizontal distance `distance` from the origin and
    height pos[2] (placing it on the lean side would put it inside the body). The shapes of the model
    never change (MJX needs fixed shapes): the body waits out of reach until t.
    """

    t: float
    mocap: int              # index into mocap_pos
    place: str
    pos: tuple              # (x, y, z) for "fixed"; z only for "lean"
    distance: float

    def target(self, xy):
        """Where the mocap body goes, given the global variable (..., 2) at the event (NumPy or JAX):
        a list of three coordinates, each a number or an array over the leading axes."""
        if self.place == "fixed":
            return [self.pos[0], self.pos[1], self.pos[2]]
        x, y = xy[..., 0], xy[..., 1]
        r = (x * x + y * y) ** 0.5 + 1e-9
        return [-self.distance * x / r, -self.distance * y / r, self.pos[2] + 0.0 * r]


@dataclasses.dataclass(frozen=True, eq=False)
class Body:
    name: str
    mj_model: mujoco.MjModel
    tc: float
    substeps: int                      # physics steps per chaos step
    actuator_ids: np.ndarray           # (N,) int
    ctrl_low: np.ndarray               # (N,) control range of those actuators
    ctrl_high: np.ndarray
    sensors: dict                      # sensor kind -> SensorSpec
    global_body_id: int
    global_origin: np.ndarray          # (2,)
    events: tuple = ()                 # Event, in time order
    mjcf_path: str = ""
    goal: object = None                # goal.Goal for goal-directed bodies (section 3.2.3), else None
    # body quantities the description chooses (its [body] table, a model.body_fields key), applied
    # on the MJCF as written: mj_model and the sensors' normalisation are the body with them
    chosen: tuple = ()
    # sensor kind -> interface.Gains for a run that names only the body, rule and sensor (its
    # [gains.KIND] tables)
    gains: dict = dataclasses.field(default_factory=dict)
    # a union body (its description's [union], model.union): member body name -> the positions of
    # that body's elements, in its own ring order, among this body's elements; {} for other bodies
    members: dict = dataclasses.field(default_factory=dict)

    @property
    def n_elements(self):
        return len(self.actuator_ids)

    def sensor_raw(self, data, kind):
        """s_raw of every element from an mjData or mjx.Data (arrays or JAX arrays)."""
        spec = self.sensors[kind]
        q = getattr(data, spec.quantity)[self.actuator_ids]
        return (q - spec.offset) / spec.scale

    def event_fires(self, event, time):
        """True during the chaos step that starts in [event.t, event.t + tc): the event's step."""
        half = 0.5 * self.mj_model.opt.timestep        # float32 time drifts by far less than dt/2
        return (time >= event.t - half) & (time < event.t + self.tc - half)

    def global_xy(self, data):
        """(x, y) of the global body's centre of mass on the base plane."""
        return data.xipos[self.global_body_id, :2] - self.global_origin


def description_folders():
    """Where body descriptions are looked up, first match first: the folders in $CMSWEEP_BODIES
    (os.pathsep-separated), then the shipped mjcf/."""
    extra = [pathlib.Path(f) for f in os.environ.get(BODIES_ENV, "").split(os.pathsep) if f]
    return (*[f for f in extra if f.is_dir()], MJCF_DIR)


def unknown_model(name):
    """The one-line error for a model no description folder holds (naming a $CMSWEEP_BODIES
    entry that is not a folder, the likely typo)."""
    missing = [f for f in os.environ.get(BODIES_ENV, "").split(os.pathsep) if f and not pathlib.Path(f).is_dir()]
    hint = f" ({BODIES_ENV} names {', '.join(missing)}, not a folder)" if missing else ""
    return BodyError(f"unknown model {name!r}{hint}; available: {', '.join(available_models())}")


def _folder_of(name):
    for folder in description_folders():
        if (folder / f"{name}.toml").exists():
            return folder
    raise unknown_model(name)


def available_models():
    return sorted({p.stem for folder in description_folders() for p in folder.glob("*.toml")})


def body_sensors(name):
    """The sensor kinds a body description declares, read without compiling its model (cached as
    load_body is: every claim of every candidate of a search generation asks)."""
    return _sensors_of(name, _folder_of(name))


@functools.lru_cache(maxsize=None)
def _sensors_of(name, folder):
    return tuple(tomllib.loads((folder / f"{name}.toml").read_text()).get("sensors", {}))


def load_body(name, tc=None, as_written=False):
    """Load mjcf/NAME.toml and its MJCF. tc overrides the description's chaos period; as_written
    leaves out the description's [body] table (the MJCF as written, which the table's choices are
    relative to).

    Cached: the same (name, tc, as_written) from the same folder of descriptions gives the same
    Body, so compiled rollouts are shared. Treat the Body and its mj_model as read-only."""
    return _load(name, tc, as_written, _folder_of(name))


@functools.lru_cache(maxsize=None)
def _load(name, tc, as_written, folder):
    desc_path = folder / f"{name}.toml"
    if not desc_path.exists():
        raise unknown_model(name)
    desc = tomllib.loads(desc_path.read_text())
    model = mujoco.MjModel.from_xml_path(str(folder / desc["mjcf"]))

    tc = float(desc["tc"] if tc is None else tc)
    substeps = int(round(tc / model.opt.timestep))
    if substeps < 1 or abs(substeps * model.opt.timestep - tc) > 1e-9:
        raise BodyError(f"tc = {tc} is not a whole number of physics steps of {model.opt.timestep} s")

    act_ids = []
    for act in desc["elements"]["actuators"]:
        i = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, act)
        if i < 0:
            raise BodyError(f"{name}: actuator {act!r} not in {desc['mjcf']}")
        act_ids.append(i)
    act_ids = np.array(act_ids)

    sensors = {}
    for kind, spec in desc.get("sensors", {}).items():
        if spec["quantity"] not in SENSOR_QUANTITIES:
            raise BodyError(f"{name}: sensor {kind}: quantity must be one of {SENSOR_QUANTITIES}")
        sensors[kind] = SensorSpec(spec["quantity"], resolve_constant(model, act_ids, spec["offset"]),
                                   resolve_constant(model, act_ids, spec["scale"]), bool(spec.get("clamp_s_in", False)),
                                   spec["offset"], spec["scale"])

    gbody = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, desc["global"]["body"])
    if gbody < 0:
        raise BodyError(f"{name}: global body {desc['global']['body']!r} not in {desc['mjcf']}")

    events = []
    for ev in desc.get("events", []):
        bid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, ev["mocap"])
        if bid < 0 or model.body_mocapid[bid] < 0:
            raise BodyError(f"{name}: event body {ev['mocap']!r} is not a mocap body of {desc['mjcf']}")
        if ev.get("place", "fixed") not in ("fixed", "swing"):
            raise BodyError(f"{name}: event place must be 'fixed' or 'swing'")
        events.append(Event(float(ev["t"]), int(model.body_mocapid[bid]), ev.get("place", "fixed"),
                            tuple(float(v) for v in ev.get("pos", (0.0, 0.0, 0.0))), float(ev.get("distance", 0.0))))

    goal = _goal(name, model, desc["goal"], act_ids) if "goal" in desc else None

    limited = model.actuator_ctrllimited[act_ids].astype(bool)
    low = np.where(limited, model.actuator_ctrlrange[act_ids, 0], -np.inf)
    high = np.where(limited, model.actuator_ctrlrange[act_ids, 1], np.inf)
    gains = {}
    for kind, table in _gains_table(name, desc, folder).items():
        if kind not in sensors or set(table) != set(GAIN_NAMES):
            raise BodyError(f"{name}: [gains.{kind}] must name a sensor of the body and give exactly "
                            f"{', '.join(GAIN_NAMES)}")
        gains[kind] = Gains(**{k: float(table[k]) for k in GAIN_NAMES})
    body = Body(name, model, tc, substeps, act_ids, low, high, sensors, gbody,
                np.asarray(desc["global"].get("origin", [0.0, 0.0]), dtype=np.float64),
                tuple(sorted(events, key=lambda e: e.t)), str(folder / desc["mjcf"]), goal, gains=gains,
                members=_members(name, desc, folder))
    return body if as_written else _with_chosen(body, _body_table(name, desc, folder))


def _members(name, desc, folder):
    """A union body's [union] members: name -> the positions of the member's elements (its own
    [elements], in its ring order) among this body's. BodyError unless each member's elements
    appear here in their own order (a subsequence: the instance's ring is then its body's)."""
    own = list(desc["elements"]["actuators"])
    out = {}
    for member in desc.get("union", {}).get("members", []):
        try:            # looked up as load_body looks a body up: a researcher's union may name shipped bodies
            path = _folder_of(member) / f"{member}.toml"
        except BodyError:
            path = None
        if member == name or path is None:
            raise BodyError(f"{name}: [union] member {member!r} is not another body description")
        theirs = tomllib.loads(path.read_text())["elements"]["actuators"]
        at = [own.index(a) if a in own else -1 for a in theirs]
        if min(at, default=-1) < 0 or at != sorted(at):
            raise BodyError(f"{name}: [union] member {member}'s elements {theirs} are not among this body's "
                            f"elements in their own order")
        out[member] = np.array(at)
    return out


def _body_table(name, desc, folder):
    """The description's [body] table; `base = "OTHER"` in it takes OTHER's [body] choices first
    (a variant built on a base body shares its choices), keys of its own replacing theirs."""
    table = dict(desc.get("body", {}))
    base = table.pop("base", None)
    if base is None:
        return table
    path = folder / f"{base}.toml"
    if base == name or not path.exists():
        raise BodyError(f"{name}: [body] base {base!r} is not another body description")
    return {**_body_table(base, tomllib.loads(path.read_text()), folder), **table}


def body_family(name):
    """The body a description is built on: its [body] table's `base`, followed to the end (the
    muscle joint's variants -> "muscle_joint"); the name itself for a body with no base."""
    folder = _folder_of(name)
    base = tomllib.loads((folder / f"{name}.toml").read_text()).get("body", {}).get("base")
    return name if base is None or base == name else body_family(base)


def _gains_table(name, desc, folder):
    """The description's [gains] tables (sensor kind -> the eight gains), or its base body's
    (`base` in its [body] table) where it has none."""
    if "gains" in desc:
        return desc["gains"]
    base = desc.get("body", {}).get("base")
    if base is None or base == name or not (folder / f"{base}.toml").exists():
        return {}
    return _gains_table(base, tomllib.loads((folder / f"{base}.toml").read_text()), folder)


def _with_chosen(body, table):
    """The body with its description's [body] table applied as a sweep applies body fields
    (model.instance_models.build): the same model and normalisation, so that an instance of this
    body equals one of the MJCF as written with those fields."""
    if not table:
        return body
    try:
        key = body_fields.check(body, table)
    except InputError as err:
        raise BodyError(f"{body.name}: [body] {err}") from None
    sensors = {}
    for kind, spec in body.sensors.items():
        offset, scale = instance_models.sensor_norm(body, kind, key)
        sensors[kind] = dataclasses.replace(spec, offset=offset, scale=scale)
    return dataclasses.replace(body, mj_model=instance_models.build(body, key), sensors=sensors, chosen=key)


def _goal(name, model, spec, act_ids):
    from cmsweep.model.goal import FREEZE_RULES, Goal

    def ident(kind, obj_name):
        i = mujoco.mj_name2id(model, kind, obj_name)
        if i < 0:
            raise BodyError(f"{name}: [goal] names {obj_name!r}, which is not in the MJCF")
        return i

    locks = np.array([ident(mujoco.mjtObj.mjOBJ_ACTUATOR, a) for a in spec["locks"]])
    if len(locks) != len(act_ids):
        raise BodyError(f"{name}: [goal] needs one lock per element ({len(act_ids)}), got {len(locks)}")
    # the direction of element i's leg: where its joint's body sits on the torso
    leg_body = model.jnt_bodyid[model.actuator_trnid[act_ids, 0]]
    azimuth = np.arctan2(model.body_pos[leg_body, 1], model.body_pos[leg_body, 0])
    hinge = ident(mujoco.mjtObj.mjOBJ_JOINT, spec["hinge"])
    torso = ident(mujoco.mjtObj.mjOBJ_JOINT, spec["torso_joint"])
    freeze = spec.get("freeze", "perpendicular")
    if freeze not in FREEZE_RULES:
        raise BodyError(f"{name}: [goal] freeze must be one of {', '.join(FREEZE_RULES)}, got {freeze!r}")
    return Goal(tuple(float(v) for v in spec["xy"]), float(spec["radius"]),
                ident(mujoco.mjtObj.mjOBJ_ACTUATOR, spec["servo"]), int(model.jnt_qposadr[hinge]),
                int(model.jnt_qposadr[torso]), locks, azimuth, int(spec["n_frozen"]), freeze)


def descriptions_at(folder, family, timestep, options=()):
    """Copy mjcf/ to folder with the MJCFs named FAMILY*.xml set to another physics time step (and
    the other <option> attributes of options, (key, value) pairs): the same bodies, integrated
    otherwise, for `descriptions_from`. Each description keeps its Tc, so a chaos step becomes
    Tc / timestep physics steps. Returns folder."""
    folder = pathlib.Path(folder)
    shutil.copytree(MJCF_DIR, folder)
    changed = 0
    for f in folder.glob(f"{family}*.xml"):       # included parts (insect_legs.xml) hold no <option>
        text, n = re.subn(r'<option timestep="[0-9.e-]+"', f'<option timestep="{timestep}"', f.read_text())
        for key, value in options:
            text = _set_option(text, key, value)
        f.write_text(text)
        changed += n
    if not changed:
        raise BodyError(f"no MJCF of family {family!r} sets an <option timestep>")
    return folder


def _set_option(text, key, value):
    """The MJCF text with attribute key of its <option> set to value (added where absent)."""
    tag = re.search(r"<option\b[^>]*>", text)
    if tag is None:
        return text
    old = tag.group(0)
    new, n = re.subn(rf'\b{key}="[^"]*"', f'{key}="{value}"', old)
    if not n:
        new = old.replace("<option", f'<option {key}="{value}"', 1)
    return text.replace(old, new, 1)


@contextlib.contextmanager
def descriptions_from(folder):
    """Within the block load_body reads the body descriptions in folder instead of mjcf/ (bodies
    loaded from either stay cached apart)."""
    global MJCF_DIR
    own, MJCF_DIR = MJCF_DIR, pathlib.Path(folder)
    try:
        yield MJCF_DIR
    finally:
        MJCF_DIR = own


def free_root(body):
    """(qpos address, dof address) of the free joint the global body's tree hangs from (a robot
    that moves freely on the floor), or None where it is fixed to the ground."""
    m = body.mj_model
    root = m.body_rootid[body.global_body_id]
    j = m.body_jntadr[root]
    if m.body_jntnum[root] > 0 and m.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE:
        return int(m.jnt_qposadr[j]), int(m.jnt_dofadr[j])
    return None
