"""`--deterministic`: XLA's deterministic GPU ops, set before JAX starts a device, recorded in the
sweep's configuration (a resume without it is refused), refused once a device is running."""

import json
import os
import subprocess
import sys

import jax

from cmsweep.engine import determinism
from cmsweep.cli import main

TINY = ["grid", "--a", "1.5", "--eps", "0.1", "--ics", "2", "--steps", "60", "--backend", "mjx", "--quiet"]


def test_a_deterministic_sweep_records_it_and_refuses_a_resume_without_it(tmp_path, monkeypatch, capsys):
    out = tmp_path / "det"
    env = os.environ | {"JAX_PLATFORMS": "cpu", "XLA_FLAGS": ""}
    r = subprocess.run([sys.executable, "-m", "cmsweep", *TINY, "--deterministic", "--out", str(out)],
                       capture_output=True, text=True, timeout=600, env=env)
    assert r.returncode == 0, r.stderr
    config = json.loads((out / "run.json").read_text())["config"]
    assert config["deterministic_ops"] is True and config["backend"] == "mjx"
    monkeypatch.setenv("XLA_FLAGS", "")
    assert main(TINY + ["--out", str(out)]) == 2          # the same sweep without it: a different one
    assert "holds a different sweep" in capsys.readouterr().err


def test_deterministic_is_refused_once_a_device_runs(tmp_path, monkeypatch, capsys):
    jax.devices()                                         # this process's backend has started
    monkeypatch.setenv("XLA_FLAGS", "")
    assert main(TINY + ["--deterministic", "--out", str(tmp_path / "x")]) == 2
    assert "before JAX starts a device" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


def test_the_flag_in_xla_flags_counts_as_asked(monkeypatch):
    monkeypatch.setenv("XLA_FLAGS", f"--xla_force_host_platform_device_count=1 {determinism.FLAG}")
    assert determinism.active()
    determinism.request()                                 # already asked: no error although a device runs
    monkeypatch.setenv("XLA_FLAGS", "--xla_force_host_platform_device_count=1")
    assert not determinism.active()
