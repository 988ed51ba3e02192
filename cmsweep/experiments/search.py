"""`python -m cmsweep search`: the free choices of the model searched jointly against the paper's
claims, one generation of candidates at a time.

The space (experiments.space: a TOML file, sweeps/search/*.toml) names each free choice and its
range, the claims, and what is held fixed.

Optimiser: CatCMA (Hamano et al., GECCO 2024, from the `cmaes` package). The space mixes
continuous body quantities with categorical choices (the sensor reading, a claim's rule), and
CatCMA adapts one joint distribution over both: a Gaussian over the continuous choices (each
mapped to [0, 1], so one step size suits all) and a categorical distribution per discrete
choice, updated together from each generation's ranking. Optuna's TPE models the choices
nearly independently, which misses the interactions that matter here (a body quantity that
helps one claim only under one reading), and evosax has no categorical choices. The cmaes
objects need only NumPy, pickle whole, and ask for a whole generation before it is told.

Shares are multiples of 1 / ICs, and a space whose candidates all meet a claim in no IC gives
the optimiser nothing to rank (every candidate ties at 0). With `tie_break = "nearness"` the
objective adds the claims' nearness (Claim.nearness: how near the ICs came, Fig. 16's share of the
way to the goal), weighted so that all of it is worth half of one IC's share: it orders candidates
of equal score and never outweighs a difference in score. With `tie_break = "multiplier"` the
tie-break is instead how near each claim's rest state is to letting motion grow, min(|mu|, 1) of
its leading multiplier under the claim's setup (experiments.stability), averaged over the claims:
a candidate whose rest states are stable where the claims need motion ranks below one whose rest
states already swing, rotate or lean; the table records each claim's |mu| (rest_mu.CLAIM). The
multipliers come from Newton with central-difference Jacobians on MuJoCo C (float64) on every
backend; on a JAX backend they are computed in host processes while the generation's calls run
on the device (Newton on the device would compile for each claim's setup and run after them).

A generation is `population` candidates, all run in one batched evaluation (experiments.evaluate)
on the seeds given (never the report's: `reproduce` uses seeds 0..31 unless told otherwise).
After each generation DIR/candidates.parquet (every candidate: its choices, per-claim shares,
score) and then DIR/state.pkl (the optimiser) are written atomically; the same command resumes
from the last whole generation (a generation cut off is run again with the same candidates:
the optimiser's random state is reseeded from the search's seed and the generation number).
"""

import dataclasses
import json
import math
import pathlib
import pickle
import time

import numpy as np
import pandas as pd

from cmsweep import processes
from cmsweep.engine import JAX_BACKENDS, resolve_backend
from cmsweep.errors import InputError
from cmsweep.experiments.claims import REPRODUCED
from cmsweep.experiments.evaluate import evaluate, score
from cmsweep.pipeline.output import write_atomic, write_json, write_parquet


def make_optimiser(space, population, seed):
    from cmaes import CMA, CatCMA
    n = len(space.continuous)
    bounds = np.tile([0.0, 1.0], (n, 1))
    mean = np.array([0.5 if c.start is None else c.encode(c.start) for c in space.continuous])
    # sigma 0.3 of the unit range (the default): the first generations reach most of every range
    if space.categorical:
        cat_num = np.array([len(c.values) for c in space.categorical])
        return CatCMA(mean=mean, sigma=space.sigma, cat_num=cat_num, bounds=bounds, seed=seed,
                      population_size=population)
    return CMA(mean=mean, sigma=space.sigma, bounds=bounds, seed=seed, population_size=population)


def _ask(opt, space):
    if space.categorical:
        return opt.ask()
    return opt.ask(), np.zeros((0, 0))


def ask_generation(opt, space, population, seed, generation):
    """Generation `generation` of a search with `seed`: (the optimiser's points, the candidates
    they decode to), the optimiser's random stream reseeded for that generation so that a resumed
    search asks what the uninterrupted one would."""
    opt.reseed_rng(seed * 100_003 + generation)
    asked = [_ask(opt, space) for _ in range(population)]
    return asked, [space.decode(x, c) for x, c in asked]


@dataclasses.dataclass
class SearchState:
    optimiser: object
    generation: int = 0          # generations told so far


def _plain(obj):
    """A configuration as comparable JSON text: NaN (a categorical choice's bounds) as null, lists
    for tuples, keys sorted."""
    def walk(o):
        if isinstance(o, float) and math.isnan(o):
            return None
        if isinstance(o, dict):
            return {k: walk(v) for k, v in o.items()}
        if isinstance(o, (list, tuple)):
            return [walk(v) for v in o]
        return o
    return json.dumps(walk(obj), sort_keys=True)


def _config(space, claims, seeds, backend, population, seed):
    # a choice's step only where it has one (searches of choices without are resumed as written)
    choices = [{k: v for k, v in dataclasses.asdict(c).items() if k != "step" or v} for c in space.choices]
    config = {"choices": choices, "claims": list(claims),
              "seeds": list(seeds), "backend": backend, "population": population, "seed": seed,
              "objective": "claims less divergence"}       # search.fitness
    if space.fixed:                                     # (absent otherwise: earlier searches resume)
        config["fixed"] = dict(space.fixed)
    if space.tie_break:
        config["objective"] += f", ties broken by {space.tie_break}"
    if space.sigma != 0.3:
        config["sigma"] = space.sigma
    return config


def run_search(space, claims, seeds, budget, out, backend="mujoco", population=None, seed=0, overwrite=False,
               judge=None, log=print, after=None):
    """Search `space` for `budget` candidates (whole generations) against `claims` (Claim
    objects) on ICs `seeds`, writing into DIR `out`; resumes a search of the same configuration.
    judge(candidates) -> list of {claim key: share} replaces the real evaluation (tests);
    after(table, config), if given, runs after each generation is saved (the command's summary).
    Returns the candidates table."""
    out = pathlib.Path(out)
    population = population or space.population or 32
    if not 0 <= seed < 2 ** 31 // 100_003 or population < 2:
        raise InputError(f"need 0 <= --seed < {2 ** 31 // 100_003} and a population >= 2")
    config = _config(space, [c.key for c in claims], seeds, backend, population, seed)
    from cmsweep.engine import determinism
    if determinism.active():            # XLA's deterministic GPU ops: a cut generation reruns to the bit
        config["deterministic"] = True
    out.mkdir(parents=True, exist_ok=True)
    cfg_path, state_path, table_path = out / "search.json", out / "state.pkl", out / "candidates.parquet"
    if cfg_path.exists() and not overwrite:
        saved = json.loads(cfg_path.read_text())
        if _plain(saved) != _plain(config):
            raise InputError(f"{out} holds a search of another configuration; use another --out or --overwrite")
    else:
        for p in (state_path, table_path):
            p.unlink(missing_ok=True)
        write_json(cfg_path, config, indent=1)
    if state_path.exists():
        try:
            state = pickle.loads(state_path.read_bytes())
        except Exception:
            raise InputError(f"{state_path} is damaged; rerun with --overwrite to start again") from None
        table = pd.read_parquet(table_path) if table_path.exists() else pd.DataFrame()
        if len(table):
            table = table[table["generation"] < state.generation]     # a generation cut off after its rows
        log(f"search: resuming after generation {state.generation} ({len(table)} candidates)")
    else:
        state, table = SearchState(make_optimiser(space, population, seed)), pd.DataFrame()
    keys = [c.key for c in claims]
    judge = generation_judge(space, claims, seeds, backend, judge)
    # all the nearness there is (1) is worth half of one IC's share of one claim
    near_weight = 0.5 / (len(seeds) * REPRODUCED) if space.tie_break else 0.0
    while state.generation * population < budget:
        g = state.generation
        asked, cands = ask_generation(state.optimiser, space, population, seed, g)
        t0 = time.perf_counter()
        shares = judge(cands)
        seconds = time.perf_counter() - t0
        scores = [score([s[k] for k in keys], REPRODUCED) for s in shares]
        diverged = [s.get(DIVERGED, 0.0) for s in shares]
        near = [s.get(NEAR, 0.0) for s in shares]
        state.optimiser.tell([(xc if space.categorical else xc[0], -fitness(sc, dv, len(keys), near_weight * nr))
                              for xc, sc, dv, nr in zip(asked, scores, diverged, near)])
        rows = pd.DataFrame([{"generation": g, "candidate": g * population + i, **cand,
                              **{f"share.{k}": s[k] for k in keys}, **{k: v for k, v in s.items() if k.startswith(REST_MU)},
                              "score": sc, "diverged": dv,
                              "n_reproduced": sum(s[k] >= REPRODUCED for k in keys),
                              **({"nearness": nr} if space.tie_break else {})}
                             for i, (cand, s, sc, dv, nr) in enumerate(zip(cands, shares, scores, diverged, near))])
        table = pd.concat([table, rows], ignore_index=True)
        state.generation = g + 1
        write_parquet(table, table_path, config)
        blob = pickle.dumps(state)
        write_atomic(state_path, lambda tmp: pathlib.Path(tmp).write_bytes(blob))
        # go on from the pickled state, as a resumed search does (cmaes rebuilds its covariance
        # from one triangle on unpickling: a few ulps that chaos would make a different search)
        state = pickle.loads(blob)
        if after is not None:
            after(table, config)
        best = best_row(table)
        log(f"search: generation {g} ({len(table)} candidates, {seconds:.0f} s): best score {rows['score'].max():.2f} "
            f"(best so far, never diverging: {best['score']:.2f}, {int(best['n_reproduced'])}/{len(keys)} claims reproduced)")
    return table


REST_MU = "rest_mu."       # a judged candidate's |mu| of a claim's rest state: REST_MU + claim key


def generation_judge(space, claims, seeds, backend, judge=None):
    """judge(candidates) -> a list (one per candidate) of {claim key: share, DIVERGED, NEAR}: a
    generation's evaluation on ICs `seeds` (or the `judge` given, in tests), with the space's
    multiplier tie-break where it has one."""
    judge = judge or (lambda cands: [{**{k: j.share for k, j in r.items()},
                                      DIVERGED: float(np.mean([j.diverged for j in r.values()])),
                                      NEAR: float(np.nanmean([j.nearness for j in r.values()]))
                                      if any(c.nearness for c in claims) else 0.0}
                                     for r in evaluate(claims, cands, seeds, backend, keep_workers=True)])
    if space.tie_break == "multiplier":
        judge = _with_rest_multipliers(judge, claims, beside=resolve_backend(backend) in JAX_BACKENDS)
    return judge


def _with_rest_multipliers(judge, claims, beside=False):
    """judge, with each candidate's rest-state multipliers per claim (REST_MU keys) and, as its
    tie-break (NEAR), their mean of min(|mu|, 1) over the claims whose body has a rest state
    (experiments.stability.claim_rest_rows, central differences on MuJoCo C). beside: compute
    them in host processes, one core each, while judge runs (a judge whose runs are on the
    device); otherwise after judge, on all cores (a judge whose runs take the cores itself)."""
    from cmsweep.experiments.stability import claims_rest_rows

    def judged(cands):
        if beside:
            # a task is a few candidates under every claim: a candidate's instance models (most of
            # a task's time) are then built in one process, once per body; two tasks per core
            # even out their lengths
            workers = processes.cores()
            size = max(1, -(-len(cands) // (2 * workers)))
            with processes.pool(workers, nice=processes.BEHIND_NICE, keep=True) as executor:
                futures = [executor.submit(claims_rest_rows, claims, cands[i:i + size], "fd", 1)
                           for i in range(0, len(cands), size)]
                out = judge(cands)
                per_claim = {c.key: [] for c in claims}
                for future in futures:
                    for key, rows in future.result().items():
                        per_claim[key].extend(rows)
        else:
            out = judge(cands)
            per_claim = claims_rest_rows(claims, cands, "fd")
        for k, row in enumerate(out):
            mus = {key: rows[k]["multiplier_abs"] for key, rows in per_claim.items() if rows[k] is not None}
            row.update({REST_MU + key: mu for key, mu in mus.items()})
            row[NEAR] = float(np.mean([min(mu, 1.0) for mu in mus.values()])) if mus else 0.0
        return out

    return judged


# The keys of a judged candidate's share of diverged runs (over all its claims' runs) and of its
# claims' mean nearness (over those that have one).
DIVERGED, NEAR = "_diverged", "_near"


def fitness(claim_score, diverged, n_claims, tie_break=0.0):
    """What the optimiser maximises: the claims' score less n_claims per unit share of diverged
    runs, so that any divergence costs more than a reproduced claim earns: a body that blows up
    in some runs is no body to adopt, however many claims its other runs meet; plus the space's
    tie-break (the weighted nearness, worth at most half an IC: 0 unless tie_break is set)."""
    return claim_score - n_claims * diverged + tie_break


def ranked(table):
    """The candidates table best first: those whose runs never diverged before the rest, then by
    score, the mean share, the nearness (where recorded), the earlier candidate. (Tables without
    a diverged column, from searches that did not record it, rank by score alone.)"""
    shares = table[[c for c in table.columns if c.startswith("share.")]]
    bad = table["diverged"] > 0 if "diverged" in table else pd.Series(False, index=table.index)
    near = table["nearness"] if "nearness" in table else pd.Series(0.0, index=table.index)
    return (table.assign(_mean=shares.mean(axis=1), _bad=bad, _near=near)
            .sort_values(["_bad", "score", "_mean", "_near", "candidate"], ascending=[True, False, False, False, True],
                         kind="stable")
            .drop(columns=["_mean", "_bad", "_near"]))


def best_row(table):
    return ranked(table).iloc[0]


def best_candidates(table, space, n=1):
    """The n best candidates (ranked()) as candidate dicts of plain Python values."""
    return [dict(space.fixed) | {c.key: (row[c.key] if c.categorical else float(row[c.key])) for c in space.choices}
            for _, row in ranked(table).head(n).iterrows()]
