"""The insect robot (section 3.2): model structure, sensors, the goal controller, locomotion
measures, and agreement of the MJX and CPU paths with contacts."""

import dataclasses
import math

import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

from cmsweep.engine import simulate
from cmsweep.model import goal
from cmsweep.measures import locomotion
from cmsweep.model.body import load_body
from cmsweep.measures.table import analyse, columns
from cmsweep.model.params import Setup
from cmsweep.model.trace import stack_traces
from cmsweep.reports.verify import ONE_STEP_TOL_CONTACT, one_step_error
from conftest import preset_params

STEPS = 6


@pytest.fixture(scope="module")
def insect():
    return load_body("insect")


@pytest.fixture(scope="module")
def insect_goal():
    return load_body("insect_goal")


def test_structure_follows_table_3(insect):
    m = insect.mj_model
    assert insect.n_elements == 12 and insect.tc == 0.17 and insect.substeps == 68     # 0.0025 s steps
    hips = [m.actuator_trnid[a, 0] for a in insect.actuator_ids]
    np.testing.assert_allclose(m.jnt_stiffness[hips], 1.0)            # K
    np.testing.assert_allclose(m.jnt_range[hips], [[-0.8, 0.8]] * 12)  # theta_lim
    assert all(m.jnt_type[h] == mujoco.mjtJoint.mjJNT_HINGE for h in hips)
    leg_geoms = [m.geom(f"leg{i}").id for i in range(12)]
    np.testing.assert_allclose(m.geom_friction[leg_geoms, 0], 0.1)    # mu
    assert m.opt.gravity[2] == pytest.approx(-9.81)


def test_only_robot_floor_contacts_and_angle_sensor(insect):
    m, d = insect.mj_model, mujoco.MjData(insect.mj_model)
    rng = np.random.default_rng(0)
    floor = m.geom("floor").id
    for k in range(150):
        if k % 17 == 0:
            d.ctrl[insect.actuator_ids] = rng.uniform(-0.7, 0.2, 12)
        mujoco.mj_step(m, d)
        assert all(floor in (d.contact[i].geom1, d.contact[i].geom2) for i in range(d.ncon))
    mujoco.mj_forward(m, d)        # actuator lengths of the current qpos
    hip_qpos = m.jnt_qposadr[m.actuator_trnid[insect.actuator_ids, 0]]
    np.testing.assert_allclose(insect.sensor_raw(d, "angle"), d.qpos[hip_qpos], atol=1e-12)
    assert d.qpos[2] > 0.14     # still standing on its legs (torso centre 0.158 m up at rest)


def test_goal_commands_weight_opposite_and_perpendicular_legs_frozen(insect_goal):
    g4 = dataclasses.replace(insect_goal.goal, n_frozen=4)          # the paper's four legs
    qpos = np.zeros(insect_goal.mj_model.nq)
    qpos[g4.torso_qpos + 3] = 1.0                      # heading 0
    target, lock = goal.commands(g4, qpos, np.zeros(2), np)
    # goal at -135 deg: the weight goes to +45 deg; legs at azimuth 120, 150, 300, 330 deg freeze
    assert target == pytest.approx(math.pi / 4)
    assert sorted(np.flatnonzero(lock)) == [4, 5, 10, 11]
    # two frozen legs (insect_goal_2legs): turned by 15 degrees, the goal is at -150 deg in the torso
    # frame and the legs exactly perpendicular to it are 4 (120 deg) and 10 (300 deg); numpy and jax agree
    assert insect_goal.goal.n_frozen == 4                               # the body as the paper's
    g = dataclasses.replace(insect_goal.goal, n_frozen=2)
    half = math.radians(15) / 2
    qpos[g.torso_qpos + 3: g.torso_qpos + 7] = [math.cos(half), 0, 0, math.sin(half)]
    t_np, l_np = goal.commands(g, qpos, np.zeros(2), np)
    t_j, l_j = goal.commands(g, jnp.asarray(qpos, jnp.float32), jnp.zeros(2), jnp)
    assert sorted(np.flatnonzero(l_np)) == [4, 10]
    assert t_np == pytest.approx(math.radians(30))
    np.testing.assert_array_equal(np.asarray(l_j), l_np)
    assert float(t_j) == pytest.approx(t_np, abs=1e-6)


def test_goal_side_and_away_side_freeze_the_legs_nearest_and_farthest_from_the_goal(insect_goal):
    qpos = np.zeros(insect_goal.mj_model.nq)
    qpos[insect_goal.goal.torso_qpos + 3] = 1.0                     # heading 0: goal at -135 deg
    frozen = {}
    for rule in ("goal_side", "away_side"):
        g = dataclasses.replace(insect_goal.goal, n_frozen=2, freeze=rule)
        _, lock_np = goal.commands(g, qpos, np.zeros(2), np)
        _, lock_j = goal.commands(g, jnp.asarray(qpos, jnp.float32), jnp.zeros(2), jnp)
        np.testing.assert_array_equal(np.asarray(lock_j), lock_np)
        frozen[rule] = sorted(np.flatnonzero(lock_np))
    # legs every 30 deg from 0: those at 210 and 240 deg flank -135 (= 225) deg, 30 and 60 deg face away
    assert frozen == {"goal_side": [7, 8], "away_side": [1, 2]}


def test_unknown_freeze_rule_is_a_body_error(tmp_path, monkeypatch):
    from cmsweep.model import body as bodies
    for f in ("insect_goal.toml", "insect_goal.xml", "insect_legs.xml"):
        text = (bodies.MJCF_DIR / f).read_text()
        (tmp_path / f).write_text(text.replace("n_frozen = 4", 'n_frozen = 4\nfreeze = "sideways"'))
    monkeypatch.setattr(bodies, "MJCF_DIR", tmp_path)
    with pytest.raises(bodies.BodyError, match="freeze must be one of"):
        bodies.load_body("insect_goal")


def test_goal_commands_batched_equal_one_at_a_time(insect_goal, rng):
    g = insect_goal.goal
    qpos = rng.normal(size=(5, insect_goal.mj_model.nq))
    qpos[:, g.torso_qpos + 3: g.torso_qpos + 7] /= np.linalg.norm(qpos[:, g.torso_qpos + 3: g.torso_qpos + 7], axis=1, keepdims=True)
    xy = rng.normal(size=(5, 2))
    target, lock = goal.commands(g, qpos, xy, np)
    for k in range(5):
        t1, l1 = goal.commands(g, qpos[k], xy[k], np)
        assert target[k] == t1 and (lock[k] == l1).all()


def test_cpu_batch_runs_the_goal_robot_like_exact(insect_goal):
    """The goal controller (servo target, leg locks) computed between periods for the whole batch
    gives the exact path's walk (cold vs warm solver start: within 1e-4 m over 12 chaos steps)."""
    setup = Setup("insect_goal", "C", "angle", 12)
    params = [preset_params("fig16", s, insect_goal) for s in range(2)]
    fast = simulate(insect_goal, setup, params, "mujoco", nthread=2)
    ref = stack_traces([simulate(insect_goal, setup, p, "reference") for p in params])
    np.testing.assert_allclose(fast.xy, ref.xy, atol=1e-4)


def test_frozen_legs_stay_still_and_weight_turns(insect_goal):
    setup = Setup("insect_goal", "C", "angle", 30)
    p = preset_params("fig16", 0, insect_goal)
    angles = []
    hip_qpos = insect_goal.mj_model.jnt_qposadr[insect_goal.mj_model.actuator_trnid[insect_goal.actuator_ids, 0]]

    weight = mujoco.mj_name2id(insect_goal.mj_model, mujoco.mjtObj.mjOBJ_GEOM, "weight")
    torso = mujoco.mj_name2id(insect_goal.mj_model, mujoco.mjtObj.mjOBJ_BODY, "torso")
    bearing = []       # world direction of the weight from the body centre, and of the goal from it

    def record(d, k):
        if k == insect_goal.substeps - 1:
            angles.append((d.qpos[hip_qpos].copy(), d.ctrl[insect_goal.goal.locks].copy(), d.qpos[insect_goal.goal.hinge_qpos]))
            w, c = d.geom_xpos[weight][:2] - d.xpos[torso][:2], np.asarray(insect_goal.goal.xy) - d.xpos[torso][:2]
            bearing.append((math.atan2(w[1], w[0]), math.atan2(c[1], c[0])))
    simulate(insect_goal, setup, p, "reference", on_substep=record)
    theta = np.array([a for a, _, _ in angles[5:]])
    lock = np.array([l for _, l, _ in angles[5:]]).astype(bool)
    assert lock.sum(axis=1).tolist() == [insect_goal.goal.n_frozen] * len(lock)
    assert np.abs(theta[lock]).max() < 0.05 < np.abs(theta[~lock]).max()
    # the weight sits opposite the goal, seen from the body centre in the world frame (after the
    # servo has had a few chaos periods to turn it there)
    opposite = [abs(math.remainder(w - g - math.pi, 2 * math.pi)) for w, g in bearing[10:]]
    assert max(opposite) < 0.05          # measured 0.002


def test_mjx_agrees_with_mujoco_c_in_contact(insect):
    setup = Setup("insect", "C", "angle", STEPS)
    params = [preset_params("fig14", s, insect) for s in range(2)]
    batch = simulate(insect, setup, params, "mjx")
    for k, p in enumerate(params):
        ref = simulate(insect, setup, p, "reference")
        # float32 MJX vs float64 MuJoCo C through contacts: within 5 mm for the first chaos steps
        np.testing.assert_allclose(batch.xy[k, :3], ref.xy[:3], atol=5e-3)
    assert one_step_error(insect, setup, params[0]) <= ONE_STEP_TOL_CONTACT
    assert (batch.contact > 0).all()          # feet on the floor in every chaos step


def test_cpu_batch_runs_the_insect_like_exact(insect):
    setup = Setup("insect", "C", "angle", 60)          # the measures need >= 60 steps
    params = [preset_params("fig14", s, insect) for s in range(3)]
    fast = simulate(insect, setup, params, "mujoco")
    ref = stack_traces([simulate(insect, setup, p, "reference") for p in params])
    np.testing.assert_allclose(fast.xy[:, :3], ref.xy[:, :3], atol=1e-4)   # cold vs warm solver start
    # penetrating contacts per chaos period, read from a contact sensor, as the exact path counts them
    np.testing.assert_array_equal(fast.contact[:, :3], ref.contact[:, :3])
    assert (fast.contact[:, :3] > 0).all()
    cols = analyse(fast, insect.tc, insect)
    assert set(cols) == set(columns(insect)) and "speed" in cols and "goal_reached_s" not in cols
    # the batched columns are the single-run measures of each trace
    from cmsweep.measures.clusters import count_clusters
    from cmsweep.measures.order import classify
    from cmsweep.measures.rhythm import rhythmicity
    for k in range(3):
        assert cols["order_class"][k] == classify(fast.xy[k], insect.tc)[0]
        assert cols["n_clusters"][k] == count_clusters(fast.u_out[k])
        np.testing.assert_allclose(cols["rhythmicity"][k], rhythmicity(fast.xy[k], 30), equal_nan=True)
        net = fast.xy[k, -1] - fast.xy[k, 30]
        assert cols["speed"][k] == pytest.approx(np.hypot(*net) / (29 * insect.tc))


def test_locomotion_measures_on_synthetic_paths():
    tc, T = 0.17, 353
    t = np.arange(T) * tc
    straight = np.stack([0.1 * t * math.cos(0.5), 0.1 * t * math.sin(0.5)], axis=-1)
    rng = np.random.default_rng(0)
    wander = np.cumsum(rng.normal(0, 0.02, (T, 2)), axis=0)
    xy = np.stack([straight, wander])
    u = rng.uniform(-1, 1, (2, T, 12))
    u[0, :, 3:7] = u[0, :, 3:4]                      # legs 3-6 move together
    out = locomotion.analyse_locomotion(xy, u, tc, np.zeros(2, bool))
    assert out["speed"][0] == pytest.approx(0.1, rel=1e-6)
    assert out["heading_deg"][0] == pytest.approx(math.degrees(0.5), abs=1e-6)
    assert out["heading_stability"][0] == pytest.approx(1.0, abs=1e-9) and out["heading_stability"][1] < 0.5
    assert out["locomotion_onset_s"][0] == 0.0 and np.isnan(out["locomotion_onset_s"][1])
    assert out["largest_leg_group"].tolist() == [4, 1] and out["n_leg_groups"][0] == 9
    # a run shorter than the 100-step sync window still groups equal legs (correlation 1)
    short = locomotion.analyse_locomotion(xy[:, :60], u[:, :60], tc, np.zeros(2, bool))
    assert short["largest_leg_group"].tolist() == [4, 1]


def test_goal_measures_on_a_straight_approach(insect_goal):
    tc = insect_goal.tc
    s = np.linspace(0, 1, 200)[:, None]
    xy = (s * np.array([-5.0, -5.0]))[None]          # straight to the goal
    out = locomotion.analyse_goal(insect_goal.goal, xy, tc)
    assert out["path_efficiency"][0] == pytest.approx(1.0, abs=1e-9)
    # distance 7.07 (1 - s) <= 0.5 first at s = 185/199 (index 185), recorded at the end of step 186
    assert out["goal_reached_s"][0] == pytest.approx(186 * tc)
    assert out["goal_distance_end"][0] == pytest.approx(0.0, abs=1e-9)
    # an L-shaped path that stops 3 m short: x to -5, then y to -2
    leg1 = np.stack([np.linspace(0, -5, 100), np.zeros(100)], -1)
    leg2 = np.stack([np.full(40, -5.0), np.linspace(0, -2, 41)[1:]], -1)
    short = locomotion.analyse_goal(insect_goal.goal, np.concatenate([leg1, leg2])[None], tc)
    assert short["goal_distance_end"][0] == pytest.approx(3.0) and short["goal_distance_min"][0] == pytest.approx(3.0)
    assert np.isnan(short["goal_reached_s"][0])
    assert short["path_efficiency"][0] == pytest.approx((5 * np.sqrt(2) - 3) / 7, abs=1e-9)


def test_a_robot_circling_is_not_in_steady_locomotion():
    """0.05 m/s on a circle of radius 0.5 m (a turn every 63 s): every 5 s window is fast and
    straight enough, but the direction is not stable (the paper's "in a stable direction"); a
    walk that turns once by 90 degrees, at 20 s, then keeps its new heading is steady from the
    first window after the corner."""
    tc, T = 0.17, 353
    t = np.arange(T) * tc
    v, r = 0.05, 0.5
    circle = np.stack([r * np.cos(v * t / r), r * np.sin(v * t / r)], -1)
    turn_at = 20.0
    bend = np.where(t[:, None] < turn_at, np.stack([v * t, 0 * t], -1),
                    np.stack([v * turn_at + 0 * t, v * (t - turn_at)], -1))
    xy = np.stack([circle, bend])
    speed, stability, starts = locomotion.window_motion(xy, tc)
    assert (speed[0] >= locomotion.MIN_SPEED).all() and (stability[0] >= locomotion.MIN_STABILITY).all()
    out = locomotion.analyse_locomotion(xy, np.zeros((2, T, 12)), tc, np.zeros(2, bool))
    assert np.isnan(out["locomotion_onset_s"][0])
    # the windows over the corner fail (stability < 0.8); the first after them starts the steady
    # run, and the stretch from there (a little x, then y to the end) is stable
    bad = np.flatnonzero((speed[1] < locomotion.MIN_SPEED) | (stability[1] < locomotion.MIN_STABILITY))
    assert len(bad) and starts[bad].max() * tc < turn_at
    onset = out["locomotion_onset_s"][1]
    assert onset == pytest.approx(starts[bad.max() + 1] * tc)
    assert locomotion.stretch_stability(xy[1:], starts)[0, bad.max() + 1] >= locomotion.MIN_STABILITY
    # the circle's stretch from its first window: no preferred direction
    assert locomotion.stretch_stability(xy[:1], starts)[0, 0] < 0.2


def test_locomotion_onset_of_a_walk_that_starts_late():
    """Still for 100 steps, then 0.1 m/s along x (T 353, Tc 0.17): the first steady window is the
    first one (windows every 5 steps) with at least 6 of its 29 intervals walking (0.1 * 6 / 29 >=
    0.02 m/s): step 80, 13.6 s, 3.4 s before the walk (the documented lead); a walk of only 10 s
    is not steady locomotion."""
    tc, T = 0.17, 353
    t = np.arange(T)
    x = 0.1 * tc * np.clip(t - 100, 0, None)
    xy = np.stack([np.stack([x, np.zeros(T)], -1),
                   np.stack([0.1 * tc * np.clip(t - (T - 60), 0, None), np.zeros(T)], -1)])
    out = locomotion.analyse_locomotion(xy, np.zeros((2, T, 12)), tc, np.zeros(2, bool))
    first_ok = min(s for s in range(0, T - 29, 5) if 0.1 * tc * max(0, s + 29 - 100) / (29 * tc) >= 0.02)
    assert first_ok == 80 and out["locomotion_onset_s"][0] == pytest.approx(80 * tc)
    assert out["displacement"][0] == pytest.approx(0.1 * tc * (T - 1 - 100))
    assert out["speed"][0] == pytest.approx(0.1)          # the second half walks throughout
    assert np.isnan(out["locomotion_onset_s"][1])


def _walker(tc, T, chaotic_s, path, group=(5, 6, 7), seed=0):
    """A Trace of known kind for Fig. 14's criterion: xy along `path` (T, 2), heading +x in the
    torso frame (yaw 0); u_out chaotic within two bands for the first `chaotic_s` (each leg its own
    values, its band phase flipped at random), then the legs in `group` in one phase and the others
    in the other, alternating every step, each phase's legs sharing their chaotic band values (to
    1 %): the pattern locks, the values stay chaotic."""
    from cmsweep.model.trace import Trace
    rng = np.random.default_rng(seed)
    N = 12
    in_group = np.isin(np.arange(N), group)
    shared = rng.uniform(0.2, 0.9, (T, 2))
    values = np.where(in_group, shared[:, :1], shared[:, 1:]) + 0.01 * rng.normal(size=(T, N))
    early = np.arange(T) * tc < chaotic_s
    values[early] = rng.uniform(0.2, 0.9, (early.sum(), N))
    phase = np.where(in_group, 1.0, -1.0)
    sign = np.empty((T, N))
    for t in range(T):
        if early[t]:
            phase = phase * np.where(rng.random(N) < 0.3, -1.0, 1.0)
        else:
            phase = np.where(in_group, 1.0, -1.0)
        sign[t] = phase * (1.0 if t % 2 else -1.0)
    return Trace(xy=path, u_out=sign * values, contact=np.zeros(T), diverged=np.array(False),
                 lyap_true=np.array(np.nan), yaw=np.zeros(T))


def test_the_legs_phase_pattern_locks_when_it_stops_changing():
    from cmsweep.measures import legs
    tc, T = 0.17, 200
    still = np.zeros((T, 2))
    runs = [_walker(tc, T, 0.0, still), _walker(tc, T, 3.0, still)]
    lock = legs.pattern_lock(np.stack([r.u_out for r in runs]), tc)
    assert lock[0] == 0.0                              # the pattern never changed
    # the last flip within the first 3 s; the first change between two late steps is the one into
    # step 3.0 s + 2 Tc
    assert 2.0 < lock[1] <= 3.0 + 2 * tc
    # a pattern still changing at the end: NaN
    changing = np.stack([runs[1].u_out, runs[1].u_out[::-1]]).copy()
    changing[:, -1] *= np.where(np.arange(12) < 6, 1.0, -1.0)
    assert np.isnan(legs.pattern_lock(changing[:1], tc)[0])


def test_fig14_criterion_on_traces_of_known_kind(insect):
    """Each clause of Fig. 14's sentence (experiments.claims): a walker that starts chaotic, curves,
    and then goes straight at a constant 0.1 m/s for 40 s with its three hind legs kicking passes;
    the same walk with its pattern locked from the start (no initial chaotic period), a hopper (no
    locomotion), one whose final stretch speeds up and slows down (window speeds' s.d. / mean 0.4),
    and one kicking with a front group fail, each on its own clause."""
    from cmsweep.experiments.claims import steady_locomotion
    tc, T = insect.tc, 353                            # 60 s
    t = np.arange(T) * tc
    v, corner = 0.1, 15.0
    curve = np.where(t[:, None] < corner, np.stack([0.5 * np.sin(t / 5.0), 0.3 * (1 - np.cos(t / 5.0))], -1), 0.0)
    straight = np.stack([v * (t - corner), np.zeros(T)], -1)
    path = np.where(t[:, None] < corner, curve, curve[int(corner / tc) - 1] + straight)
    surging = path.copy()
    surging[t >= corner, 0] = path[int(corner / tc) - 1, 0] + v * (t[t >= corner] - corner) \
        + 0.2 * np.sin(2 * np.pi * (t[t >= corner] - corner) / 20.0)      # 0.04-0.16 m/s, never back
    cases = {"walker": _walker(tc, T, 3.0, path), "locked from the start": _walker(tc, T, 0.0, path),
             "hopper": _walker(tc, T, 3.0, np.zeros((T, 2))), "surging": _walker(tc, T, 3.0, surging),
             "front legs": _walker(tc, T, 3.0, path, group=(11, 0, 1))}
    got = {name: steady_locomotion(insect, [run], None) for name, run in cases.items()}
    assert got["walker"][0] == 1.0, got["walker"][1]
    for name in ("locked from the start", "hopper", "surging", "front legs"):
        assert got[name][0] == 0.0, (name, got[name][1])
    assert "chaotic start 0" in got["locked from the start"][1]
    assert "final stretch 0" in got["hopper"][1]
    assert "final stretch 1, of them at constant speed 0" in got["surging"][1]
    assert "hind legs 0" in got["front legs"][1]


def _goal_run(goal, tc, T, detour, u_kind, seed=0):
    """A goal robot's Trace of known kind: from (0, 0) straight at 0.05 m/s toward goal.xy; with
    `detour`, 30 s in it turns 150 degrees away for 6 s and then heads for the goal again; it stops
    at the goal. The torso keeps yaw 0. u_out: "gallop" (the legs ahead of the direction of travel
    move one way and the legs behind the other, alternating every step, chaotic magnitudes),
    "hop" (all legs in one phase, chaotic magnitudes) or "locked" (the gallop's signs, fixed
    magnitudes: a cycle of period 2)."""
    from cmsweep.model.trace import Trace
    rng = np.random.default_rng(seed)
    v = 0.05
    to_goal = np.arctan2(goal.xy[1], goal.xy[0])
    pos, xy = np.zeros(2), []
    for t in range(T):
        if np.hypot(*(pos - goal.xy)) > 0.2:
            s = t * tc
            away = detour and 30.0 <= s < 36.0
            d = to_goal + np.radians(150.0) if away else np.arctan2(goal.xy[1] - pos[1], goal.xy[0] - pos[0])
            pos = pos + v * tc * np.array([np.cos(d), np.sin(d)])
        xy.append(pos.copy())
    az = np.radians(30 * np.arange(12))
    ahead = np.cos(az - to_goal) > 0
    alternate = np.where(np.arange(T)[:, None] % 2, 1.0, -1.0)
    sign = alternate * (np.where(ahead, 1.0, -1.0) if u_kind != "hop" else 1.0)
    size = 0.5 if u_kind == "locked" else rng.uniform(0.2, 0.9, (T, 12))
    return Trace(xy=np.array(xy), u_out=sign * size, contact=np.zeros(T), diverged=np.array(False),
                 lyap_true=np.array(np.nan), yaw=np.zeros(T))


def test_fig16_criterion_on_traces_of_known_kind(insect_goal):
    """Fig. 16's clauses (experiments.claims.reaches_goal_adjusting): a robot that loses its
    heading once (150 degrees off for 6 s), recovers and reaches the goal with a gallop of chaotic
    legs passes; the same straight to the goal fails on "adjusting", hopping with all legs in one
    phase on the gallop, and with the legs locked in a cycle on the chaos; the no-feedback control's
    predicate counts a run that never arrives."""
    from cmsweep.experiments.claims import misses_goal, reaches_goal_adjusting
    g, tc, T = insect_goal.goal, insect_goal.tc, 1765
    cases = {"adjusting": _goal_run(g, tc, T, True, "gallop"), "straight": _goal_run(g, tc, T, False, "gallop"),
             "hopping": _goal_run(g, tc, T, True, "hop"), "locked": _goal_run(g, tc, T, True, "locked")}
    got = {name: reaches_goal_adjusting(insect_goal, [run], None) for name, run in cases.items()}
    assert got["adjusting"][0] == 1.0, got["adjusting"][1]
    for name, clause in (("straight", "heading lost and recovered 0"), ("hopping", "gallop-like 0"),
                         ("locked", "free legs chaotic 0")):
        assert got[name][0] == 0.0 and clause in got[name][1], (name, got[name][1])
    short = _goal_run(g, tc, 400, False, "gallop")            # 68 s: 3.4 m of the 7.07
    assert misses_goal(insect_goal, [short], None)[0] == 1.0
    assert misses_goal(insect_goal, [cases["straight"]], None)[0] == 0.0
