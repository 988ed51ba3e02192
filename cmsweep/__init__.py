"""cmsweep: batched simulation of embodied coupled chaotic systems (MuJoCo/MJX + logistic maps).

The public API (see cmsweep.api for an example):
  grid(spec=None, out=None, **options) -> DataFrame   a sweep, as `python -m cmsweep grid`
  make_sweep(spec=None, **options) -> Sweep           the sweep grid would run, without running it
  load_body(name) -> Body                             a body of mjcf/ (muscle_joint, insect, ...)
  simulate(body, setup, params, backend) -> Trace     run instances of the closed loop
  analyse(trace, body) -> DataFrame                   every per-instance measure of a Trace
  PRESETS, Experiment, Params, Setup, Gains, Trace, InputError
"""

__version__ = "0.1.0"

# Loaded on first use (PEP 562): `python -m cmsweep render` must choose MuJoCo's OpenGL platform
# before anything imports mujoco, and a command should not pay for modules it does not use.
_EXPORTS = {"analyse": "cmsweep.api", "grid": "cmsweep.api", "make_sweep": "cmsweep.api",
            "BACKENDS": "cmsweep.engine", "simulate": "cmsweep.engine", "InputError": "cmsweep.errors",
            "PRESETS": "cmsweep.config.presets", "Experiment": "cmsweep.config.presets",
            "load_body": "cmsweep.model.body", "Gains": "cmsweep.model.interface",
            "Params": "cmsweep.model.params", "Setup": "cmsweep.model.params", "Trace": "cmsweep.model.trace"}
__all__ = sorted(_EXPORTS)


def __getattr__(name):
    if name not in _EXPORTS:
        raise AttributeError(f"module 'cmsweep' has no attribute {name!r}")
    import importlib
    value = getattr(importlib.import_module(_EXPORTS[name]), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(list(globals()) + __all__)
