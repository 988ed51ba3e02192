"""JAX's persistent compilation cache, so that a sweep repeated in a new process loads its
compiled rollout from disk instead of compiling it again (docs/performance.md#compilation-cache).

Where, from the environment variable CMSWEEP_COMPILE_CACHE:
  unset        $XDG_CACHE_HOME/cmsweep/jax, or ~/.cache/cmsweep/jax without XDG_CACHE_HOME;
               a directory already given to JAX (JAX_COMPILATION_CACHE_DIR) is kept instead
  a path       that directory (created if missing)
  off          no persistent cache in this process (also 0, no, false, none or empty)

`enable()` sets JAX's `jax_compilation_cache_dir` once per process, before the MJX engine's
first compile (engine.mjx). That is all JAX 0.10 needs, on the CPU as on GPUs: its thresholds are
kept (`jax_persistent_cache_min_compile_time_secs` 1 s: the rollouts take several seconds to
compile and are written, the many tiny eager-op programs are not; `..._min_entry_size_bytes` 0:
no size floor). The cache holds XLA executables only: tracing and lowering the rollout (Python)
still happen in every process. Entries are keyed by JAX on the lowered program, the XLA flags,
the backend and the devices, so a changed program or --deterministic never loads a stale one.
"""

import os
import sys

ENV = "CMSWEEP_COMPILE_CACHE"
OFF = ("off", "0", "no", "false", "none", "")

_state = {"set_up": False, "dir": None}


def default_dir():
    """The per-user cache directory (XDG base directory layout)."""
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return os.path.join(base, "cmsweep", "jax")


def requested_dir():
    """The directory CMSWEEP_COMPILE_CACHE asks for: None when off, "" when unset (the default)."""
    value = os.environ.get(ENV)
    if value is None:
        return ""
    if value.strip().lower() in OFF:
        return None
    return os.path.abspath(os.path.expanduser(value.strip()))


def enable():
    """Set up the persistent cache for this process (once; later calls return the first answer).
    Returns the cache directory, or None when it is off or cannot be written (one warning line)."""
    if _state["set_up"]:
        return _state["dir"]
    import jax

    _state["set_up"] = True
    path = requested_dir()
    if path is None:
        jax.config.update("jax_enable_compilation_cache", False)
        return None
    if path == "":
        path = jax.config.jax_compilation_cache_dir or default_dir()
    try:
        os.makedirs(path, exist_ok=True)
        if not os.access(path, os.W_OK | os.X_OK):
            raise PermissionError(f"not writable: {path}")
    except OSError as e:
        print(f"cmsweep: warning: compilation cache off ({e}); set {ENV}=DIR or {ENV}=off", file=sys.stderr)
        return None
    jax.config.update("jax_compilation_cache_dir", path)
    _state["dir"] = path
    return path


def active_dir():
    """The directory enable() set up in this process, or None (off, or not set up yet)."""
    return _state["dir"]
