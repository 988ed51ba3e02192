"""Running a per-run NumPy function over a large batch: in chunks, on all cores.

The measures are elementwise over runs, so a batch can be cut into chunks of runs and each chunk
computed on its own: a chunk's temporaries stay in the cores' caches, and since NumPy releases
the GIL inside its loops, threads over chunks use every core. Each run's numbers come from the
same operations whatever the chunk, so the result does not depend on the chunk size or the
number of threads.
"""

import concurrent.futures
import os
import threading

import numpy as np

from cmsweep.engine import compile_cache

# Runs per chunk. A chunk of the host's columns costs a few milliseconds of Python that holds the
# GIL whatever its size (the patterns' loops, NumPy's per-call overhead), which threads run one
# chunk at a time; its arrays must still fit the caches. measures.table.host_columns, one thread of
# the 2-core CPU, 8,192 runs: 0.25 ms a run at 64, 0.14 at 128, 0.135 at 256, 0.14 at 512.
CHUNK = 256
_POOL = None
_INSIDE = threading.local()     # set in the pool's threads: a nested map_runs runs in its caller


def threads():
    """Cores this process may use; CMSWEEP_ANALYSE_THREADS caps it (1: no thread pool)."""
    n = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1
    cap = os.environ.get("CMSWEEP_ANALYSE_THREADS")
    return max(1, min(n, int(cap))) if cap else n


def _pool(n):
    global _POOL
    if _POOL is None or _POOL._max_workers != n:
        _POOL = concurrent.futures.ThreadPoolExecutor(n, thread_name_prefix="cmsweep-analyse")
    return _POOL


def map_runs(fn, arrays, chunk=None):
    """fn(*chunk_arrays) -> a dict or tuple of arrays whose first axis is the chunk's runs, over
    the leading axis of every array of `arrays` (all of one length B); the chunks' results
    joined in order, of the same structure."""
    B, chunk = len(arrays[0]), chunk or CHUNK
    spans = range(0, max(B, 1), chunk)

    def one(s):
        _INSIDE.on = True
        try:
            return fn(*(a[s:s + chunk] for a in arrays))
        finally:
            _INSIDE.on = False

    n = min(threads(), len(spans))
    if n <= 1 or getattr(_INSIDE, "on", False) or B <= chunk:
        parts = [fn(*(a[s:s + chunk] for a in arrays)) for s in spans]
    else:
        parts = list(_pool(n).map(one, spans))
    if len(parts) == 1:
        return parts[0]
    if isinstance(parts[0], dict):
        return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
    return tuple(np.concatenate(c) for c in zip(*parts))


def row_sums(values, n):
    """values[b, :n[b]].sum() for every row b of values (B, T), to the bit as NumPy sums that
    row prefix alone: its pairwise summation depends on the count, so rows of one count are
    summed together, each as a row of its own."""
    out = np.zeros(len(values))
    for k in np.unique(n):
        rows = n == k
        out[rows] = values[rows, :k].sum(axis=-1)
    return out


def start_in_chunks(run, batch, size):
    """Dispatch a jitted run(chunk) -> tuple of arrays over batch (B, ...) in chunks of `size`
    rows, the last padded with copies of the batch's last row so that one compiled shape serves
    all; returns at once (JAX computes asynchronously, on a GPU while the host works) a waiter:
    wait() returns the outputs joined, as NumPy arrays of B rows; wait(rows), rows a slice of
    the batch, returns those rows only, waiting only for the chunks that hold them (a consumer
    that goes through the batch in order starts before the device has finished). The compile
    goes through the persistent cache (engine.compile_cache), so a new process loads it from
    disk."""
    compile_cache.enable()
    B = len(batch)
    if B == 0:
        parts = [run(batch)]
        return lambda rows=None: tuple(np.asarray(x) for x in parts[0])
    padded = np.concatenate([batch, np.repeat(batch[-1:], (-B) % size, axis=0)])
    parts = [run(padded[s:s + size]) for s in range(0, len(padded), size)]

    def wait(rows=None):
        lo, hi, _ = (rows or slice(0, B)).indices(B)
        first = min(lo // size, len(parts) - 1)
        last = max(first, (hi - 1) // size)
        held = [[np.asarray(x) for x in parts[k]] for k in range(first, last + 1)]
        return tuple(np.concatenate(c)[lo - first * size:hi - first * size] for c in zip(*held))

    return wait


def ready(arrays):
    """A waiter like start_in_chunks' for arrays already computed."""
    return lambda rows=None: tuple(arrays) if rows is None else tuple(a[rows] for a in arrays)
