"""The batched MJX rollout: against a loop of single rollouts, against CPU MuJoCo, recompilation."""

import functools

import jax
import numpy as np
import pytest

from cmsweep.engine import reference as exact
from cmsweep.engine import mjx_physics as physics
from cmsweep.engine._mjx import mjx
from cmsweep.engine import simulate
from cmsweep.model.params import stack, unstack
from cmsweep.engine.mjx import make_rollout, rollout_one
from cmsweep.reports.verify import horizon, one_step_error
from conftest import preset_params
from divergence import assert_within_envelope, rounding_envelope


@pytest.fixture(scope="module")
def fig4_batch(body, fig4_setup):
    plist = [preset_params("fig4", s, body) for s in range(3)]
    run = make_rollout(body, fig4_setup)
    return plist, run, run(stack(plist))


@pytest.fixture(scope="module")
def fig4_envelopes(body, fig4_setup, fig4_batch):
    return [rounding_envelope(body, fig4_setup, p) for p in fig4_batch[0]]


def test_physics_step_matches_mujoco_c(body, rng):
    """21 MJX substeps from rest with random activations track mj_step to float32 precision."""
    m = body.mj_model
    d = exact.new_data(body)
    d.ctrl[:] = rng.uniform(0, 1, m.nu)
    mx, dx = mjx.put_model(m), mjx.put_data(m, d)
    step = jax.jit(physics.step)
    for _ in range(body.substeps):
        exact.mujoco.mj_step(m, d)
        dx = step(mx, dx)
    for f in ("qpos", "qvel", "act"):
        np.testing.assert_allclose(np.asarray(getattr(dx, f)), getattr(d, f), atol=1e-4)


def test_one_chaos_step_agrees_from_a_moving_state(body, fig4_setup):
    p = preset_params("fig4", 0, body)
    assert one_step_error(body, fig4_setup, p) < 1e-4


def test_batched_equals_loop_of_single_rollouts(body, fig4_setup, fig4_batch, fig4_envelopes):
    """vmapped and unbatched programs fuse float32 ops differently: last-bit differences that the
    chaos amplifies. They agree within what rounding can make of each run before its horizon."""
    plist, _, batch = fig4_batch
    single = jax.jit(functools.partial(rollout_one, body, fig4_setup, False))
    mx = mjx.put_model(body.mj_model)
    for k, p in enumerate(plist):
        one = jax.tree_util.tree_map(np.asarray, single(mx, unstack(stack([p]), 0)))
        assert_within_envelope(unstack(batch, k), one, fig4_envelopes[k])


def test_closed_loop_tracks_cpu_over_initial_horizon(body, fig4_setup, fig4_batch, fig4_envelopes):
    """MJX's float32 against MuJoCo C's float64, from the same u0: rounding again."""
    plist, _, batch = fig4_batch
    for k, p in enumerate(plist):
        cpu = simulate(body, fig4_setup, p, "reference")
        assert_within_envelope(unstack(batch, k), cpu, fig4_envelopes[k])


def test_second_call_compiles_nothing(body, fig4_setup, fig4_batch):
    plist, run, _ = fig4_batch
    from cmsweep.engine.executables import EXECUTABLES
    compiled, n_executables = run.compile_s, len(EXECUTABLES)
    new = [preset_params("fig4", s, body) for s in (7, 8, 9)]
    new = [type(p)(1.5, 0.1, 0.2, p.gains, p.u0) for p in new]
    out = run(stack(new))
    again = make_rollout(body, fig4_setup)(stack(new))       # a new Rollout shares the executable
    assert run.compile_s == compiled and len(EXECUTABLES) == n_executables
    # the sizes a setup has compiled, which a search pads its groups to (evaluate.padded_size)
    from cmsweep.engine import compiled_batches
    from cmsweep.experiments.evaluate import padded_size
    assert 3 in compiled_batches(body, fig4_setup, "mjx") and not compiled_batches(body, fig4_setup, "mujoco")
    assert padded_size(2, compiled_batches(body, fig4_setup, "mjx")) in compiled_batches(body, fig4_setup, "mjx")
    np.testing.assert_array_equal(again.xy, out.xy)
    assert np.isfinite(out.xy).all()
    # the call's device memory (XLA's memory analysis) holds at least its inputs and the trace
    trace_bytes = sum(np.asarray(x).nbytes for x in (out.xy, out.u_out, out.contact))
    assert run.memory_bytes >= trace_bytes


def test_diverging_instance_is_flagged_and_isolated(body, fig4_setup, fig4_batch):
    plist, run, batch = fig4_batch
    bad = type(plist[1])(plist[1].a, plist[1].eps1, plist[1].eps2, plist[1].gains, np.full(12, np.nan))
    out = run(stack([plist[0], bad, plist[2]]))
    assert list(out.diverged) == [False, True, False]
    np.testing.assert_array_equal(out.xy[[0, 2]], batch.xy[[0, 2]])
