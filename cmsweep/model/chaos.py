"""Chaos elements in JAX: the logistic map (3), Kaneko's GCM (2) and CML (1), and the paper's
update rules Type-A (4), Type-B (5), Type-C (6).

Every function acts on the element axis (last axis); batching is done by vmap at the rollout
boundary, or by leading axes. `xp` is the array module: jax.numpy (default) or numpy, for the
vectorised float64 CPU batch path (`cpu_batch`). The element-by-element NumPy twin that the
tests check these against is `chaos_np`.
"""

import jax.numpy as jnp

RULES = ("A", "B", "C")


def logistic(x, a, xp=jnp):
    """f(x) = 1 - a x^2 with the argument clipped to [-1, 1] (footnote 1), so |f| <= 1 for a <= 2."""
    x = xp.clip(x, -1.0, 1.0)
    return 1.0 - a * x * x


def ring_mean(v, xp=jnp):
    """Mean of the two ring neighbours (i-1, i+1), indices wrapping."""
    return 0.5 * (xp.roll(v, 1, axis=-1) + xp.roll(v, -1, axis=-1))


def gcm_step(x, a, eps):
    """Globally coupled map (2): x_i <- (1 - eps) f(x_i) + eps mean_j f(x_j)."""
    fx = logistic(x, a)
    return (1.0 - eps) * fx + eps * jnp.mean(fx, axis=-1, keepdims=True)


def cml_step(x, a, eps):
    """Coupled map lattice (1): x_i <- (1 - eps) f(x_i) + eps/2 (f(x_{i-1}) + f(x_{i+1}))."""
    fx = logistic(x, a)
    return (1.0 - eps) * fx + eps * ring_mean(fx)


def sensor_coupling(s, eps1, eps2, xp=jnp):
    """eps1 (mean(s) - s_i) + eps2 ((s_{i+1} + s_{i-1})/2 - s_i): the GCM-like and CML-like terms of (4), (6)."""
    return eps1 * (xp.mean(s, axis=-1, keepdims=True) - s) + eps2 * (ring_mean(s, xp) - s)


def update(rule, u, s, a, eps1, eps2, xp=jnp):
    """One chaos update of all elements.

    rule: "A" u <- f(u + coupling(s))     (4)
          "B" u <- f(s)                   (5)
          "C" u <- f(s + coupling(s))     (6)
    s is the reading the rule takes: the closed loop (engine.loop.chaos_step) passes the latest
    one (after the body moved under the previous command) to every rule with Setup.reading =
    "same", so the paper's s_{n-1} in (4), (6) and s_n in (5) are the same array; with "older" it
    passes rules A and C the reading of the step before. Type-A with eps1 = eps2 = 0 is the "no
    sensor feedback" case: u <- f(u).
    """
    if rule == "A":
        arg = u + sensor_coupling(s, eps1, eps2, xp)
    elif rule == "B":
        arg = s
    elif rule == "C":
        arg = s + sensor_coupling(s, eps1, eps2, xp)
    else:
        raise ValueError(f"unknown rule {rule!r}; expected one of {', '.join(RULES)}")
    return logistic(arg, a, xp)
