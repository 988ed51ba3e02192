"""JAX's persistent compilation cache, so that a sweep repeated in a new process loads its
compiled rollout from disk instead of compiling it again (docs/performance.md#compilation-cache).

Where, from the environment variable CMSWEEP_COMPILE_CACHE:
  unset        $XDG_CACHE_HOME/cmsweep/jax, or ~/.cache/cmsweep/jax without XDG_CACHE_HOME;
               a directory already given to JAX (JAX_COMPILATION_CACHE_DIR) is kept instead
  a path       that directory (created if missing)
  off          no persistent cache in this process (also 0, no, false, none or empty)

`enable()` sets JAX's `jax_compilation_cache_dir` once per process, before the MJX engine's
first compile (engine.mjx). That is all JAX 0.10 needs, on the CPU as on GPUs, with one threshold
lowered: a program is written once its compile takes MIN_COMPILE_S (JAX's default 1 s left out the
analysis's rhythm programs, 0.5-0.9 s each on the 2-core CPU, compiled again by every new
process: 2 of the 3 s of a new process's first `analyse` of 64 runs there); the many tiny
eager-op programs stay out. A threshold set in the environment
(JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS) is kept. `..._min_entry_size_bytes` stays 0 (no size
floor). Entries are keyed by JAX on the lowered program, the XLA flags, the backend and the
devices, so a changed program or --deterministic never loads a stale one.

JAX's cache holds XLA executables only, and tracing and lowering the MJX rollout (Python) cost
about 10 s of a process's compile (2-core CPU: 10.5 s of 11.3 s with the XLA cache warm). So
`lowered` also keeps each rollout as an exported program (jax.export: its StableHLO, serialised)
in DIR/exported, under a digest of everything the program depends on (the caller's key: the
body, the setup, the shapes, the devices, the library versions and cmsweep's own source); a new
process deserialises it instead of tracing. A file that does not load is exported again.
"""

import dataclasses
import hashlib
import os
import pathlib
import pickle
import sys

ENV = "CMSWEEP_COMPILE_CACHE"
MIN_COMPILE_S = 0.2     # seconds of compile from which a program is written (module docstring)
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
    if "JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS" not in os.environ:
        jax.config.update("jax_persistent_cache_min_compile_time_secs", MIN_COMPILE_S)
    _state["dir"] = path
    return path


def active_dir():
    """The directory enable() set up in this process, or None (off, or not set up yet)."""
    return _state["dir"]


def source_digest():
    """sha256 of cmsweep's Python source: part of every exported program's key, so that a changed
    engine never loads a program exported by another version."""
    if "source" not in _state:
        h = hashlib.sha256()
        root = pathlib.Path(__file__).resolve().parent.parent
        for f in sorted(root.rglob("*.py")):
            h.update(str(f.relative_to(root)).encode() + b"\0" + f.read_bytes())
        _state["source"] = h.hexdigest()
    return _state["source"]


def lowered(fn, key, args):
    """(lowered, restructure) of the jitted fn for args, through the exported program saved for
    key (a string naming everything fn's program depends on) when the cache is on: `lowered` is
    the exported program's lowering over the flattened args, restructure(outputs) rebuilds fn's
    result from the compiled call's outputs. Without a cache directory: (fn.lower(*args), None)."""
    import jax

    if active_dir() is None:
        return fn.lower(*args), None
    leaves, in_tree = jax.tree_util.tree_flatten(args)
    path = pathlib.Path(active_dir()) / "exported" / hashlib.sha256(key.encode()).hexdigest()
    try:
        blob, out_tree = pickle.loads(path.read_bytes())
        exported = jax.export.deserialize(bytearray(blob))
    except Exception:                      # none yet, or damaged: export it (again)
        trees = []

        def flat(*xs):
            out, tree = jax.tree_util.tree_flatten(fn(*jax.tree_util.tree_unflatten(in_tree, xs)))
            trees.append(tree)
            return out

        exported = jax.export.export(jax.jit(flat))(*leaves)
        out_tree = trees[0]
        try:
            blob = pickle.dumps((bytes(exported.serialize()), out_tree))
        except ImportError:                # serialising needs flatbuffers (a dependency)
            blob = None
        if blob is not None:
            path.parent.mkdir(parents=True, exist_ok=True)
            part = path.with_suffix(f".{os.getpid()}.part")
            part.write_bytes(blob)
            os.replace(part, path)              # whole or not at all, whatever runs beside it
    return jax.jit(exported.call).lower(*leaves), lambda outs: jax.tree_util.tree_unflatten(out_tree, outs)


def program_key(key):
    """A process-independent string for an executable's key (body, setup, tangent, changed leaves,
    shapes, devices, impl): the body by its compiled MuJoCo model's bytes and its other fields,
    with the versions of JAX, MuJoCo and cmsweep's source."""
    import jax
    import mujoco
    import numpy as np

    body, *rest = key
    parts = []
    for f in dataclasses.fields(body):
        v = getattr(body, f.name)
        if isinstance(v, mujoco.MjModel):
            buf = np.empty(mujoco.mj_sizeModel(v), np.uint8)
            mujoco.mj_saveModel(v, None, buf)
            v = hashlib.sha256(buf.tobytes()).hexdigest()
        elif isinstance(v, np.ndarray):
            v = (v.shape, v.dtype.str, v.tolist())
        parts.append(f"{f.name}={v!r}")
    versions = (jax.__version__, mujoco.__version__, source_digest())
    return repr((parts, rest, versions, [d.device_kind for d in jax.local_devices()]))
