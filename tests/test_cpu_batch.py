"""The threaded CPU batch path (mujoco.rollout + vectorised NumPy chaos) against the exact path."""

import numpy as np

from cmsweep.model import chaos
from cmsweep.model import chaos_np
from cmsweep.model.body import load_body
from cmsweep.engine import simulate
from cmsweep.model.params import Setup
from cmsweep.config.presets import PRESETS
from conftest import preset_params
from cmsweep.model.trace import unstack_trace
from divergence import FLOAT64_SEED, assert_within_envelope, rounding_envelope


def test_numpy_vectorised_rules_match_the_twin(rng):
    u, s = rng.uniform(-1, 1, (5, 12)), rng.uniform(-3, 1, (5, 12))
    a, e1, e2 = rng.uniform(1, 2, (5, 1)), rng.uniform(0, 1, (5, 1)), rng.uniform(0, 1, (5, 1))
    for rule in chaos.RULES:
        got = chaos.update(rule, u, s, a, e1, e2, xp=np)
        for i in range(5):
            np.testing.assert_allclose(got[i], chaos_np.update(rule, u[i], s[i], a[i, 0], e1[i, 0], e2[i, 0]), atol=1e-14)


def test_batch_equals_exact_path(body):
    for name in ("fig4", "fig5"):
        e = PRESETS[name]
        setup = Setup(e.model, e.rule, e.sensor, 20)
        plist = [preset_params(name, s, body) for s in range(3)]
        batch = simulate(body, setup, plist, "mujoco", tangent=True, nthread=2)
        for i, p in enumerate(plist):
            # float64 on both, but vector code and summation order differ: rounding of 1e-16 that
            # Fig. 4's chaotic start (rest multiplier -15.6) grows to 1e-7 within 20 steps
            ex = simulate(body, setup, p, "reference", tangent=True)
            assert_within_envelope(unstack_trace(batch, i), ex, rounding_envelope(body, setup, p, seed=FLOAT64_SEED))
        # instance 0 draws the same twin perturbation as the exact path; the twins differ only in
        # the solver's warm start (carried by the exact path, not by mujoco.rollout): measured 2.1e-4
        # (9e-6 at a 0.01 s physics step, half as many steps per chaos step)
        assert abs(batch.lyap_true[0] - simulate(body, setup, plist[0], "reference", tangent=True).lyap_true) < 1e-3
        assert not batch.diverged.any()


def test_scripted_obstacle_moves_in_like_the_exact_path():
    """The obstacle (a mocap body, event at t = 3 s) is brought in between chaos periods through
    mujoco.rollout's control vector: the batch follows the exact path through the event and the
    collisions after it (the cold solver start of each period: within 1e-4 m). Fig. 5's settings:
    its wide swing meets the post in every IC (Fig. 12's gains, in few of them)."""
    body = load_body("muscle_joint_obstacle")
    e = PRESETS["fig5"]
    setup = Setup(body.name, e.rule, e.sensor, 24)            # 24 x 0.21 s: past the event at 3 s
    plist = [preset_params("fig5", s, body) for s in range(2)]
    batch = simulate(body, setup, plist, "mujoco", nthread=2)
    refs = [simulate(body, setup, p, "reference") for p in plist]
    event_step = int(np.ceil(3.0 / body.tc))
    assert all(r.contact[:event_step].sum() == 0 for r in refs)      # absent before 3 s
    assert any(r.contact[event_step:].sum() > 0 for r in refs)       # then in the way
    for i, ref in enumerate(refs):
        np.testing.assert_allclose(batch.xy[i], ref.xy, atol=1e-4)
        np.testing.assert_array_equal(batch.contact[i], ref.contact)      # collisions counted alike


def test_tangent_twins_with_contacts_leave_the_instances_alone():
    """With the tangent on, a contact body runs a twin lane per instance: the instances' paths
    and contact counts equal the run without twins, and each gets a finite exponent."""
    body = load_body("insect")
    e = PRESETS["fig14"]
    setup = Setup(body.name, e.rule, e.sensor, 15)
    plist = [preset_params("fig14", s, body) for s in range(2)]
    plain = simulate(body, setup, plist, "mujoco", nthread=2)
    twins = simulate(body, setup, plist, "mujoco", tangent=True, nthread=2)
    np.testing.assert_array_equal(twins.xy, plain.xy)
    np.testing.assert_array_equal(twins.contact, plain.contact)
    assert plain.contact.sum() > 0 and np.isfinite(twins.lyap_true).all()


def _bits(x):
    return np.ascontiguousarray(x, np.float64).view(np.uint64)


def test_normalize4_is_mju_normalize4_to_the_bit(rng):
    """The twins' quaternions are renormalised vectorised over the lanes; every row equals
    MuJoCo's own mju_normalize4, also at its two thresholds (a norm below mjMINVAL, a norm within
    mjMINVAL of 1)."""
    import mujoco

    from cmsweep.engine.mujoco_batch import normalize4

    unit = rng.normal(size=(2000, 4))
    unit /= np.linalg.norm(unit, axis=1, keepdims=True)
    q = np.concatenate([unit + s * rng.normal(size=unit.shape) for s in (0, 1e-16, 1e-15, 1e-12, 1e-8, 1e-2, 3)]
                       + [rng.normal(size=(200, 4)) * 1e-16, np.zeros((1, 4)), [[np.nan, 0, 0, 1], [np.inf, 0, 0, 1]]])
    want = q.copy()
    for row in want:
        mujoco.mju_normalize4(row)
    np.testing.assert_array_equal(_bits(normalize4(q)), _bits(want))


def test_twins_are_renormalised_like_mj_normalizeQuat(rng):
    """set_twins on a free joint (the insect): the twin lanes equal, to the bit, the original
    lane-by-lane mj_normalizeQuat of the moved states (the muscle joint's hinges have none)."""
    import mujoco

    from cmsweep.engine.mujoco_batch import BatchPhysics

    assert not BatchPhysics(load_body("muscle_joint"), nthread=1).quats
    for name in ("insect",):
        phys = BatchPhysics(load_body(name), nthread=1)
        try:
            s = phys.initial_state(8)
            s.x[:4, phys.phys] += rng.normal(size=(4, phys.phys.stop - phys.phys.start)) * 0.1
            dz = rng.normal(size=(4, phys.phys.stop - phys.phys.start)) * 1e-8
            want = s.x[:4].copy()
            want[:, phys.phys] += dz
            for row in want:
                mujoco.mj_normalizeQuat(phys.model, row[phys.phys][: phys.model.nq])
            phys.set_twins(s, 4, dz)
            assert phys.quats                                     # the body has a quaternion to renormalise
            np.testing.assert_array_equal(_bits(s.x[4:]), _bits(want))
        finally:
            phys.close()


def test_results_do_not_depend_on_the_thread_count():
    """One thread (mujoco.rollout on the calling thread) and two (its pool) give the same bits:
    every lane starts its period from its own full state with no solver warm start."""
    for name, steps in (("fig4", 15), ("fig14", 6)):
        e = PRESETS[name]
        body = load_body(e.model)
        setup = Setup(body.name, e.rule, e.sensor, steps)
        plist = [preset_params(name, s, body) for s in range(3)]
        one, two = (simulate(body, setup, plist, "mujoco", tangent=True, nthread=k) for k in (1, 2))
        for field in ("xy", "u_out", "lyap_true"):
            np.testing.assert_array_equal(_bits(getattr(one, field)), _bits(getattr(two, field)))
        np.testing.assert_array_equal(one.contact, two.contact)


def test_the_open_loop_bench_replays_the_closed_loops_physics():
    """bench's open-loop rows (mujoco-open) replay the controls the closed loop applied: one
    mujoco.rollout call per chaos period ends in the closed loop's states to the bit, so the two
    rows time the same physics (here through the obstacle's mocap event at 3 s); the recorded
    start of each period is the state the closed loop had there."""
    from cmsweep.reports.bench import record_controls, replay_open_loop

    for name, steps in (("fig4", 10), ("fig12", 18)):
        e = PRESETS[name]
        body = load_body(e.model)
        setup = Setup(body.name, e.rule, e.sensor, steps)
        controls, starts, final = record_controls(body, setup, [preset_params(name, s, body) for s in range(3)], 2)
        assert controls.shape[:2] == starts.shape[:2] == (3, steps)
        _, replayed = replay_open_loop(body, setup, controls, starts, nthread=2)
        np.testing.assert_array_equal(_bits(replayed), _bits(final))
        _, one_period = replay_open_loop(body, setup, controls[:, 4:5], starts[:, 4:5], nthread=2)
        np.testing.assert_array_equal(_bits(one_period), _bits(starts[:, 5]))
        seconds, _ = replay_open_loop(body, setup, controls, starts, nthread=2, segment=4)
        assert seconds > 0


def test_a_batch_split_into_thread_groups_gives_the_same_bits(body):
    """With many cores the batch runs as two groups of lanes in two threads (engine.mujoco_batch
    groups): lanes are independent, so the result is the one-group result to the bit, body fields,
    twins and all."""
    import dataclasses

    from cmsweep.engine import mujoco_batch
    from cmsweep.model import body_fields
    e = PRESETS["fig4"]
    setup = Setup("muscle_joint", e.rule, e.sensor, 14)
    plist = [e.params(s, body.n_elements) for s in range(5)]
    plist[3] = dataclasses.replace(plist[3], body={"damping": 0.3})
    keys = body_fields.keys(body, plist)
    assert mujoco_batch.groups(5, 8) == 2 and mujoco_batch.groups(5, 2) == 1
    split = mujoco_batch.run_batch(body, setup, plist, True, nthread=8, keys=keys)
    whole = mujoco_batch.run_batch(body, setup, plist, True, nthread=2, keys=keys)
    for f in ("xy", "u_out", "contact", "diverged", "lyap_true", "yaw"):
        np.testing.assert_array_equal(getattr(split, f), getattr(whole, f))
