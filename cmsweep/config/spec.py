"""Sweep specifications: grid syntax, TOML specs, and the list of instances they expand to.

Value syntax (CLI flags and spec values alike):
  "lo:hi"        lo to hi inclusive in steps of 0.05
  "lo:hi:step"   lo to hi inclusive in steps of step
  "v"            one value;   "v1,v2,v3"  a list
A spec file (sweeps/NAME.toml) holds the same keys as the CLI flags (see SPEC_KEYS); flags given on
the command line override it; anything unset takes the Fig. 7 caption's value.

Body fields (model.body_fields.FIELDS) are grid keys too: body.NAME (--body.NAME on the command
line, `body.damping = "0.1:0.4"` or a [body] table in a spec), one axis each, in the rows and cells
as columns body.NAME; cells are the Cartesian product of every axis. `map = "a,body.damping"`
names the two axes of the fig7.png maps (presentation only: not part of the sweep's identity).
"""

import dataclasses
import itertools
import math
import pathlib
import tomllib

import numpy as np

from cmsweep.model import body_fields
from cmsweep.model.interface import GAIN_NAMES, Gains
from cmsweep.errors import InputError
from cmsweep.model.params import READINGS, Params, Setup, check, initial_u
from cmsweep.config.presets import PRESETS, default_gains
from cmsweep.model.body import available_models, body_sensors, load_body, package_data, unknown_model

SPECS_DIR = package_data("cmsweep.specs", "sweeps")       # the sweep specs and search spaces cmsweep ships

DEFAULT_STEP = 0.05
# The axes of Fig. 7, used when the sweep is the Fig. 7 preset and gives no a / eps.
FIG7_AXES = {"a": "1.3:1.8", "eps": "0:0.5"}
GRID_KEYS = ("a", "eps1", "eps2") + GAIN_NAMES           # may hold several values
# body fields of every body in mjcf/ (sensor.KIND.* for each kind one of them has)
BODY_KEYS = tuple("body." + n for n in body_fields.names(sorted({k for m in available_models() for k in body_sensors(m)})))
SCALAR_KEYS = ("model", "rule", "sensor", "steps", "ics", "seed", "tc", "tangent", "reading")
SPEC_KEYS = GRID_KEYS + BODY_KEYS + SCALAR_KEYS + ("eps", "name", "preset", "map")


def flatten_body(options):
    """{"body": {"damping": v, "sensor": {"length": {"zero": z}}}} (a TOML [body] table or the
    API's body= dict) -> {"body.damping": v, "body.sensor.length.zero": z}; other keys as given."""
    out = {}

    def walk(prefix, value):
        if isinstance(value, dict):
            for k, v in value.items():
                walk(f"{prefix}.{k}", v)
        else:
            out[prefix] = value

    for k, v in options.items():
        if k == "body" and isinstance(v, dict):
            walk("body", v)
        else:
            out[k] = v
    return out


def add_flags(p, grid_syntax):
    """The CLI flags of the reading and of every body field (run: numbers; grid: grid syntax)."""
    p.add_argument("--reading", choices=READINGS, help="the reading rules A and C take: same (default; the one "
                                                       "rule B takes) or older (the step before, s_{n-1} of eqs 4, 6)")
    group = p.add_argument_group("body fields", "per-instance body and interface quantities (docs/model.md, "
                                                "\"Swept body fields\"); unset: the body's own")
    for key in BODY_KEYS:
        field = body_fields.template(key[5:])
        group.add_argument("--" + key, dest=key, type=str if grid_syntax else float, metavar="V",
                           help=f"{field.meaning} [{field.valid}] (default: the body's)")
    if grid_syntax:
        p.add_argument("--map", help="the two axes of fig7.png's maps, X,Y (e.g. a,body.damping; default: a and "
                                     "eps, or the first two swept)")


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
    axes: dict             # key -> tuple of values: GRID_KEYS, with "eps" for eps1 = eps2 when tied, and body.NAME
    ics: int
    seed: int
    tangent: bool
    map_axes: tuple = ()   # (x, y) of the fig7.png maps; () for the default (reports.plots)

    def config(self):
        """JSON-able identity of the sweep: a different config means different results. The
        reading is recorded when it is not the default, so that sweeps written before it resume."""
        config = {"name": self.name, "model": self.setup.model, "rule": self.setup.rule,
                  "sensor": self.setup.sensor, "steps": self.setup.n_steps, "tc": self.setup.tc,
                  "axes": {k: list(v) for k, v in self.axes.items()}, "ics": self.ics,
                  "seed": self.seed, "tangent": self.tangent}
        if self.setup.reading != "same":
            config["reading"] = self.setup.reading
        return config

    def varied(self):
        """Grid keys with more than one value ("eps" stands for eps1 = eps2)."""
        return [k for k, v in self.axes.items() if len(v) > 1]

    def body_keys(self):
        """The body.NAME axes of the sweep, in order."""
        return [k for k in self.axes if k.startswith("body.")]

    def cells(self):
        """One dict per parameter cell (keys GRID_KEYS, then the body axes), in a fixed order:
        the product of the axes, a slowest."""
        keys = list(self.axes)
        columns = list(GRID_KEYS) + self.body_keys()
        cells = []
        for combo in itertools.product(*(self.axes[k] for k in keys)):
            cell = dict(zip(keys, combo))
            if "eps" in cell:
                cell["eps1"] = cell["eps2"] = cell.pop("eps")
            cells.append({k: cell[k] for k in columns})
        return cells

    def instance(self, cell, ic, n_elements):
        """The Params of initial condition ic of cell number `cell` (as in instances())."""
        return self._params(self.cells()[cell], self.seed + ic, n_elements)

    def _params(self, cell, seed, n_elements):
        gains = Gains(**{g: cell[g] for g in GAIN_NAMES})
        body = {k[len("body."):]: cell[k] for k in self.body_keys()}
        return Params(cell["a"], cell["eps1"], cell["eps2"], gains, initial_u(seed, n_elements), body)

    def row_of(self, params):
        """The parameter columns of a row (GRID_KEYS, then the body axes), read from the Params
        that runs: a row says what ran."""
        body = {k: params.body[k[len("body."):]] for k in self.body_keys()}
        gains = {g: getattr(params.gains, g) for g in GAIN_NAMES}     # asdict's deep copies cost 60 us a row
        return {"a": params.a, "eps1": params.eps1, "eps2": params.eps2, **gains, **body}

    def instances(self, n_elements, seeds=None):
        """(rows, params): one Params per (cell, initial condition) and its row. Initial condition
        ic of every cell uses seed + ic (or seeds[ic] where seeds are given: a claim's held-out
        ICs), so each cell sees the same ICs (comparable cells)."""
        seeds = range(self.seed, self.seed + self.ics) if seeds is None else list(seeds)
        rows, params = [], []
        for c, cell in enumerate(self.cells()):
            for ic, seed in enumerate(seeds):
                p = self._params(cell, seed, n_elements)
                rows.append({"cell": c, "ic": ic, "seed": seed, **self.row_of(p)})
                params.append(p)
        return rows, params


def shipped(path, kind="spec"):
    """The file `path` names: the path itself where it exists, else the spec cmsweep ships under
    that name (pyproject.toml ships sweeps/ as cmsweep.specs): "fig7", "fig7.toml",
    "sweeps/fig7.toml" and "search/muscle_joint.toml" all find it from any directory."""
    path = pathlib.Path(path)
    if path.exists():
        return path
    parts = path.parts[1:] if path.parts and path.parts[0] == "sweeps" else path.parts
    name = pathlib.Path(*parts) if parts else path
    candidate = SPECS_DIR / (name if name.suffix == ".toml" else name.with_suffix(".toml"))
    if candidate.is_file():
        return candidate
    raise InputError(f"{kind} {path} not found (neither a file nor one of the specs cmsweep ships: "
                     f"{', '.join(shipped_names())})")


def shipped_names():
    return sorted(str(p.relative_to(SPECS_DIR).with_suffix("")) for p in SPECS_DIR.rglob("*.toml"))


def load_spec(path):
    path = shipped(path)
    try:
        with open(path, "rb") as f:
            spec = tomllib.load(f)
    except tomllib.TOMLDecodeError as e:
        raise InputError(f"spec {path}: {e}") from None
    spec = flatten_body(spec)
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
        raise unknown_model(model)
    sensors = body_sensors(model)
    if "sensor" not in merged and sensor not in sensors and sensors:
        sensor = sensors[0]                 # another body without the preset's sensor: its first one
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
    # every body.NAME given, the shipped bodies' fields in BODY_KEYS order (a sweep's identity)
    # and any other (a field of a body in $CMSWEEP_BODIES) after them; each checked on the body
    body_axes = sorted((k for k in merged if k.startswith("body.")),
                       key=lambda k: (BODY_KEYS.index(k) if k in BODY_KEYS else len(BODY_KEYS), k))
    axes.update({k: parse_values(merged[k], k) for k in body_axes})
    setup = Setup(model, str(merged.get("rule", base.rule)), sensor, int(merged.get("steps", 310)),
                  None if merged.get("tc") is None else float(merged["tc"]), str(merged.get("reading", "same")))
    if min_steps is not None and setup.n_steps < min_steps:
        raise InputError(f"steps = {setup.n_steps}: the analysis needs at least {min_steps} chaos steps")
    ics = int(merged.get("ics", 10))
    if ics < 1:
        raise InputError(f"ics = {ics} must be at least 1")
    eps1 = axes.get("eps1", axes.get("eps"))
    eps2 = axes.get("eps2", axes.get("eps"))
    for a, e1, e2 in itertools.product(axes["a"], eps1, eps2):
        check(setup, a, e1, e2)
    _check_body_axes(setup, {k: v for k, v in axes.items() if k.startswith("body.")})
    return Sweep(str(merged.get("name", preset)), setup, axes, ics,
                 int(merged.get("seed", 0)), bool(merged.get("tangent", True)), _map_axes(merged.get("map"), axes))


def _check_body_axes(setup, axes):
    """Every combination of the body axes, checked on the body before anything runs."""
    if not axes:
        return
    body = load_body(setup.model, setup.tc)
    for combo in itertools.product(*axes.values()):
        body_fields.check(body, {k[len("body."):]: v for k, v in zip(axes, combo)})


def _map_axes(text, axes):
    """map = "X,Y" -> (X, Y), each a column of the cells: a grid key, eps when tied, a body axis."""
    if text is None:
        return ()
    parts = [p.strip() for p in str(text).split(",")]
    allowed = list(GRID_KEYS) + ["eps"] * ("eps" in axes) + [k for k in axes if k.startswith("body.")]
    if len(parts) != 2 or parts[0] == parts[1] or not set(parts) <= set(allowed):
        raise InputError(f"map {text!r}: expected two different axes X,Y among {', '.join(allowed)}")
    return tuple(parts)


def sweep_from(spec_path=None, options=None, default_preset="fig7", min_steps=None):
    """resolve() of a spec file (path or None) and options (SPEC_KEYS -> value or None); unknown
    option names are refused like unknown spec keys."""
    options = flatten_body(dict(options or {}))
    unknown = sorted(set(options) - set(SPEC_KEYS))
    if unknown:
        raise InputError(f"unknown option(s) {', '.join(unknown)}; allowed: {', '.join(SPEC_KEYS)}")
    return resolve(load_spec(spec_path) if spec_path else {}, options, default_preset, min_steps)


def instance_count(sweep):
    return int(np.prod([len(v) for v in sweep.axes.values()])) * sweep.ics
