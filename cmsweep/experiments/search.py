"""`python -m cmsweep search`: the free choices of the model searched jointly against the paper's
claims, one generation of candidates at a time.

The space (a TOML file, sweeps/search/*.toml) names each free choice and its range:
    [choice."body.damping"]            # a continuous quantity; log = true searches log(value)
    range = [0.02, 0.6]
    log = true
    start = 0.24                       # where the search's distribution is centred (default: mid-range)
    [choice.reading]                   # a categorical choice
    values = ["same", "older"]
    [choice."fig6.rule"]               # a setting of one claim (experiments.evaluate's keys)
    values = ["A", "B"]
Optional top-level keys: `claims` (the default claim list), `population`, `sigma` (the first
generation's spread on the unit range of every continuous choice, 0.3 unless given: smaller for
a search near a known candidate), `tie_break = "nearness"` (below), and a `[fixed]` table
of choices held at one value in every candidate (a robot found by an earlier search, say, while
this one varies its goal parts):
    [fixed]
    "body.leg.length" = 0.101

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
of equal score and never outweighs a difference in score.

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
import tomllib

import numpy as np
import pandas as pd

from cmsweep.errors import InputError
from cmsweep.experiments.claims import CLAIMS, REPRODUCED
from cmsweep.experiments.evaluate import CLAIM_SETTINGS, evaluate, score, split_key
from cmsweep.pipeline.output import write_atomic, write_json, write_parquet

READINGS = ("same", "older")
RULE_NAMES = ("A", "B", "C")


@dataclasses.dataclass(frozen=True)
class Choice:
    key: str
    low: float = math.nan          # continuous: the range
    high: float = math.nan
    log: bool = False
    values: tuple = ()             # categorical: the values
    start: float | None = None     # continuous: the initial mean (None: the middle of the range)

    @property
    def categorical(self):
        return bool(self.values)

    def encode(self, value):
        """The value -> z in [0, 1] (continuous choices)."""
        if self.log:
            return (math.log(value) - math.log(self.low)) / (math.log(self.high) - math.log(self.low))
        return (value - self.low) / (self.high - self.low)

    def decode(self, z):
        """z in [0, 1] -> the value (continuous choices)."""
        z = float(np.clip(z, 0.0, 1.0))
        if self.log:
            return float(math.exp(math.log(self.low) + z * (math.log(self.high) - math.log(self.low))))
        return float(self.low + z * (self.high - self.low))


@dataclasses.dataclass(frozen=True)
class Space:
    choices: tuple
    claims: tuple = ()
    population: int | None = None
    fixed: tuple = ()              # (key, value) pairs every candidate holds
    tie_break: str | None = None   # "nearness" or None (module docstring)
    sigma: float = 0.3             # the optimiser's initial step size on the unit range

    @property
    def continuous(self):
        return [c for c in self.choices if not c.categorical]

    @property
    def categorical(self):
        return [c for c in self.choices if c.categorical]

    def decode(self, x, onehot):
        """An optimiser sample (x in [0, 1]^n_continuous, one-hot rows per categorical choice) ->
        a candidate dict."""
        cand = dict(self.fixed) | {c.key: c.decode(z) for c, z in zip(self.continuous, x)}
        for c, row in zip(self.categorical, onehot):
            cand[c.key] = c.values[int(np.argmax(row[: len(c.values)]))]
        return cand


# what kind of choice each key takes: "categorical" (values) or "continuous" (a range)
def _kind(key):
    scope, name = split_key(key)
    return "categorical" if (scope, name) == ("", "reading") or (scope not in ("", "body") and name == "rule") \
        else "continuous"


def check_key(key, known_field=None, where="space"):
    """InputError unless `key` names a choice a candidate can hold (experiments.evaluate's keys)."""
    scope, name = split_key(key)
    if scope == "body":
        if known_field is not None and not known_field(name):
            raise InputError(f"{where}: unknown body quantity {name!r} (model/body_fields.py lists them)")
    elif scope == "":
        if name not in ("reading", "tc"):
            raise InputError(f"{where}: unknown choice {key!r}; expected body.NAME, reading, tc or CLAIM.{{rule,eps,a}}")
    elif scope not in {c.key for c in CLAIMS}:
        raise InputError(f"{where}: {key!r} names no claim; claims: {', '.join(c.key for c in CLAIMS)}")
    elif name not in CLAIM_SETTINGS:
        raise InputError(f"{where}: {key!r}: a claim's choice is one of {', '.join(CLAIM_SETTINGS)}")


def check_value(key, value, where="space"):
    """InputError unless `value` is one a candidate's `key` can take."""
    scope, name = split_key(key)
    if _kind(key) == "categorical":
        allowed = READINGS if name == "reading" else RULE_NAMES
        if value not in allowed:
            raise InputError(f"{where}: {key} = {value!r}: expected one of {', '.join(allowed)}")
        return
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise InputError(f"{where}: {key} = {value!r}: expected a finite number")
    if name == "tc" and value <= 0:
        raise InputError(f"{where}: tc = {value}: must be positive")
    if name == "eps" and scope != "body" and not 0 <= value <= 1:
        raise InputError(f"{where}: {key} = {value}: eps is in [0, 1]")
    if name == "a" and scope != "body" and not 0 < value <= 2:
        raise InputError(f"{where}: {key} = {value}: a is in (0, 2]")


def _number(value, what):
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(f"space: {what}: {value!r} is not a number")
    return float(value)


def parse_space(doc, known_field=None):
    """A space from its TOML document (a dict); known_field(name) -> whether a body quantity exists
    (None: not checked)."""
    table = doc.get("choice", {})
    if not isinstance(table, dict):
        raise InputError("space: `choice` must be a table of [choice.KEY] sections")
    choices = []
    for key, spec in table.items():
        if not isinstance(spec, dict):
            raise InputError(f"space: {key}: expected a [choice.{key}] table with range or values")
        check_key(key, known_field)
        if _kind(key) == "categorical":
            values = spec.get("values")
            if not isinstance(values, list) or len(values) < 2:
                raise InputError(f"space: {key}: give `values = [...]`, at least two")
            for v in values:
                check_value(key, v)
            choices.append(Choice(key, values=tuple(values)))
            continue
        rng = spec.get("range")
        if not isinstance(rng, list) or len(rng) != 2:
            raise InputError(f"space: {key}: give `range = [low, high]`")
        lo, hi = (_number(v, key) for v in rng)
        log = bool(spec.get("log", False))
        if not hi > lo or (log and lo <= 0):
            raise InputError(f"space: {key}: range must be [low, high] with low < high (and low > 0 with log)")
        for v in (lo, hi):
            check_value(key, v)
        start = spec.get("start")
        if start is not None and not lo <= _number(start, f"{key} start") <= hi:
            raise InputError(f"space: {key}: start {start} is outside its range")
        choices.append(Choice(key, lo, hi, log, start=None if start is None else float(start)))
    if sum(not c.categorical for c in choices) < 2:      # CMA-ES adapts a covariance: two dimensions at least
        raise InputError("space: at least two continuous choices (ranges) are needed")
    claims = doc.get("claims", [])
    if not isinstance(claims, list) or set(claims) - {c.key for c in CLAIMS}:
        raise InputError(f"space: claims must be a list of claim keys; claims: {', '.join(c.key for c in CLAIMS)}")
    pop = doc.get("population")
    if pop is not None and (isinstance(pop, bool) or not isinstance(pop, int) or pop < 2):
        raise InputError(f"space: population = {pop!r}: a whole number >= 2")
    fixed = doc.get("fixed", {})
    if not isinstance(fixed, dict):
        raise InputError('space: `fixed` must be a table of "KEY" = value')
    fixed = check_choices(fixed, known_field, "space: fixed")
    both = sorted(set(fixed) & {c.key for c in choices})
    if both:
        raise InputError(f"space: {', '.join(both)} both fixed and searched")
    tie_break = doc.get("tie_break")
    if tie_break not in (None, "nearness"):
        raise InputError(f'space: tie_break = {tie_break!r}: the one tie-break is "nearness"')
    sigma = doc.get("sigma", 0.3)
    if isinstance(sigma, bool) or not isinstance(sigma, (int, float)) or not 0 < sigma <= 1:
        raise InputError(f"space: sigma = {sigma!r}: a number in (0, 1]")
    return Space(tuple(choices), tuple(claims), pop, tuple(fixed.items()), tie_break, float(sigma))


def check_choices(choices, known_field=None, where="--choices"):
    """A candidate's choices (a dict, e.g. a search's best.json) checked key by key."""
    for key, value in choices.items():
        check_key(key, known_field, where)
        check_value(key, value, where)
    return dict(choices)


def load_space(path, known_field=None):
    path = pathlib.Path(path)
    if not path.is_file():
        raise InputError(f"space file {path} does not exist")
    try:
        doc = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as e:
        raise InputError(f"space file {path}: {e}") from None
    return parse_space(doc, known_field)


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
    config = {"choices": [dataclasses.asdict(c) for c in space.choices], "claims": list(claims),
              "seeds": list(seeds), "backend": backend, "population": population, "seed": seed,
              "objective": "claims less divergence"}       # search.fitness
    if space.fixed:                                     # (absent otherwise: earlier searches resume)
        config["fixed"] = dict(space.fixed)
    if space.tie_break:
        config["objective"] += ", ties broken by nearness"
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
    judge = judge or (lambda cands: [{**{k: j.share for k, j in r.items()},
                                      DIVERGED: float(np.mean([j.diverged for j in r.values()])),
                                      NEAR: float(np.nanmean([j.nearness for j in r.values()] + [np.nan]))
                                      if any(c.nearness for c in claims) else 0.0}
                                     for r in evaluate(claims, cands, seeds, backend)])
    # all the nearness there is (1) is worth half of one IC's share of one claim
    near_weight = 0.5 / (len(seeds) * REPRODUCED) if space.tie_break else 0.0
    while state.generation * population < budget:
        g = state.generation
        state.optimiser.reseed_rng(seed * 100_003 + g)
        asked = [_ask(state.optimiser, space) for _ in range(population)]
        cands = [space.decode(x, c) for x, c in asked]
        t0 = time.perf_counter()
        shares = judge(cands)
        seconds = time.perf_counter() - t0
        scores = [score([s[k] for k in keys], REPRODUCED) for s in shares]
        diverged = [s.get(DIVERGED, 0.0) for s in shares]
        near = [s.get(NEAR, 0.0) for s in shares]
        state.optimiser.tell([(xc if space.categorical else xc[0], -fitness(sc, dv, len(keys)) - near_weight * nr)
                              for xc, sc, dv, nr in zip(asked, scores, diverged, near)])
        rows = pd.DataFrame([{"generation": g, "candidate": g * population + i, **cand,
                              **{f"share.{k}": s[k] for k in keys}, "score": sc, "diverged": dv,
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


# The keys of a judged candidate's share of diverged runs (over all its claims' runs) and of its
# claims' mean nearness (over those that have one).
DIVERGED, NEAR = "_diverged", "_near"


def fitness(claim_score, diverged, n_claims):
    """What the optimiser maximises: the claims' score less n_claims per unit share of diverged
    runs, so that any divergence costs more than a reproduced claim earns: a body that blows up
    in some runs is no body to adopt, however many claims its other runs meet."""
    return claim_score - n_claims * diverged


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
