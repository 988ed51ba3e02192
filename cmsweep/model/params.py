"""Per-instance parameters as an explicit pytree, and the static choices that select code.

`Params` holds everything that varies between instances of a batch (a, eps1, eps2, the gains, the
initial element states and the body's swept fields); `Setup` holds what is fixed for a compiled
rollout (body, rule, sensor kind, number of chaos steps, which reading the rules take). A batch is
a `Params` whose leaves have a leading axis.

One compiled rollout can also run instances of several loops on one body (`merged`): its Setup
lists the loops' (rule, sensor, reading) as `variants`, and each instance's `Params.loop` picks
its own. A JAX backend's time on a small batch is set by the number of physics steps run one after
another, not by the batch, so a search generation's claims on one body run as one batch.
"""

import dataclasses
import functools

import jax
import numpy as np

from cmsweep.errors import InputError
from cmsweep.model.chaos import RULES
from cmsweep.model.interface import GAIN_NAMES, Gains


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class Params:
    """One instance. body: the body's swept fields, name -> number (model.body_fields.FIELDS:
    {"damping": 0.2, "muscle.force": 90.0, "sensor.length.zero": 0.0, ...}); a field not named
    keeps the body's own value, and {} (the default) is the body as compiled. Instances of one
    call may name different fields and values:

        simulate(body, setup, [Params(a, e1, e2, gains, u0, body={"damping": 0.2}),
                               Params(a, e1, e2, gains, u0, body={"damping": 0.3, "mass_scale": 2.0})],
                 backend)

    runs each on its own model (engine.simulate builds one per distinct set of values, with the
    derived constants recomputed, and caches it). simulate takes the body dicts out before it
    stacks a batch, so `stack` sees only the numeric fields."""

    a: float
    eps1: float
    eps2: float
    gains: Gains
    u0: np.ndarray        # (N,) initial element states
    body: dict = dataclasses.field(default_factory=dict)
    loop: int = 0         # which of a merged Setup's variants this instance runs (0 otherwise)


@dataclasses.dataclass(frozen=True)
class Setup:
    model: str
    rule: str
    sensor: str
    n_steps: int
    tc: float | None = None     # None: the body description's Tc
    # which sensor reading rules A and C take: "same", the one rule B takes (s_n, read after the
    # body moved under the previous command), or "older", the one before it (s_{n-1}, as eqs (4)
    # and (6) write it; the first step, having no earlier reading, takes s_n)
    reading: str = "same"
    # a merged Setup (`merged`): the (rule, sensor, reading) of each loop it runs, its rule, sensor
    # and reading fields empty; () for a Setup of one loop
    variants: tuple = ()
    # a Setup on a union body (model.union): the member body each loop's instances are, one per
    # loop of `variants` (or the one loop of a Setup of one loop); () on any other body
    members: tuple = ()


READINGS = ("same", "older")


def variants(setup):
    """The (rule, sensor, reading) of each loop a Setup runs: its own, or a merged Setup's."""
    return setup.variants or ((setup.rule, setup.sensor, setup.reading),)


def sensor_kinds(setup):
    """The sensor kinds a Setup's loops read, each once."""
    return tuple(dict.fromkeys(kind for _, kind, _ in variants(setup)))


def merged(setups, union=None):
    """One Setup for instances of several Setups of one body, Tc and length (a Setup of one loop
    when they all share it), and the index of each given Setup's loop in it (Params.loop). With
    `union`, a union body's name (model.union), the setups may be of its member bodies: a loop is
    then a (rule, sensor, reading) of one member (Setup.members)."""
    setups = list(setups)
    base = {(union or s.model, s.n_steps, s.tc) for s in setups}
    if len(base) != 1:
        raise InputError(f"setups to merge differ in body, steps or Tc: {sorted(base, key=str)}")
    if any(s.variants or s.members for s in setups):
        raise InputError("a merged setup cannot be merged again")
    model, n_steps, tc = base.pop()
    if union is None:
        loops = tuple(sorted({v for s in setups for v in variants(s)}))
        if len(loops) == 1:
            return setups[0], [0] * len(setups)
        return Setup(model, "", "", n_steps, tc, "", variants=loops), [loops.index(variants(s)[0]) for s in setups]
    loops = tuple(sorted({variants(s)[0] + (s.model,) for s in setups}))
    index = [loops.index(variants(s)[0] + (s.model,)) for s in setups]
    members = tuple(loop[3] for loop in loops)
    if len(loops) == 1:
        return Setup(model, *loops[0][:2], n_steps, tc, loops[0][2], members=members), index
    return Setup(model, "", "", n_steps, tc, "", variants=tuple(loop[:3] for loop in loops), members=members), index


@functools.lru_cache(maxsize=4096)
def initial_u(seed, n):
    """Initial element states, uniform in (0, 1) (section 2.2), reproducible from the seed.
    Read-only and cached: a search generation's thousands of runs share a few ICs (one generator
    each cost 50 us)."""
    u = np.random.default_rng(seed).uniform(0.0, 1.0, n)
    u.flags.writeable = False
    return u


def check(setup, a, eps1, eps2):
    for rule, _, reading in variants(setup):
        if rule not in RULES:
            raise InputError(f"unknown rule {rule!r}; expected one of {', '.join(RULES)}")
        if reading not in READINGS:
            raise InputError(f"unknown reading {reading!r}; expected one of {', '.join(READINGS)}")
    if not 0.0 < a <= 2.0:
        raise InputError(f"a = {a} is outside (0, 2]")
    for name, e in (("eps1", eps1), ("eps2", eps2)):
        if not 0.0 <= e <= 1.0:
            raise InputError(f"{name} = {e} is outside [0, 1]")
    if setup.n_steps < 1:
        raise InputError(f"steps = {setup.n_steps} must be at least 1")


def make_params(a, eps1, eps2, gains, seed, n):
    return Params(float(a), float(eps1), float(eps2), gains, initial_u(seed, n))


def stack(params_list, dtype=np.float32):
    """Stack single-instance Params into a batch with canonical dtypes (so that every call with
    the same batch size hits the same compiled function). Their body dicts are left out (the
    batch has body = {}): simulate applies them to per-instance models."""
    params_list = [dataclasses.replace(p, body={}) if p.body else p for p in params_list]
    return jax.tree_util.tree_map(lambda *xs: np.stack([np.asarray(x, dtype) for x in xs]), *params_list)


def unstack(batch, i):
    return jax.tree_util.tree_map(lambda x: np.asarray(x)[i], batch)


def gains_with(gains, **overrides):
    unknown = set(overrides) - set(GAIN_NAMES)
    if unknown:
        raise InputError(f"unknown gain(s) {sorted(unknown)}; expected {GAIN_NAMES}")
    return dataclasses.replace(gains, **{k: float(v) for k, v in overrides.items() if v is not None})
