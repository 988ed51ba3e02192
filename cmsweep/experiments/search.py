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
Optional top-level keys: `claims` (the default claim list) and `population`.

Optimiser: CatCMA (Hamano et al., GECCO 2024, from the `cmaes` package). The space mixes
continuous body quantities with categorical choices (the sensor reading, a claim's rule), and
CatCMA adapts one joint distribution over both: a Gaussian over the continuous choices (each
mapped to [0, 1], so one step size suits all) and a categorical distribution per discrete
choice, updated together from each generation's ranking. Optuna's TPE models the choices
nearly independently, which misses the interactions that matter here (a body quantity that
helps one claim only under one reading), and evosax has no categorical choices. The cmaes
objects need only NumPy, pickle whole, and ask for a whole generation before it is told.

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

    @property
    def continuous(self):
        return [c for c in self.choices if not c.categorical]

    @property
    def categorical(self):
        return [c for c in self.choices if c.categorical]

    def decode(self, x, onehot):
        """An optimiser sample (x in [0, 1]^n_continuous, one-hot rows per categorical choice) ->
        a candidate dict."""
        cand = {c.key: c.decode(z) for c, z in zip(self.continuous, x)}
        for c, row in zip(self.categorical, onehot):
            cand[c.key] = c.values[int(np.argmax(row[: len(c.values)]))]
        return cand


def _check_key(key, spec, known_field):
    scope, name = split_key(key)
    if scope == "body":
        if known_field is not None and not known_field(name):
            raise InputError(f"space: unknown body quantity {name!r} (model/body_fields.py lists them)")
        return
    if scope == "":
        if name not in ("reading", "tc"):
            raise InputError(f"space: unknown choice {key!r}; expected body.NAME, reading, tc or CLAIM.{{rule,eps,a}}")
        if name == "tc" and (spec.get("values") or float(spec.get("range", [1])[0]) <= 0):
            raise InputError("space: tc takes a positive range")
        if name == "reading" and set(spec.get("values", ())) - set(READINGS):
            raise InputError(f"space: reading values must be among {', '.join(READINGS)}")
        return
    if scope not in {c.key for c in CLAIMS}:
        raise InputError(f"space: {key!r} names no claim; claims: {', '.join(c.key for c in CLAIMS)}")
    if name not in CLAIM_SETTINGS:
        raise InputError(f"space: {key!r}: a claim's choice is one of {', '.join(CLAIM_SETTINGS)}")
    if name == "rule" and set(spec.get("values", ())) - set(RULE_NAMES):
        raise InputError(f"space: {key}: rules are among {', '.join(RULE_NAMES)}")


def parse_space(doc, known_field=None):
    """A space from its TOML document (a dict); known_field(name) -> whether a body quantity exists
    (None: not checked)."""
    choices = []
    for key, spec in doc.get("choice", {}).items():
        _check_key(key, spec, known_field)
        if "values" in spec:
            values = tuple(spec["values"])
            if len(values) < 2:
                raise InputError(f"space: {key}: a categorical choice needs at least two values")
            choices.append(Choice(key, values=values))
        elif "range" in spec:
            lo, hi = (float(v) for v in spec["range"])
            log = bool(spec.get("log", False))
            if not hi > lo or (log and lo <= 0):
                raise InputError(f"space: {key}: range must be [low, high] with low < high (and low > 0 with log)")
            start = spec.get("start")
            if start is not None and not lo <= float(start) <= hi:
                raise InputError(f"space: {key}: start {start} is outside its range")
            choices.append(Choice(key, lo, hi, log, start=None if start is None else float(start)))
        else:
            raise InputError(f"space: {key}: give `range = [low, high]` or `values = [...]`")
    if sum(not c.categorical for c in choices) < 2:      # CMA-ES adapts a covariance: two dimensions at least
        raise InputError("space: at least two continuous choices (ranges) are needed")
    claims = tuple(doc.get("claims", ()))
    unknown = set(claims) - {c.key for c in CLAIMS}
    if unknown:
        raise InputError(f"space: unknown claim(s) {', '.join(sorted(unknown))}")
    pop = doc.get("population")
    return Space(tuple(choices), claims, int(pop) if pop else None)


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
    # sigma 0.3 of the unit range: the first generations reach most of every range
    if space.categorical:
        cat_num = np.array([len(c.values) for c in space.categorical])
        return CatCMA(mean=mean, sigma=0.3, cat_num=cat_num, bounds=bounds, seed=seed, population_size=population)
    return CMA(mean=mean, sigma=0.3, bounds=bounds, seed=seed, population_size=population)


def _ask(opt, space):
    if space.categorical:
        return opt.ask()
    return opt.ask(), np.zeros((0, 0))


@dataclasses.dataclass
class SearchState:
    optimiser: object
    generation: int = 0          # generations told so far


def _config(space, claims, seeds, backend, population, seed):
    return {"choices": [dataclasses.asdict(c) for c in space.choices], "claims": list(claims),
            "seeds": list(seeds), "backend": backend, "population": population, "seed": seed}


def run_search(space, claims, seeds, budget, out, backend="mujoco", population=None, seed=0, overwrite=False,
               judge=None, log=print):
    """Search `space` for `budget` candidates (whole generations) against `claims` (Claim
    objects) on ICs `seeds`, writing into DIR `out`; resumes a search of the same configuration.
    judge(candidates) -> list of {claim key: share} replaces the real evaluation (tests).
    Returns the candidates table."""
    out = pathlib.Path(out)
    population = population or space.population or 32
    config = _config(space, [c.key for c in claims], seeds, backend, population, seed)
    out.mkdir(parents=True, exist_ok=True)
    cfg_path, state_path, table_path = out / "search.json", out / "state.pkl", out / "candidates.parquet"
    if cfg_path.exists() and not overwrite:
        saved = json.loads(cfg_path.read_text())
        if saved != json.loads(json.dumps(config)):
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
    judge = judge or (lambda cands: [{k: j.share for k, j in r.items()} for r in evaluate(claims, cands, seeds, backend)])
    while state.generation * population < budget:
        g = state.generation
        state.optimiser.reseed_rng(seed * 100_003 + g)
        asked = [_ask(state.optimiser, space) for _ in range(population)]
        cands = [space.decode(x, c) for x, c in asked]
        t0 = time.perf_counter()
        shares = judge(cands)
        seconds = time.perf_counter() - t0
        scores = [score([s[k] for k in keys], REPRODUCED) for s in shares]
        state.optimiser.tell([(xc if space.categorical else xc[0], -sc) for xc, sc in zip(asked, scores)])
        rows = pd.DataFrame([{"generation": g, "candidate": g * population + i, **cand,
                              **{f"share.{k}": s[k] for k in keys}, "score": sc,
                              "n_reproduced": sum(s[k] >= REPRODUCED for k in keys)}
                             for i, (cand, s, sc) in enumerate(zip(cands, shares, scores))])
        table = pd.concat([table, rows], ignore_index=True)
        state.generation = g + 1
        write_parquet(table, table_path, config)
        write_atomic(state_path, lambda tmp: pathlib.Path(tmp).write_bytes(pickle.dumps(state)))
        best = table.loc[table["score"].idxmax()]
        log(f"search: generation {g} ({len(table)} candidates, {seconds:.0f} s): best score {rows['score'].max():.2f} "
            f"(so far {best['score']:.2f}, {int(best['n_reproduced'])}/{len(keys)} claims reproduced)")
    return table


def best_candidates(table, space, n=1):
    """The n best rows of a candidates table (score, then the mean share), as candidate dicts."""
    shares = table[[c for c in table.columns if c.startswith("share.")]]
    order = table.assign(_mean=shares.mean(axis=1)).sort_values(["score", "_mean"], ascending=False)
    return [{c.key: row[c.key] for c in space.choices} for _, row in order.head(n).iterrows()]
