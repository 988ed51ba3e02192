"""The command line: one instance to parquet + PNG on both backends, verify, bad input."""

import pandas as pd
import pytest

from cmsweep.cli import main
from cmsweep.output import read_metadata
from conftest import SHORT

RUN = ["run", "--model", "muscle_joint", "--rule", "A", "--sensor", "tension", "--a", "1.55",
       "--eps1", "0.3", "--eps2", "0.3", "--seed", "0", "--steps", str(SHORT)]


@pytest.mark.parametrize("backend", ["cpu", "mjx"])
def test_run_writes_trace_and_plot(tmp_path, backend, capsys):
    out = tmp_path / "trace.parquet"
    assert main(RUN + ["--backend", backend, "--out", str(out)]) == 0
    df = pd.read_parquet(out)
    assert list(df.columns[:4]) == ["step", "t", "x", "y"]
    assert [c for c in df.columns if c.startswith("u_out_")] == [f"u_out_{i}" for i in range(12)]
    assert len(df) == SHORT and df["t"].iloc[0] == pytest.approx(0.21)
    assert df[["x", "y"]].abs().max().max() > 1e-3          # the link moved
    assert (tmp_path / "trace.png").stat().st_size > 10_000
    meta = read_metadata(out)
    assert meta["backend"] == backend and meta["a"] == 1.55 and len(meta["u0"]) == 12


def test_cpu_and_mjx_runs_agree(tmp_path):
    for b in ("cpu", "mjx"):
        assert main(RUN + ["--backend", b, "--no-plot", "--out", str(tmp_path / f"{b}.parquet")]) == 0
    cpu, mjx = (pd.read_parquet(tmp_path / f"{b}.parquet") for b in ("cpu", "mjx"))
    assert (cpu[["x", "y"]] - mjx[["x", "y"]]).abs().max().max() < 1e-3


@pytest.mark.parametrize("args, message", [
    (["--model", "nope"], "unknown model"),
    (["--rule", "D"], "unknown rule"),
    (["--a", "2.5"], "outside (0, 2]"),
    (["--a", "0"], "outside (0, 2]"),
    (["--eps1", "1.5"], "outside [0, 1]"),
    (["--eps2", "-0.1"], "outside [0, 1]"),
    (["--steps", "0"], "at least 1"),
    (["--sensor", "smell"], "no sensor"),
    (["--a", "abc"], "invalid float"),
])
def test_bad_input_is_one_line_exit_2(tmp_path, capsys, args, message):
    out = tmp_path / "x.parquet"
    assert main(["run", "--backend", "cpu", "--out", str(out)] + args) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err and "Traceback" not in err
    assert not out.exists()


def test_unwritable_output_is_refused(tmp_path, capsys):
    assert main(["run", "--backend", "cpu", "--out", str(tmp_path / "missing" / "x.parquet")]) == 2
    assert "does not exist" in capsys.readouterr().err
    assert main(["run", "--backend", "cpu", "--out", str(tmp_path)]) == 2


def test_verify_passes_on_a_tiny_case(capsys):
    assert main(["verify", "--cases", "fig5", "--seeds", "1", "--steps", str(SHORT)]) == 0
    out = capsys.readouterr().out
    assert "agreement: PASS" in out and "fig5" in out


def test_bench_table_and_files(tmp_path, capsys):
    """The bench prints its table and writes the same rows as CSV and JSON; --skip leaves
    workloads out; the lyap rate is series per second."""
    out = tmp_path / "bench"
    assert main(["bench", "--quick", "--skip", "exact,cpu-batch,rollout,tangent,elements,insect", "--out", str(out)]) == 0
    table = capsys.readouterr().out
    assert "lyap m=2 k=30" in table and "series/s" in table and "XLA cost" in table
    rows = pd.read_csv(f"{out}.csv")
    assert list(rows["workload"]) == ["lyap m=2 k=30"] and (rows["rate"] > 0).all()


@pytest.mark.parametrize("args, message", [
    (["--skip", "rollout,warp"], "unknown workload(s) warp"),
    (["--sizes", "4,x"], "comma list of integers"),
    (["--steps", "0"], "must be positive"),
])
def test_bench_bad_flags_are_one_line_exit_2(capsys, args, message):
    assert main(["bench", "--quick"] + args) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err
