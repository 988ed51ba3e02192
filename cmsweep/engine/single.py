"""One instance end to end, on either backend: what `python -m cmsweep run` does."""

import dataclasses

import numpy as np

from cmsweep.model.body import load_body
from cmsweep.engine.reference import run_exact
from cmsweep.model.params import make_params, stack, unstack
from cmsweep.engine.mjx import make_rollout

def run_single(setup, a, eps1, eps2, gains, seed, backend, body=None):
    """Returns (body, params, trace) for one instance; trace arrays are NumPy."""
    body = body or load_body(setup.model, setup.tc)
    params = make_params(a, eps1, eps2, gains, seed, body.n_elements)
    if backend == "cpu":
        trace = run_exact(body, setup, params)
    elif backend == "mjx":
        trace = unstack(make_rollout(body, setup)(stack([params])), 0)
    else:
        raise ValueError(f"unknown backend {backend!r}")
    return body, params, trace


def describe(setup, params, backend, seed):
    return {"model": setup.model, "rule": setup.rule, "sensor": setup.sensor, "steps": setup.n_steps,
            "a": params.a, "eps1": params.eps1, "eps2": params.eps2, "seed": seed, "backend": backend,
            "gains": dataclasses.asdict(params.gains), "u0": np.asarray(params.u0).tolist()}
