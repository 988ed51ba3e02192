"""The stability of an experiment's states: for every cell of a sweep, or under a claim's setup,
the rest state's fixed point and, from the late states of a run, the periodic orbit the run
settles near, each with its multipliers and the motion its leading one means (measures.stability);
one row (a dict) per state. `python -m cmsweep stability` prints and draws them
(reports.stability), `reproduce` gives each claim its rest state, and a search may break ties with
how far each candidate's rest states are from letting motion grow (experiments.search).

The rest state: every element at the logistic map's fixed point u* = (-1 + sqrt(1 + 4a)) / 2a,
the body in its reference pose with the activations that command sustains; Newton takes it to the
exact fixed point of the closed loop (upright with equal activations on a symmetric body). The
run: the cell's first initial condition (seed), `settle` chaos steps from rest, then the period k
(1..max_period) at which its state comes closest to repeating (measures.stability.period_of),
and Newton on F^k from its last state: a rhythm's own multipliers (the orbit's Floquet
multipliers), or no orbit where Newton does not converge (the run is not near one).
"""


import numpy as np

from cmsweep.engine.step_map import StepMap
from cmsweep.errors import InputError
from cmsweep.measures import stability as st
from cmsweep.model.body import load_body

SETTLE = 300            # chaos steps of the run before its orbit is sought (Fig. 7's runs are 310)
# a robot free on the floor stands this many chaos periods under its rest command before Newton
# (60 s at the insect's 0.17 s: its legs' splay creeps to rest with a time constant of about 15 s)
SETTLE_FREE = 353
FREE_NEWTON_TOL = 1e-9  # relative residual of a fixed point with contacts (MuJoCo's solver stops at 1e-8)
MAX_PERIOD = 16
ORBIT_SAMPLES = st.ORBIT_SAMPLES


def has_rest_frame(body):
    """Whether the body's states can rest: fixed to the ground, or free on the floor with nothing
    that depends on where it stands or faces (engine.step_map reads those in the robot's own
    frame); a goal-directed robot steers by both."""
    return body.goal is None


def bend_angles(body, qpos):
    """Bend of the global body (rad: the angle between its z axis and the world's, the muscle
    joint's upper link against its base) at positions (..., nq). A twist about its own axis does
    not count."""
    import mujoco
    m = body.mj_model
    d = mujoco.MjData(m)
    flat = np.asarray(qpos).reshape(-1, m.nq)
    out = np.empty(len(flat))
    for i, q in enumerate(flat):
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        out[i] = np.arccos(np.clip(d.xmat[body.global_body_id][8], -1.0, 1.0))
    return out.reshape(np.shape(qpos)[:-1])


def _mode_shape(step_map, vector):
    """What the leading eigenvector moves: the tilt axis (unit (x, y) of its first two position
    coordinates, real part: the rotation about x and y of the muscle joint's link) and each
    element's share of its u part (max 1)."""
    L = step_map.layout
    dq, u = vector[L.part("dq")], np.abs(vector[L.part("u")])
    tilt = np.real(dq[:2]) if L.nv >= 2 else np.zeros(2)
    norm = np.linalg.norm(tilt)
    return ([round(float(c), 4) for c in tilt / norm] if norm > 1e-12 else None,
            [round(float(c), 3) for c in (u / u.max() if u.max() > 0 else u)])


def _row(cell, kind, step_map, fp, i, orbit_states=None):
    m = st.multipliers(fp.jacobian[i])
    lead = m.values[0]
    tilt, elements = _mode_shape(step_map, m.vectors[:, 0])
    L = step_map.layout
    states = orbit_states if orbit_states is not None else fp.z[i][None]
    bend = bend_angles(step_map.body, step_map.qpos(states))
    return {**cell, "kind": kind, "period": fp.period, "converged": bool(fp.converged[i]),
            "residual": float(fp.residual[i]),
            "multiplier_abs": float(abs(lead)), "multiplier": [float(lead.real), float(lead.imag)],
            "mode": st.mode_of(lead), "leading_kind": st.kind_of(lead),
            "stable": bool(np.all(np.abs(m.values) < 1.0)),
            "unstable_multipliers": int(np.sum(np.abs(m.values) > 1.0)),
            "multipliers": [[float(v.real), float(v.imag)] for v in m.values[:4]],
            "bend_rad": float(np.nanmax(bend)) if np.isfinite(bend).any() else None,
            "mean_activation": float(np.mean(states[:, L.part("act")])) if L.na else None,
            "tilt_axis": tilt, "elements": elements}


JACOBIANS = ("fd", "jvp")


def derivative(step_map, jacobian):
    """The Jacobian Newton and the multipliers use: None for "fd" (measures.stability's central
    differences, float64, MuJoCo C); for "jvp" forward-mode autodiff of the same map on MJX
    (float32, engine.mjx.step_map_jacobian), a function (z, k) -> (n, dim, dim)."""
    if jacobian not in JACOBIANS:
        raise InputError(f"unknown Jacobian {jacobian!r}; expected one of {', '.join(JACOBIANS)}")
    if jacobian == "fd":
        return None
    from cmsweep.engine.mjx import step_map_jacobian
    return lambda z, k: step_map_jacobian(step_map.body, step_map.setup, step_map.params_list, z, k)[0]


def rest_fixed_point(body, setup, params_list, nthread=None, jacobian="fd"):
    """(StepMap, FixedPoint): the rest state's fixed point of every instance (module docstring),
    its Jacobian by `jacobian` (derivative)."""
    F = StepMap(body, setup, params_list, nthread)
    a = np.array([p.a for p in params_list])
    ustar = (-1 + np.sqrt(1 + 4 * a)) / (2 * a)
    z0 = F.rest(np.repeat(ustar[:, None], body.n_elements, axis=1))
    tol = st.NEWTON_TOL
    if F.own_frame is not None:              # a robot on the floor: let it stand first; its contacts'
        z0 = F.held(z0[None], SETTLE_FREE)[0]    # solver (tolerance 1e-8) sets the map's precision
        tol = FREE_NEWTON_TOL
    if F.layout.older:
        z0 = F(z0[None])[0]                  # the rest reading becomes the earlier reading
    return F, st.newton(F, z0, tol=tol, derivative=derivative(F, jacobian))


def analyse_sweep(sweep, orbits=True, settle=SETTLE, max_period=MAX_PERIOD, nthread=None, jacobian="fd"):
    """Rows (dicts, module docstring) for every cell of `sweep` and each cell's late (x, y)
    samples of its run, (cells, ORBIT_SAMPLES, 2) (NaN without orbits); the multipliers from the
    Jacobian `jacobian` (derivative)."""
    body = load_body(sweep.setup.model, sweep.setup.tc)
    if not has_rest_frame(body):
        raise InputError(f"stability: {body.name} steers toward a goal (its position and heading matter), so "
                         f"it has no rest state; the command takes bodies fixed to the ground or free on it")
    cells = sweep.cells()
    plist = [sweep.instance(c, 0, body.n_elements) for c in range(len(cells))]
    F, rest = rest_fixed_point(body, sweep.setup, plist, nthread, jacobian)
    rows = [_row(cell, "rest", F, rest, i) for i, cell in enumerate(cells)]
    samples = np.full((len(cells), ORBIT_SAMPLES, 2), np.nan)
    if orbits:
        start = F.rest(np.stack([p.u0 for p in plist]))
        start[:, F.layout.part("act")] = 0.0   # a run starts at rest with no activation
        late = F(start[None], settle - ORBIT_SAMPLES)
        more, xys = F.trajectory(late, max(ORBIT_SAMPLES, 3 * max_period))
        states = more[:, 0]                                      # (steps, cells, dim)
        samples[:] = xys[-ORBIT_SAMPLES:, 0].transpose(1, 0, 2)
        periods = [st.period_of(states[:, i], max_period) for i in range(len(cells))]
        for k in sorted({p for p, _ in periods}):
            which = [i for i, (p, _) in enumerate(periods) if p == k]
            sub = StepMap(body, sweep.setup, [plist[i] for i in which], nthread)
            fp = st.newton(sub, states[-1][which], k, derivative=derivative(sub, jacobian))
            orbit = np.concatenate([fp.z[None], sub.trajectory(fp.z[None], k - 1)[0][:, 0]]) if k > 1 else fp.z[None]
            for j, i in enumerate(which):
                row = _row(cells[i], "orbit", sub, fp, j, orbit[:, j])
                row["return_distance"] = periods[i][1]
                # the run came to rest: its "orbit" is the rest state's fixed point
                row["at_rest"] = bool(np.abs(orbit[:, j] - rest.z[i]).max() < 1e-6 * max(1.0, np.abs(rest.z[i]).max()))
                rows.append(row)
    return rows, samples


def jacobian_for(body, jacobian):
    """The Jacobian a body's step map can take: jvp needs positions that form a vector space
    (nq == nv: hinges and slides); a body with ball or free joints takes the central differences."""
    return jacobian if body.mj_model.nq == body.mj_model.nv else "fd"


def claim_rest_rows(claim, candidates, jacobian="fd", nthread=None):
    """The rest state's row under a claim's setup for each candidate (experiments.evaluate.configure:
    its rule, sensor, gains, a, eps and body, with a search candidate's choices; {} for the
    committed model), all candidates of one setup one batch, the Jacobians by `jacobian` where the
    body can take it (jacobian_for). Where the claim needs motion, a stable rest state (`stable`, mode "none") means runs
    that start near rest cannot leave it: the claim can appear only from initial conditions far
    from it, on an orbit or attractor beside the rest state. None for each candidate where the
    body steers toward a goal (has_rest_frame). nthread: MuJoCo C threads (default all cores)."""
    from cmsweep.experiments.evaluate import configure
    groups = {}
    for k, cand in enumerate(candidates):
        sweep = configure(claim, cand)
        body = load_body(sweep.setup.model, sweep.setup.tc)
        groups.setdefault(sweep.setup, []).append((k, sweep.instances(body.n_elements, [0])[1][0]))
    rows = [None] * len(candidates)
    for setup, items in groups.items():
        body = load_body(setup.model, setup.tc)
        if not has_rest_frame(body):
            continue
        F, rest = rest_fixed_point(body, setup, [p for _, p in items], nthread, jacobian_for(body, jacobian))
        for i, (k, p) in enumerate(items):
            rows[k] = _row({"a": p.a, "eps1": p.eps1, "eps2": p.eps2}, "rest", F, rest, i)
    return rows


def claims_rest_rows(claims, candidates, jacobian="fd", nthread=None):
    """{claim key: claim_rest_rows} for several claims on the same candidates, in one process:
    each candidate's instance models are built once per body, whichever claims run on it."""
    return {c.key: claim_rest_rows(c, candidates, jacobian, nthread) for c in claims}


def claim_rest_row(claim, candidate=None):
    """claim_rest_rows for one candidate (default: the committed model)."""
    return claim_rest_rows(claim, [candidate or {}])[0]
