"""Independent pieces of work as Ray tasks: the chunks of a sweep (pipeline.sweep) and the claims
of `reproduce`, on a Ray cluster (docs/performance.md, "A sweep on a Ray cluster").

Ray is an optional extra (`pip install -e ".[ray]"`) and is imported only here, only when a
command is given `--ray`. A task writes its result to the shared output directory itself
(atomically, as a one-process run does) and returns only its timings: the driver learns that a
piece is done from the task, and reads and checks the file as a resumed run does. The results so
never pass through the driver's memory or Ray's object store, and a driver that dies loses
nothing that a task finished.
"""

import contextlib
import logging
import os

from cmsweep.errors import InputError

MAX_RETRIES = 3       # a task that fails (an exception, or its worker or node dies) runs again, up to 3 more times
CORES_PER_TASK = 4    # default cores of a CPU task (the mujoco backend's threads), at most a node's


class TaskFailed(Exception):
    """A task that failed on every try; the message names it and the first line of its error."""


def _ray():
    try:
        import ray
    except ImportError:
        raise InputError('--ray needs Ray, an optional extra: pip install -e ".[ray]"') from None
    return ray


@contextlib.contextmanager
def connect(address):
    """Connected to the Ray cluster at address ("local": start one on this machine, "auto": the
    one `ray start` started here) for the block; one this process is connected to already (a
    test's) is used as it is. A cluster started here is shut down at the end."""
    ray = _ray()
    started = False
    if not ray.is_initialized():
        try:
            ray.init(address=address, include_dashboard=False, logging_level=logging.WARNING)
        except (ConnectionError, RuntimeError, ValueError) as err:
            first = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
            raise InputError(f"cannot connect to the Ray cluster at {address!r}: {first}") from None
        started = True
    try:
        yield
    finally:
        if started:
            ray.shutdown()


def cluster_gpus():
    """GPUs of the connected cluster, all nodes together."""
    return int(_ray().cluster_resources().get("GPU", 0))


def cores_per_task(requested=None):
    """Cores a CPU task asks for: `requested`, or CORES_PER_TASK, at most the largest node's (a
    task that asks for more than any node has would never start)."""
    nodes = [n["Resources"].get("CPU", 0) for n in _ray().nodes() if n.get("Alive")]
    largest = int(max(nodes, default=1)) or 1
    if requested is not None:
        if requested < 1:
            raise InputError("--ray-cpus must be at least 1")
        if requested > largest:
            raise InputError(f"--ray-cpus {requested}: no node of the cluster has more than {largest} cores")
        return requested
    return min(CORES_PER_TASK, largest)


def forwarded_env():
    """The driver's environment that its tasks get too: cmsweep's own variables (the compile
    cache, the bodies folder) and XLA_FLAGS (--deterministic)."""
    return {k: v for k, v in os.environ.items() if k.startswith("CMSWEEP_") or k == "XLA_FLAGS"}


def map_tasks(fn, items, resources, max_retries=None, name=str):
    """Run fn(item) for every item as a Ray task asking for `resources` (e.g. {"num_gpus": 1} or
    {"num_cpus": 4}), scheduled by Ray as resources free up anywhere in the cluster; a failed
    task is retried up to max_retries (default MAX_RETRIES) times. Yields (item, fn(item)) as each finishes, in any
    order; TaskFailed (naming name(item)) if one failed on every try, after which the tasks still
    running are cancelled. fn and items must pickle (a module-level function or a dataclass)."""
    ray = _ray()
    max_retries = MAX_RETRIES if max_retries is None else max_retries
    items = list(items)
    if not items:
        return
    remote = ray.remote(_call).options(max_retries=max_retries, retry_exceptions=True,
                                       runtime_env={"env_vars": forwarded_env()}, **resources)
    fn_ref = ray.put(fn)
    pending = {remote.remote(fn_ref, item): item for item in items}
    try:
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1)
            item = pending.pop(done[0])
            try:
                result = ray.get(done[0])
            except ray.exceptions.RayError as err:
                cause = getattr(err, "cause", None) or err
                first = str(cause).strip().splitlines()[0] if str(cause).strip() else type(cause).__name__
                raise TaskFailed(f"{name(item)} failed {max_retries + 1} time(s); last: "
                                 f"{type(cause).__name__}: {first}") from None
            yield item, result
    finally:
        for ref in pending:
            ray.cancel(ref, force=True)


def _call(fn, item):
    return fn(item)
