"""The closed loop as a map of its whole state, z_{n+1} = F(z_n): one chaos step (engine.loop's,
on the mujoco backend's adapter, MuJoCo C in float64) applied to given states, for fixed points,
periodic orbits and their multipliers (measures.stability).

The state z of one instance between chaos steps is everything the next step depends on, as one
float64 vector:
  dq    (nv)  the positions as a tangent vector from the body's reference pose (mj_differentiatePos:
              a ball joint's quaternion becomes a rotation vector, so every coordinate is free)
  qvel  (nv)  the velocities
  act   (na)  the actuators' activations (the muscles' first-order dynamics)
  u     (N)   the elements' states
  s     (N)   with Setup.reading = "older" only: the previous step's reading, which drives the next
              update (rules A and C)
A body that moves freely on the floor (its tree hangs from a free joint: the insect) has three
neutral directions: moved along the floor or turned about the vertical it behaves the same. F
reads such a state in the robot's own frame (its free joint's x, y and heading set back to the
reference pose's, the linear velocity turned with it), so that a standing robot is a fixed point
and a gait that walks on is a periodic orbit; those three coordinates read 0 after every step,
and their multipliers are 0 instead of the neutral 1. A body with a goal is not invariant (its
controller steers by position and heading) and keeps the world frame.

The map is autonomous: each step starts at time 0 with the solver cold (the state MuJoCo C's
rollout carries has no warm start), so scripted events (the obstacle of Fig. 12) never fire: F is
the body before them. A goal controller, where the body has one, acts as in every run (it reads
the state).

Lanes are laid out in blocks: z has shape (blocks, n, dim), instance i of every block runs
params_list[i] (its own model where its Params.body names fields), so that a Jacobian's columns of
n instances are one batch of mujoco.rollout on all cores.
"""

import dataclasses

import mujoco
import numpy as np

from cmsweep.engine.loop import chaos_step, columns
from cmsweep.engine.mujoco_batch import BatchPhysics, setup_quantities
from cmsweep.model import body_fields
from cmsweep.model.body import free_root
from cmsweep.model.interface import motor_command


@dataclasses.dataclass(frozen=True)
class Layout:
    """Where each part of the state vector sits."""

    nv: int
    na: int
    n_elements: int
    older: bool

    @property
    def dim(self):
        return 2 * self.nv + self.na + self.n_elements * (2 if self.older else 1)

    def part(self, name):
        sizes = {"dq": self.nv, "qvel": self.nv, "act": self.na, "u": self.n_elements,
                 "s": self.n_elements if self.older else 0}
        start = 0
        for key, size in sizes.items():
            if key == name:
                return slice(start, start + size)
            start += size
        raise KeyError(name)


class StepMap:
    """F for the instances of params_list under `setup` (its rule, sensor, gains per instance and
    reading). `self(z, steps)` applies F `steps` times to z of shape (blocks, n, dim);
    `trajectory` keeps every step's state and global variable. nthread: MuJoCo C threads (default all cores)."""

    def __init__(self, body, setup, params_list, nthread=None):
        self.body, self.setup, self.params_list = body, setup, list(params_list)
        keys = body_fields.keys(body, self.params_list)
        self.keys = keys if any(keys) else None
        self.nthread = nthread
        m = body.mj_model
        self.layout = Layout(m.nv, m.na, body.n_elements, setup.reading == "older")
        self.qpos0 = m.qpos0.copy()
        self.own_frame = free_root(body) if body.goal is None else None     # (qpos adr, dof adr) or None

    @property
    def n(self):
        return len(self.params_list)

    def rest(self, u):
        """States (n, dim) at rest in the reference pose with every element at u (n, N) and the
        activations the command of u sustains (the muscles' steady state); under reading "older"
        s is NaN ("no earlier reading": the first step takes its own)."""
        L, z = self.layout, np.zeros((self.n, self.layout.dim))
        z[:, L.part("u")] = u
        for i, p in enumerate(self.params_list):
            command = np.clip(motor_command(np.asarray(u[i]), p.gains), self.body.ctrl_low, self.body.ctrl_high)
            adr = self.body.mj_model.actuator_actadr[self.body.actuator_ids]
            has = adr >= 0                           # actuators with activation dynamics (muscles)
            z[i, L.part("act")][adr[has]] = command[has]
        if L.older:
            z[:, L.part("s")] = np.nan
        return z

    def __call__(self, z, steps=1):
        """F applied `steps` times to every lane of z (blocks, n, dim)."""
        return self.trajectory(z, steps, every=False)[0][-1]

    def trajectory(self, z, steps, every=True):
        """The states after each of `steps` chaos steps from z (blocks, n, dim), (steps, blocks, n,
        dim), and the global variable then, (steps, blocks, n, 2); with every=False only the last."""
        z = np.asarray(z, np.float64)
        blocks, n, dim = z.shape
        assert n == self.n and dim == self.layout.dim, (z.shape, self.n, self.layout.dim)
        lanes = blocks * n
        phys = BatchPhysics(self.body, self.nthread, setup_quantities(self.body, self.setup), self.keys)
        L = self.layout
        try:
            state = phys.initial_state(lanes)
            flat = z.reshape(lanes, dim)
            self._place(phys, state, flat)
            params = columns(self.params_list, blocks)
            u = flat[:, L.part("u")].copy()
            s_prev = flat[:, L.part("s")].copy() if L.older else None
            states, xys = [], []
            for step in range(steps):
                state.x[:, 0] = 0.0                  # autonomous: no event ever falls due
                state, u, rec = chaos_step(phys, self.body, self.setup, params, state, u, s_prev)
                if L.older:
                    s_prev = np.array(rec.s)
                if every or step == steps - 1:
                    states.append(self._read(phys, state, u, s_prev).reshape(blocks, n, dim))
                    xys.append(np.array(rec.xy).reshape(blocks, n, 2))
        finally:
            phys.close()
        return np.array(states), np.array(xys)

    def held(self, z, steps):
        """States (blocks, n, dim) after `steps` chaos periods of physics with every lane's command
        held at the one its u gives (u and the readings unchanged): a body let settle under the
        rest command before Newton polishes the fixed point (a robot on the floor creeps to rest
        over tens of seconds)."""
        z = np.asarray(z, np.float64)
        blocks, n, dim = z.shape
        phys = BatchPhysics(self.body, self.nthread, setup_quantities(self.body, self.setup), self.keys)
        L = self.layout
        try:
            state = phys.initial_state(blocks * n)
            flat = z.reshape(blocks * n, dim)
            self._place(phys, state, flat)
            g = columns(self.params_list, blocks).gains
            command = np.clip(motor_command(flat[:, L.part("u")], g), self.body.ctrl_low, self.body.ctrl_high)
            for _ in range(steps):
                state.x[:, 0] = 0.0
                state, _ = phys.hold(state, command)
            s_prev = flat[:, L.part("s")] if L.older else None
            return self._read(phys, state, flat[:, L.part("u")], s_prev).reshape(blocks, n, dim)
        finally:
            phys.close()

    def _place(self, phys, state, flat):
        """Lanes' MuJoCo states from state vectors, with the readings of that instant (the global
        variable the step begins from)."""
        L, m0 = self.layout, phys.model
        qvel, act = flat[:, L.part("qvel")], flat[:, L.part("act")]
        datas = {}              # one MjData per instance model, reset for each lane (a new one costs 20x the forward)
        for i, model in enumerate(phys.models):
            d = datas.get(id(model))
            if d is None:
                d = datas[id(model)] = mujoco.MjData(model)
            else:
                mujoco.mj_resetData(model, d)
            mujoco.mj_integratePos(model, d.qpos, flat[i, L.part("dq")], 1.0)   # from qpos0, as MjData starts
            d.qvel[:], d.act[:] = qvel[i], act[i]
            d.mocap_pos[:] = state.control[i, 0, m0.nu:].reshape(-1, 3)
            mujoco.mj_forward(model, d)
            mujoco.mj_getState(model, d, state.x[i], mujoco.mjtState.mjSTATE_FULLPHYSICS)
            state.reading[i] = d.sensordata
        state.xy = state.reading[:, phys.com: phys.com + 2] - self.body.global_origin

    def _read(self, phys, state, u, s_prev):
        L = self.layout
        x = state.x[:, phys.phys]
        qpos, qvel, act = x[:, : phys.model.nq], x[:, phys.model.nq: phys.model.nq + L.nv], x[:, phys.model.nq + L.nv:]
        out = np.empty((len(x), L.dim))
        if self.own_frame is not None:
            qpos, qvel = self._in_own_frame(qpos, qvel)
        for i, model in enumerate(phys.models):
            dq = np.zeros(L.nv)
            mujoco.mj_differentiatePos(model, dq, 1.0, self.qpos0, qpos[i])
            out[i, L.part("dq")] = dq
        out[:, L.part("qvel")], out[:, L.part("act")], out[:, L.part("u")] = qvel, act, u
        if L.older:
            out[:, L.part("s")] = s_prev
        return out

    def _in_own_frame(self, qpos, qvel):
        """Positions and velocities (lanes, nq / nv) moved back along the floor and turned about the
        vertical to the reference pose's x, y and heading (module docstring)."""
        qa, da = self.own_frame
        qpos, qvel = qpos.copy(), qvel.copy()
        turn = heading(self.qpos0[qa + 3: qa + 7]) - heading(qpos[:, qa + 3: qa + 7])      # (lanes,)
        c, s = np.cos(turn), np.sin(turn)
        qpos[:, qa: qa + 2] = self.qpos0[qa: qa + 2]
        w, z = np.cos(turn / 2), np.sin(turn / 2)          # q_turn = (w, 0, 0, z) about the world's z
        q = qpos[:, qa + 3: qa + 7]
        qpos[:, qa + 3: qa + 7] = np.stack([w * q[:, 0] - z * q[:, 3], w * q[:, 1] - z * q[:, 2],
                                            w * q[:, 2] + z * q[:, 1], w * q[:, 3] + z * q[:, 0]], axis=1)
        vx, vy = qvel[:, da].copy(), qvel[:, da + 1].copy()      # a free joint's linear velocity: world frame
        qvel[:, da], qvel[:, da + 1] = c * vx - s * vy, s * vx + c * vy
        return qpos, qvel

    def qpos(self, z):
        """Positions (…, nq) of states (…, dim)."""
        z = np.asarray(z)
        flat = z.reshape(-1, self.layout.dim)
        out = np.empty((len(flat), self.body.mj_model.nq))
        for i, row in enumerate(flat):
            q = self.qpos0.copy()
            mujoco.mj_integratePos(self.body.mj_model, q, row[self.layout.part("dq")], 1.0)
            out[i] = q
        return out.reshape(z.shape[:-1] + (self.body.mj_model.nq,))


def heading(quat):
    """Heading (rad) of orientations (..., 4), MuJoCo's (w, x, y, z): the angle of the body's x
    axis about the world's z."""
    w, x, y, z = np.moveaxis(np.asarray(quat), -1, 0)
    return np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


__all__ = ["Layout", "StepMap", "heading"]
