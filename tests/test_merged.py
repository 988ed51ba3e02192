"""Merged setups (model.params.merged): instances of several loops (rule, sensor, reading) on one
body in one batch, each running its own loop (Params.loop), as a search generation's claims run on
the JAX backends (experiments.evaluate.engine_calls)."""

import dataclasses

import numpy as np
import pytest

from divergence import PRECISION_SEED, assert_within_envelope, rounding_envelope

from cmsweep.config.presets import PRESETS
from cmsweep.engine import simulate
from cmsweep.errors import InputError
from cmsweep.experiments.evaluate import engine_calls
from cmsweep.model.params import Setup, merged, variants
from cmsweep.model.trace import unstack_trace

STEPS = 12
# three loops that differ in rule, sensor and reading: Fig. 4's (A, tension; its eps lowered from
# 0.3, where the loop stretches a difference about 15-fold a step, so that float32 and float64
# stay comparable for several steps), Fig. 5's (B, length) and Fig. 6's rule A on the length
# sensor with the older reading
LOOPS = (("fig4", "same", 0.05), ("fig5", "same", None), ("fig6", "older", None))


def _loops(body):
    setups, plists = [], []
    for name, reading, eps in LOOPS:
        e = PRESETS[name] if eps is None else dataclasses.replace(PRESETS[name], eps1=eps, eps2=eps)
        setups.append(Setup(e.model, e.rule, e.sensor, STEPS, reading=reading))
        # the second instance moves the length sensor's zero: its norm differs from the body's
        plists.append([e.params(0, body.n_elements),
                       dataclasses.replace(e.params(1, body.n_elements), body={"sensor.length.zero": 0.5})])
    return setups, plists


def test_merged_lists_each_loop_once_and_numbers_the_setups():
    a = Setup("muscle_joint", "A", "tension", 5)
    b = Setup("muscle_joint", "B", "length", 5)
    setup, loops = merged([a, b, a])
    assert setup.variants == (("A", "tension", "same"), ("B", "length", "same"))
    assert loops == [0, 1, 0] and setup.rule == setup.sensor == ""
    assert variants(a) == (("A", "tension", "same"),)
    assert merged([a, a]) == (a, [0, 0])                       # one loop: the setup itself
    with pytest.raises(InputError, match="differ in body, steps or Tc"):
        merged([a, dataclasses.replace(b, n_steps=6)])
    with pytest.raises(InputError, match="exponent runs one loop at a time"):
        simulate(None, setup, [dataclasses.replace(PRESETS["fig4"].params(0, 12), loop=1)], "mujoco", tangent=True)


def test_a_merged_batch_on_a_numpy_backend_is_each_loop_run_apart(body):
    setups, plists = _loops(body)
    setup, loops = merged(setups)
    batch = [dataclasses.replace(p, loop=k) for k, plist in zip(loops, plists) for p in plist][::-1]
    got = simulate(body, setup, batch, "mujoco", nthread=2)
    for j, p in enumerate(batch):
        own = setups[loops.index(p.loop)]
        want = simulate(body, own, dataclasses.replace(p, loop=0), "mujoco", nthread=2)
        np.testing.assert_array_equal(unstack_trace(got, j).u_out, want.u_out)
        np.testing.assert_array_equal(unstack_trace(got, j).xy, want.xy)


def test_a_merged_batch_on_mjx_runs_each_instance_on_its_own_loop(body):
    """MJX (float32) against MuJoCo C (float64) running each loop apart, within the rounding
    envelope of each run; the same instance told to run another loop leaves it."""
    setups, plists = _loops(body)
    setup, loops = merged(setups)
    batch = [dataclasses.replace(p, loop=k) for k, plist in zip(loops, plists) for p in plist]
    wrong = [dataclasses.replace(p, loop=(p.loop + 1) % len(loops)) for p in batch[:1]]
    got = simulate(body, setup, batch + wrong, "mjx")
    for j, p in enumerate(batch):
        own = setups[loops.index(p.loop)]
        p0 = dataclasses.replace(p, loop=0)
        want = simulate(body, own, p0, "mujoco", nthread=2)
        assert_within_envelope(unstack_trace(got, j), want, rounding_envelope(body, own, p0, PRECISION_SEED),
                               min_horizon=3)
    off = np.abs(unstack_trace(got, len(batch)).u_out - unstack_trace(got, 0).u_out)[1:].max()
    assert off > 0.05, "the loop index changed nothing"


def test_a_generation_calls_the_engine_once_per_body_on_jax():
    a, b = Setup("muscle_joint", "A", "tension", 5), Setup("muscle_joint", "B", "length", 5)
    c = Setup("muscle_joint_obstacle", "B", "length", 3)
    groups = {a: ["a1", "a2"], b: ["b1"], c: ["c1"]}
    calls = engine_calls(groups, merge=True)
    assert [(s.model, s.variants, members) for s, members in calls] == [
        ("muscle_joint", (("A", "tension", "same"), ("B", "length", "same")), [(0, ["a1", "a2"]), (1, ["b1"])]),
        ("muscle_joint_obstacle", (), [(0, ["c1"])])]
    assert engine_calls(groups, merge=False) == [(a, [(0, ["a1", "a2"])]), (b, [(0, ["b1"])]), (c, [(0, ["c1"])])]


def test_a_generation_judged_in_merged_calls_gets_the_verdicts_of_one_call_per_setup(monkeypatch):
    """evaluate on a JAX backend merges each body's setup groups, builds the instance models and
    judges the claims in worker processes beside the calls; with the engine's calls handed to
    MuJoCo C (which runs a merged setup's loops apart) every run must come back to its own claim
    and candidate: the verdicts equal those of evaluate on MuJoCo C, one call per setup."""
    from cmsweep.experiments import evaluate as ev
    from cmsweep.experiments.claims import CLAIMS
    calls = []

    def on_mujoco(body, setup, plist, backend, **_):
        calls.append(setup)
        return simulate(body, setup, plist, "mujoco", nthread=2)

    claims = [c for c in CLAIMS if c.key in ("fig4", "fig5", "fig6")]
    cands = [{"reading": "older", "fig6.rule": "A"}, {"reading": "same", "body.damping": 0.3, "fig6.rule": "A"}]
    want = ev.evaluate(claims, cands, [3, 4], "mujoco", workers=1)
    monkeypatch.setattr(ev, "simulate", on_mujoco)
    got = ev.evaluate(claims, cands, [3, 4], "mjx", workers=2)     # models built and runs judged in 2 workers
    assert len(calls) == 1 and len(calls[0].variants) == 5      # A on either sensor under either reading, and B
    assert [{k: (j.share, j.measured) for k, j in r.items()} for r in got] == \
        [{k: (j.share, j.measured) for k, j in r.items()} for r in want]


def test_a_call_whose_loops_a_compiled_setup_holds_runs_on_that_setup():
    """A generation whose candidates leave a loop out runs on the program of a setup that holds its
    loops (no new compile), its groups' loops renumbered; with its own setup compiled, or none that
    holds its loops at its length, it keeps its own."""
    from cmsweep.experiments.evaluate import loops_of, onto_compiled
    a, b = Setup("muscle_joint", "A", "tension", 5), Setup("muscle_joint", "B", "length", 5)
    c = Setup("muscle_joint", "A", "length", 5, reading="older")
    big, _ = merged([a, b, c])
    call = engine_calls({b: ["b1"], a: ["a1"]}, merge=True)[0]
    setup, members = onto_compiled(call, [big])
    assert setup == big
    assert sorted((loops_of(big)[loop][0], items) for loop, items in members) == \
        [(variants(a)[0], ["a1"]), (variants(b)[0], ["b1"])]
    assert onto_compiled(call, []) == call
    assert onto_compiled(call, [call[0], big]) == call
    assert onto_compiled(call, [dataclasses.replace(big, n_steps=6)]) == call
    one = engine_calls({b: ["b1"]}, merge=True)[0]                  # a setup of one loop moves too
    assert onto_compiled(one, [big])[0] == big


def test_a_generation_on_a_compiled_setup_gets_the_verdicts_of_one_call_per_setup(monkeypatch):
    """evaluate on a JAX backend with a compiled setup of more loops than its candidates take (the
    calls handed to MuJoCo C): the call runs on that setup and every run comes back to its claim."""
    from cmsweep.experiments import evaluate as ev
    from cmsweep.experiments.claims import CLAIMS
    claims = [c for c in CLAIMS if c.key in ("fig4", "fig5")]
    cands = [{"reading": "same"}, {"reading": "same", "body.damping": 0.3}]
    want = ev.evaluate(claims, cands, [3], "mujoco", workers=1)
    extra = Setup("muscle_joint", "A", "length", 310, reading="older")
    calls = []

    def on_mujoco(body, setup, plist, backend, **_):
        calls.append(setup)
        return simulate(body, setup, plist, "mujoco", nthread=2)

    own = ev.engine_calls({ev.run_setup(ev.configure(c, {}).setup): [] for c in claims}, merge=True)[0][0]
    big, _ = merged([Setup(own.model, rule, sensor, own.n_steps, own.tc, reading)
                      for rule, sensor, reading in own.variants] + [extra])
    monkeypatch.setattr(ev, "simulate", on_mujoco)
    monkeypatch.setattr(ev, "compiled_setups", lambda body, backend: [big])
    got = ev.evaluate(claims, cands, [3], "mjx", workers=1)
    assert calls == [big] and len(big.variants) == 3
    assert [{k: (j.share, j.measured) for k, j in r.items()} for r in got] == \
        [{k: (j.share, j.measured) for k, j in r.items()} for r in want]
