"""Tangent-space (jvp + Benettin) exponents: analytic logistic value, and the embodied system."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from cmsweep.model import chaos
from cmsweep.engine import simulate
from cmsweep.model.params import Setup
from cmsweep.engine.tangent import benettin
from conftest import preset_params
from divergence import assert_within_envelope, rounding_envelope
from cmsweep.model.trace import unstack_trace


def test_bare_logistic_map_gives_ln2_at_a2():
    def f(aux, z):
        return chaos.logistic(z, 2.0), (aux, None)

    lam, _, _ = jax.jit(lambda z: benettin(f, None, z, 3000, 100))(jnp.float32(0.3))
    # float32 orbit of the fully chaotic map: finite-time mean of ln|4x| over 2900 steps
    assert float(lam) == pytest.approx(np.log(2), abs=0.03)


def test_no_feedback_exponent_is_the_elements_logistic_exponent(body):
    """Without feedback the elements are independent logistic maps driving a damped body, so the
    system's exponent is the largest finite-time exponent among the elements' own orbits."""
    setup = Setup("muscle_joint", "A", "tension", 120)
    plist = [preset_params("fig3", s, body) for s in range(2)]
    out = simulate(body, setup, plist, "mjx", tangent=True)
    lam, bad = out.lyap_true, out.diverged
    assert not bad.any()
    for p, got in zip(plist, lam):
        u, logs = np.asarray(p.u0, np.float64), []
        for _ in range(120):
            logs.append(np.log(np.abs(2 * p.a * u)))
            u = 1 - p.a * u**2
        want = np.max(np.mean(logs[10:], axis=0))
        assert got == pytest.approx(want, abs=0.05)
    # the same scan's trace equals the plain rollout's
    plain = simulate(body, setup, plist, "mjx")
    for k, p in enumerate(plist):
        assert_within_envelope(unstack_trace(out, k), unstack_trace(plain, k), rounding_envelope(body, setup, p))


def test_jvp_exponent_equals_the_exact_paths_twin_trajectory_estimate(body):
    """Two independent estimates of the same exponent: MJX's jvp tangent (float32) and MuJoCo C's
    twin trajectory 1e-8 away (float64). Fig. 4 seed 23 settles into order at once and stays on
    MuJoCo C's trajectory for all 120 steps, within what rounding can make of it (its envelope's
    horizon is the whole run; of seeds 2, 8, 14, 16 and 25, which also settle, 6-16 steps: they
    leave it in the chaotic start); Fig. 3 (chaotic) only statistically."""

    setup = Setup("muscle_joint", "A", "tension", 120)       # the compiled setup of the test above
    plist = [preset_params("fig4", 23, body), preset_params("fig3", 0, body)]
    out = simulate(body, setup, plist, "mjx", tangent=True)
    exact = [simulate(body, setup, p, "reference", tangent=True) for p in plist]
    assert_within_envelope(unstack_trace(out, 0), exact[0], rounding_envelope(body, setup, plist[0]), min_horizon=120)
    assert out.lyap_true[0] == pytest.approx(exact[0].lyap_true, abs=0.01) and out.lyap_true[0] < -0.5
    assert out.lyap_true[1] == pytest.approx(exact[1].lyap_true, abs=0.05) and exact[1].lyap_true > 0.3


def test_the_twin_trajectory_exponent_of_known_maps():
    """engine.tangent.twin (the warp backend's exponent, no derivatives) in float32: ln 2 for the
    logistic map at a = 2, 0.419 for the Henon map (a = 1.4, b = 0.3), as the jvp gives."""
    from cmsweep.engine.tangent import twin

    def logistic(aux, z):
        return chaos.logistic(z, 2.0), (aux, None)

    def henon(aux, z):
        x, y = z
        return (1 - 1.4 * x * x + y, 0.3 * x), (aux, None)

    for f, z0, want in ((logistic, jnp.float32(0.3), np.log(2)), (henon, (jnp.float32(0.1), jnp.float32(0.1)), 0.419)):
        lam_twin, _, _ = jax.jit(lambda z: twin(f, None, z, 3000, 100))(z0)
        lam_jvp, _, _ = jax.jit(lambda z: benettin(f, None, z, 3000, 100))(z0)
        assert float(lam_twin) == pytest.approx(want, abs=0.03)
        assert float(lam_twin) == pytest.approx(float(lam_jvp), abs=0.03)


def test_the_twins_stretch_per_step_averages_to_the_exponent(body):
    """Trace.stretch is each chaos step's log stretch of the twin separation: its mean from
    TANGENT_SKIP on is lyap_true, and a run without the twin has none."""
    from cmsweep.engine.loop import TANGENT_SKIP
    setup = Setup("muscle_joint", "A", "tension", 30)
    p = preset_params("fig4", 0, body)
    out = simulate(body, setup, p, "reference", tangent=True)
    assert out.stretch.shape == (30,)
    assert np.mean(out.stretch[TANGENT_SKIP:]) == pytest.approx(out.lyap_true, abs=1e-12)
    assert simulate(body, setup, p, "reference").stretch is None
