"""Setup.reading: which sensor reading the update rules take. "same" (the default) is the code's
reading before the option existed (tests/test_regression.py holds it to the bit); "older" gives
rules A and C the previous chaos step's reading, eqs (4) and (6)'s s_{n-1}, on every backend."""

import dataclasses

import numpy as np

from cmsweep.model.trace import unstack_trace
from divergence import FLOAT64_SEED, PRECISION_SEED, assert_within_envelope, rounding_envelope
import pytest

from cmsweep.engine import simulate
from cmsweep.engine.loop import chaos_step, columns, no_reading
from cmsweep.engine.reference import ReferencePhysics
from cmsweep.errors import InputError
from cmsweep.config.presets import PRESETS
from cmsweep.model import chaos_np
from cmsweep.model.params import Setup

STEPS = 20


def _setup(name, reading, steps=STEPS):
    e = PRESETS[name]
    return Setup(e.model, e.rule, e.sensor, steps, reading=reading), [e.params(s, 12) for s in range(2)]


@pytest.mark.parametrize("name", ["fig4", "fig5", "fig6"])      # rules A, B, A
def test_older_changes_rules_a_and_c_only(body, name):
    same, plist = _setup(name, "same")
    older = dataclasses.replace(same, reading="older")
    a = simulate(body, same, plist, "mujoco", nthread=2)
    b = simulate(body, older, plist, "mujoco", nthread=2)
    default = simulate(body, dataclasses.replace(same, reading="same"), plist, "mujoco", nthread=2)
    np.testing.assert_array_equal(a.xy, default.xy)
    if same.rule == "B":
        np.testing.assert_array_equal(a.xy, b.xy)
    else:
        # the first update has no earlier reading and takes this step's: u_out of steps 0 and 1 agree
        np.testing.assert_array_equal(a.u_out[:, :2], b.u_out[:, :2])
        assert np.abs(a.u_out[:, 2:] - b.u_out[:, 2:]).max() > 1e-3


def test_rule_c_takes_the_older_reading(body):
    setup, plist = _setup("fig4", "older")
    setup = dataclasses.replace(setup, rule="C")
    a = simulate(body, setup, plist, "mujoco", nthread=2)
    b = simulate(body, dataclasses.replace(setup, reading="same"), plist, "mujoco", nthread=2)
    assert np.abs(a.u_out[:, 2:] - b.u_out[:, 2:]).max() > 1e-3


def test_older_is_eq_4_with_the_previous_reading(body):
    """Step by step on one instance: u_{n+1} = f(u_n + coupling(s_{n-1})), with s the readings the
    loop recorded."""
    setup, plist = _setup("fig4", "older")
    p = plist[0]
    phys = ReferencePhysics(body)
    state, u = phys.initial_state(1), np.asarray(p.u0)[None]
    s_prev, readings, us = no_reading(np, (1, 12)), [], [u]
    for _ in range(4):
        state, u, rec = chaos_step(phys, body, setup, columns([p]), state, u, s_prev)
        s_prev = rec.s
        readings.append(rec.s[0])
        us.append(u)
    for n in range(1, 4):
        want = chaos_np.update("A", us[n][0], readings[n - 1], p.a, p.eps1, p.eps2)
        np.testing.assert_allclose(us[n + 1][0], want, rtol=0, atol=1e-15)
    np.testing.assert_allclose(us[1][0], chaos_np.update("A", us[0][0], readings[0], p.a, p.eps1, p.eps2), atol=1e-15)


def test_backends_agree_on_the_older_reading(body):
    setup, plist = _setup("fig4", "older", 12)
    batch = simulate(body, setup, plist, "mujoco", tangent=True, nthread=2)
    ref = simulate(body, setup, plist, "reference", tangent=True)
    mjx = simulate(body, setup, plist, "mjx", tangent=True)
    for k, p in enumerate(plist):       # within what rounding can make of each run (tests/divergence.py)
        assert_within_envelope(unstack_trace(batch, k), unstack_trace(ref, k),
                               rounding_envelope(body, setup, p, seed=FLOAT64_SEED))
        assert_within_envelope(unstack_trace(mjx, k), unstack_trace(ref, k),
                               rounding_envelope(body, setup, p, seed=PRECISION_SEED))
    assert np.isfinite(batch.lyap_true).all() and np.abs(batch.lyap_true - ref.lyap_true).max() < 1e-3
    assert np.isfinite(mjx.lyap_true).all()
    same = simulate(body, dataclasses.replace(setup, reading="same"), plist, "mjx")
    assert np.abs(same.u_out[:, 2:] - mjx.u_out[:, 2:]).max() > 1e-3


def test_reading_is_a_grid_option_recorded_in_the_rows(tmp_path, capsys):
    import json

    import pandas as pd

    from cmsweep.cli import main
    out = tmp_path / "g"
    assert main(["grid", "--preset", "fig4", "--a", "1.55", "--eps", "0.3", "--reading", "older", "--ics", "1",
                 "--steps", "60", "--backend", "mujoco", "--quiet", "--no-traces", "--out", str(out)]) == 0
    assert json.loads((out / "run.json").read_text())["config"]["reading"] == "older"
    assert pd.read_parquet(out / "instances.parquet")["reading"].tolist() == ["older"]
    assert main(["grid", "--reading", "newest", "--out", str(tmp_path / "h")]) == 2
    assert "invalid choice: 'newest'" in capsys.readouterr().err


def test_an_unknown_reading_is_refused(body):
    setup, plist = _setup("fig4", "newest")
    with pytest.raises(InputError, match="unknown reading 'newest'"):
        simulate(body, setup, plist, "mujoco")
