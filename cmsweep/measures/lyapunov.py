"""Lyapunov spectrum of a scalar time series by the Sano-Sawada / Eckmann method, following
TISEAN's `lyap_spec` (the estimator the paper used):

  1. rescale the series to [0, 1];
  2. delay-1 embedding of dimension m: X_t = (x_t, x_{t-1}, ..., x_{t-m+1});
  3. at every point t = m-1 .. T-2, the k nearest neighbours X_j (max-norm, j != t, j <= T-2 so
     that x_{j+1} exists);
  4. affine least-squares fit x_{j+1} ~ c0 + sum_i c_i x_{j-i} over those neighbours;
  5. Jacobian = companion matrix of (c_1..c_m) (first row c, ones on the subdiagonal);
  6. propagate m tangent vectors (random start, fixed seed), re-orthonormalise by Gram-Schmidt
     every step; exponent i = mean of ln(stretch_i) over the T - m steps.

Two implementations: `lyap_spec_np` (NumPy float64, one series, the reference) and
`lyap_spec_batch` (JAX, any number of series of equal length at once). A singular local fit
(typical of exactly periodic data, where TISEAN exits with code 19) is returned as a flag with
NaN exponents, never raised. Known behaviour on short series, documented in docs/measurements.md: with m
larger than needed a spurious exponent appears, and noise gives negative exponents, so
lambda_max <= 0 alone does not mean order.
"""

import functools

import jax
import jax.numpy as jnp
import numpy as np

from cmsweep.measures.batch import start_in_chunks

# A local fit is singular when the neighbours' centred embedding covariance has an eigenvalue
# below SINGULAR_RTOL times its mean eigenvalue (the neighbours span fewer than m dimensions).
SINGULAR_RTOL = 1e-6
TANGENT_SEED = 0x098342


class SeriesError(ValueError):
    """A series that cannot be analysed (too short for k neighbours, not finite)."""


def _check(n, m, k):
    if m < 1 or k < 1:
        raise SeriesError(f"m = {m} and k = {k} must be at least 1")
    if k > n - m - 1:  # candidates are t = m-1 .. n-2 minus the point itself
        raise SeriesError(f"series of {n} points is too short for k = {k} neighbours at m = {m}")


def initial_tangents(m):
    """m random unit vectors, orthonormalised (rows), from a fixed seed as lyap_spec does."""
    q, _ = np.linalg.qr(np.random.default_rng(TANGENT_SEED).uniform(0, 1, (m, m)).T)
    return q.T


def embed(x, m):
    """Rows X_t = (x_t, ..., x_{t-m+1}) for t = m-1 .. n-1, shape (n - m + 1, m)."""
    n = x.shape[-1]
    return jnp.stack([x[..., m - 1 - i: n - i] for i in range(m)], axis=-1) if isinstance(x, jax.Array) \
        else np.stack([x[..., m - 1 - i: n - i] for i in range(m)], axis=-1)


def _rescale_np(x):
    lo, hi = x.min(), x.max()
    return (x - lo) / (hi - lo) if hi > lo else np.zeros_like(x)


def _gram_schmidt_np(vectors):
    """Orthonormalise rows in order; returns (new rows, stretches)."""
    out = np.empty_like(vectors)
    stretch = np.empty(len(vectors))
    for i, v in enumerate(vectors):
        w = v - sum(np.dot(v, out[j]) * out[j] for j in range(i))
        stretch[i] = np.linalg.norm(w)
        out[i] = w / stretch[i]
    return out, stretch


def lyap_spec_np(x, m=2, k=30):
    """Reference: NumPy float64, one series. Returns (exponents sorted largest first, singular)."""
    x = np.asarray(x, dtype=np.float64)
    if not np.all(np.isfinite(x)):
        raise SeriesError("series has non-finite values")
    n = len(x)
    _check(n, m, k)
    x = _rescale_np(x)
    X = embed(x, m)                     # row r is the point t = r + m - 1
    cand = X[:-1]                       # points with a successor
    target = x[m:]                      # x_{t+1} for each candidate
    delta = initial_tangents(m)
    total = np.zeros(m)
    for r in range(len(cand)):
        d = np.abs(cand - cand[r]).max(axis=1)
        d[r] = np.inf
        nb = np.argsort(d, kind="stable")[:k]
        Xn, yn = cand[nb], target[nb]
        Xc = Xn - Xn.mean(axis=0)
        cov = Xc.T @ Xc / k
        eig = np.linalg.eigvalsh(cov)
        if eig[0] <= SINGULAR_RTOL * max(eig.mean(), 1e-300):
            return np.full(m, np.nan), True
        coef = np.linalg.solve(cov, Xc.T @ (yn - yn.mean()) / k)
        jac = np.zeros((m, m))
        jac[0] = coef
        jac[1:, :-1] = np.eye(m - 1)
        delta, stretch = _gram_schmidt_np(delta @ jac.T)
        total += np.log(stretch)
    return np.sort(total / len(cand))[::-1], False


def _gram_schmidt(vectors):
    """JAX Gram-Schmidt on rows of (m, m) (m is static and small)."""
    rows, stretches = [], []
    for i in range(vectors.shape[0]):
        w = vectors[i]
        for q in rows:
            w = w - jnp.dot(vectors[i], q) * q
        s = jnp.linalg.norm(w)
        rows.append(w / s)
        stretches.append(s)
    return jnp.stack(rows), jnp.stack(stretches)


# The local fits are millions of tiny (m x m) symmetric problems per batch. jnp.linalg's batched
# eigvalsh / solve call cuSolver on GPUs, which refused a batch of 8192 series x 297 fits
# ("gpusolverDnSsyevjBatched ... invalid value", H100, jax 0.11.2); written out for a static small
# m they are elementwise array arithmetic that runs on any backend and fuses into a few kernels.
JACOBI_SWEEPS = 6     # cyclic Jacobi converges quadratically; m = 2 is exact after one rotation


def small_eigvalsh(a):
    """Eigenvalues, ascending, of symmetric (..., m, m) with m static and small (cyclic Jacobi)."""
    m = a.shape[-1]
    A = [[a[..., i, j] for j in range(m)] for i in range(m)]
    for _ in range(JACOBI_SWEEPS if m > 2 else 1):
        for p in range(m):
            for q in range(p + 1, m):
                # rotation that zeroes A[p][q] (Golub & Van Loan, Algorithm 8.4.1)
                apq = A[p][q]
                nonzero = apq != 0
                tau = (A[q][q] - A[p][p]) / (2.0 * jnp.where(nonzero, apq, 1.0))
                t = jnp.sign(tau) / (jnp.abs(tau) + jnp.sqrt(1.0 + tau * tau))
                t = jnp.where(nonzero, jnp.where(tau == 0, 1.0, t), 0.0)
                c = 1.0 / jnp.sqrt(1.0 + t * t)
                s = t * c
                for r in range(m):                       # columns p, q
                    arp, arq = A[r][p], A[r][q]
                    A[r][p], A[r][q] = c * arp - s * arq, s * arp + c * arq
                for r in range(m):                       # rows p, q
                    apr, aqr = A[p][r], A[q][r]
                    A[p][r], A[q][r] = c * apr - s * aqr, s * apr + c * aqr
    return jnp.sort(jnp.stack([A[i][i] for i in range(m)], axis=-1), axis=-1)


def small_spd_solve(a, b):
    """x with a x = b for symmetric positive definite (..., m, m) a and (..., m) b, m static and
    small (Cholesky, written out)."""
    m = a.shape[-1]
    L = [[None] * m for _ in range(m)]
    for j in range(m):
        L[j][j] = jnp.sqrt(a[..., j, j] - sum(L[j][k] ** 2 for k in range(j)))
        for i in range(j + 1, m):
            L[i][j] = (a[..., i, j] - sum(L[i][k] * L[j][k] for k in range(j))) / L[j][j]
    y = []
    for i in range(m):                                   # L y = b
        y.append((b[..., i] - sum(L[i][k] * y[k] for k in range(i))) / L[i][i])
    x = [None] * m
    for i in reversed(range(m)):                         # L^T x = y
        x[i] = (y[i] - sum(L[k][i] * x[k] for k in range(i + 1, m))) / L[i][i]
    return jnp.stack(x, axis=-1)


def _one_series(x, m, k):
    x = jnp.asarray(x, jnp.float32)
    lo, hi = jnp.min(x), jnp.max(x)
    span = hi - lo
    x = jnp.where(span > 0, (x - lo) / jnp.where(span > 0, span, 1.0), 0.0)
    X = embed(x, m)
    cand, target = X[:-1], x[m:]
    n_c = cand.shape[0]
    d = jnp.max(jnp.abs(cand[:, None, :] - cand[None, :, :]), axis=-1)
    d = d.at[jnp.arange(n_c), jnp.arange(n_c)].set(jnp.inf)
    _, nb = jax.lax.top_k(-d, k)                          # (n_c, k) nearest, self excluded
    Xn, yn = cand[nb], target[nb]                         # (n_c, k, m), (n_c, k)
    Xc = Xn - Xn.mean(axis=1, keepdims=True)
    yc = yn - yn.mean(axis=1, keepdims=True)
    cov = jnp.einsum("tki,tkj->tij", Xc, Xc) / k
    eig = small_eigvalsh(cov)
    singular = jnp.any(eig[:, 0] <= SINGULAR_RTOL * jnp.maximum(eig.mean(axis=1), 1e-30))
    safe = cov + jnp.where(singular, 1.0, 0.0) * jnp.eye(m)   # keep the solve finite; result is masked
    coef = small_spd_solve(safe, jnp.einsum("tki,tk->ti", Xc, yc) / k)
    jac = jnp.zeros((n_c, m, m)).at[:, 0, :].set(coef)
    if m > 1:
        jac = jac.at[:, 1:, :-1].set(jnp.broadcast_to(jnp.eye(m - 1), (n_c, m - 1, m - 1)))

    def step(delta, j):
        delta, s = _gram_schmidt(delta @ j.T)
        return delta, jnp.log(s)

    _, logs = jax.lax.scan(step, jnp.asarray(initial_tangents(m), jnp.float32), jac)
    lam = jnp.sort(logs.mean(axis=0))[::-1]
    bad = singular | ~jnp.all(jnp.isfinite(x))
    return jnp.where(bad, jnp.nan, lam), bad


@functools.lru_cache(maxsize=None)
def _batched(m, k):
    batched = jax.vmap(functools.partial(_one_series, m=m, k=k))

    def run(series):
        with jax.default_matmul_precision("highest"):   # no TF32 in the local fits on GPUs
            return batched(series)

    return jax.jit(run)


# Series per compiled call: the neighbour search holds a (T, T) distance matrix per series, so
# 8192 series of 300 points take about 3 GB; larger batches go through in chunks of this size.
BATCH_CHUNK = 8192


def lyap_spec_batch(series, m=2, k=30, chunk=BATCH_CHUNK):
    """JAX, float32: series (B, T) -> (exponents (B, m) largest first, singular (B,) bool).
    A series that is singular or not finite gets NaN exponents and singular = True. Batches
    larger than `chunk` run chunk by chunk (the last padded, so one compiled shape serves all)."""
    return lyap_spec_start(series, m, k, chunk)()


def lyap_spec_start(series, m=2, k=30, chunk=BATCH_CHUNK):
    """lyap_spec_batch, dispatched: returns at once (JAX computes asynchronously, on a GPU while
    the host does other work) a function that waits for the result and returns it."""
    series = np.asarray(series, dtype=np.float32)
    _check(series.shape[-1], m, k)
    return start_in_chunks(_batched(m, k), series, min(chunk, len(series)))
