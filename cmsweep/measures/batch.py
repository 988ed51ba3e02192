"""Running a per-run NumPy function over a large batch: in chunks, on all cores.

The measures are elementwise over runs, so a batch can be cut into chunks of runs and each chunk
computed on its own: the chunks keep the temporaries of a chunk in the cores' caches, and since
NumPy releases the GIL inside its loops, threads over chunks use every core. Each run's numbers
come from the same operations whatever the chunk, so the result does not depend on the chunk
size or the number of threads.
"""

import concurrent.futures
import os

import numpy as np

CHUNK = 64            # runs per chunk: the lag products of 64 runs (310 x 60 each) fit in L2
_POOL = None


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


def map_runs(fn, arrays, out_shapes, chunk=CHUNK):
    """fn(*chunk_arrays) -> tuple of arrays whose first axis is the chunk's runs, over the
    leading axis of every array of `arrays` (all of one length B). out_shapes: the per-run shape
    and dtype of each output, [(shape, dtype), ...]. Returns the outputs for the whole batch."""
    B = len(arrays[0])
    outs = [np.empty((B, *shape), dtype) for shape, dtype in out_shapes]

    def one(s):
        for o, r in zip(outs, fn(*(a[s:s + chunk] for a in arrays))):
            o[s:s + chunk] = r

    spans = range(0, B, chunk)
    n = min(threads(), len(spans))
    if n <= 1:
        for s in spans:
            one(s)
    else:
        list(_pool(n).map(one, spans))        # list(): re-raises a chunk's exception here
    return outs
