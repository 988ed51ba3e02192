import jax.numpy as jnp
import numpy as np
import pytest

from cmsweep.model import chaos
from cmsweep.model import chaos_np

N = 12


def test_logistic_values_and_clip():
    x = np.array([-2.0, -1.0, -0.5, 0.0, 0.5, 1.0, 3.0])
    got = np.asarray(chaos.logistic(jnp.asarray(x, jnp.float32), 1.6))
    want = 1.0 - 1.6 * np.clip(x, -1, 1) ** 2
    np.testing.assert_allclose(got, want, atol=1e-6)
    # the clip of footnote 1 keeps the map in [1 - a, 1] for any argument
    assert got.min() >= 1.0 - 1.6 - 1e-6 and got.max() <= 1.0


@pytest.mark.parametrize("rule", chaos.RULES)
def test_update_rules_match_numpy_twin(rule, rng):
    for _ in range(20):
        u = rng.uniform(-1, 1, N)
        s = rng.uniform(-3, 1, N)           # tension-sensor s spans [-3, 1]
        a, e1, e2 = rng.uniform(0.1, 2.0), rng.uniform(0, 1), rng.uniform(0, 1)
        got = np.asarray(chaos.update(rule, jnp.asarray(u, jnp.float32), jnp.asarray(s, jnp.float32), a, e1, e2))
        want = chaos_np.update(rule, u, s, a, e1, e2)
        np.testing.assert_allclose(got, want, atol=2e-5)


def test_rule_coupling_terms_by_hand():
    # element 0's ring neighbours are 1 and N-1 (wrapping)
    s = np.zeros(N)
    s[1], s[N - 1] = 0.4, -0.2
    u = np.full(N, 0.1)
    e1, e2, a = 0.25, 0.5, 1.0
    arg0 = 0.1 + e1 * (s.mean() - 0.0) + e2 * ((0.4 - 0.2) / 2 - 0.0)
    got = chaos_np.update("A", u, s, a, e1, e2)[0]
    assert got == pytest.approx(1.0 - arg0**2)
    got_jax = float(chaos.update("A", jnp.asarray(u), jnp.asarray(s), a, e1, e2)[0])
    assert got_jax == pytest.approx(1.0 - arg0**2, abs=1e-6)


def test_no_feedback_ignores_sensors(rng):
    u = rng.uniform(0, 1, N)
    s1, s2 = rng.uniform(-1, 1, N), rng.uniform(-1, 1, N)
    a = 1.6
    r1 = chaos_np.update("A", u, s1, a, 0.0, 0.0)
    r2 = chaos_np.update("A", u, s2, a, 0.0, 0.0)
    np.testing.assert_array_equal(r1, r2)
    np.testing.assert_allclose(r1, 1 - a * u**2)


def test_type_b_depends_only_on_own_sensor(rng):
    u1, u2 = rng.uniform(0, 1, N), rng.uniform(0, 1, N)
    s = rng.uniform(-1, 0, N)
    np.testing.assert_array_equal(chaos_np.update("B", u1, s, 1.6, 0.3, 0.3), chaos_np.update("B", u2, s, 1.6, 0.3, 0.3))
    np.testing.assert_allclose(chaos_np.update("B", u1, s, 1.6, 0.3, 0.3), 1 - 1.6 * s**2)


@pytest.mark.parametrize("name", ["gcm_step", "cml_step"])
def test_gcm_cml_match_numpy_twin(name, rng):
    x = rng.uniform(-1, 1, N)
    xj = jnp.asarray(x, jnp.float32)
    for _ in range(5):   # a few iterations: float32 vs float64 stay within tolerance this early
        x = getattr(chaos_np, name)(x, 1.8, 0.2)
        xj = getattr(chaos, name)(xj, 1.8, 0.2)
    np.testing.assert_allclose(np.asarray(xj), x, atol=5e-4)


def test_gcm_strong_coupling_synchronises(rng):
    # eps = 1: every element gets the mean field, so all are equal after one step
    x = chaos_np.gcm_step(rng.uniform(-1, 1, N), 2.0, 1.0)
    assert np.ptp(x) < 1e-12


def test_unknown_rule_raises():
    with pytest.raises(ValueError):
        chaos.update("D", jnp.zeros(3), jnp.zeros(3), 1.0, 0.0, 0.0)
