"""`--backend auto`: per body and kind of device, the backend that `bench` measured fastest.

`bench` records, for every body it timed, each backend's best closed-loop rate (instance-steps/s;
the tangent rows and the open-loop replays are not backends) under this process's JAX device, in
fastest.json in the per-user cache directory ($XDG_CACHE_HOME/cmsweep, or ~/.cache/cmsweep; the
file CMSWEEP_FASTEST names instead): {device: {model: {backend: rate}}}. A later bench on the
same device replaces that device's entries for the bodies it timed. `choose` takes the fastest
measured backend that can run in this process (warp only with warp-lang installed); with nothing
measured for the body on this device it falls back to mjx on a GPU or TPU and mujoco on a CPU.
"""

import json
import os
import pathlib

ENV = "CMSWEEP_FASTEST"


def path():
    if os.environ.get(ENV):
        return pathlib.Path(os.path.expanduser(os.environ[ENV]))
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return pathlib.Path(base) / "cmsweep" / "fastest.json"


def device():
    """This process's JAX device kind, 'gpu:NVIDIA H100 80GB HBM3' or 'cpu:cpu'."""
    import jax
    d = jax.local_devices()[0]
    return f"{d.platform}:{getattr(d, 'device_kind', '')}"


def load():
    """The recorded rates, {} when there are none or the file is unreadable."""
    try:
        data = json.loads(path().read_text())
    except (OSError, ValueError):
        return {}
    return data if isinstance(data, dict) else {}


def record(rows):
    """Add a bench run's rows (dicts with model, backend, rate; a backend 'mujoco (16 cores)' counts
    as mujoco) to the file for this device. Returns {model: fastest backend}."""
    from cmsweep.atomic import write_json
    rates = {}
    for r in rows:
        name = r["backend"].split(" ")[0]
        if r.get("model") and name in RUNNABLE and not r.get("tangent", False):
            per = rates.setdefault(r["model"], {})
            per[name] = max(per.get(name, 0.0), float(r["rate"]))
    data = load()
    data.setdefault(device(), {}).update(rates)
    path().parent.mkdir(parents=True, exist_ok=True)
    write_json(path(), data, indent=1)
    return {m: max(per, key=per.get) for m, per in rates.items()}


def _warp_installed():
    from cmsweep.engine.mjx import warp_missing
    return warp_missing() is None


RUNNABLE = {"mjx": lambda: True, "warp": _warp_installed, "mujoco": lambda: True, "reference": lambda: True}


def choose(model=None):
    """The backend for `model` on this process's device (module docstring)."""
    measured = load().get(device(), {}).get(model or "", {})
    usable = {b: r for b, r in measured.items() if b in RUNNABLE and RUNNABLE[b]()}
    if usable:
        return max(usable, key=usable.get)
    import jax
    return "mjx" if jax.default_backend() != "cpu" else "mujoco"
