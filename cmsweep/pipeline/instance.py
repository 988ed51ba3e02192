"""One instance end to end (`python -m cmsweep run`): its per-step trace as parquet, with the
run's parameters in the file's metadata."""

import dataclasses

import numpy as np

from cmsweep.engine import simulate
from cmsweep.model.body import load_body
from cmsweep.pipeline.output import check_writable, trace_frame, write_parquet


def describe(setup, params, backend, seed):
    return {"model": setup.model, "rule": setup.rule, "sensor": setup.sensor, "steps": setup.n_steps,
            "reading": setup.reading, "a": params.a, "eps1": params.eps1, "eps2": params.eps2, "seed": seed,
            "backend": backend, "gains": dataclasses.asdict(params.gains), "u0": np.asarray(params.u0).tolist(),
            "body": dict(params.body)}


def run_instance(sweep, backend, out):
    """Initial condition 0 of the sweep's first cell (seed = sweep.seed) on `backend`, written to
    out (parquet; checked before anything runs). Returns (trace, params). The plot beside it is
    the caller's (reports.plots.instance_figure)."""
    out = check_writable(out)
    setup = sweep.setup
    body = load_body(setup.model, setup.tc)
    params = sweep.instance(0, 0, body.n_elements)
    trace = simulate(body, setup, params, backend)
    meta = describe(setup, params, backend, sweep.seed) | {"tc": body.tc, "diverged": bool(trace.diverged)}
    write_parquet(trace_frame(trace, body.tc), out, meta)
    return trace, params
