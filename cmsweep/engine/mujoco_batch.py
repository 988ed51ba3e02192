"""The batched closed loop on CPU MuJoCo: `mujoco.rollout` steps every instance of a batch
through one chaos period on all cores, and the chaos update runs vectorised in NumPy (float64)
between chaos periods. The fast path of `grid --backend mujoco` on machines without a GPU; the same
system as engine.mjx and engine.reference (one instance at a time), checked against the latter.

mujoco.rollout returns states and sensor readings, not mjData fields, so the body's per-element
quantities (actuator force and length), the global body's centre of mass and orientation (its yaw
is a Trace field) and, for bodies with contacts, the deepest contact (a contact sensor: found, distance) are read through sensors added
to a copy of the model (sensors do not change the dynamics). MuJoCo computes sensors in the
forward pass of each step, as engine.reference reads data.contact after each mj_step, so the reading of a
chaos period's last physics step is the instant the other backends read, and the contact
column counts the physics steps with a penetrating contact as engine.reference does. Everything that
changes once per chaos step is computed here between periods, vectorised over the batch, and
passed to mujoco.rollout as its per-period control: the motor commands, a goal controller's
servo target and leg locks (goal.py), and scripted events' mocap positions (the control vector
is ctrl then mocap_pos). The state passed between chaos periods has no solver warm start, so
with contacts the solver starts cold each period (its result agrees to the solver tolerance).
The order of a chaos step and the twin trajectories of tangent=True are engine.loop's.

Speed (docs/performance.md#the-batched-mujoco-c-loop): one thread pool (mujoco.rollout.Rollout)
serves every chaos period of a run, the rollout's inputs and outputs are buffers allocated once
and called with skip_checks, the model carries only the sensors the setup reads, and the twins'
quaternions are renormalised vectorised over the lanes (bitwise mju_normalize4); none of this
changes a result.
"""

import dataclasses
import functools
import os

import mujoco
import mujoco.rollout
import numpy as np

from cmsweep.engine.loop import run_lanes
from cmsweep.model.trace import concat_traces
from cmsweep.model import body_fields, chaos, goal, instance_models

STATE = mujoco.mjtState.mjSTATE_FULLPHYSICS   # what mujoco.rollout takes and returns (no warm start)
_SENSOR = {"actuator_force": mujoco.mjtSensor.mjSENS_ACTUATORFRC,
           "actuator_length": mujoco.mjtSensor.mjSENS_ACTUATORPOS}
_QUANTITIES = ("actuator_force", "actuator_length")


def has_contacts(model):
    return bool(np.any((model.geom_contype | model.geom_conaffinity) != 0))


@functools.lru_cache(maxsize=1024)
def sensing_model(body, quantities=_QUANTITIES, key=()):
    """The body's model (compiled again from its MJCF file, with the body fields of `key`:
    model.instance_models.build) plus sensors: per element each of `quantities` (actuator force,
    length), the global COM (3) and orientation (xquat, 4), and for bodies with contacts the deepest contact (found, dist) of
    all contacts. MuJoCo computes every sensor at every physics step, so the closed loop asks only
    for the quantity its setup reads (sensors do not change the dynamics; fewer make the step
    faster, docs/performance.md). The compiler's muscle length ranges (computed by simulation)
    are replaced by the instance model's, the body's own without geometry fields."""

    def add_sensors(spec):
        names = [mujoco.mj_id2name(body.mj_model, mujoco.mjtObj.mjOBJ_ACTUATOR, i) for i in body.actuator_ids]
        for kind in quantities:
            for name in names:
                s = spec.add_sensor()
                s.type, s.objtype, s.objname = _SENSOR[kind], mujoco.mjtObj.mjOBJ_ACTUATOR, name
        s = spec.add_sensor()
        s.type, s.objtype = mujoco.mjtSensor.mjSENS_FRAMEPOS, mujoco.mjtObj.mjOBJ_BODY   # a body's COM (xipos)
        s.objname = mujoco.mj_id2name(body.mj_model, mujoco.mjtObj.mjOBJ_BODY, body.global_body_id)
        s = spec.add_sensor()
        s.type, s.objtype = mujoco.mjtSensor.mjSENS_FRAMEQUAT, mujoco.mjtObj.mjOBJ_BODY      # its xquat
        s.objname = mujoco.mj_id2name(body.mj_model, mujoco.mjtObj.mjOBJ_BODY, body.global_body_id)
        if has_contacts(body.mj_model):
            s = spec.add_sensor()
            s.type = mujoco.mjtSensor.mjSENS_CONTACT          # no object named: every contact
            s.intprm[0] = (1 << int(mujoco.mjtConDataField.mjCONDATA_FOUND)) | (1 << int(mujoco.mjtConDataField.mjCONDATA_DIST))
            s.intprm[1], s.intprm[2] = 1, 1                   # reduce to the one contact of least distance

    return instance_models.build(body, key, edit_spec=add_sensors)


def _physical(model):
    """The slice of the FULLPHYSICS state vector that is (qpos, qvel, act)."""
    sizes = [mujoco.mj_stateSize(model, s) for s in (mujoco.mjtState.mjSTATE_TIME, mujoco.mjtState.mjSTATE_QPOS,
                                                     mujoco.mjtState.mjSTATE_QVEL, mujoco.mjtState.mjSTATE_ACT)]
    return slice(sizes[0], sum(sizes))


@dataclasses.dataclass
class BatchState:
    """The NumPy state of a batch between chaos periods."""

    x: np.ndarray          # (lanes, FULLPHYSICS state): what mujoco.rollout takes and returns
    control: np.ndarray    # (lanes, 1, nu + 3 nmocap): ctrl then mocap_pos, held for a period
    reading: np.ndarray    # (lanes, nsensordata) at the end of the last period
    xy: np.ndarray         # (lanes, 2) global variable at the end of the last period
    yaw: np.ndarray        # (lanes,) the global body's yaw then
    periods: int = 0       # chaos periods run so far


class BatchPhysics:
    """The loop's physics adapter (engine.loop) for a batch of MuJoCo C states: one chaos period
    of every lane is one mujoco.rollout call on `nthread` threads. Holds a thread pool from
    initial_state on: `close()` it (run_batch does)."""

    xp = np
    CONTROL_SPEC = mujoco.mjtState.mjSTATE_CTRL | mujoco.mjtState.mjSTATE_MOCAP_POS

    def __init__(self, body, nthread=None, quantities=_QUANTITIES, keys=None):
        self.body, self.keys = body, keys        # keys: each instance's body fields (body_fields.keys)
        self.quantities = tuple(quantities)
        self.model = model = sensing_model(body, self.quantities)
        self.nthread = nthread or os.cpu_count() or 1
        self.phys = _physical(model)
        self.qpos_of = slice(self.phys.start, self.phys.start + model.nq)
        self.quats = _quaternion_columns(model)
        self.touching = has_contacts(model)
        self.pool = None
        k = len(self.quantities) * body.n_elements      # sensing_model's layout after the per-element values
        self.com, self.quat, self.found, self.depth = k, k + 3, k + 7, k + 8

    @staticmethod
    def update(rule, u, s, a, eps1, eps2):
        return chaos.update(rule, u, s, a, eps1, eps2, xp=np)

    def initial_state(self, lanes):
        model, body = self.model, self.body
        self.close()
        self.datas = [mujoco.MjData(model) for _ in range(min(self.nthread, lanes))]
        # as mujoco.rollout.rollout: a pool of len(datas) threads, none (the calling thread) for one
        self.pool = mujoco.rollout.Rollout(nthread=len(self.datas) if len(self.datas) > 1 else 0)
        keys = list(self.keys or [()] * lanes)
        self.lane_keys = keys * (lanes // len(keys))          # twins (lanes n..) repeat their instances
        self._norms = {}                                      # sensor kind -> this batch's (offset, scale)
        # mujoco.rollout takes one model per lane (of one size signature): the instances' own
        self.models = [sensing_model(body, self.quantities, body_fields.physical(k)) for k in self.lane_keys]
        nstate, nstep = mujoco.mj_stateSize(model, STATE), body.substeps
        self.control_buf = np.empty((lanes, nstep, mujoco.mj_stateSize(model, self.CONTROL_SPEC)))
        self.state_buf = np.empty((lanes, nstep, nstate))
        self.sensor_buf = np.empty((lanes, nstep, model.nsensordata))
        start = {}                      # per distinct instance model
        for k, m in zip(self.lane_keys, self.models):
            if k not in start:
                start[k] = _start(m, body)
        state0 = np.stack([start[k][0] for k in self.lane_keys])
        self.t0 = state0[0, 0]
        control = np.zeros((lanes, 1, model.nu + 3 * model.nmocap))
        control[:, 0, model.nu:] = np.stack([start[k][1] for k in self.lane_keys])   # mocap bodies stay until an event
        xy = np.stack([start[k][2] for k in self.lane_keys])
        yaw = np.stack([start[k][3] for k in self.lane_keys])
        return BatchState(state0, control, np.zeros((lanes, model.nsensordata)), xy, yaw)

    def sensor_norm(self, kind):
        # the same every chaos step: resolved once per batch (it reads every lane's model)
        if kind not in self._norms:
            self._norms[kind] = instance_models.lane_norms(self.body, kind, self.lane_keys)
        return self._norms[kind]

    def close(self):
        """Stop the thread pool (a later initial_state starts another)."""
        if self.pool is not None:
            self.pool.close()
            self.pool = None

    def global_xy(self, s):
        return s.xy

    def global_yaw(self, s):
        return s.yaw

    def qpos(self, s):
        return s.x[:, self.qpos_of]

    def time(self, s):
        return s.x[:, 0]

    def move_mocap(self, s, mocap, fire, target):
        lanes, at = len(s.x), self.model.nu + 3 * mocap
        target = np.broadcast_to(np.stack(np.broadcast_arrays(*target), axis=-1), (lanes, 3))
        s.control[fire, 0, at: at + 3] = target[fire]
        return s

    def set_goal_controls(self, s, target, lock):
        s.control[:, 0, self.body.goal.servo] = target
        s.control[:, 0, self.body.goal.locks] = lock
        return s

    def hold(self, s, ctrl):
        s.control[:, 0, self.body.actuator_ids] = ctrl
        self.control_buf[:] = s.control                  # the period's control at every substep
        x = np.ascontiguousarray(s.x)
        # skip_checks: every array is C-contiguous float64 of the shapes mujoco.rollout checks
        self.pool.rollout(self.models, self.datas, x, self.control_buf, control_spec=self.CONTROL_SPEC,
                          skip_checks=True, nstep=self.body.substeps, state=self.state_buf,
                          sensordata=self.sensor_buf)
        sens = self.sensor_buf
        s.x, s.reading, s.periods = self.state_buf[:, -1].copy(), sens[:, -1].copy(), s.periods + 1
        s.xy = s.reading[:, self.com: self.com + 2] - self.body.global_origin
        s.yaw = goal.yaw(s.reading[:, self.quat: self.quat + 4], np)
        if self.touching:                # physics steps of this period with a penetrating contact
            contact = ((sens[:, :, self.found] > 0) & (sens[:, :, self.depth] < 0)).sum(axis=1)
        else:
            contact = np.zeros(len(s.x), np.int32)
        return s, contact

    def actuator_quantity(self, s, quantity):
        k, N = self.quantities.index(quantity), self.body.n_elements
        return s.reading[:, k * N:(k + 1) * N]

    def unstable(self, s):
        # MuJoCo C resets a state whose integration blows up: its time falls behind
        return ~np.isfinite(s.x).all(axis=1) | (s.x[:, 0] < self.t0 + s.periods * self.body.tc - 1e-6)

    def physical(self, s):
        return s.x[:, self.phys]

    def set_twins(self, s, n, dz):
        """Lanes n.. become lanes ..n moved by dz in (qpos, qvel, act), quaternions kept unit length
        (mj_normalizeQuat of every twin, done on all twins at once)."""
        s.x[n:] = s.x[:n]
        s.x[n:, self.phys] += dz
        for q in self.quats:
            cols = slice(self.phys.start + q, self.phys.start + q + 4)
            s.x[n:, cols] = normalize4(s.x[n:, cols])
        return s


def _start(model, body):
    """(FULLPHYSICS state, mocap positions, global variable, its yaw) of a model at rest in its reference pose."""
    d0 = mujoco.MjData(model)
    mujoco.mj_forward(model, d0)
    state0 = np.empty(mujoco.mj_stateSize(model, STATE))
    mujoco.mj_getState(model, d0, state0, STATE)
    return (state0, np.asarray(d0.mocap_pos).ravel(), d0.xipos[body.global_body_id, :2] - body.global_origin,
            goal.yaw(d0.xquat[body.global_body_id], np))


def _quaternion_columns(model):
    """Offsets in qpos of the unit quaternions that mj_normalizeQuat renormalises (ball joints,
    and the rotation of free joints), in its order."""
    cols = []
    for j in range(model.njnt):
        if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_BALL:
            cols.append(int(model.jnt_qposadr[j]))
        elif model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE:
            cols.append(int(model.jnt_qposadr[j]) + 3)
    return tuple(cols)


def normalize4(q):
    """mju_normalize4 on each row of q (..., 4), bit for bit: the same operations in the same
    order (sum of squares left to right, one reciprocal, four products); a norm below mjMINVAL
    gives (1, 0, 0, 0), one within mjMINVAL of 1 leaves the row as it is."""
    q = np.array(q, np.float64)
    with np.errstate(all="ignore"):            # a diverged lane (inf, nan) stays as C leaves it, silently
        norm = np.sqrt(q[..., 0] * q[..., 0] + q[..., 1] * q[..., 1] + q[..., 2] * q[..., 2] + q[..., 3] * q[..., 3])
        tiny, scale = norm < mujoco.mjMINVAL, np.abs(norm - 1) > mujoco.mjMINVAL
        out = np.where((scale & ~tiny)[..., None], q * (1 / norm)[..., None], q)
    out[tiny] = (1.0, 0.0, 0.0, 0.0)
    return out


def setup_quantities(body, setup):
    """The actuator quantities the closed loop of `setup` reads: its sensor's."""
    return (body.sensors[setup.sensor].quantity,)


# The batch runs as this many groups of lanes, each its own closed loop in its own Python thread
# with its share of the cores: mujoco.rollout releases the GIL, so while one group's chaos update
# runs in NumPy (one core) the other group's physics keeps the rest busy. With one group the
# cores wait for every update (docs/performance.md#the-batched-mujoco-c-loop). Lanes are
# independent, so the grouping changes no result.
MIN_THREADS_PER_GROUP = 4


def groups(n_instances, nthread):
    return max(1, min(2, nthread // MIN_THREADS_PER_GROUP, n_instances))


def run_batch(body, setup, params_list, tangent=False, nthread=None, keys=None):
    """All instances of params_list at once; returns a batched Trace (NumPy, float64). keys: the
    instances' body fields (model.body_fields.keys), None for the body as compiled."""
    nthread = nthread or os.cpu_count()
    k = groups(len(params_list), nthread)
    if k == 1:
        return _run_group(body, setup, params_list, tangent, nthread, keys)
    import concurrent.futures

    bounds = np.linspace(0, len(params_list), k + 1).astype(int)
    parts = [(params_list[a:b], keys and keys[a:b], nthread // k + (i < nthread % k))
             for i, (a, b) in enumerate(zip(bounds[:-1], bounds[1:]))]
    with concurrent.futures.ThreadPoolExecutor(k) as pool:
        traces = list(pool.map(lambda p: _run_group(body, setup, p[0], tangent, p[2], p[1]), parts))
    return concat_traces(traces)


def _run_group(body, setup, params_list, tangent, nthread, keys):
    phys = BatchPhysics(body, nthread, setup_quantities(body, setup), keys)
    try:
        return run_lanes(phys, body, setup, params_list, tangent)
    finally:
        phys.close()
