"""Host work spread over worker processes: one pool definition for every layer (building a
generation's per-instance models, judging its candidates).

Each worker is a fresh interpreter (forkserver), not a fork of this process and its device
runtime: the server is started by fork + exec, which JAX's warning about os.fork does not concern.
Workers compute on the host (JAX on its CPU), leaving the device to the parent process.
"""

import atexit
import concurrent.futures
import contextlib
import multiprocessing
import os
import warnings


# Niceness of host workers that run beside a process driving a device. XLA's GPU loops send
# every iteration's predicate through the host, so the driving process must get a core when it
# asks: work the device's next call waits for (its instance models, the claims' predicates)
# yields to it, and work nothing waits for until a generation ends (the rest states) yields to both.
BESIDE_NICE = 5
BEHIND_NICE = 10


def cores():
    """The cores this process may run on."""
    return len(os.sched_getaffinity(0))


def workers_for(n_items, per_worker):
    """Processes for n_items of work: one per core, as many as have per_worker items each (a
    process costs about a second to start); 1 means this process does the work."""
    return max(1, min(cores(), n_items // per_worker))


def _start_on_host(nice=0):
    # no device for a worker: MuJoCo Warp, whose models a search on warp builds here, looks for
    # CUDA devices when it starts, and a context of its own would take the parent's device memory
    os.environ["CUDA_VISIBLE_DEVICES"] = ""
    import jax
    jax.config.update("jax_platforms", "cpu")
    if nice:
        os.nice(nice)


# Pools kept for this process's life, (workers, nice) -> ProcessPoolExecutor (pool(keep=True)),
# shut down at its exit while the interpreter is whole (not collected during its teardown).
_KEPT = {}


@atexit.register
def _shut_kept():
    while _KEPT:
        _KEPT.popitem()[1].shutdown(wait=True, cancel_futures=True)


@contextlib.contextmanager
def pool(workers, nice=0, keep=False):
    """A ProcessPoolExecutor of `workers` fresh host processes (module docstring), each `nice`
    (added to its niceness: work that should yield the cores to other host work). keep: the same
    processes serve the next pool(keep=True) of this size and niceness, which a search's every
    generation asks for (16 processes starting and importing MJX cost seconds each time); a kept
    pool one of whose processes died is dropped, and the next starts afresh."""
    with warnings.catch_warnings():      # processes start at a submit: inside every use of a kept pool
        warnings.filterwarnings("ignore", message=r"os\.fork\(\) was called", category=RuntimeWarning)
        if not keep:
            with _executor(workers, nice) as executor:
                yield executor
            return
        executor = _KEPT.get((workers, nice))
        if executor is None:
            executor = _KEPT[workers, nice] = _executor(workers, nice)
        try:
            yield executor
        except concurrent.futures.process.BrokenProcessPool:
            _KEPT.pop((workers, nice), None)
            executor.shutdown(wait=False, cancel_futures=True)
            raise


def _executor(workers, nice):
    return concurrent.futures.ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("forkserver"),
                                                  initializer=_start_on_host, initargs=(nice,))


def map_spread(fn, items, workers):
    """[fn(item) for item in items], in `workers` processes where more than one (fn and the items
    must pickle), in order."""
    items = list(items)
    if workers <= 1 or len(items) <= 1:
        return [fn(item) for item in items]
    with pool(workers) as executor:
        return list(executor.map(fn, items, chunksize=max(1, len(items) // (4 * workers))))
