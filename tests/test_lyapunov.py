"""The TISEAN-style estimator: NumPy reference vs batched JAX, and known exponents on 300 points."""

import numpy as np
import pytest

from cmsweep.measures.lyapunov import SeriesError, lyap_spec_batch, lyap_spec_np
from conftest import henon_series, logistic_series

# Largest exponents of x -> 1 - a x^2 (long orbits; shared/REFERENCE.md)
LOGISTIC = {1.5: 0.241, 1.6: 0.370, 1.7: 0.435, 1.9: 0.549, 2.0: np.log(2)}


@pytest.fixture(scope="module")
def series():
    rng = np.random.default_rng(0)
    s = {f"logistic {a}": logistic_series(a) for a in LOGISTIC}
    s["henon"] = henon_series()
    s["sine"] = np.sin(2 * np.pi * np.arange(300) / 17.3)
    s["noise"] = rng.normal(size=300)
    return s


def test_logistic_exponents_at_m1(series):
    names = [f"logistic {a}" for a in LOGISTIC]
    lam, singular = lyap_spec_batch(np.stack([series[n] for n in names]), m=1, k=30)
    assert not singular.any()
    for (a, want), got in zip(LOGISTIC.items(), lam[:, 0]):
        ref, _ = lyap_spec_np(series[f"logistic {a}"], m=1, k=30)
        assert got == pytest.approx(ref[0], abs=2e-3)          # JAX float32 vs NumPy float64
        assert got == pytest.approx(want, abs=0.04)            # vs the long-orbit exponent


def test_henon_spectrum_at_m2(series):
    lam, singular = lyap_spec_np(series["henon"], m=2, k=30)
    assert not singular
    assert lam[0] == pytest.approx(0.420, abs=0.06) and lam[1] == pytest.approx(-1.624, abs=0.25)
    jl, js = lyap_spec_batch(series["henon"][None], m=2, k=30)
    np.testing.assert_allclose(jl[0], lam, atol=5e-3)


def test_periodic_near_zero_and_noise_negative(series):
    sine, _ = lyap_spec_np(series["sine"], m=2, k=30)
    assert abs(sine[0]) < 0.02
    noise, _ = lyap_spec_np(series["noise"], m=2, k=30)
    assert noise[0] < 0          # noise looks "ordered" to this measure: documented, not hidden


def test_over_embedding_gives_spurious_exponent(series):
    """A 1-D map embedded at m = 2 on 300 points: the largest exponent comes out near 2 lambda."""
    lam, _ = lyap_spec_np(series["logistic 2.0"], m=2, k=30)
    assert lam[0] == pytest.approx(2 * np.log(2), abs=0.15)


def test_exactly_periodic_is_a_singular_flag_not_a_crash():
    period2 = np.tile([0.1, -0.1], 150)
    lam, singular = lyap_spec_np(period2)
    assert singular and np.isnan(lam).all()
    jl, js = lyap_spec_batch(np.stack([period2, henon_series()]))
    assert list(js) == [True, False] and np.isnan(jl[0]).all() and np.isfinite(jl[1]).all()


def test_too_short_series_is_an_error():
    with pytest.raises(SeriesError):
        lyap_spec_np(np.arange(20.0), m=2, k=30)


@pytest.mark.parametrize("m", [1, 2, 3, 4])
def test_small_linear_algebra_equals_numpy_float64(m):
    """The written-out eigvalsh and SPD solve of the local fits (no cuSolver) against NumPy, on
    neighbour covariances like the estimator's, including rank-deficient ones (singular flag)."""
    import jax.numpy as jnp

    from cmsweep.measures.lyapunov import SINGULAR_RTOL, small_eigvalsh, small_spd_solve

    rng = np.random.default_rng(m)
    X = rng.uniform(0, 1, (200, 30, m))
    if m > 1:
        X[:20, :, -1] = X[:20, :, 0]                 # neighbours spanning m - 1 dimensions
    cov = np.einsum("tki,tkj->tij", X - X.mean(1, keepdims=True), X - X.mean(1, keepdims=True)) / 30
    eig = np.asarray(small_eigvalsh(jnp.asarray(cov, jnp.float32)))
    ref = np.linalg.eigvalsh(cov)
    np.testing.assert_allclose(eig, ref, atol=2e-6 * ref.max())
    singular = eig[:, 0] <= SINGULAR_RTOL * eig.mean(axis=1)
    assert list(singular) == [m > 1] * 20 + [False] * 180
    b = rng.normal(size=(180, m))
    x = np.asarray(small_spd_solve(jnp.asarray(cov[20:], jnp.float32), jnp.asarray(b, jnp.float32)))
    np.testing.assert_allclose(x, np.linalg.solve(cov[20:], b[..., None])[..., 0], rtol=1e-3, atol=1e-4)


def test_chunked_batch_equals_one_call(series):
    """A batch larger than the chunk goes through in padded chunks with the same results."""
    x = np.stack([series[n] for n in ("henon", "logistic 1.7", "sine", "noise", "logistic 2.0")])
    whole = lyap_spec_batch(x)
    chunked = lyap_spec_batch(x, chunk=2)
    np.testing.assert_array_equal(whole[1], chunked[1])
    np.testing.assert_allclose(whole[0], chunked[0], rtol=1e-6, atol=1e-7)
