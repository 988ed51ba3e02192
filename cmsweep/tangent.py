"""Ground-truth maximal Lyapunov exponent of the whole coupled system, by forward-mode autodiff.

The state of one instance is z = (qpos, qvel, act, u): the body's positions, velocities and
muscle activations and the elements' states. One chaos step is a map z -> F(z) (Tc/dt physics
substeps under the held command, sensor read, chaos update). A tangent vector v is pushed through
F with `jax.jvp` and renormalised every chaos step (Benettin's method); the exponent is the mean
of ln |J v| over chaos steps [skip, n_steps), in units of 1/chaos step like the time-series
estimate.

Non-smooth points, and what the derivative does there (JAX's convention, which is the one-sided
derivative of the branch taken):
- clip of the logistic argument (footnote 1), the tension clamp (footnote 3) and the control
  range [0, 1]: derivative 0 while saturated, i.e. a saturated element forgets perturbations, as
  the real map does;
- the joint-limit constraint switching on or off: the derivative of the active branch;
- the CG constraint solver's iterations are differentiated as run (forward mode through
  while_loop); the solver warm start is treated as a constant.
Away from these measure-zero switching sets the derivative is exact.
"""

import functools

import jax
import jax.numpy as jnp
import numpy as np

from .rollout import coupled_step, initial_data


def _state(d, u):
    return (d.qpos, d.qvel, d.act, u)


def _norm(v):
    return jnp.sqrt(sum(jnp.sum(x * x) for x in jax.tree_util.tree_leaves(v)))


def _random_unit(z, seed=0):
    leaves, tree = jax.tree_util.tree_flatten(z)
    keys = jax.random.split(jax.random.PRNGKey(seed), len(leaves))
    v = jax.tree_util.tree_unflatten(tree, [jax.random.normal(k, x.shape, jnp.float32) for k, x in zip(keys, leaves)])
    n = _norm(v)
    return jax.tree_util.tree_map(lambda x: x / n, v)


def benettin(chaos_map, aux0, z0, n_steps, skip, seed=0):
    """Maximal Lyapunov exponent of z -> chaos_map(aux, z) = (z', aux') by one tangent vector,
    pushed with jax.jvp and renormalised every step; mean ln growth over steps [skip, n_steps).
    aux carries what is not part of the state (solver warm start, flags). Returns (lambda, aux)."""

    def step(carry, _):
        aux, z, v = carry
        z1, v1, aux1 = jax.jvp(functools.partial(chaos_map, aux), (z,), (v,), has_aux=True)
        growth = _norm(v1)
        v1 = jax.tree_util.tree_map(lambda x: x / growth, v1)
        return (aux1, z1, v1), jnp.log(growth)

    (aux, _, _), logs = jax.lax.scan(step, (aux0, z0, _random_unit(z0, seed)), None, length=n_steps)
    return jnp.mean(logs[skip:]), aux


def tangent_exponent_one(body, setup, skip, mx, params):
    """(lambda_true, diverged) of one instance; jit/vmap over params at the caller."""
    d0 = initial_data(mx)
    u0 = jnp.asarray(params.u0, jnp.float32)

    def chaos_map(aux, z):
        d_prev, bad = aux
        qpos, qvel, act, u = z
        d = d_prev.replace(qpos=qpos, qvel=qvel, act=act)
        (d1, u1, bad1), _ = coupled_step(mx, body, setup, params, (d, u, bad))
        return _state(d1, u1), (d1, bad1)

    lam, (_, bad) = benettin(chaos_map, (d0, jnp.array(False)), _state(d0, u0), setup.n_steps, skip)
    return jnp.where(bad, jnp.nan, lam), bad


@functools.lru_cache(maxsize=None)
def _compiled(body, setup, skip):
    return jax.jit(jax.vmap(functools.partial(tangent_exponent_one, body, setup, skip), in_axes=(None, 0)))


def make_tangent_exponent(body, setup, skip=10):
    """A function batch_params -> (lambda_true (B,), diverged (B,)), compiled once per setup."""
    from ._mjx import mjx

    mx = mjx.put_model(body.mj_model)
    fn = _compiled(body, setup, skip)

    def run(batch):
        lam, bad = fn(mx, batch)
        return np.asarray(lam), np.asarray(bad)

    run.jitted = fn
    return run
