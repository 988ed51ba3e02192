"""The persistent compilation cache (engine.compile_cache): a second process running the same MJX
sweep loads the compiled rollout from disk, and its exported program instead of tracing it again;
a damaged exported program is exported again; CMSWEEP_COMPILE_CACHE moves or disables the cache."""

import json
import os
import subprocess
import sys

import pytest

# A process that runs `grid` with JAX's compilation-cache events counted and prints them: hits
# (executables loaded from the cache), writes (executables compiled and written) and the compile
# seconds the hits saved, as JAX reports them, the rollouts it traced and exported, and the
# sweep's compile_s.
GRID = """
import json, sys
import jax.export, jax.monitoring
events, saved, exports = [], [], []
jax.monitoring.register_event_listener(lambda name, **kw: events.append(name))
jax.monitoring.register_event_duration_secs_listener(
    lambda name, secs, **kw: saved.append(secs) if name == "/jax/compilation_cache/compile_time_saved_sec" else None)
export = jax.export.export
jax.export.export = lambda *a, **k: (exports.append(1), export(*a, **k))[1]     # counts the tracings
from cmsweep.cli import main
out = sys.argv[1]
assert main(["grid", "--a", "1.5", "--eps", "0.1", "--ics", "2", "--steps", "60", "--backend", "mjx",
             "--no-tangent", "--quiet", "--out", out]) == 0
print(json.dumps({"exports": len(exports), "hits": events.count("/jax/compilation_cache/cache_hits"),
                  "writes": events.count("/jax/compilation_cache/cache_misses"), "saved_s": sum(saved),
                  "compile_s": json.load(open(out + "/run.json"))["summary"]["compile_s"]}))
"""


def _env(**values):
    env = {k: v for k, v in os.environ.items() if not k.startswith(("CMSWEEP_COMPILE_CACHE", "JAX_COMPILATION_CACHE"))}
    # every program written, however fast it compiled: with JAX's 1 s floor a program that compiles
    # in about a second is written by one process and not the other, as the machine's load has it
    return env | {"JAX_PLATFORMS": "cpu", "JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS": "0"} | values


def _grid(tmp_path, name, env):
    out = subprocess.run([sys.executable, "-c", GRID, str(tmp_path / name)], capture_output=True, text=True,
                         env=env, cwd=tmp_path, timeout=300)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout.strip().splitlines()[-1])


def _entries(path):
    """JAX's cache entries (the exported programs have their own folder)."""
    return sorted(p.name for p in path.iterdir() if p.name != "exported") if path.exists() else []


def _exported(cache):
    return {p.name: p.read_bytes() for p in (cache / "exported").iterdir()}


@pytest.fixture(scope="module")
def first(tmp_path_factory):
    """A cache filled by one process's sweep: (its folder, the process's counts, its folder's
    entries and exported programs then, the sweep's instances). The tests below run more processes
    on the same cache; each leaves it as it found it."""
    tmp_path = tmp_path_factory.mktemp("cache")
    cache = tmp_path / "cache"
    counts = _grid(tmp_path, "first", _env(CMSWEEP_COMPILE_CACHE=str(cache)))
    return cache, counts, _entries(cache), _exported(cache), tmp_path / "first" / "instances.parquet"


def test_a_second_process_loads_the_compiled_sweep(first, tmp_path):
    cache, first, written, exported, _ = first
    env = _env(CMSWEEP_COMPILE_CACHE=str(cache))
    assert first["hits"] == 0 and first["writes"] >= 1 and len(written) == first["writes"]
    assert first["exports"] == len(exported) == 1
    second = _grid(tmp_path, "second", env)
    # every executable the first process wrote is loaded, none is compiled again, and the rollout
    # is not traced again: its exported program is read
    assert second["hits"] >= first["writes"] and second["writes"] == 0, second
    assert second["exports"] == 0 and _exported(cache) == exported
    assert _entries(cache) == written
    # JAX's own count of the compile seconds skipped (recorded by the first process); the sweep's
    # compile_s itself is a timing, left to docs/performance.md#compilation-cache
    assert second["saved_s"] >= 1.0


ENABLE = "from cmsweep.engine import compile_cache as c; import jax; print(c.enable(), jax.config.jax_enable_compilation_cache)"


@pytest.mark.parametrize("value, expect", [
    (None, "{xdg}/cmsweep/jax True"),        # the default: the per-user cache directory
    ("{tmp}/elsewhere", "{tmp}/elsewhere True"),
    ("off", "None False"),
    ("OFF", "None False"),
])
def test_the_variable_moves_or_disables_the_cache(tmp_path, value, expect):
    xdg = tmp_path / "xdg"
    extra = {} if value is None else {"CMSWEEP_COMPILE_CACHE": value.format(tmp=tmp_path)}
    out = subprocess.run([sys.executable, "-c", ENABLE], capture_output=True, text=True, timeout=120,
                         env=_env(XDG_CACHE_HOME=str(xdg), **extra))
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == expect.format(xdg=xdg, tmp=tmp_path)


THRESHOLD = "from cmsweep.engine import compile_cache as c; import jax; c.enable(); print(jax.config.jax_persistent_cache_min_compile_time_secs)"


@pytest.mark.parametrize("env_value, expect", [(None, 0.2), ("3", 3.0)])
def test_programs_from_a_fifth_of_a_second_of_compile_are_written_unless_the_environment_says(tmp_path, env_value,
                                                                                              expect):
    """The analysis's rhythm programs (0.5-0.9 s to compile on the 2-core CPU) fall under JAX's
    default 1 s: enable() lowers it to compile_cache.MIN_COMPILE_S, and keeps a value the user set."""
    env = _env(CMSWEEP_COMPILE_CACHE=str(tmp_path / "cache"))
    env.pop("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS")
    if env_value is not None:
        env["JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS"] = env_value
    out = subprocess.run([sys.executable, "-c", THRESHOLD], capture_output=True, text=True, timeout=120, env=env)
    assert out.returncode == 0, out.stderr
    assert float(out.stdout.strip()) == expect


def test_an_unwritable_cache_is_one_warning_not_a_failure(tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    out = subprocess.run([sys.executable, "-c", ENABLE], capture_output=True, text=True, timeout=120,
                         env=_env(CMSWEEP_COMPILE_CACHE=str(blocker / "jax")))
    assert out.returncode == 0, out.stderr
    assert out.stdout.split()[0] == "None"
    assert out.stderr.count("\n") == 1 and "compilation cache off" in out.stderr


def test_a_damaged_exported_program_is_exported_again(first, tmp_path):
    """A truncated exported program (a full disk, a killed writer) is traced and exported again,
    and the sweep's rows are those of an undamaged run."""
    import pandas as pd
    cache, _, _, exported, rows = first
    env = _env(CMSWEEP_COMPILE_CACHE=str(cache))
    (name, blob), = exported.items()
    (cache / "exported" / name).write_bytes(blob[: len(blob) // 2])
    again = _grid(tmp_path, "again", env)
    assert again["exports"] == 1 and _exported(cache) == {name: blob}
    pd.testing.assert_frame_equal(pd.read_parquet(tmp_path / "again" / "instances.parquet"), pd.read_parquet(rows))
