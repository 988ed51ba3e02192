"""Judging claims for many candidate settings at once: the work of `reproduce` (one candidate, the
committed body) and of `search` (a generation of candidates).

A candidate is a dict of free choices (experiments.space's keys):
  "body.NAME"     a swept body or interface quantity (model.body_fields), applied to every body a
                  claim runs on (the variants askew, disproportionate and obstacle are the base
                  body plus their own changes, so a body quantity changes all of them alike);
                  body.goal.NAME (the goal robot's weight and locks) only to goal-directed bodies
  "reading"       the update rule's reading of the sensor (Setup.reading: "same" or "older")
  "tc"            the chaos period Tc (s), taken to the nearest whole number of physics steps
  "CLAIM.rule", "CLAIM.eps", "CLAIM.a"   a setting of one claim only (Fig. 6's rule and eps, say)
The empty candidate is the committed model as the presets and claims give it. A claim under a
candidate is stated as options of the one resolver (claim_settings -> config.spec.resolve), so its
runs are built as a sweep's are, with the same epsilon convention ("CLAIM.eps" is eps1 = eps2).

All runs of a generation that share a static setup (body, rule, sensor, steps, and the reading
where the rule takes it: run_setup) form one group, whichever claims and candidates they belong
to. On MuJoCo C each group is one call of the engine; on mjx and warp every group of one body, Tc
and length goes in one call of their merged Setup (engine_calls), so that a muscle-joint
generation is one call per body, and on an accelerator the bodies of a union body (model.union:
the muscle joint, askew and disproportionate) one call on it; each call padded (padded_size) to a
size the search compiles once (a float32 run can depend on its batch's shape: there a
candidate's shares are not independent of the others'). The predicates then judge each
candidate apart, in worker processes for a large generation.
"""

import concurrent.futures
import contextlib
import dataclasses

import numpy as np

from cmsweep import processes
from cmsweep.config.spec import resolve
from cmsweep.engine import BACKEND_TABLE, JAX_BACKENDS, compiled_batches, compiled_setups, resolve_backend, simulate
from cmsweep.engine.loop import OLDER_RULES
from cmsweep.errors import InputError
from cmsweep.model import body_fields, union
from cmsweep.model.body import load_body
from cmsweep.model.params import merged, variants
from cmsweep.model.trace import unstack_trace

CLAIM_SETTINGS = ("rule", "eps", "a")


def split_key(key):
    """A candidate key -> (scope, name): ("body", "damping"), ("", "reading"), ("fig6", "rule")."""
    if key.startswith("body."):
        return "body", key[len("body."):]
    scope, dot, name = key.rpartition(".")
    return (scope, name) if dot else ("", key)


def claim_settings(claim, candidate, model=None):
    """`claim` under `candidate` as options of the one resolver (config.spec.resolve): its preset,
    body (model: its baseline's instead), a, eps, rule and chaos steps with the candidate's own
    keys for this claim, the reading, Tc and the body fields; the goal robot's parts only on a
    goal-directed body."""
    e = claim.experiment(model)
    own = {name: v for k, v in candidate.items() for scope, name in [split_key(k)] if scope == claim.key}
    options = {"preset": claim.preset, "model": e.model, "rule": str(own.get("rule", e.rule)),
               "a": float(own.get("a", e.a)), "steps": claim.steps, "reading": str(candidate.get("reading", "same"))}
    if "eps" in own or e.eps1 == e.eps2:
        options["eps"] = float(own.get("eps", e.eps1))
    else:
        options["eps1"], options["eps2"] = e.eps1, e.eps2
    if "tc" in candidate:               # Tc must be whole physics steps (model.body.load_body) ...
        body = load_body(e.model)
        dt = body.mj_model.opt.timestep
        options["tc"] = round(max(1, round(float(candidate["tc"]) / dt)) * dt, 12)
        options["steps"] = max(1, round(claim.steps * body.tc / options["tc"]))   # ... the claim keeps its seconds
    goal = load_body(e.model).goal is not None
    options |= {k: v for k, v in candidate.items()
                if k.startswith("body.") and (goal or not k.startswith("body.goal."))}
    return options


def configure(claim, candidate, model=None):
    """The Sweep (one cell) of `claim` under `candidate`: resolve of claim_settings. Its setup
    groups the runs; its instances(n_elements, seeds) are the runs."""
    return resolve({}, claim_settings(claim, candidate, model), default_preset=claim.preset)


def run_setup(setup):
    """The setup a claim's runs are batched under: rule B reads this step's sensor whatever the
    reading (the reading applies to rules A and C, engine.loop.OLDER_RULES), so its runs under
    either reading are one batch and one compiled program (without the tangent, which evaluate
    does not ask for, the runs are the same)."""
    return setup if setup.rule in OLDER_RULES else dataclasses.replace(setup, reading="same")


def engine_calls(groups, merge, unite=False):
    """A generation's calls of the engine: [(setup, [(loop, items), ...])], each setup group on its
    own (loop 0), or with `merge` (the JAX backends, where a small batch's time is the physics
    steps run one after another, not its size) every group of one body, Tc and length in one call
    of their merged Setup (model.params.merged), each group's runs taking its loop: a muscle-joint
    generation is then 4 calls, one per body, where it is 9 setups. With `unite` as well, the
    bodies of one union body (model.union) share a call on it where more than one of them runs:
    the muscle joint's three 310-step bodies one call, the obstacle's runs (80 steps) another."""
    if not merge:
        return [(setup, [(0, items)]) for setup, items in groups.items()]
    by_body = {}
    for setup, items in groups.items():
        model = (union.union_of(setup.model) or setup.model) if unite else setup.model
        by_body.setdefault((model, setup.n_steps, setup.tc), []).append((setup, items))
    calls = []
    for (model, _, _), members in by_body.items():
        united = len({s.model for s, _ in members}) > 1      # one member's runs are faster on its own body
        setup, loops = merged([s for s, _ in members], union=model if united else None)
        calls.append((setup, [(loop, items) for loop, (_, items) in zip(loops, members)]))
    return calls


def loops_of(setup):
    """A setup's loops as (rule, sensor, reading) with the member body each runs (None off a union)."""
    return list(zip(variants(setup), setup.members or [None] * len(variants(setup))))


def onto_compiled(call, compiled):
    """An engine call moved onto the smallest compiled setup (`compiled`, engine.compiled_setups) of
    its body, length and Tc that holds all its loops, its groups' loops renumbered; the call itself
    where none does. A generation whose candidates leave a loop out (no candidate reads "same" under
    rule A, say: the search's categorical choices narrow as it converges) so runs on a program it
    has, where its own loop set would compile another (10-30 s on a GPU). The loops it does not use
    cost each physics step nothing; their chaos updates are a few elementwise operations."""
    setup, members = call
    mine = loops_of(setup)
    fits = [s for s in compiled if (s.model, s.n_steps, s.tc) == (setup.model, setup.n_steps, setup.tc)
            and set(mine) <= set(loops_of(s)) and s != setup]
    if not fits or setup in compiled:
        return call
    best = min(fits, key=lambda s: (len(loops_of(s)), str(s)))
    theirs = loops_of(best)
    return best, [(theirs.index(mine[loop]), items) for loop, items in members]


def unites(backend):
    """Whether evaluate runs a union body's members as one call by default: on a JAX backend on an
    accelerator, where a call's time is its physics steps one after another. On a CPU a call's time
    is its instance-steps, and an instance on the union steps all 28 fibres where its body has 12-24."""
    import jax
    return backend in JAX_BACKENDS and jax.default_backend() != "cpu"


def padded_size(n, compiled=()):
    """The batch an engine call of n runs is padded to on a JAX backend: the smallest batch already
    compiled for its setup (`compiled`, engine.compiled_batches) that holds it and is at most twice
    its next power of two, else n rounded up to an eighth of that power of two. So a call pays a
    compile (10-30 s on a GPU) only for a size its setup has not run, padding costs at most three
    times the call's own work where a compiled size is reused and 12.5 % where one is compiled.
    A merged call (engine_calls) holds every candidate's runs of its body, so its size is the
    same in every generation of a search; an unmerged group's moves with the readings' shares."""
    power = 1 << max(n - 1, 0).bit_length()
    fits = [s for s in compiled if n <= s <= 2 * power]
    quantum = max(1, power // 8)
    return min(fits) if fits else -(-n // quantum) * quantum


@dataclasses.dataclass(frozen=True)
class Judged:
    share: float
    measured: str
    runs: list          # the single-instance Traces of the claim's ICs (kept only when asked)
    diverged: float = 0.0   # share of the claim's runs (its baseline's too) that diverged
    nearness: float = float("nan")   # Claim.nearness (NaN where the claim has none)


def evaluate(claims, candidates, seeds, backend="mujoco", keep_runs=False, workers=None, keep_workers=False,
             unite=None):
    """Every claim under every candidate on ICs `seeds`: a list (one per candidate) of dicts
    claim key -> Judged. The predicates run in `workers` processes (default judging_workers), and
    on a JAX backend the candidates' instance models are built in the same processes; with
    keep_workers the same processes serve the next call (processes.pool's keep: a search). The host's
    work runs beside the device's: each call's models are built while the calls before it run,
    and a claim is judged as soon as its runs are in, while the next calls run. unite: the bodies of
    a union body as one call on it (engine_calls; on a JAX backend only), None for `unites`."""
    seeds = list(seeds)
    if not seeds:
        raise InputError("evaluate needs at least one seed")
    backend = resolve_backend(backend)
    groups = {}                                  # Setup -> [(claim index, role, candidate index, params list)]
    setups = {}                                  # (claim index, candidate index) -> its Setup
    for ci, claim in enumerate(claims):
        for role, model in (("main", None), ("baseline", claim.baseline_model)):
            if role == "baseline" and model is None:
                continue
            for k, cand in enumerate(candidates):
                sweep = configure(claim, cand, model)
                n = load_body(sweep.setup.model, sweep.setup.tc).n_elements
                groups.setdefault(run_setup(sweep.setup), []).append((ci, role, k, sweep.instances(n, seeds)[1]))
                if role == "main":
                    setups[ci, k] = sweep.setup
    workers = judging_workers(len(candidates)) if workers is None else workers
    unite = unites(backend) if unite is None else unite and backend in JAX_BACKENDS
    calls = engine_calls(groups, merge=backend in JAX_BACKENDS, unite=unite)
    # the smallest call first: its instance models are built first, and it runs while the larger
    # calls' are built (a muscle-joint generation's obstacle call, 2,048 runs, before the union's 20,480)
    calls.sort(key=lambda call: sum(len(group) for _, group in call[1]))
    if backend in JAX_BACKENDS:
        calls = [onto_compiled(call, compiled_setups(load_body(call[0].model, call[0].tc), backend)) for call in calls]
    with processes.pool(workers, nice=processes.BESIDE_NICE, keep=keep_workers) if workers > 1 \
            else contextlib.nullcontext() as executor:
        run = executor.submit if executor else _now
        impl = BACKEND_TABLE[backend].impl
        # a JAX backend's new instance models and their MJX leaves, built over the host's cores while
        # the device runs the calls before theirs (a call waits only for its own body's)
        params = [call_params(load_body(setup.model, setup.tc), setup, members) for setup, members in calls]
        builds = [_submit_builds(run, setup, plist, workers, impl) for (setup, _), plist in zip(calls, params)] \
            if backend in JAX_BACKENDS else [[] for _ in calls]
        runs, judging, judged = {}, [], set()
        for (setup, members), plist, built in zip(calls, params, builds):
            for tasks, future in built:
                _keep_built(tasks, future.result())
            body = load_body(setup.model, setup.tc)
            items = [(loop, item) for loop, group in members for item in group]
            pad = padded_size(len(plist), compiled_batches(body, setup, backend)) if backend in JAX_BACKENDS else None
            trace = simulate(body, setup, plist, backend, pad_to=pad)
            for j, (loop, (ci, role, k, _)) in enumerate(items):
                runs[ci, role, k] = [_own_trace(body, setup, loop, unstack_trace(trace, j * len(seeds) + i))
                                     for i in range(len(seeds))]
            # the claims whose runs are all in are judged while the device runs the next call
            ready = [ci for ci, claim in enumerate(claims) if ci not in judged and all(
                (ci, role, k) in runs for k in range(len(candidates))
                for role in ("main",) + (("baseline",) if claim.baseline_model else ()))]
            judged.update(ready)
            if ready:
                tasks = [[(ci, (claims[ci], setups[ci, k], runs[ci, "main", k], runs.get((ci, "baseline", k))))
                          for ci in ready] for k in range(len(candidates))]
                judging += [(chunk, run(judge_candidates, [[t for _, t in task] for _, task in chunk]))
                            for chunk in _chunks(list(enumerate(tasks)), workers)]
        verdicts = {}
        for chunk, future in judging:
            for (k, task), got in zip(chunk, future.result()):
                verdicts.update({(k, ci): v for (ci, _), v in zip(task, got)})
    return [{claim.key: Judged(*verdicts[k, ci][:2], runs[ci, "main", k] if keep_runs else [], *verdicts[k, ci][2:])
             for ci, claim in enumerate(claims)} for k in range(len(candidates))]


def call_params(body, setup, members):
    """An engine call's instances: each group's runs with its loop, and on a union body as
    instances of their loop's member (model.union.as_members)."""
    plist = [dataclasses.replace(p, loop=loop) for loop, group in members for *_, plist in group for p in plist]
    return union.as_members(body, setup, plist) if setup.members else plist


def _own_trace(body, setup, loop, trace):
    """A run's trace as its own body's: on a union body, its member's elements alone."""
    return union.member_trace(body, setup.members[loop], trace) if setup.members else trace


def _submit_builds(run, setup, plist, workers, impl):
    """The instance-model builds of an engine call of `plist` on MJX implementation `impl` as
    (tasks, future) pairs (mjx_models.build_tasks)."""
    from cmsweep.engine import mjx_models
    body = load_body(setup.model, setup.tc)
    keys = body_fields.keys(body, plist)
    tasks = mjx_models.build_tasks([(body, keys)], tasks_per_call=workers, impl=impl)
    return [([t], run(_build_all, [t])) for t in tasks]


def _build_all(tasks):
    from cmsweep.engine import mjx_models
    return [mjx_models.build_task(t) for t in tasks]


def _keep_built(tasks, results):
    from cmsweep.engine import mjx_models
    mjx_models.keep_built(tasks, results)


def _now(fn, *args):
    """fn(*args) as a finished future: the pool's submit when there is no pool."""
    future = concurrent.futures.Future()
    future.set_result(fn(*args))
    return future


def _chunks(items, workers):
    """items in about 4 chunks per worker, in order."""
    size = max(1, -(-len(items) // (4 * max(workers, 1))))
    return [items[i:i + size] for i in range(0, len(items), size)]


def judge_candidates(tasks):
    """judge_candidate for each task, in order (one worker's share)."""
    return [judge_candidate(t) for t in tasks]


# a generation is judged in worker processes when it has at least this many candidates per worker
CANDIDATES_PER_WORKER = 16


def judging_workers(n_candidates):
    """Processes that judge a generation of n_candidates (processes.workers_for): one per core, as
    many as have CANDIDATES_PER_WORKER each; 1 judges in this one."""
    return processes.workers_for(n_candidates, CANDIDATES_PER_WORKER)


def judge_candidate(task):
    """One candidate's verdicts: task, a list of (claim, setup, main runs, baseline runs or None)
    per claim -> a list of (share, measured, diverged, nearness). A pure function of its input,
    run in this process or a worker."""
    out = []
    for claim, setup, main, baseline in task:
        body = load_body(setup.model, setup.tc)
        share, measured = claim.predicate(body, main, baseline)
        diverged = float(np.mean([bool(t.diverged) for t in main + (baseline or [])]))
        near = float(claim.nearness(body, main, baseline)) if claim.nearness else float("nan")
        out.append((float(share), measured, diverged, near))
    return out


def score(shares, reproduced):
    """A candidate's score: each claim counts share / `reproduced`, at most 1 (fully once it is
    reproduced), so pushing a claim from 80 % to 100 % earns nothing while raising another claim
    does. Partial credit is linear: many claims half way can outscore a few reproduced ones. The
    search maximises it; its ceiling is the number of claims."""
    return float(np.sum(np.minimum(np.asarray(shares, float) / reproduced, 1.0)))
