"""A search's space: the free choices of the model and their ranges, read from a TOML file
(sweeps/search/*.toml), and the checks of a candidate's choices (a search's best.json).

    [choice."body.damping"]            # a continuous quantity; log = true searches log(value)
    range = [0.02, 0.6]
    log = true
    start = 0.24                       # where the search's distribution is centred (default: mid-range)
    [choice.reading]                   # a categorical choice
    values = ["same", "older"]
    [choice."fig6.rule"]               # a setting of one claim (experiments.evaluate's keys)
    values = ["A", "B"]
    [choice.tc]                        # `step`: the values lie on low, low + step, ..., high
    range = [0.1, 0.3]
    step = 0.02
Optional top-level keys: `base` (another space file, by path beside this one or by a shipped name:
its keys, with this file's over them, choice by choice and field by field), `claims` (the default claim list), `population`, `sigma` (the first
generation's spread on the unit range of every continuous choice, 0.3 unless given: smaller for
a search near a known candidate), `tie_break = "nearness"` or `"multiplier"` (experiments.search), and a `[fixed]`
table of choices held at one value in every candidate (a robot found by an earlier search, say,
while this one varies its goal parts):
    [fixed]
    "body.leg.length" = 0.101
"""

import dataclasses
import math
import pathlib
import tomllib

import numpy as np

from cmsweep.errors import InputError
from cmsweep.experiments.claims import CLAIMS
from cmsweep.experiments.evaluate import CLAIM_SETTINGS, split_key
from cmsweep.model.chaos import RULES
from cmsweep.model.params import READINGS

# how a search orders candidates of equal score (experiments.search)
TIE_BREAKS = ("nearness", "multiplier")


@dataclasses.dataclass(frozen=True)
class Choice:
    key: str
    low: float = math.nan          # continuous: the range
    high: float = math.nan
    log: bool = False
    values: tuple = ()             # categorical: the values
    start: float | None = None     # continuous: the initial mean (None: the middle of the range)
    step: float = 0.0              # continuous: the values snap to low + k step (0: any value)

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
        value = float(self.low + z * (self.high - self.low))
        if self.step:          # rounded to 12 decimals: 0.1 + 3 x 0.02 is 0.16, not 0.16000000000000003
            value = round(min(self.low + round((value - self.low) / self.step) * self.step, self.high), 12)
        return value


@dataclasses.dataclass(frozen=True)
class Space:
    choices: tuple
    claims: tuple = ()
    population: int | None = None
    fixed: tuple = ()              # (key, value) pairs every candidate holds
    tie_break: str | None = None   # one of TIE_BREAKS or None (experiments.search)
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
        allowed = READINGS if name == "reading" else RULES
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
        step = _number(spec.get("step", 0.0), f"{key} step")
        if step < 0 or (step and log) or step > hi - lo:
            raise InputError(f"space: {key}: step must be positive, at most the range's width, and not with log")
        choices.append(Choice(key, lo, hi, log, start=None if start is None else float(start), step=step))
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
    if tie_break not in (None, *TIE_BREAKS):
        raise InputError(f"space: tie_break = {tie_break!r}: expected one of {', '.join(map(repr, TIE_BREAKS))}")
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
    """A search space from its file, or from one cmsweep ships (config.spec.shipped:
    "search/muscle_joint" finds sweeps/search/muscle_joint.toml from any directory)."""
    return parse_space(_read_space(path), known_field)


def _read_space(path, seen=()):
    """A space file's TOML document, over its `base`'s (space.py's docstring)."""
    from cmsweep.config.spec import shipped
    path = shipped(path, "space file")
    if not path.is_file():
        raise InputError(f"space file {path} does not exist")
    try:
        doc = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as e:
        raise InputError(f"space file {path}: {e}") from None
    base = doc.pop("base", None)
    if base is None:
        return doc
    if not isinstance(base, str):
        raise InputError(f"space file {path}: base must be the name of another space file")
    if path.resolve() in seen:
        raise InputError(f"space file {path}: its bases lead back to it")
    beside = path.parent / (base if base.endswith(".toml") else base + ".toml")
    under = _read_space(beside if beside.is_file() else base, seen + (path.resolve(),))
    choices = dict(under.get("choice", {}))
    for key, spec in doc.pop("choice", {}).items():
        choices[key] = choices.get(key, {}) | spec if isinstance(spec, dict) else spec
    return under | doc | {"choice": choices}
