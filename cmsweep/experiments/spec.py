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
from cmsweep.errors import InputError
from cmsweep.model.params import Params, Setup, check, initial_u
from cmsweep.experiments.presets import PRESETS, default_gains
from cmsweep.model.body import available_models, body_sensors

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

    def instance(self, cell, ic, n_elements):
        """The Params of initial condition ic of cell number `cell` (as in instances())."""
        return self._params(self.cells()[cell], ic, n_elements)

    def _params(self, cell, ic, n_elements):
        gains = Gains(**{g: cell[g] for g in GAIN_NAMES})
        return Params(cell["a"], cell["eps1"], cell["eps2"], gains, initial_u(self.seed + ic, n_elements))

    def instances(self, n_elements):
        """(rows, params): one row dict and one Params per (cell, ic). Initial condition ic of
        every cell uses seed + ic, so each cell sees the same ICs (comparable cells)."""
        rows, params = [], []
        for c, cell in enumerate(self.cells()):
            for ic in range(self.ics):
                rows.append({"cell": c, "ic": ic, "seed": self.seed + ic, **cell})
                params.append(self._params(cell, ic, n_elements))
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


def resolve(spec, flags, default_preset="fig7", min_steps=None):
    """The one configuration merge: a preset, overridden by a spec (dict from TOML), overridden by
    flags (dict of CLI or API values, None = not given), checked, as a Sweep. Used by grid, run,
    render and the Python API.

    default_preset: the preset when neither names one (grid: fig7, whose a and eps default to
    Fig. 7's axes; run: fig4). min_steps: refuse fewer chaos steps (a sweep's analysis needs
    measures.table.MIN_STEPS; a single run does not)."""
    merged = {k: v for k, v in spec.items()}
    merged.update({k: v for k, v in flags.items() if v is not None})
    preset = merged.get("preset", default_preset)
    if preset not in PRESETS:
        raise InputError(f"unknown preset {preset!r}; presets: {', '.join(sorted(PRESETS))}")
    base = PRESETS[preset]
    model, sensor = str(merged.get("model", base.model)), str(merged.get("sensor", base.sensor))
    if model not in available_models():
        raise InputError(f"unknown model {model!r}; available: {', '.join(available_models())}")
    sensors = body_sensors(model)
    if sensor not in sensors:
        raise InputError(f"model {model} has no sensor {sensor!r}; it has {', '.join(sensors)}")
    gains = base.gains
    if "preset" not in merged and (model, sensor) != (base.model, base.sensor):
        gains = default_gains(model, sensor)   # another body or sensor: its own gains, not the preset's
    # eps ties eps1 = eps2 (one axis); a flag --eps1/--eps2 unties them, --eps on the command
    # line overrides a spec's eps1/eps2
    if flags.get("eps") is not None:
        for key in ("eps1", "eps2"):
            if flags.get(key) is None:
                merged.pop(key, None)
    defaults = {"a": base.a, "eps1": base.eps1, "eps2": base.eps2, **dataclasses.asdict(gains)}
    if preset == "fig7" and default_preset == "fig7":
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
    setup = Setup(model, str(merged.get("rule", base.rule)), sensor, int(merged.get("steps", 310)),
                  None if merged.get("tc") is None else float(merged["tc"]))
    if min_steps is not None and setup.n_steps < min_steps:
        raise InputError(f"steps = {setup.n_steps}: the analysis needs at least {min_steps} chaos steps")
    ics = int(merged.get("ics", 10))
    if ics < 1:
        raise InputError(f"ics = {ics} must be at least 1")
    eps1 = axes.get("eps1", axes.get("eps"))
    eps2 = axes.get("eps2", axes.get("eps"))
    for a, e1, e2 in itertools.product(axes["a"], eps1, eps2):
        check(setup, a, e1, e2)
    return Sweep(str(merged.get("name", preset)), setup, axes, ics,
                 int(merged.get("seed", 0)), bool(merged.get("tangent", True)))


def sweep_from(spec_path=None, options=None, default_preset="fig7", min_steps=None):
    """resolve() of a spec file (path or None) and options (SPEC_KEYS -> value or None); unknown
    option names are refused like unknown spec keys."""
    options = dict(options or {})
    unknown = sorted(set(options) - set(SPEC_KEYS))
    if unknown:
        raise InputError(f"unknown option(s) {', '.join(unknown)}; allowed: {', '.join(SPEC_KEYS)}")
    return resolve(load_spec(spec_path) if spec_path else {}, options, default_preset, min_steps)


def instance_count(sweep):
    return int(np.prod([len(v) for v in sweep.axes.values()])) * sweep.ics
