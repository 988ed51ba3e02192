"""The Python API, for notebooks and scripts: the same calls the command line makes.

    import cmsweep
    df = cmsweep.grid(a="1.5:1.6:0.1", eps="0.1", ics=2, steps=60)     # instances, one row each
    body = cmsweep.load_body("muscle_joint")
    exp = cmsweep.PRESETS["fig4"]
    setup = cmsweep.Setup(exp.model, exp.rule, exp.sensor, 310)
    trace = cmsweep.simulate(body, setup, [exp.params(s, body.n_elements) for s in range(4)],
                             backend="mujoco", tangent=True)
    cmsweep.analyse(trace, body)                                          # the same columns as df
"""

import pathlib
import tempfile

import numpy as np
import pandas as pd

from cmsweep.errors import InputError
from cmsweep.config.spec import sweep_from
from cmsweep.measures import table


def sweep_dir(out, sweep):
    """The output directory of a sweep (default results/NAME), refused early if it cannot be one."""
    out = pathlib.Path(out or pathlib.Path("results") / sweep.name)
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out} is a file, not a directory")
    parent = out.parent if str(out.parent) else pathlib.Path(".")
    if not out.exists() and not parent.exists() and parent != pathlib.Path("results"):
        raise InputError(f"cannot create {out}: {parent} does not exist")
    return out


def make_sweep(spec=None, **options):
    """The Sweep that `grid` would run: a spec file (path) and options (as grid's)."""
    return sweep_from(spec, options, "fig7", table.MIN_STEPS)


def grid(spec=None, out=None, *, backend="auto", chunk=None, overwrite=False, quiet=True, traces=True, **options):
    """Run (or resume) a sweep and return its instances as a DataFrame, one row per instance.

    spec: a sweep spec file (sweeps/NAME.toml) or None; options: grid's flags with underscores
    (a="1.3:1.8", eps="0:0.5", eps1, eps2, g_u, ..., ics=10, seed=0, rule, sensor, model, steps,
    tc, tangent, preset, name), overriding the spec. out: the output directory (instances.parquet,
    cells.parquet, traces.parquet unless traces=False, fig7.png, explore.html, run.json); None runs
    in a temporary directory that is removed after."""
    sweep = make_sweep(spec, **options)
    from cmsweep.pipeline.sweep import run_sweep
    if out is None:
        with tempfile.TemporaryDirectory(prefix="cmsweep-") as tmp:
            return run_sweep(sweep, pathlib.Path(tmp) / sweep.name, backend, chunk, overwrite, quiet,
                             traces=traces)[0]
    from cmsweep.reports.sweep_figures import draw_sweep
    out = sweep_dir(out, sweep)
    instances, cells, _ = run_sweep(sweep, out, backend, chunk, overwrite, quiet, traces=traces)
    draw_sweep(out, sweep, instances, cells)
    return instances


def analyse(trace, body):
    """Every per-instance measure of a Trace (batched, or one instance) as a DataFrame."""
    if np.ndim(trace.diverged) == 0:
        from cmsweep.model.trace import stack_traces
        trace = stack_traces([trace])
    return pd.DataFrame(table.analyse(trace, body.tc, body))
