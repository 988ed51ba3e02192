"""Sweep specifications: grid syntax, TOML specs, and the list of instances they expand to.

Value syntax (CLI flags and spec values alike):
  "lo:hi"        lo to hi inclusive in steps of 0.05
  "lo:hi:step"   lo to hi inclusive in steps of step
  "v"            one value;   "v1,v2,v3"  a list
A spec file (sweeps/NAME.toml) holds the same keys as the CLI flags (see SPEC_KEYS); flags given on
the command line override it; anything unset takes the Fig. 7 caption's value.
"""

import dataclasses
import itertools
import math
import tomllib

import numpy as np

from cmsweep.model.interface import GAIN_NAMES, Gains
from cmsweep.model.params import InputError, Params, Setup, check, initial_u
from cmsweep.experiments.presets import PRESETS

DEFAULT_STEP = 0.05
# The axes of Fig. 7, used when the sweep is the Fig. 7 preset and gives no a / eps.
FIG7_AXES = {"a": "1.3:1.8", "eps": "0:0.5"}
GRID_KEYS = ("a", "eps1", "eps2") + GAIN_NAMES           # may hold several values
SCALAR_KEYS = ("model", "rule", "sensor", "steps", "ics", "seed", "tc", "tangent")
SPEC_KEYS = GRID_KEYS + SCALAR_KEYS + ("eps", "name", "preset")


def parse_values(text, name):
    """Grid syntax -> sorted tuple of floats (a list keeps its order)."""
    if isinstance(text, (int, float)):
        return (float(text),)
    if isinstance(text, list):
        return tuple(float(v) for v in text)
    s = str(text).strip()
    try:
        if ":" in s:
            parts = [float(p) for p in s.split(":")]
            if len(parts) not in (2, 3):
                raise ValueError
            lo, hi = parts[0], parts[1]
            step = parts[2] if len(parts) == 3 else DEFAULT_STEP
            if step <= 0:
                raise InputError(f"--{name} {s}: step must be positive")
            if hi < lo:
                raise InputError(f"--{name} {s}: upper end {hi} is below lower end {lo}")
            n = int(math.floor((hi - lo) / step + 1e-9)) + 1
            return tuple(float(round(lo + i * step, 10)) for i in range(n))
        values = tuple(float(v) for v in s.split(","))
        if not all(math.isfinite(v) for v in values):
            raise InputError(f"--{name} {s}: values must be finite")
        return values
    except InputError:
        raise
    except ValueError:
        raise InputError(f"--{name} {s!r}: expected lo:hi, lo:hi:step, a value or a comma list") from None


@dataclasses.dataclass(frozen=True)
class Sweep:
    """A fully resolved sweep: static setup, the grid axes, and the ICs per cell."""

    name: str
    setup: Setup
    axes: dict             # key -> tuple of values: GRID_KEYS, with "eps" for eps1 = eps2 when tied
    ics: int
    seed: int
    tangent: bool

    def config(self):
        """JSON-able identity of the sweep: a different config means different results."""
        return {"name": self.name, "model": self.setup.model, "rule": self.setup.rule,
                "sensor": self.setup.sensor, "steps": self.setup.n_steps, "tc": self.setup.tc,
                "axes": {k: list(v) for k, v in self.axes.items()}, "ics": self.ics,
                "seed": self.seed, "tangent": self.tangent}

    def varied(self):
        """Grid keys with more than one value ("eps" stands for eps1 = eps2)."""
        return [k for k, v in self.axes.items() if len(v) > 1]

    def cells(self):
        """One dict per parameter cell (keys GRID_KEYS), in a fixed order: a slowest."""
        keys = list(self.axes)
        cells = []
        for combo in itertools.product(*(self.axes[k] for k in keys)):
            cell = dict(zip(keys, combo))
            if "eps" in cell:
                cell["eps1"] = cell["eps2"] = cell.pop("eps")
            cells.append({k: cell[k] for k in GRID_KEYS})
        return cells

    def instances(self, n_elements):
        """(rows, params): one row dict and one Params per (cell, ic). Initial condition ic of
        every cell uses seed + ic, so each cell sees the same ICs (comparable cells)."""
        rows, params = [], []
        for c, cell in enumerate(self.cells()):
            gains = Gains(**{g: cell[g] for g in GAIN_NAMES})
            for ic in range(self.ics):
                seed = self.seed + ic
                rows.append({"cell": c, "ic": ic, "seed": seed, **cell})
                params.append(Params(cell["a"], cell["eps1"], cell["eps2"], gains, initial_u(seed, n_elements)))
        return rows, params


def load_spec(path):
    try:
        with open(path, "rb") as f:
            spec = tomllib.load(f)
    except FileNotFoundError:
        raise InputError(f"spec {path} not found") from None
    except tomllib.TOMLDecodeError as e:
        raise InputError(f"spec {path}: {e}") from None
    unknown = sorted(set(spec) - set(SPEC_KEYS))
    if unknown:
        raise InputError(f"spec {path}: unknown key(s) {', '.join(unknown)}; allowed: {', '.join(SPEC_KEYS)}")
    return spec


def resolve(spec, flags):
    """Merge spec (dict from TOML) and flags (dict of CLI values, None = not given) into a Sweep."""
    merged = {k: v for k, v in spec.items()}
    merged.update({k: v for k, v in flags.items() if v is not None})
    base = PRESETS[merged.get("preset", "fig7")] if merged.get("preset", "fig7") in PRESETS else None
    if base is None:
        raise InputError(f"unknown preset {merged['preset']!r}; presets: {', '.join(sorted(PRESETS))}")
    # eps ties eps1 = eps2 (one axis); a flag --eps1/--eps2 unties them, --eps on the command
    # line overrides a spec's eps1/eps2
    if flags.get("eps") is not None:
        for key in ("eps1", "eps2"):
            if flags.get(key) is None:
                merged.pop(key, None)
    defaults = {"a": base.a, "eps1": base.eps1, "eps2": base.eps2, **dataclasses.asdict(base.gains)}
    if merged.get("preset", "fig7") == "fig7":
        merged.setdefault("a", FIG7_AXES["a"])
        if not any(k in merged for k in ("eps", "eps1", "eps2")):
            merged["eps"] = FIG7_AXES["eps"]
    tied = "eps" in merged and "eps1" not in merged and "eps2" not in merged
    if not tied and "eps" in merged:
        merged.setdefault("eps1", merged["eps"])
        merged.setdefault("eps2", merged["eps"])
    if tied or ("eps1" not in merged and "eps2" not in merged and base.eps1 == base.eps2):
        axes = {"a": parse_values(merged.get("a", defaults["a"]), "a"),
                "eps": parse_values(merged.get("eps", defaults["eps1"]), "eps")}
    else:
        axes = {k: parse_values(merged.get(k, defaults[k]), k) for k in ("a", "eps1", "eps2")}
    axes.update({k: parse_values(merged.get(k, defaults[k]), k.replace("_", "-")) for k in GAIN_NAMES})
    setup = Setup(str(merged.get("model", base.model)), str(merged.get("rule", base.rule)),
                  str(merged.get("sensor", base.sensor)), int(merged.get("steps", 310)),
                  None if merged.get("tc") is None else float(merged["tc"]))
    from cmsweep.measures.table import MIN_STEPS
    if setup.n_steps < MIN_STEPS:
        raise InputError(f"steps = {setup.n_steps}: the analysis needs at least {MIN_STEPS} chaos steps")
    ics = int(merged.get("ics", 10))
    if ics < 1:
        raise InputError(f"ics = {ics} must be at least 1")
    eps1 = axes.get("eps1", axes.get("eps"))
    eps2 = axes.get("eps2", axes.get("eps"))
    for a, e1, e2 in itertools.product(axes["a"], eps1, eps2):
        check(setup, a, e1, e2)
    return Sweep(str(merged.get("name", merged.get("preset", "fig7"))), setup, axes, ics,
                 int(merged.get("seed", 0)), bool(merged.get("tangent", True)))


def instance_count(sweep):
    return int(np.prod([len(v) for v in sweep.axes.values()])) * sweep.ics
