"""Running a per-run NumPy function over a large batch: in chunks, on all cores.

The measures are elementwise over runs, so a batch can be cut into chunks of runs and each chunk
computed on its own: a chunk's temporaries stay in the cores' caches. Each run's numbers come
from the same operations whatever the chunk, so the result does not depend on the chunk size, the
number of workers or their kind.

Two kinds of workers. Threads: NumPy releases the GIL inside its loops, but a chunk of the host's
columns also runs Python (the patterns' loop over windows, NumPy's per-call overhead) that holds
it, about a third of a chunk's time on one core of the 2-core CPU, so threads stop gaining at a
few cores. Worker processes (cmsweep.processes' kept pool) share no GIL: the batch's arrays go
to them once through a file in shared memory, each chunk's small inputs by pickle. map_runs uses
processes where the caller's fn allows it (a module-level function) and the machine has
PROCESSES_FROM cores or more, except in a worker process of a pool itself.
"""

import concurrent.futures
import importlib
import multiprocessing
import os
import shutil
import tempfile
import threading

import numpy as np

from cmsweep import processes
from cmsweep.engine import compile_cache

# Runs per chunk. A chunk of the host's columns costs a few milliseconds of Python that holds the
# GIL whatever its size (the patterns' loops, NumPy's per-call overhead), which threads run one
# chunk at a time; its arrays must still fit the caches. measures.table.host_columns, one thread of
# the 2-core CPU, 8,192 runs: 0.25 ms a run at 64, 0.14 at 128, 0.135 at 256, 0.14 at 512.
CHUNK = 256
# Cores from which map_runs hands chunks to worker processes rather than threads (where its
# caller allows). On the 2-core CPU two processes were no faster than two threads (0.87 s against
# 0.77 s for the host's columns of 8,192 runs, the arrays pickled); with a third of a chunk's time
# under the GIL, threads gain at most about 3x however many cores there are.
PROCESSES_FROM = 4
_POOL = None
_STARTED = None                 # the worker processes start_workers started (their number)
_INSIDE = threading.local()     # set in the pool's threads and processes: a nested map_runs runs in its caller


def threads():
    """Cores this process may use; CMSWEEP_ANALYSE_THREADS caps it (1: no thread pool)."""
    n = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1
    cap = os.environ.get("CMSWEEP_ANALYSE_THREADS")
    return max(1, min(n, int(cap))) if cap else n


def workers():
    """The kind of workers map_runs uses where its caller allows processes: "processes" or
    "threads". CMSWEEP_ANALYSE_WORKERS sets it; by default processes from PROCESSES_FROM cores."""
    kind = os.environ.get("CMSWEEP_ANALYSE_WORKERS")
    if kind not in (None, "", "threads", "processes"):
        raise ValueError(f"CMSWEEP_ANALYSE_WORKERS must be threads or processes, not {kind!r}")
    if multiprocessing.parent_process() is not None:     # a worker of a pool already: no pool of its own
        return "threads"
    return kind or ("processes" if threads() >= PROCESSES_FROM else "threads")


def _pool(n):
    global _POOL
    if _POOL is None or _POOL._max_workers != n:
        _POOL = concurrent.futures.ThreadPoolExecutor(n, thread_name_prefix="cmsweep-analyse")
    return _POOL


def _ready_worker(module):
    importlib.import_module(module)      # the measures a worker will run: their imports, once


def start_workers(module):
    """Start the worker processes (cmsweep.processes' kept pool) on a thread of their own, each
    importing `module` (the caller's, whose functions the chunks will run), so that their start
    (a second or so each: a fresh interpreter and its imports) overlaps the caller's own work,
    such as a simulation before its analysis; nothing where threads are the workers or the
    processes are up."""
    global _STARTED
    n = threads()
    if workers() != "processes" or _STARTED == n:
        return
    _STARTED = n

    def start():
        with processes.pool(n, keep=True) as executor:
            for f in [executor.submit(_ready_worker, module) for _ in range(n)]:
                f.result()

    threading.Thread(target=start, name="cmsweep-start-workers", daemon=True).start()


def _chunk_in_process(fn, paths, rows, extra):
    _INSIDE.on = True              # a map_runs inside fn runs here, not on a pool of its own
    arrays = [np.load(p, mmap_mode="r")[rows] for p in paths]
    return fn(*arrays, *extra)


def map_runs(fn, arrays, chunk=None, inputs=None, allow_processes=False):
    """fn(*chunk_arrays, *inputs(rows)) -> a dict or tuple of arrays whose first axis is the
    chunk's runs, over the leading axis of every array of `arrays` (all of one length B); the
    chunks' results joined in order, of the same structure. inputs(rows), rows a slice of the
    batch: a chunk's further arguments (default none), asked for in the worker thread, or for
    worker processes in this one before the chunk is handed out. allow_processes: fn is a
    module-level function, so the chunks may go to worker processes (see workers())."""
    B, chunk = len(arrays[0]), chunk or CHUNK
    chunks = [slice(s, min(s + chunk, B)) for s in range(0, max(B, 1), chunk)]
    inputs = inputs or (lambda rows: ())

    def one(rows):
        _INSIDE.on = True
        try:
            return fn(*(a[rows] for a in arrays), *inputs(rows))
        finally:
            _INSIDE.on = False

    n = min(threads(), len(chunks))
    if n <= 1 or getattr(_INSIDE, "on", False) or B <= chunk:
        parts = [fn(*(a[rows] for a in arrays), *inputs(rows)) for rows in chunks]
    elif allow_processes and workers() == "processes":
        parts = _map_on_processes(fn, arrays, chunks, inputs)
    else:
        parts = list(_pool(n).map(one, chunks))
    if len(parts) == 1:
        return parts[0]
    if isinstance(parts[0], dict):
        return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
    return tuple(np.concatenate(c) for c in zip(*parts))


def _map_on_processes(fn, arrays, chunks, inputs):
    """map_runs' chunks on the worker processes: the arrays written once to a folder in shared
    memory (/dev/shm where it has room: a container's may hold only 64 MB; else the temporary
    folder), which each worker maps; removed when the chunks are done."""
    need = sum(np.asarray(a).nbytes for a in arrays) * 1.1 + 2**20
    shm = "/dev/shm" if os.path.isdir("/dev/shm") and shutil.disk_usage("/dev/shm").free > need else None
    folder = tempfile.mkdtemp(prefix="cmsweep-runs-", dir=shm)
    try:
        paths = []
        for i, a in enumerate(arrays):
            paths.append(os.path.join(folder, f"{i}.npy"))
            np.save(paths[-1], np.ascontiguousarray(a))
        with processes.pool(threads(), keep=True) as pool:
            futures = [pool.submit(_chunk_in_process, fn, paths, rows, inputs(rows)) for rows in chunks]
            return [f.result() for f in futures]
    finally:
        shutil.rmtree(folder, ignore_errors=True)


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
