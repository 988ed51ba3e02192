"""The sweep explorer: explore.html, one self-contained page beside a sweep's parquet files.

Maps of the sweep's cells (P(lambda_max <= delta), the class with the cells at rest marked, the
whole system's P(exponent <= delta), and any cell column from a menu) over two swept quantities;
hover shows a cell's values, a click its instances as a table and, per initial condition, the
(x, y) trajectory coloured by time and the u_out cluster plot, with the `run` and `render`
command lines that re-run it. Charts are Vega-Lite specs made with Altair; the page swaps data
into them. Vega, Vega-Lite and vega-embed are inlined from vl-convert's bundle, so the file opens
from disk with no network. docs/explorer.md describes the page, the data it embeds and its size.

The page embeds the cells and the instances' measures as JSON and the traces as 8-bit copies
(each run's x, y and u_out scaled to its own range: 1/254 of it, enough for a plot; 255 marks a
missing value), one fixed-size record per instance, the records of a cell compressed together
(zlib) and written as one base64 line per cell; a click decodes that cell's line (the browser's
DecompressionStream). traces.parquet keeps the float32 values.
"""

import base64
import functools
import zlib
import json
import math
import os
import pathlib
import re

import numpy as np
import pandas as pd
import pyarrow as pa

from cmsweep.engine import BACKENDS
from cmsweep.errors import InputError
from cmsweep.config.spec import GRID_KEYS
from cmsweep.pipeline import traces as trace_files
from cmsweep.pipeline.cells import parameter_columns
from cmsweep.pipeline.output import read_sweep_parquet, write_atomic

HERE = pathlib.Path(__file__).resolve().parent
CLASS_COLOURS = {"A": "#1a9850", "B": "#fee08b", "C": "#d73027"}   # as reports/plots.py
LABELS = {"a": "a", "eps1": "ε1", "eps2": "ε2", "eps": "ε1 = ε2"}
# The three fixed maps: column, title. The fourth map shows the column chosen from the menu.
MAPS = [("p_ordered", "P(λmax ≤ δ), the paper's measure"),
        ("majority_class", "class (majority of ICs; • at rest)"),
        ("p_true_ordered", "P(true exponent ≤ δ)")]
DEFAULT_MENU = "mean_lyap_max"
# Instance columns of the cell table, in this order where present; other measure columns follow.
INSTANCE_COLUMNS = ["ic", "seed", "lyap_x", "lyap_y", "lyap_max", "ordered", "lyap_true", "true_ordered",
                    "order_class", "order_onset_s", "period_steps", "n_switches", "rhythmicity", "still",
                    "n_clusters", "speed", "heading_stability", "locomotion_onset_s", "goal_reached_s",
                    "path_efficiency", "lyap_singular", "diverged"]
SETUP_COLUMNS = {"model", "rule", "sensor", "steps", "cell"} | set(GRID_KEYS)
MISSING = 255          # the 8-bit code of a missing (NaN) value; values take 0..254
BUNDLE_END = "window.vegaLite="        # the last statement of vl-convert's default bundle


def write_explorer(out, instances=None, cells=None, traces=None, config=None, path=None):
    """Write the explorer of the sweep in directory out to path (default out/explore.html);
    returns (path, {cells, instances, traced}: counts). What is not given is read from the
    directory: instances.parquet (needed), cells.parquet (else computed from the instances),
    traces.parquet (optional; a pyarrow Table as pipeline/traces.py writes it) and run.json's
    configuration."""
    out = pathlib.Path(out)
    if instances is None:
        instances = read_sweep_parquet(out / "instances.parquet", "the sweep's instances")
    if cells is None:
        if (out / "cells.parquet").exists():
            cells = read_sweep_parquet(out / "cells.parquet", "the sweep's cells")
        else:
            from cmsweep.pipeline.cells import cell_table
            cells = cell_table(instances)
    if config is None and (out / "run.json").exists():
        try:
            config = json.loads((out / "run.json").read_text()).get("config")
        except ValueError:
            config = None
    meta = None
    if traces is None and (out / "traces.parquet").exists():
        try:
            traces, meta = trace_files.read_table(out / "traces.parquet")
        except (OSError, KeyError, ValueError, pa.ArrowException) as err:
            raise InputError(f"cannot read {out / 'traces.parquet'}: {str(err).splitlines()[0]}") from None
        if config and meta.get("config") not in (None, config):
            raise InputError(f"{out / 'traces.parquet'} is another sweep's (its configuration is not run.json's)")
    elif traces is not None:
        meta = trace_files.metadata(traces)
    html, info = page(instances, cells, traces, meta, config or {})
    path = pathlib.Path(path or out / "explore.html")
    write_atomic(path, lambda tmp: pathlib.Path(tmp).write_text(html, encoding="utf-8"))
    return path, info


def page(instances, cells, traces, meta, config):
    """(the explorer's HTML text, {cells, instances, traced}: counts)."""
    for col in ("cell", "ic", "seed"):
        if col not in instances:
            raise InputError(f"the instances have no {col!r} column; not a sweep's instances.parquet")
    if "cell" not in cells:
        raise InputError("the cells have no 'cell' column; not a sweep's cells.parquet")
    instances = instances.sort_values(["cell", "ic"], kind="stable").reset_index(drop=True)
    cells = cells.sort_values("cell", kind="stable").reset_index(drop=True)
    cells = cells[cells["cell"].isin(instances["cell"])].reset_index(drop=True)
    axes = swept_axes(cells)
    first = instances.groupby("cell").indices
    cells = cells.assign(_first=[int(first[c][0]) for c in cells["cell"]],
                         _n=[len(first[c]) for c in cells["cell"]])
    setup = {k: (config.get(k) if k in config else _constant(instances, k))
             for k in ("name", "model", "rule", "sensor", "steps", "tc", "ics", "seed", "backend")}
    if setup["steps"] is None and meta:
        setup["steps"] = meta.get("steps")
    if setup["ics"] is None and cells["_n"].nunique() == 1:
        setup["ics"] = int(cells["_n"].iloc[0])
    record = None
    if traces is not None:
        record, blob = encode_traces(instances, cells, traces, meta)
    numeric = [c for c in cells.columns if c not in ("cell", "_first", "_n")
               and pd.api.types.is_numeric_dtype(cells[c]) and not pd.api.types.is_bool_dtype(cells[c])
               and c not in parameter_columns(cells)]
    menu = [c for c in numeric if cells[c].nunique(dropna=True) > 0] + ["majority_class"]
    data = {
        "setup": setup,
        "axes": axes,
        "params": parameter_columns(cells),
        "cells": _columns(cells),
        "instances": _columns(instances[_instance_columns(instances)]),
        "maps": [{"column": c, "title": t} for c, t in MAPS if c in cells],
        "menu": menu,
        "menuDefault": DEFAULT_MENU if DEFAULT_MENU in menu else menu[0],
        "traces": record,
        "commands": commands(config or setup, axes, cells),
        "specs": specs(cells),
    }
    template = (HERE / "explorer.html").read_text(encoding="utf-8")
    parts = {
        "/*@VEGA@*/": _script_safe(vega_bundle()),
        "/*@EXPLORER@*/": _script_safe((HERE / "explorer.js").read_text(encoding="utf-8")),
        "@DATA@": _json_safe(data),
        "@TRACES@": blob if record else "",
        "@TITLE@": _escape(f"{setup.get('name') or 'sweep'}: explorer"),
    }
    missing = [m for m in parts if template.count(m) != 1]
    if missing:
        raise RuntimeError(f"the explorer template needs each of {', '.join(missing)} once")
    # one pass, so that no inserted text is searched for markers
    html = re.sub("|".join(re.escape(m) for m in parts), lambda m: parts[m.group(0)], template)
    traced = sum(record["present"]) if record else 0
    return html, {"cells": len(cells), "instances": len(instances), "traced": traced}


def swept_axes(cells):
    """The quantities that vary over the cells, each {key, label, values}; eps1 and eps2 that are
    equal in every cell are one axis (key eps1, label eps1 = eps2)."""
    varied = [k for k in parameter_columns(cells) if cells[k].nunique() > 1]
    tied = "eps1" in varied and "eps2" in varied and bool((cells["eps1"] == cells["eps2"]).all())
    axes = []
    for k in varied:
        if tied and k == "eps2":
            continue
        label = LABELS["eps"] if tied and k == "eps1" else LABELS.get(k, k)
        axes.append({"key": k, "label": label, "values": sorted(float(v) for v in cells[k].unique())})
    for k in ("a", "eps1"):           # a map needs two axes: a swept quantity or a fixed one
        if len(axes) < 2 and k in cells and k not in [a["key"] for a in axes]:
            tied_fixed = k == "eps1" and "eps2" in cells and bool((cells["eps1"] == cells["eps2"]).all())
            axes.append({"key": k, "label": LABELS["eps"] if tied_fixed else LABELS[k],
                         "values": sorted(float(v) for v in cells[k].unique())})
    return axes


def _constant(df, col):
    if col not in df or df[col].nunique() != 1:
        return None
    v = df[col].iloc[0]
    return v.item() if hasattr(v, "item") else v


def placeholder(key):
    """A parameter's name in the command templates: letters, digits and _ (body.damping -> body__damping)."""
    return key.replace(".", "__")


def _instance_columns(instances):
    known = [c for c in INSTANCE_COLUMNS if c in instances]
    extra = [c for c in instances.columns if c not in known and c not in SETUP_COLUMNS and not c.startswith("body.")]
    return known + extra


def _columns(df):
    """{columns: [...], data: {column: [values]}}: floats rounded to 6 significant digits,
    NaN and infinities as null, numpy scalars as Python ones."""
    out = {}
    for c in df.columns:
        s = df[c]
        if pd.api.types.is_bool_dtype(s):
            out[c] = [bool(v) for v in s]
        elif pd.api.types.is_integer_dtype(s):
            out[c] = [int(v) for v in s]
        elif pd.api.types.is_float_dtype(s):
            v = s.to_numpy(dtype=np.float64)
            keep = c in GRID_KEYS or c.startswith("body.")     # parameters exactly: the command lines re-run them
            out[c] = [None if not math.isfinite(x) else (x if keep else _round(x)) for x in v.tolist()]
        else:
            out[c] = [None if (isinstance(v, float) and not math.isfinite(v)) else str(v) for v in s]
    return {"columns": list(df.columns), "data": out}


def _round(x, digits=6):
    if x == 0.0:
        return 0.0
    return round(x, digits - 1 - int(math.floor(math.log10(abs(x)))))


def encode_traces(instances, cells, traces, meta):
    """({steps, nElements, window, uOutFirstStep, recordBytes, present}, text): one record per
    instance in `instances`' order: 6 float32 little-endian (x lo, x hi, y lo, y hi, u lo, u hi),
    then x of every step, y of every step and u_out (window x N, step-major), each value as
    round(254 (v - lo) / (hi - lo)); the records of cell row j (instances _first .. _first + _n - 1
    of `cells`) zlib-compressed and base64-encoded on line j of the text. An instance with no
    trace gets a record of 255s."""
    arr = trace_files.arrays(traces, meta)
    steps, n_el = arr["xy"].shape[1], arr["u_out"].shape[2]
    window = arr["u_out"].shape[1]
    row = {(int(c), int(i)): k for k, (c, i) in enumerate(zip(arr["cell"], arr["ic"]))}
    order = np.array([row.get((int(c), int(i)), -1) for c, i in zip(instances["cell"], instances["ic"])])
    present = order >= 0
    n = len(order)
    xy = np.full((n, steps, 2), np.nan, np.float32)
    u = np.full((n, window, n_el), np.nan, np.float32)
    xy[present] = arr["xy"][order[present]]
    u[present] = arr["u_out"][order[present]]
    qx, sx = _quantise(xy[:, :, 0])
    qy, sy = _quantise(xy[:, :, 1])
    qu, su = _quantise(u.reshape(n, -1))
    scales = np.stack([sx[:, 0], sx[:, 1], sy[:, 0], sy[:, 1], su[:, 0], su[:, 1]], axis=1)
    records = np.ascontiguousarray(np.concatenate([scales.astype("<f4").view(np.uint8), qx, qy, qu], axis=1))
    lines = [base64.b64encode(zlib.compress(records[f:f + k].tobytes(), 6)).decode("ascii")
             for f, k in zip(cells["_first"], cells["_n"])]
    info = {"steps": int(steps), "nElements": int(n_el), "window": int(window),
            "uOutFirstStep": int(steps - window), "recordBytes": int(records.shape[1]),
            "present": [bool(p) for p in present]}
    return info, "\n".join(lines)


def _quantise(v):
    """(uint8 codes (n, m), (lo, hi) per row (n, 2)) of a float array (n, m) with NaNs."""
    finite = np.isfinite(v)
    lo = np.where(finite, v, np.inf).min(axis=1)
    hi = np.where(finite, v, -np.inf).max(axis=1)
    lo, hi = np.where(np.isfinite(lo), lo, 0.0), np.where(np.isfinite(hi), hi, 0.0)   # rows of NaN only
    span = np.where(hi > lo, hi - lo, 1.0)
    with np.errstate(invalid="ignore"):
        q = np.rint((v - lo[:, None]) / span[:, None] * (MISSING - 1))
    q = np.where(finite, np.clip(q, 0, MISSING - 1), MISSING).astype(np.uint8)
    return q, np.stack([lo, hi], axis=1).astype(np.float32)


def decode_cell(text, info, j):
    """The traces of cell row j as the page decodes them: a list, one (xy (steps, 2), u_out
    (window, N)) per instance of the cell (for tests and for reading an explorer file back)."""
    raw = np.frombuffer(zlib.decompress(base64.b64decode(text.split("\n")[j])), np.uint8)
    steps, w, n_el, size = info["steps"], info["window"], info["nElements"], info["recordBytes"]

    def back(q, lo, hi):
        return np.where(q == MISSING, np.nan, lo + q.astype(np.float64) / (MISSING - 1) * (hi - lo))

    out = []
    for rec in raw.reshape(-1, size):
        s = rec[:24].view("<f4")
        x = back(rec[24:24 + steps], s[0], s[1])
        y = back(rec[24 + steps:24 + 2 * steps], s[2], s[3])
        u = back(rec[24 + 2 * steps:24 + 2 * steps + w * n_el], s[4], s[5]).reshape(w, n_el)
        out.append((np.stack([x, y], axis=1), u))
    return out


def commands(config, axes, cells):
    """Command-line templates that re-run one instance: {run, render}, with {name} placeholders
    for the cell's parameters, {seed}, {ic} and {cell}, filled in by the page (and by str.format).
    The fixed parameters are written out, so the command needs no spec file."""
    params = parameter_columns(cells)
    varied = {k for k in params if cells[k].nunique() > 1}

    def value(k):
        return "{" + placeholder(k) + "}" if k in varied else repr(float(cells[k].iloc[0]))

    setup = [(k, config.get(k)) for k in ("model", "rule", "sensor", "steps", "tc", "reading")
             if config.get(k) is not None]
    backend = config.get("backend")
    if backend not in BACKENDS:       # none recorded, or an older name ("cpu": the batched MuJoCo C)
        backend = "mujoco"
    run = ["python -m cmsweep run"] + [f"--{k} {v}" for k, v in setup]
    run += [f"--{k if k.startswith('body.') else k.replace('_', '-')} {value(k)}" for k in params]
    run += ["--seed {seed}", f"--backend {backend}", "--out cell{cell}_ic{ic}.parquet"]
    toml = [f'{k} = "{v}"' if isinstance(v, str) else f"{k} = {v}" for k, v in setup]
    toml += [f"seed = {config.get('seed') if config.get('seed') is not None else '{seed}'}"]
    toml += [f'"{k}" = {value(k)}' if k.startswith("body.") else f"{k} = {value(k)}" for k in params]
    ic = "{ic}" if config.get("seed") is not None else "0"
    render = ("printf '%s\\n' " + " ".join(f"'{line}'" for line in toml) + " > cell{cell}.toml && "
              f"python -m cmsweep render --spec cell{{cell}}.toml --ic {ic} --out cell{{cell}}_ic{{ic}}.gif")
    return {"run": " ".join(run), "render": render}


def specs(cells):
    """The page's Vega-Lite specs, made with Altair: a map (continuous or class colours) over
    fields the page fills in (_x0.._y1 the cell's rectangle, _v the value, _label its name),
    and the pair of plots of one initial condition (trajectory and cluster plot)."""
    import altair as alt

    tooltip = [alt.Tooltip("cell:Q")] + [
        alt.Tooltip(f"{c}:N") if not pd.api.types.is_numeric_dtype(cells[c]) or pd.api.types.is_bool_dtype(cells[c])
        else alt.Tooltip(f"{c}:Q", format=".4~g")
        for c in cells.columns if c not in ("cell", "_first", "_n")]
    sel = alt.param(name="sel", value=-1)
    pos = dict(x=alt.X("_x0:Q", title="x", scale=alt.Scale(zero=False, nice=False)), x2="_x1:Q",
               y=alt.Y("_y0:Q", title="y", scale=alt.Scale(zero=False, nice=False)), y2="_y1:Q",
               description="_label:N", tooltip=tooltip)
    outline = dict(stroke=alt.condition("datum.cell == sel", alt.value("black"), alt.value("transparent")),
                   strokeWidth=alt.condition("datum.cell == sel", alt.value(2.5), alt.value(0)))
    size = dict(width=210, height=210)
    cont = alt.Chart(alt.Data(name="cells")).mark_rect().encode(
        color=alt.Color("_v:Q", title=None, scale=alt.Scale(scheme="viridis")), **pos, **outline
    ).add_params(sel).properties(**size)
    rect = alt.Chart(alt.Data(name="cells")).mark_rect().encode(
        color=alt.Color("_v:N", title="class", scale=alt.Scale(domain=list(CLASS_COLOURS),
                                                               range=list(CLASS_COLOURS.values()))),
        **pos, **outline).add_params(sel)
    still = alt.Chart(alt.Data(name="cells")).transform_filter("datum._still").mark_point(
        shape="circle", filled=True, size=12, color="black").encode(
        x="_xc:Q", y="_yc:Q", description="_label:N", tooltip=tooltip)
    classes = alt.layer(rect, still).properties(**size)
    traj = alt.Chart(alt.Data(name="traj")).mark_rule(strokeWidth=1.2).encode(
        x=alt.X("x:Q", title="x [m]", scale=alt.Scale(domain=[-1, 1], nice=False)),
        y=alt.Y("y:Q", title="y [m]", scale=alt.Scale(domain=[-1, 1], nice=False)), x2="x2:Q", y2="y2:Q",
        color=alt.Color("step:Q", title="step", scale=alt.Scale(scheme="plasma"))
    ).properties(name="trajectory", width=220, height=220, title="(x, y), the global variable, by step")
    clusters = alt.Chart(alt.Data(name="clusters")).mark_line(strokeWidth=0.8, opacity=0.35, point=True,
                                                              clip=True).encode(
        x=alt.X("i:Q", title="element index i", axis=alt.Axis(tickMinStep=1), scale=alt.Scale(nice=False)),
        y=alt.Y("u:Q", title="u_out", scale=alt.Scale(zero=False)),
        color=alt.Color("step:Q", scale=alt.Scale(scheme="plasma"), legend=None),
        detail="step:N").properties(name="clusters", width=220, height=220, title="cluster plot (last steps)")
    pair = alt.hconcat(traj, clusters).resolve_scale(color="independent")
    out = {}
    for name, chart in (("map", cont), ("classMap", classes), ("ic", pair)):
        spec = chart.to_dict()
        spec.pop("$schema", None)
        out[name] = spec
    return out


@functools.lru_cache(maxsize=1)
def vega_bundle():
    """Vega, Vega-Lite (the version Altair writes) and vega-embed as one script that defines
    window.vega, window.vegaLite and window.vegaEmbed: vl-convert's bundle, as Altair's
    chart.save(inline=True) uses. Bundling takes 1.5 s on the 2-core CPU machine, so the result
    is kept in the user's cache directory (XDG_CACHE_HOME or ~/.cache), per version."""
    from importlib.metadata import version as installed

    from altair.utils._importers import vl_version_for_vl_convert

    version = vl_version_for_vl_convert()
    cache = (pathlib.Path(os.environ.get("XDG_CACHE_HOME") or pathlib.Path.home() / ".cache") / "cmsweep"
             / f"vega-bundle-{installed('vl-convert-python')}-{version}.js")
    try:
        text = cache.read_text(encoding="utf-8")
        if BUNDLE_END in text[-200:]:
            return text
    except (OSError, UnicodeDecodeError):
        pass
    import vl_convert
    text = vl_convert.javascript_bundle(vl_version=version)
    if BUNDLE_END not in text[-200:]:
        raise RuntimeError("vl-convert's bundle does not define window.vegaLite as expected")
    try:
        cache.parent.mkdir(parents=True, exist_ok=True)
        write_atomic(cache, lambda tmp: pathlib.Path(tmp).write_text(text, encoding="utf-8"))
    except OSError:                 # no cache then: the next process bundles again
        pass
    return text


def _script_safe(code):
    """Script code that cannot end the <script> element it is put in ("<\\/" is "</" in a
    string or a regular expression)."""
    return code.replace("</script", "<\\/script").replace("</SCRIPT", "<\\/SCRIPT")


def _json_safe(obj):
    """JSON text for a <script type="application/json"> element: no "<" at all."""
    return json.dumps(obj, allow_nan=False, separators=(",", ":")).replace("<", "\\u003c")


def _escape(text):
    return text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")
