"""A grid on a local Ray cluster (one for the whole module, 2 CPUs): its chunks as tasks, equal
row for row to the one-process run; a task that fails once is retried; a driver killed with
kill -9 and started again keeps the chunks already written."""

import json
import os
import signal
import subprocess
import sys
import time

import pandas as pd
import pytest
import ray

from cmsweep.cli import main
from cmsweep.pipeline import ray_tasks
from cmsweep.pipeline import sweep as sweep_module

# 2 cells x 2 ICs in chunks of 2: two tasks. mujoco is float64 and deterministic, so a chunk
# computed anywhere equals the one-process run's to the bit.
GRID = ["--preset", "fig4", "--a", "1.5,1.6", "--eps", "0.3", "--ics", "2", "--steps", "60",
        "--backend", "mujoco", "--chunk", "2", "--quiet"]


@pytest.fixture(scope="module")
def cluster():
    context = ray.init(num_cpus=2, include_dashboard=False)
    yield context.address_info["gcs_address"]
    ray.shutdown()


def _grid(out, *extra, args=GRID):
    return main(["grid", *args, "--out", str(out), *extra])


@pytest.fixture(scope="module")
def one_process(tmp_path_factory):
    out = tmp_path_factory.mktemp("ray") / "one"
    assert _grid(out) == 0
    return out


def _assert_same_rows(out, reference):
    for name in ("instances.parquet", "cells.parquet"):
        pd.testing.assert_frame_equal(pd.read_parquet(out / name), pd.read_parquet(reference / name))


def _summary(out):
    return json.loads((out / "run.json").read_text())["summary"]


def test_grid_as_ray_tasks_equals_the_one_process_run(cluster, one_process, tmp_path):
    out = tmp_path / "ray"
    assert _grid(out, "--ray", "local", "--ray-cpus", "1") == 0
    assert _summary(out)["ray_tasks"] == 2 and len(list((out / "chunks").glob("chunk-*.parquet"))) == 2
    _assert_same_rows(out, one_process)
    assert {p.name for p in out.iterdir()} == {p.name for p in one_process.iterdir()}


class FailingOnce(sweep_module.ChunkJob):
    """A chunk job whose chunk 1 fails the first time any process computes it (until the marker
    file exists). Sent to the tasks by value: its module is the test's, not the package's."""

    marker = None

    def __call__(self, i):
        if i == 1 and not os.path.exists(self.marker):
            open(self.marker, "w").close()
            raise RuntimeError(f"injected fault in chunk {i}")
        return super().__call__(i)


ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])


def _failing_chunk(monkeypatch, marker):
    monkeypatch.setattr(FailingOnce, "marker", str(marker))
    monkeypatch.setattr(sweep_module, "ChunkJob", FailingOnce)


def test_a_task_that_fails_once_is_retried(cluster, one_process, tmp_path, monkeypatch):
    marker = tmp_path / "failed-once"
    _failing_chunk(monkeypatch, marker)
    out = tmp_path / "ray"
    assert _grid(out, "--ray", "local", "--ray-cpus", "1") == 0
    assert marker.exists()                     # the fault did happen, in a task
    _assert_same_rows(out, one_process)


def test_a_task_that_fails_on_every_try_is_one_error_line(cluster, tmp_path, monkeypatch, capsys):
    """Without retries the injected fault ends the run: the retry above is what saved it."""
    _failing_chunk(monkeypatch, tmp_path / "failed-once")
    monkeypatch.setattr(ray_tasks, "MAX_RETRIES", 0)
    assert _grid(tmp_path / "ray", "--ray", "local", "--ray-cpus", "1") == 1
    err = capsys.readouterr().err
    assert err.startswith("cmsweep: error: chunk 1 failed 1 time(s); last: RuntimeError: injected fault in chunk 1")
    assert err.count("\n") == 1, err


def test_a_killed_driver_resumes_from_the_chunks_written(cluster, tmp_path):
    """8 chunks one task at a time (--ray-cpus 2 on 2 CPUs); the driver, a process of its own
    connected to the module's cluster, is killed once the first chunk is on disk."""
    args = [*GRID[:GRID.index("--ics")], "--ics", "8", *GRID[GRID.index("--ics") + 2:]]
    out = tmp_path / "ray"
    cmd = [sys.executable, "-m", "cmsweep", "grid", *args, "--out", str(out), "--ray", cluster, "--ray-cpus", "2"]
    with open(tmp_path / "driver.log", "w") as log:
        driver = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT)
    try:
        deadline = time.time() + 120
        while not list((out / "chunks").glob("chunk-*.parquet")) and driver.poll() is None and time.time() < deadline:
            time.sleep(0.02)
        os.kill(driver.pid, signal.SIGKILL)
    finally:
        driver.kill()
        driver.wait()
    time.sleep(2)                              # Ray stops the dead driver's tasks
    before = {p.name: p.stat().st_mtime_ns for p in (out / "chunks").glob("chunk-*.parquet")}
    assert 1 <= len(before) < 8, (before, (tmp_path / "driver.log").read_text())
    assert not (out / "instances.parquet").exists()
    assert _grid(out, "--ray", cluster, "--ray-cpus", "2", args=args) == 0
    assert {n: (out / "chunks" / n).stat().st_mtime_ns for n in before} == before
    assert _summary(out)["chunks_computed"] == 8 - len(before)
    reference = tmp_path / "one"
    assert _grid(reference, args=args) == 0
    _assert_same_rows(out, reference)


def test_map_tasks_yields_every_result(cluster):
    got = dict(ray_tasks.map_tasks(abs, [-3, 4, -5], {"num_cpus": 1}))
    assert got == {-3: 3, 4: 4, -5: 5}


def test_ray_flags_errors_are_one_line(cluster, tmp_path, capsys, monkeypatch):
    assert _grid(tmp_path / "a", "--ray", "local", "--ray-cpus", "3") == 2
    assert capsys.readouterr().err == "cmsweep: error: --ray-cpus 3: no node of the cluster has more than 2 cores\n"
    assert _grid(tmp_path / "b", "--ray-cpus", "1") == 2
    assert capsys.readouterr().err == "cmsweep: error: --ray-cpus goes with --ray\n"
    monkeypatch.setitem(sys.modules, "ray", None)           # as if Ray were not installed
    assert _grid(tmp_path / "c", "--ray", "local") == 2
    assert capsys.readouterr().err == 'cmsweep: error: --ray needs Ray, an optional extra: pip install -e ".[ray]"\n'


def test_reproduce_claims_as_ray_tasks_equal_the_one_process_run(cluster, tmp_path):
    for out, extra in ((tmp_path / "one", []), (tmp_path / "ray", ["--ray", "local"])):
        assert main(["reproduce", "--quick", "--claims", "fig3,fig4", "--out", str(out), *extra]) == 0
    for key in ("fig3", "fig4"):
        one, on_ray = (json.loads((tmp_path / d / "claims" / f"{key}.json").read_text()) for d in ("one", "ray"))
        assert on_ray == one and (tmp_path / "ray" / one["figure"]).exists()
