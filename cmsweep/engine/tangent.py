"""Maximal Lyapunov exponents by forward-mode autodiff (Benettin's method).

A state z is mapped by one chaos step z -> F(z). A tangent vector v is pushed through F with
`jax.jvp` and renormalised every step; the exponent is the mean of ln |J v| over steps
[skip, n_steps), in units of 1/step. For the coupled system (`rollout`, tangent=True) z is
(qpos, qvel, act, u): the body's positions, velocities and muscle activations and the elements'
states, and the unit is 1/chaos step, as for the time-series estimate.

Non-smooth points, and what the derivative does there (JAX's convention: the derivative of the
branch taken):
- clip of the logistic argument (footnote 1), the tension clamp (footnote 3) and the control
  range [0, 1]: derivative 0 while saturated, i.e. a saturated element forgets perturbations, as
  the real map does;
- the joint-limit constraint switching on or off: the derivative of the active branch;
- the CG constraint solver's iterations are differentiated as run (forward mode through
  while_loop); the solver warm start is carried as a constant.
Away from these switching sets, which a trajectory crosses at isolated instants, the derivative
is exact.
"""

import functools

import jax
import jax.numpy as jnp


def tree_norm(v):
    return jnp.sqrt(sum(jnp.sum(x * x) for x in jax.tree_util.tree_leaves(v)))


def random_unit(z, seed=0):
    """A random unit tangent vector shaped like the state z (fixed seed: reproducible)."""
    leaves, tree = jax.tree_util.tree_flatten(z)
    keys = jax.random.split(jax.random.PRNGKey(seed), len(leaves))
    v = jax.tree_util.tree_unflatten(tree, [jax.random.normal(k, jnp.shape(x), jnp.float32)
                                            for k, x in zip(keys, leaves)])
    n = tree_norm(v)
    return jax.tree_util.tree_map(lambda x: x / n, v)


def benettin(chaos_map, aux0, z0, n_steps, skip, seed=0):
    """Maximal exponent of z -> chaos_map(aux, z) = (z', (aux', record)).

    aux carries what is not part of the state (solver warm start, flags); record is anything to
    keep per step. Returns (lambda, final aux, stacked records)."""

    def step(carry, _):
        aux, z, v = carry
        z1, v1, (aux1, record) = jax.jvp(functools.partial(chaos_map, aux), (z,), (v,), has_aux=True)
        growth = tree_norm(v1)
        v1 = jax.tree_util.tree_map(lambda x: x / growth, v1)
        return (aux1, z1, v1), (jnp.log(growth), record)

    (aux, _, _), (logs, records) = jax.lax.scan(step, (aux0, z0, random_unit(z0, seed)), None, length=n_steps)
    return jnp.mean(logs[skip:]), aux, records
