"""Union bodies (model.union): the muscle joint and its askew and disproportionate variants as one
body of 28 fibres, each instance running its own body's fibres and elements, so that a search
generation's three 310-step bodies are one call on a GPU (experiments.evaluate.engine_calls)."""

import dataclasses

import mujoco
import numpy as np
import pytest

from divergence import FLOAT64_SEED, PRECISION_SEED, assert_within_envelope, rounding_envelope

from cmsweep.config.presets import PRESETS
from cmsweep.engine import simulate
from cmsweep.errors import InputError
from cmsweep.experiments.evaluate import engine_calls
from cmsweep.model import body_fields, instance_models, union
from cmsweep.model.body import load_body
from cmsweep.model.params import Setup, make_params, merged
from cmsweep.model.trace import unstack_trace

UNION = "muscle_joint_union"
MEMBERS = ("muscle_joint", "muscle_joint_askew", "muscle_joint_disproportionate")
STEPS = 12


def _fibre(m, actuator):
    """A muscle's fibre as written: its tendon's two sites' positions and the muscle's length range."""
    t = m.actuator_trnid[actuator, 0]
    sites = [m.wrap_objid[w] for w in range(m.tendon_adr[t], m.tendon_adr[t] + m.tendon_num[t])]
    return np.concatenate([m.site_pos[sites].ravel(), m.site_bodyid[sites], m.actuator_lengthrange[actuator]])


def _cone(m):
    """The joint's cone: the fixed tendons' coefficients, ranges and margins."""
    cone = [t for t in range(m.ntendon) if m.wrap_type[m.tendon_adr[t]] == mujoco.mjtWrap.mjWRAP_JOINT]
    return np.concatenate([m.wrap_prm[m.tendon_adr[cone]], m.wrap_prm[m.tendon_adr[cone] + 1],
                           m.tendon_range[cone].ravel(), m.tendon_margin[cone]])


@pytest.mark.parametrize("fields", [{}, {"fibre.radius": 0.16, "muscle.force": 120.0}])
def test_each_member_is_the_union_with_the_fibres_it_lacks_forceless(fields):
    """A member's elements are its own actuators, in its ring order; on the union with its
    union.member they are the same fibres (sites, bodies, length ranges: the geometry fields move
    them alike) with the same F0, and every other fibre has F0 = 0; the rest of the model (links,
    joints, the cone's limits) is the member's."""
    u = load_body(UNION)
    assert u.n_elements == 28 and tuple(u.members) == MEMBERS
    for k, name in enumerate(MEMBERS):
        own = load_body(name)
        assert union.union_of(name) == UNION
        names = [mujoco.mj_id2name(u.mj_model, mujoco.mjtObj.mjOBJ_ACTUATOR, a) for a in u.actuator_ids]
        want = [mujoco.mj_id2name(own.mj_model, mujoco.mjtObj.mjOBJ_ACTUATOR, a) for a in own.actuator_ids]
        assert [names[i] for i in u.members[name]] == want
        mu = instance_models.instance_model(u, body_fields.check(u, fields | {"union.member": k}))
        mo = instance_models.instance_model(own, body_fields.check(own, fields))
        at = u.actuator_ids[u.members[name]]
        for a, b in zip(at, own.actuator_ids):
            np.testing.assert_array_equal(_fibre(mu, a), _fibre(mo, b))
        np.testing.assert_array_equal(mu.actuator_gainprm[at], mo.actuator_gainprm[own.actuator_ids])
        others = np.setdiff1d(u.actuator_ids, at)
        assert len(others) == 28 - own.n_elements and not np.any(mu.actuator_gainprm[others, 2])
        assert not np.any(mu.actuator_biasprm[others, 2])
        for field in ("body_mass", "body_inertia", "dof_damping", "jnt_stiffness", "jnt_range"):
            np.testing.assert_array_equal(getattr(mu, field), getattr(mo, field))
        np.testing.assert_array_equal(_cone(mu), _cone(mo))
    assert union.union_of("muscle_joint_obstacle") is None
    with pytest.raises(InputError, match="has 3 members"):
        body_fields.check(u, {"union.member": 3})
    with pytest.raises(InputError, match="no union body"):
        body_fields.check(load_body("muscle_joint"), {"union.member": 0})


def _member_setups(rule_sensor=(("A", "tension"), ("B", "length"))):
    """Each member under two loops, with a params list of one instance each (its own seed)."""
    setups, plists = [], []
    for i, name in enumerate(MEMBERS):
        body = load_body(name)
        for j, (rule, sensor) in enumerate(rule_sensor):
            setups.append(Setup(name, rule, sensor, STEPS))
            eps = 0.05 if sensor == "tension" else 0.1
            plists.append([make_params(1.7, eps, eps, body.gains[sensor], 10 * i + j, body.n_elements)])
    return setups, plists


def test_a_member_on_the_union_runs_as_on_its_own_body_in_float64():
    """MuJoCo C, float64, one instance at a time: a member's run on the union, its loop's member
    given by the merged setup, is its run on its own body (its elements' outputs and the global
    variable), to float64 rounding; on the union with all 28 fibres pulling the same instance moves
    otherwise (the member's field is what makes it the member)."""
    u = load_body(UNION)
    setups, plists = _member_setups()
    setup, loops = merged(setups, union=UNION)
    assert setup.model == UNION and len(setup.members) == len(setup.variants) == 6
    batch = [dataclasses.replace(p, loop=k) for k, plist in zip(loops, plists) for p in plist]
    got = simulate(u, setup, batch, "mujoco", nthread=2)
    for j, (own, (p,)) in enumerate(zip(setups, plists)):
        want = simulate(None, own, p, "reference")
        run = union.member_trace(u, own.model, unstack_trace(got, j))
        # two float64 programs (28 fibres against 12-24, batched against one at a time): within
        # the envelope that float64 rounding grows to over the run's own stretch, at every step
        envelope = rounding_envelope(load_body(own.model), own, p, FLOAT64_SEED)
        assert_within_envelope(run, want, envelope, min_horizon=STEPS)
    p = plists[0][0]
    all28 = simulate(u, Setup(UNION, "A", "tension", STEPS), dataclasses.replace(
        p, u0=union.spread(np.asarray(p.u0), u.members[MEMBERS[0]], 28, np)), "mujoco", nthread=2)
    assert np.abs(all28.xy - simulate(None, setups[0], p, "reference").xy).max() > 1e-3
    with pytest.raises(InputError, match="element states"):
        simulate(u, Setup(UNION, "A", "tension", 3, members=(MEMBERS[1],)), p, "mujoco")
    with pytest.raises(InputError, match="set from a union setup's loops"):
        simulate(u, Setup(UNION, "A", "tension", 3), dataclasses.replace(p, u0=np.zeros(28), body={"union.member": 0}),
                 "mujoco")
    with pytest.raises(InputError, match="names union.member"):
        simulate(u, Setup(UNION, "A", "tension", 3, members=(MEMBERS[0],)),
                 dataclasses.replace(p, body={"union.member": 2}), "mujoco")


def test_a_union_call_on_mjx_runs_each_member_within_its_rounding_envelope():
    """The three members' loops as one MJX batch (float32) on the union, against each member's run
    on its own body in MuJoCo C (float64), within the rounding envelope of each run."""
    u = load_body(UNION)
    setups, plists = _member_setups((("A", "tension"),))
    setup, loops = merged(setups, union=UNION)
    batch = [dataclasses.replace(p, loop=k) for k, plist in zip(loops, plists) for p in plist]
    got = simulate(u, setup, batch, "mjx")
    for j, (own, (p,)) in enumerate(zip(setups, plists)):
        body = load_body(own.model)
        want = simulate(body, own, p, "mujoco", nthread=2)
        assert_within_envelope(union.member_trace(u, own.model, unstack_trace(got, j)), want,
                               rounding_envelope(body, own, p, PRECISION_SEED), min_horizon=3)


def test_a_generation_unites_the_union_s_members_in_one_call():
    a, b = Setup("muscle_joint", "A", "tension", 5), Setup("muscle_joint_askew", "B", "length", 5)
    c = Setup("muscle_joint_obstacle", "B", "length", 3)
    d = Setup("muscle_joint_disproportionate", "A", "tension", 5)
    groups = {a: ["a1", "a2"], b: ["b1"], c: ["c1"], d: ["d1"]}
    calls = engine_calls(groups, merge=True, unite=True)
    assert [(s.model, s.members, members) for s, members in calls] == [
        (UNION, ("muscle_joint", "muscle_joint_disproportionate", "muscle_joint_askew"),
         [(0, ["a1", "a2"]), (2, ["b1"]), (1, ["d1"])]),
        ("muscle_joint_obstacle", (), [(0, ["c1"])])]
    assert len(engine_calls(groups, merge=True)) == 4
    alone = engine_calls({a: ["a1"], c: ["c1"]}, merge=True, unite=True)      # one member: its own body
    assert [s.model for s, _ in alone] == ["muscle_joint", "muscle_joint_obstacle"]


def test_a_united_generation_gets_the_verdicts_of_one_call_per_setup(monkeypatch):
    """evaluate with unite on a JAX backend, its calls handed to MuJoCo C: Fig. 10's claim (the
    disproportionate body against the muscle joint's baseline) and Fig. 9's (askew) as one call on
    the union, with a body field; the verdicts equal evaluate's on MuJoCo C, one call per setup."""
    from cmsweep.experiments import evaluate as ev
    from cmsweep.experiments.claims import CLAIMS
    calls = []

    def on_mujoco(body, setup, plist, backend, **_):
        calls.append(setup)
        return simulate(body, setup, plist, "mujoco", nthread=2)

    claims = [c for c in CLAIMS if c.key in ("fig10", "fig9_1.3")]
    assert len(claims) == 2
    cands = [{}, {"body.damping": 0.3}]
    want = ev.evaluate(claims, cands, [3], "mujoco", workers=1)
    monkeypatch.setattr(ev, "simulate", on_mujoco)
    got = ev.evaluate(claims, cands, [3], "mjx", workers=1, unite=True)
    assert [s.model for s in calls] == [UNION]
    assert [{k: (j.share, j.measured) for k, j in r.items()} for r in got] == \
        [{k: (j.share, j.measured) for k, j in r.items()} for r in want]


def test_a_union_whose_member_rings_are_not_subsequences_is_refused(tmp_path, monkeypatch):
    """A union description (here a researcher's own, in $CMSWEEP_BODIES, of a shipped member) lists
    its members' elements in their own ring orders, each a subsequence of its own; one that does
    not (here m1 before m0) or names no such body is a one-line BodyError at load."""
    from cmsweep.errors import BodyError
    from cmsweep.model.body import MJCF_DIR
    (tmp_path / "muscle_joint_union.xml").write_text((MJCF_DIR / "muscle_joint_union.xml").read_text())
    desc = (MJCF_DIR / "muscle_joint_union.toml").read_text()
    monkeypatch.setenv("CMSWEEP_BODIES", str(tmp_path))
    (tmp_path / "swapped_union.toml").write_text(desc.replace('["m0", "ma0", "m1",', '["m1", "ma0", "m0",').replace(
        'members = ["muscle_joint", "muscle_joint_askew", "muscle_joint_disproportionate"]', 'members = ["muscle_joint"]'))
    with pytest.raises(BodyError, match="muscle_joint's elements .* are not among this body's elements in their own order"):
        load_body("swapped_union")
    (tmp_path / "missing_union.toml").write_text(desc.replace('members = ["muscle_joint",', 'members = ["no_such_body",'))
    with pytest.raises(BodyError, match="member 'no_such_body' is not another body description"):
        load_body("missing_union")
