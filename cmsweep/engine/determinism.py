"""Bit-for-bit reruns of the MJX path on a GPU, on request (`--deterministic`).

By default XLA's GPU kernels are not run-to-run deterministic; the likely sources (not isolated
here) are scatter-adds run with atomics in no fixed order (MJX sums the insect's contact forces so)
and kernels that each process autotunes on its own. Chaos grows the float32 rounding differences
to the size of the motion. Measured on one H100 80GB
(analysis/gpu_determinism.py, 32 ICs x 40 chaos steps): the insect of Fig. 16 differed between two
runs in one process in all 32 ICs (up to 0.03 m); the muscle joint of Fig. 4 was equal within a
process but differed between two processes in all 32 (up to 0.26 m). With XLA's deterministic
ops both were equal to the bit, within and between processes, at a price: the muscle joint's
rollout at the grid's batch of 26,010 ran 4.2x slower (3.5x with the tangent exponent), the
insect at B 32 1.2x. Each default run is still a valid sample of the same chaotic system, so the
default stays fast; a researcher who needs a rerun to give the same parquet asks for it.
"""

import os

from cmsweep.model.params import InputError

FLAG = "--xla_gpu_deterministic_ops=true"


def active():
    """Whether this process asked XLA for deterministic GPU ops."""
    return FLAG in os.environ.get("XLA_FLAGS", "").split()


def request():
    """Ask XLA for deterministic GPU ops in this process. XLA reads XLA_FLAGS once, when JAX starts
    its first backend, so this must come before anything touches a device."""
    if active():
        return
    try:                                   # JAX has no public way to ask; without this one, trust the caller
        from jax._src.xla_bridge import backends_are_initialized
        started = backends_are_initialized()
    except ImportError:
        started = False
    if started:
        raise InputError("--deterministic must be set before JAX starts a device: run the command in a process of its own")
    os.environ["XLA_FLAGS"] = f"{os.environ.get('XLA_FLAGS', '')} {FLAG}".strip()
