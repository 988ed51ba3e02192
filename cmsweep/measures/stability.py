"""Whether a behaviour can appear at all: fixed points and periodic orbits of the chaos-step map
(engine.step_map), their multipliers, and what the leading one means for motion.

A state z* with F^k(z*) = z* is found by Newton's method on G(z) = F^k(z) − z, the Jacobian of
F^k by central differences in float64 (a step per coordinate, scaled to it), all columns of all
instances one batch. The eigenvalues μ of that Jacobian are the multipliers: a small perturbation
along an eigenvector is multiplied by μ every k chaos steps. The fixed point is stable when every
|μ| < 1; where the leading multiplier (largest |μ|) leaves the unit circle the motion that grows
depends on where it leaves:
  real, negative  -> "swing": the perturbation flips sign every step (a period-doubling: the body
                     swings back and forth with twice the chaos period)
  complex         -> "rotation": it turns by arg μ per step (a Neimark-Sacker bifurcation: the
                     link circles)
  real, positive  -> "lean": it grows without flipping (a pitchfork: the body tips to one side and
                     stays)
and "none" while |μ| < 1 (nothing grows: the body rests, or the rhythm holds).
"""

import dataclasses

import numpy as np

MODES = ("swing", "rotation", "lean", "none")
# a multiplier is complex when its imaginary part exceeds this share of its modulus
COMPLEX_SHARE = 1e-6
# central-difference step per coordinate: RELATIVE_STEP * max(1, |z_i|)
RELATIVE_STEP = 1e-6
# late chaos steps of each run an orbit diagram shows (stability's figure, grid's orbit_diagram.png)
ORBIT_SAMPLES = 100


def jacobian(F, z, k=1, h=None):
    """Jacobians (n, dim, dim) of F^k at states z (n, dim) by central differences; F maps
    (blocks, n, dim) -> (blocks, n, dim). Returns (J, F^k(z))."""
    n, dim = z.shape
    h = RELATIVE_STEP * np.maximum(1.0, np.abs(z)) if h is None else h
    eye = np.eye(dim)
    plus = z[None] + (eye[:, None, :] * h[None])                 # (dim, n, dim): column j moved by h_j
    minus = z[None] - (eye[:, None, :] * h[None])
    out = F(np.concatenate([z[None], plus, minus]), k)
    fz, fp, fm = out[0], out[1: dim + 1], out[dim + 1:]
    J = ((fp - fm) / (2 * h.T[:, :, None])).transpose(1, 2, 0)    # J[i, :, j] = dF/dz_j
    return J, fz


@dataclasses.dataclass(frozen=True)
class FixedPoint:
    """A fixed point of F^k for each instance."""

    z: np.ndarray             # (n, dim) the state
    period: int               # k
    residual: np.ndarray      # (n,) max |F^k(z) - z|
    converged: np.ndarray     # (n,) bool
    jacobian: np.ndarray      # (n, dim, dim) of F^k at z
    iterations: int


# Newton's step is tried at these fractions at once (one batch) and the one with the smallest
# residual kept: far from a fixed point a full step can throw the body past its joint limits
STEP_FRACTIONS = (1.0, 0.5, 0.25, 0.1)


NEWTON_TOL = 1e-11      # relative residual max |F^k(z) - z| / max(1, max |z|) of a converged fixed point


def newton(F, z0, k=1, tol=NEWTON_TOL, max_iter=30, derivative=None):
    """Fixed points of F^k from z0 (n, dim): Newton with the central-difference Jacobian (or
    derivative(z, k) -> (n, dim, dim), another estimate of the same Jacobian: the residual is
    always F's) and a step cut back where the full one does not lower the residual
    (STEP_FRACTIONS); an instance that does not converge keeps its best state (converged False)."""
    if derivative is not None:
        def jacobian_at(z):
            return derivative(z, k), F(z[None], k)[0]
    else:
        def jacobian_at(z):
            return jacobian(F, z, k)
    z = np.array(z0, np.float64)
    n, dim = z.shape
    fractions = np.array(STEP_FRACTIONS)
    for it in range(1, max_iter + 1):
        J, fz = jacobian_at(z)
        g = fz - z
        res = _residual(g)
        done = res <= tol * np.maximum(1.0, np.abs(z).max(axis=1))
        if done.all() or it == max_iter:
            break
        step = np.zeros_like(z)
        for i in np.flatnonzero(~done & np.isfinite(res)):
            try:
                step[i] = np.linalg.solve(J[i] - np.eye(dim), -g[i])
            except np.linalg.LinAlgError:
                pass
        trials = z[None] + fractions[:, None, None] * step[None]            # (fractions, n, dim)
        tried = _residual(F(trials, k) - trials)                           # (fractions, n)
        best = np.argmin(tried, axis=0)
        better = tried[best, np.arange(n)] < res
        z = np.where((better & ~done)[:, None], trials[best, np.arange(n)], z)
        if not (better & ~done).any():          # no step lowers any residual: as good as it gets
            J, fz = jacobian_at(z)
            res = _residual(fz - z)
            break
    return FixedPoint(z, k, res, done, J, it)


def _residual(g):
    r = np.abs(g).max(axis=-1)
    return np.where(np.isfinite(r), r, np.inf)


@dataclasses.dataclass(frozen=True)
class Multipliers:
    values: np.ndarray        # (dim,) complex, largest |mu| first
    vectors: np.ndarray       # (dim, dim) complex, column j the eigenvector of values[j]


def multipliers(J):
    mu, v = np.linalg.eig(J)
    order = np.argsort(-np.abs(mu), kind="stable")
    return Multipliers(mu[order], v[:, order])


def mode_of(mu):
    """The kind of motion a multiplier mu gives once |mu| > 1 (module docstring); "none" inside
    the unit circle."""
    if abs(mu) <= 1.0:
        return "none"
    return kind_of(mu)


def kind_of(mu):
    """swing, rotation or lean by where mu sits, whatever its modulus."""
    if abs(mu.imag) > COMPLEX_SHARE * abs(mu):
        return "rotation"
    return "swing" if mu.real < 0 else "lean"


def period_of(states, max_period):
    """The period k (1..max_period) at which a late stretch of a run comes closest to repeating
    itself: states (steps, dim) with steps > max_period; the smallest k whose mean return
    distance is within 1.5 times the best. Returns (k, its relative return distance)."""
    states = np.asarray(states)
    scale = np.maximum(np.abs(states).max(axis=0), 1e-12)
    n = len(states) - max_period
    d = np.array([np.mean(np.abs((states[k: k + n] - states[:n]) / scale)) for k in range(1, max_period + 1)])
    k = int(np.flatnonzero(d <= 1.5 * d.min() + 1e-15)[0]) + 1
    return k, float(d[k - 1])
