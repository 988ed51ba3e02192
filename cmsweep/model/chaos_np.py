"""NumPy float64 twin of `chaos`, written element by element on purpose: it is the independent
reference the JAX rules are tested against, and the chaos core of the exact CPU path."""

import numpy as np


def logistic(x, a):
    """f(x) = 1 - a x^2, argument clipped to [-1, 1] (footnote 1)."""
    x = np.minimum(np.maximum(np.asarray(x, dtype=np.float64), -1.0), 1.0)
    return 1.0 - a * x**2


def _neighbour_mean(v, i):
    n = len(v)
    return 0.5 * (v[(i + 1) % n] + v[(i - 1) % n])


def gcm_step(x, a, eps):
    fx = logistic(x, a)
    mean = sum(fx) / len(fx)
    return np.array([(1.0 - eps) * fx[i] + eps * mean for i in range(len(fx))])


def cml_step(x, a, eps):
    fx = logistic(x, a)
    return np.array([(1.0 - eps) * fx[i] + eps * _neighbour_mean(fx, i) for i in range(len(fx))])


def update(rule, u, s, a, eps1, eps2):
    """Type-A (4), Type-B (5), Type-C (6); see `chaos.update` for the time indexing."""
    u = np.asarray(u, dtype=np.float64)
    s = np.asarray(s, dtype=np.float64)
    n = len(s)
    s_mean = sum(s) / n
    out = np.empty(n)
    for i in range(n):
        coupling = eps1 * (s_mean - s[i]) + eps2 * (_neighbour_mean(s, i) - s[i])
        if rule == "A":
            arg = u[i] + coupling
        elif rule == "B":
            arg = s[i]
        elif rule == "C":
            arg = s[i] + coupling
        else:
            raise ValueError(f"unknown rule {rule!r}")
        out[i] = logistic(arg, a)
    return out
