"""Tangent-space (jvp + Benettin) exponents: analytic logistic value, and the embodied system."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from cmsweep import chaos
from cmsweep.params import Setup, stack
from cmsweep.tangent import benettin, make_tangent_exponent
from conftest import preset_params


def test_bare_logistic_map_gives_ln2_at_a2():
    def f(aux, z):
        return chaos.logistic(z, 2.0), aux

    lam, _ = jax.jit(lambda z: benettin(f, None, z, 3000, 100))(jnp.float32(0.3))
    # float32 orbit of the fully chaotic map: finite-time mean of ln|4x| over 2900 steps
    assert float(lam) == pytest.approx(np.log(2), abs=0.03)


def test_no_feedback_exponent_is_the_elements_logistic_exponent(body):
    """Without feedback the elements are independent logistic maps driving a damped body, so the
    system's exponent is the largest finite-time exponent among the elements' own orbits."""
    setup = Setup("muscle_joint", "A", "tension", 120)
    plist = [preset_params("fig3", s, body) for s in range(2)]
    lam, bad = make_tangent_exponent(body, setup, skip=10)(stack(plist))
    assert not bad.any()
    for p, got in zip(plist, lam):
        u, logs = np.asarray(p.u0, np.float64), []
        for _ in range(120):
            logs.append(np.log(np.abs(2 * p.a * u)))
            u = 1 - p.a * u**2
        want = np.max(np.mean(logs[10:], axis=0))
        assert got == pytest.approx(want, abs=0.05)
