"""Compiled MJX programs and where they run: executables compiled ahead of time (so that the
compile is measured apart from the run) and kept per process, through JAX's persistent cache;
a batch split over several devices."""

import time

import jax
import numpy as np
from jax.sharding import Mesh, NamedSharding
from jax.sharding import PartitionSpec as P

from cmsweep.engine import compile_cache


def shard_over_devices(batch, devices):
    """Place a batch with its leading axis split over `devices` (padded with copies of the last
    instance to a multiple of their number). Returns (sharded batch, padding, replicated sharding)."""
    n_dev = len(devices)
    size = len(jax.tree_util.tree_leaves(batch)[0])
    pad = (-size) % n_dev
    if pad:
        batch = jax.tree_util.tree_map(lambda x: np.concatenate([x, np.repeat(x[-1:], pad, axis=0)]), batch)
    mesh = Mesh(np.array(devices), ("batch",))
    return jax.device_put(batch, NamedSharding(mesh, P("batch"))), pad, NamedSharding(mesh, P())


# Compiled executables, one per (body, setup, tangent, batch shapes, devices): compiled ahead of
# time so that the compile time is measured apart from the run (sweep summaries, bench).
EXECUTABLES = {}


def executable(fn, key, *args, exportable=False):
    """(executable, its device memory in bytes, seconds spent compiling it now: 0.0 when cached in
    this process). The XLA compile inside `.compile()` goes through JAX's persistent cache, set up
    here before the first one (engine.compile_cache), so another process finds it on disk; an
    exportable program (one device, the jax implementation) is also traced and lowered once for
    all processes (compile_cache.lowered). The seconds count tracing, lowering and compiling."""
    if key in EXECUTABLES:
        return *EXECUTABLES[key], 0.0
    compile_cache.enable()
    t = time.perf_counter()
    lowered, restructure = compile_cache.lowered(fn, compile_cache.program_key(key), args) if exportable else (fn.lower(*args), None)
    compiled = lowered.compile()
    exe = compiled if restructure is None else \
        (lambda *a: restructure(compiled(*jax.tree_util.tree_leaves(a))))
    EXECUTABLES[key] = exe, memory_bytes(compiled)
    return *EXECUTABLES[key], time.perf_counter() - t


def memory_bytes(exe):
    """Arguments + outputs + temporaries of a compiled executable, from XLA's memory analysis (per
    device; NaN where the backend does not report it): what one call needs, unlike the process-wide
    peak counter."""
    try:
        m = exe.memory_analysis()
        return float(m.argument_size_in_bytes + m.output_size_in_bytes + m.temp_size_in_bytes)
    except Exception:                  # backends without memory analysis
        return float("nan")
