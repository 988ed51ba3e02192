"""A body is data: its MJCF and its description (TOML) and nothing else. The two-link arm of
tests/fixtures/bodies, which no paper experiment uses, runs through grid, run, stability and
explore from a folder named in $CMSWEEP_BODIES; the shipped bodies' default gains are their
descriptions' [gains] tables, equal to the presets they come from."""

import json
import os
import pathlib
import subprocess
import sys

import pandas as pd
import pytest

from cmsweep.config.presets import INSECT_GAINS, PRESETS, default_gains

FIXTURES = pathlib.Path(__file__).parent / "fixtures" / "bodies"


def cli(*args, bodies=True):
    env = {k: v for k, v in os.environ.items() if k != "CMSWEEP_BODIES"}
    if bodies:
        env["CMSWEEP_BODIES"] = str(FIXTURES)
    return subprocess.run([sys.executable, "-m", "cmsweep", *args], capture_output=True, text=True, env=env, timeout=600)


def test_a_new_body_runs_through_grid_run_stability_and_explore(tmp_path):
    grid = tmp_path / "grid"
    r = cli("grid", "--model", "arm2", "--rule", "B", "--a", "1.5,1.7", "--eps", "0.1", "--ics", "2", "--steps", "60",
            "--backend", "mujoco", "--quiet", "--out", str(grid))
    assert r.returncode == 0, r.stderr
    rows = pd.read_parquet(grid / "instances.parquet")
    assert len(rows) == 4 and set(rows["model"]) == {"arm2"} and rows["g_u"].eq(1.0).all()   # its own gains
    r = cli("run", "--model", "arm2", "--rule", "B", "--a", "1.6", "--eps", "0.2", "--steps", "40", "--backend",
            "mujoco", "--out", str(tmp_path / "run.parquet"))
    assert r.returncode == 0, r.stderr
    assert len(pd.read_parquet(tmp_path / "run.parquet")) == 40
    r = cli("stability", "--model", "arm2", "--rule", "B", "--a", "1.5,1.7", "--eps", "0.2", "--no-orbits", "--json")
    assert r.returncode == 0, r.stderr
    rest = [json.loads(line) for line in r.stdout.splitlines()]
    assert [row["a"] for row in rest] == [1.5, 1.7] and all(row["converged"] for row in rest)
    (grid / "explore.html").unlink()
    r = cli("explore", str(grid))
    assert r.returncode == 0 and (grid / "explore.html").stat().st_size > 0, r.stderr
    r = cli("grid", "--model", "arm2", "--out", str(tmp_path / "none"), bodies=False)      # not on the path: one line
    assert r.returncode != 0 and "unknown model 'arm2'" in r.stderr and "Traceback" not in r.stderr
    env = {k: v for k, v in os.environ.items() if k != "CMSWEEP_BODIES"} | {"CMSWEEP_BODIES": str(tmp_path / "typo")}
    r = subprocess.run([sys.executable, "-m", "cmsweep", "grid", "--model", "arm2", "--out", str(tmp_path / "none")],
                       capture_output=True, text=True, env=env, timeout=600)
    assert r.returncode != 0 and len(r.stderr.strip().splitlines()) == 1 and "typo, not a folder" in r.stderr, r.stderr


def test_the_default_gains_are_the_descriptions_and_equal_the_presets():
    assert default_gains("muscle_joint", "tension") == PRESETS["fig4"].gains
    assert default_gains("muscle_joint", "length") == PRESETS["fig5"].gains
    assert default_gains("muscle_joint_askew", "length") == PRESETS["fig5"].gains     # a variant: its base's
    for model in ("insect", "insect_goal", "insect_goal_2legs"):
        assert default_gains(model, "angle") == INSECT_GAINS
    with pytest.raises(Exception, match=r"\[gains.angle\]"):
        default_gains("muscle_joint", "angle")


def test_a_variant_belongs_to_its_base_bodys_family():
    from cmsweep.model.body import body_family
    assert [body_family(m) for m in ("muscle_joint_askew", "muscle_joint_48", "muscle_joint", "insect_goal")] == \
        ["muscle_joint", "muscle_joint", "muscle_joint", "insect_goal"]
