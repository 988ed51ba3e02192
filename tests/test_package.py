"""cmsweep as an installed package: the wheel carries the bodies and the sweep specs, and runs
from a directory that has nothing to do with the source tree."""

import os
import pathlib
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """The wheel built from this checkout, installed (without its dependencies, which this
    environment has) into a folder of its own."""
    tmp = tmp_path_factory.mktemp("wheel")
    build = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(tmp / "dist"), str(ROOT)],
                           capture_output=True, text=True, timeout=600)
    assert build.returncode == 0, build.stderr[-2000:]
    wheel = next((tmp / "dist").glob("cmsweep-*.whl"))
    target = tmp / "site"
    inst = subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target", str(target), str(wheel)],
                          capture_output=True, text=True, timeout=600)
    assert inst.returncode == 0, inst.stderr[-2000:]
    return target


def run(target, cwd, *args):
    env = dict(os.environ, PYTHONPATH=str(target))
    return subprocess.run([sys.executable, *args], capture_output=True, text=True, cwd=cwd, env=env, timeout=600)


def test_the_wheel_ships_bodies_and_specs_and_runs_outside_the_source_tree(installed, tmp_path):
    where = run(installed, tmp_path, "-c", "import cmsweep; from cmsweep.model.body import MJCF_DIR, available_models; "
                                          "from cmsweep.config.spec import SPECS_DIR; "
                                          "print(cmsweep.__file__); print(MJCF_DIR); print(SPECS_DIR); print(available_models())")
    assert where.returncode == 0, where.stderr
    module, bodies, specs, models = where.stdout.splitlines()
    for path in (module, bodies, specs):
        assert pathlib.Path(path).is_relative_to(installed), path          # not the checkout's
    assert "muscle_joint" in models and "insect" in models
    grid = run(installed, tmp_path, "-m", "cmsweep", "grid", "--a", "1.5,1.6", "--eps", "0.3", "--ics", "1",
               "--steps", "60", "--backend", "mujoco", "--quiet", "--no-explore", "--out", "tiny")
    assert grid.returncode == 0, grid.stderr[-2000:]
    assert (tmp_path / "tiny" / "cells.parquet").exists() and (tmp_path / "tiny" / "fig7.png").exists()
    spec = run(installed, tmp_path, "-m", "cmsweep", "grid", "--spec", "fig12", "--ics", "1", "--steps", "60",
               "--backend", "mujoco", "--quiet", "--no-explore", "--out", "shipped")
    assert spec.returncode == 0, spec.stderr[-2000:]
    assert (tmp_path / "shipped" / "instances.parquet").exists()
    version = run(installed, tmp_path, "-m", "cmsweep", "--version")
    assert version.returncode == 0 and version.stdout.strip() == "cmsweep 0.1.0"


def test_a_spec_is_found_by_name_or_by_path_and_a_missing_one_is_one_line(tmp_path, monkeypatch):
    from cmsweep.errors import InputError
    from cmsweep.config.spec import SPECS_DIR, shipped
    monkeypatch.chdir(tmp_path)             # where no sweeps/ folder is
    assert shipped("fig7") == shipped("fig7.toml") == shipped("sweeps/fig7.toml") == SPECS_DIR / "fig7.toml"
    assert shipped("search/muscle_joint") == SPECS_DIR / "search" / "muscle_joint.toml"
    own = tmp_path / "mine.toml"
    own.write_text('preset = "fig4"\n')
    assert shipped(own) == own
    with pytest.raises(InputError, match="fig99 not found.*fig7"):
        shipped("fig99")


def test_the_console_script_is_declared():
    import tomllib
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())
    assert project["project"]["scripts"]["cmsweep"] == "cmsweep.__main__:entry"


def test_every_subpackage_is_in_the_wheel():
    """pyproject.toml lists the packages by hand (the bodies and specs are mapped into it): a new
    subpackage must be listed too."""
    import tomllib
    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    found = {".".join(p.parent.relative_to(ROOT).parts) for p in (ROOT / "cmsweep").rglob("__init__.py")}
    assert found <= listed, sorted(found - listed)
