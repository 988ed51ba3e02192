"""Several processes of one sweep: start jax.distributed so that each learns its index (the
chunks are shared by index in pipeline.sweep)."""

from cmsweep.errors import InputError


def start(auto=False, coordinator=None, num_processes=None, process_id=None):
    """jax.distributed.initialize() from the cluster environment (auto: SLURM and the like), or
    from an explicit coordinator HOST:PORT, process count and index; nothing when none is given."""
    explicit = (coordinator, num_processes, process_id)
    if not auto and all(v is None for v in explicit):
        return
    if not auto and any(v is None for v in explicit):
        raise InputError("--coordinator, --num-processes and --process-id go together")
    if num_processes is not None and not 0 <= process_id < num_processes:
        raise InputError("--process-id must be in [0, --num-processes)")
    import jax
    try:
        if auto and all(v is None for v in explicit):
            jax.distributed.initialize()
        else:
            jax.distributed.initialize(coordinator, num_processes, process_id)
    except (RuntimeError, ValueError) as err:
        raise InputError(f"jax.distributed could not start: {str(err).splitlines()[0]}") from None
