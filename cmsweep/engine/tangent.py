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

`twin` estimates the same exponent without derivatives (for MuJoCo Warp, which has none): a
second trajectory FLOAT32_TWIN_DISTANCE away along the same fixed direction, renormalised back after every
step, the finite-difference form of Benettin's method that engine.loop runs on the NumPy backends.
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


# The twin's distance in float32: far above the rounding of states of order 1 (6e-8) and the
# contact solver's tolerance, far below the scale on which the chaos map bends (the NumPy
# backends' float64 twin uses 1e-8). Measured on the walking insect through MuJoCo Warp (8 ICs,
# 120 chaos steps; MuJoCo C's float64 twin: mean 0.555): 1e-5 gave 0.98 (the solver's float32
# residuals, not the dynamics, set the stretch), 1e-4 0.572, 1e-3 0.588.
FLOAT32_TWIN_DISTANCE = 1e-4
FLOOR = 1e-3          # the smallest stretch a float32 twin resolves at that distance (~6e-8 / 1e-4)


def twin(chaos_map, aux0, z0, n_steps, skip, seed=0, distance=FLOAT32_TWIN_DISTANCE, shared=None):
    """Maximal exponent of z -> chaos_map(aux, z) = (z', (aux', record)) from a twin trajectory
    (the module docstring), the same signature and return as `benettin`: (lambda, final aux of
    the main trajectory, its stacked records).

    Both trajectories take each step as one call of chaos_map, vmapped over the pair: a backend
    that launches its kernels per call (MuJoCo Warp) runs one launch of twice the worlds instead
    of two. shared(aux): a pytree of bools like aux, True for the leaves that are one for the
    whole call rather than one per trajectory (MuJoCo Warp's contact pool, its index tables);
    the pair sees the main trajectory's."""
    T = jax.tree_util
    v = random_unit(z0, seed)
    mask = T.tree_leaves(shared(aux0)) if shared else [False] * len(T.tree_leaves(aux0))
    pair = lambda a, b: T.tree_map(lambda x, y: jnp.stack([x, y]), a, b)

    def both_maps(aux, aux_t, z, z_t):
        leaves, tree = T.tree_flatten(aux)
        own = [jnp.stack([x, y]) for m, x, y in zip(mask, leaves, T.tree_leaves(aux_t)) if not m]

        def one(own_leaves, z):
            rest = iter(own_leaves)
            return chaos_map(T.tree_unflatten(tree, [x if m else next(rest) for m, x in zip(mask, leaves)]), z)

        zs, (auxs, records) = jax.vmap(one)(own, pair(z, z_t))
        # a leaf that comes back without the pair axis (MuJoCo Warp returns its empty per-world
        # fields so) is the same for both
        pick = lambda t, i: T.tree_map(lambda x: x[i], t)
        pick_aux = lambda i: T.tree_map(lambda x, ref: x[i] if x.shape == (2,) + ref.shape else x, auxs, aux)
        return pick(zs, 0), pick_aux(0), pick(records, 0), pick(zs, 1), pick_aux(1)

    def step(carry, _):
        aux, z, aux_t, z_t = carry
        z1, aux1, record, z1_t, aux1_t = both_maps(aux, aux_t, z, z_t)
        dz = jax.tree_util.tree_map(lambda a, b: b - a, z1, z1_t)
        dist = tree_norm(dz)
        # a twin that float32 rounds onto its trajectory (where the map contracts hard) starts
        # again along v; that step's stretch counts as the rounding floor
        merged = dist <= 0
        unit = jax.tree_util.tree_map(lambda d, w: jnp.where(merged, w, d / jnp.where(merged, 1.0, dist)), dz, v)
        z1_t = jax.tree_util.tree_map(lambda a, u: a + distance * u, z1, unit)
        stretch = jnp.where(merged, FLOOR, dist / distance)
        return (aux1, z1, aux1_t, z1_t), (jnp.log(stretch), record)

    z0_t = jax.tree_util.tree_map(lambda a, d: a + distance * d, z0, v)
    (aux, _, _, _), (logs, records) = jax.lax.scan(step, (aux0, z0, aux0, z0_t), None, length=n_steps)
    return jnp.mean(logs[skip:]), aux, records
