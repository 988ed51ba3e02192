"""One grid run by two jax.distributed processes on localhost into one directory equals the
one-process run (a cluster runs one grid with the same command)."""

import socket
import subprocess
import sys

import pandas as pd

ARGS = ["--preset", "fig7", "--a", "1.5,1.6", "--eps", "0.1,0.3", "--ics", "2", "--steps", "60",
        "--backend", "mujoco", "--chunk", "2", "--quiet"]


def _free_port():
    with socket.socket() as s:
        s.bind(("localhost", 0))
        return s.getsockname()[1]


def _grid(*extra):
    return [sys.executable, "-m", "cmsweep", "grid", *ARGS, *extra]


def test_two_processes_share_chunks_and_merge_to_the_one_process_result(tmp_path):
    port = _free_port()
    shared = tmp_path / "two"
    logs = [tmp_path / f"process-{i}.log" for i in (1, 0)]
    # output to files, not pipes: a process blocked on a full pipe would stall the other at the
    # coordination barrier
    procs = []
    for i, log in zip((1, 0), logs):
        with open(log, "w") as f:
            procs.append(subprocess.Popen(_grid("--out", str(shared), "--coordinator", f"localhost:{port}",
                                                "--num-processes", "2", "--process-id", str(i)),
                                          stdout=f, stderr=subprocess.STDOUT, text=True))
    try:
        codes = [p.wait(timeout=300) for p in procs]
    finally:
        for p in procs:
            p.kill()
    outs = [log.read_text() for log in logs]
    assert codes == [0, 0], outs
    assert "process 1: computed its 4 instances" in outs[0]
    assert "wrote" in outs[1]
    single = tmp_path / "one"
    subprocess.run(_grid("--out", str(single)), check=True, capture_output=True, timeout=300)
    for name in ("instances.parquet", "cells.parquet"):
        pd.testing.assert_frame_equal(pd.read_parquet(shared / name), pd.read_parquet(single / name))
    assert len(list((shared / "chunks").glob("chunk-*.parquet"))) == 4


def test_distributed_flags_must_come_together(tmp_path):
    r = subprocess.run(_grid("--out", str(tmp_path / "x"), "--num-processes", "2"), capture_output=True, text=True)
    assert r.returncode == 2 and "go together" in r.stderr and "Traceback" not in r.stderr
