"""The threaded CPU batch path (mujoco.rollout + vectorised NumPy chaos) against the exact path."""

import numpy as np

from cmsweep.model import chaos
from cmsweep.model import chaos_np
from cmsweep.model.body import load_body
from cmsweep.engine import simulate
from cmsweep.model.params import Setup
from cmsweep.experiments.presets import PRESETS
from conftest import preset_params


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
            ex = simulate(body, setup, p, "reference", tangent=True)
            np.testing.assert_allclose(batch.xy[i], ex.xy, atol=1e-9)
            np.testing.assert_allclose(batch.u_out[i], ex.u_out, atol=1e-9)
        # instance 0 draws the same twin perturbation as the exact path; the twins differ only in
        # the solver's warm start (carried by the exact path, not by mujoco.rollout): measured 9e-6
        assert abs(batch.lyap_true[0] - simulate(body, setup, plist[0], "reference", tangent=True).lyap_true) < 1e-4
        assert not batch.diverged.any()


def test_scripted_obstacle_moves_in_like_the_exact_path():
    """The obstacle (a mocap body, event at t = 3 s) is brought in between chaos periods through
    mujoco.rollout's control vector: the batch follows the exact path through the event and the
    collisions after it (the cold solver start of each period: within 1e-4 m)."""
    body = load_body("muscle_joint_obstacle")
    e = PRESETS["fig12"]
    setup = Setup(body.name, e.rule, e.sensor, 24)            # 24 x 0.17 s: past the event at 3 s
    plist = [preset_params("fig12", s, body) for s in range(2)]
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
