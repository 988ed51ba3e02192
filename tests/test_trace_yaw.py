"""Trace.yaw: the global body's heading about z per chaos step, read at the instant xy is, the same
on every backend; NaN from divergence; traces saved without it still load."""

import dataclasses
import math

import numpy as np

from divergence import PRECISION_SEED, assert_within_envelope, rounding_envelope
import pytest

from cmsweep.engine import simulate
from cmsweep.config.presets import PRESETS
from cmsweep.model.body import load_body
from cmsweep.model.params import Setup
from cmsweep.model.trace import Trace, stack_traces, unstack_trace

STEPS = 12


def _setup(preset, steps=STEPS):
    e = PRESETS[preset]
    body = load_body(e.model)
    return body, Setup(e.model, e.rule, e.sensor, steps), [e.params(s, body.n_elements) for s in range(2)]


@pytest.mark.parametrize("preset", ["fig4", "fig14"])        # the muscle joint's upper link, the insect's torso
def test_reference_yaw_is_the_heading_of_the_global_bodys_frame(preset):
    """Against an independent formula: atan2 of the rotation matrix's (1, 0), (0, 0) entries
    (ZYX yaw), at the last physics step of each chaos step, as xy is read."""
    body, setup, plist = _setup(preset)
    want = []

    def frame(data, k):
        if k == body.substeps - 1:
            r = data.xmat[body.global_body_id].reshape(3, 3)
            want.append(math.atan2(r[1, 0], r[0, 0]))

    trace = simulate(body, setup, plist[0], "reference", on_substep=frame)
    assert trace.yaw.shape == (STEPS,)
    np.testing.assert_allclose(trace.yaw, want, rtol=0, atol=1e-12)
    assert np.ptp(trace.yaw) > 1e-3                            # the body turns


@pytest.mark.parametrize("preset, atol", [("fig4", 1e-9), ("fig14", 1e-5)])
def test_the_batched_mujoco_backend_records_the_same_yaw(preset, atol):
    # the insect's contacts: the batch's cold-started solver agrees to its tolerance, amplified
    body, setup, plist = _setup(preset, 6 if preset == "fig14" else STEPS)
    ref = simulate(body, setup, plist, "reference")
    got = simulate(body, setup, plist, "mujoco")
    assert got.yaw.shape == ref.yaw.shape == (2, setup.n_steps)
    np.testing.assert_allclose(got.yaw, ref.yaw, rtol=0, atol=atol)


def test_mjx_records_the_same_yaw():
    """Fig. 5's swing (a rest multiplier of -2, not Fig. 4's -15.6, so float32 and float64 stay
    together for more than a few steps): the yaw MJX records is MuJoCo C's, within what rounding
    can make of the run."""
    body = load_body("muscle_joint")
    e = PRESETS["fig5"]
    setup = Setup(e.model, e.rule, e.sensor, 12)
    plist = [e.params(s, body.n_elements) for s in range(2)]
    got = simulate(body, setup, plist, "mjx")
    ref = simulate(body, setup, plist, "mujoco")
    assert got.yaw.shape == (2, setup.n_steps)
    for k, p in enumerate(plist):
        env = rounding_envelope(body, setup, p, seed=PRECISION_SEED)
        h = assert_within_envelope(unstack_trace(got, k), unstack_trace(ref, k), env)
        turn = np.angle(np.exp(1j * (got.yaw[k, :h] - ref.yaw[k, :h])))      # wrapped difference
        assert (np.abs(turn) <= env.xy[:h]).all()        # an angle of the state: its envelope as x, y's


@pytest.mark.parametrize("backend", ["reference", "mujoco"])
def test_yaw_is_nan_where_xy_is(backend):
    body, setup, plist = _setup("fig4")
    plist[0] = dataclasses.replace(plist[0], body={"gravity": 1e9})       # blows up at once
    t = simulate(body, setup, plist, backend)
    assert t.diverged.tolist() == [True, False]
    np.testing.assert_array_equal(np.isnan(t.yaw), np.isnan(t.xy[..., 0]))
    assert np.isnan(t.yaw[0]).all() and np.isfinite(t.yaw[1]).all()


def test_a_trace_saved_without_yaw_still_loads():
    n, T = 2, 5
    old = Trace(xy=np.zeros((n, T, 2)), u_out=np.zeros((n, T, 3)), contact=np.zeros((n, T), np.int32),
                diverged=np.zeros(n, bool), lyap_true=np.zeros(n))
    assert old.yaw is None
    again = stack_traces([unstack_trace(old, i) for i in range(n)])
    assert again.yaw is None and again.xy.shape == (n, T, 2)


@pytest.mark.parametrize("preset", ["fig14", "fig16"])       # the insect, the goal robot
def test_the_rows_of_mobile_bodies_hold_the_leg_measures_with_the_yaw(preset):
    from cmsweep.measures import legs, table
    body, setup, plist = _setup(preset, 60)
    trace = simulate(body, setup, plist, "mujoco")
    out = table.analyse(trace, body.tc, body)
    assert set(legs.COLUMNS) <= set(out) and list(out) == list(table.columns(body))
    bad = np.asarray(trace.diverged)
    want = legs.analyse_legs(trace.xy, trace.u_out, body.tc, legs.leg_azimuth(body), bad, yaw=trace.yaw)
    for k in legs.COLUMNS:
        np.testing.assert_array_equal(out[k], want[k], err_msg=k)
    if body.goal is not None:
        assert set(legs.GOAL_COLUMNS) <= set(out)
        heading = legs.analyse_heading(body.goal, trace.xy, body.tc)
        for k in legs.GOAL_COLUMNS:
            np.testing.assert_array_equal(out[k], heading[k], err_msg=k)
    # a trace saved before the yaw was recorded: the same columns, the torso frame taken as the world's
    old = table.analyse(dataclasses.replace(trace, yaw=None), body.tc, body)
    assert list(old) == list(out)
