"""The sweep engine on tiny grids: rows, types, resume, determinism, refusal, bad input."""

import json
import shutil

import numpy as np
import pandas as pd
import pytest

from cmsweep.cli import main

TINY = ["grid", "--a", "1.5,1.6", "--eps", "0,0.3", "--ics", "2", "--steps", "60", "--quiet"]


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("grid") / "run"
    assert main(TINY + ["--backend", "mujoco", "--chunk", "3", "--out", str(out)]) == 0
    return out


def test_rows_columns_and_types(tiny_run):
    df = pd.read_parquet(tiny_run / "instances.parquet")
    assert len(df) == 2 * 2 * 2
    for col in ("model", "rule", "sensor", "a", "eps1", "eps2", "ic", "seed", "lyap_x", "lyap_y",
                "lyap_max", "ordered", "lyap_true", "order_class", "order_onset_s", "n_clusters", "diverged"):
        assert col in df.columns
    assert df["ordered"].dtype == bool and df["diverged"].dtype == bool
    assert df["n_clusters"].dtype.kind == "i" and df["a"].dtype == np.float64
    assert set(df["order_class"]) <= {"A", "B", "C"}
    assert (df["eps1"] == df["eps2"]).all() and sorted(df["a"].unique()) == [1.5, 1.6]
    assert np.isfinite(df["lyap_true"]).all()
    # no feedback (eps = 0) at a = 1.6: the true exponent is the logistic map's, positive
    assert (df.query("eps1 == 0 and a == 1.6")["lyap_true"] > 0.2).all()
    cells = pd.read_parquet(tiny_run / "cells.parquet")
    assert len(cells) == 4 and (cells["n"] == 2).all()
    assert ((cells["frac_A"] + cells["frac_B"] + cells["frac_C"]) == 1).all()
    assert (tiny_run / "fig7.png").stat().st_size > 10_000
    config = json.loads((tiny_run / "run.json").read_text())
    assert config["config"]["ics"] == 2 and "jax" in config["versions"]


def test_resume_after_interruption_gives_identical_files(tiny_run, tmp_path):
    out = tmp_path / "resumed"
    shutil.copytree(tiny_run, out)
    # an interrupted run: the last chunk and the merged files missing, a stray temp file left
    (out / "chunks" / "chunk-00002.parquet").unlink()
    (out / "instances.parquet").unlink()
    (out / "cells.parquet").unlink()
    (out / "chunks" / ".chunk-00002.parquet.x.tmp").write_bytes(b"half")
    before = (out / "chunks" / "chunk-00000.parquet").stat().st_mtime_ns
    assert main(TINY + ["--backend", "mujoco", "--out", str(out)]) == 0     # --chunk taken from run.json
    assert (out / "chunks" / "chunk-00000.parquet").stat().st_mtime_ns == before   # not recomputed
    for f in ("instances.parquet", "cells.parquet"):
        assert (out / f).read_bytes() == (tiny_run / f).read_bytes()


def test_same_command_twice_is_deterministic(tiny_run, tmp_path):
    out = tmp_path / "again"
    assert main(TINY + ["--backend", "mujoco", "--chunk", "3", "--out", str(out)]) == 0
    assert (out / "instances.parquet").read_bytes() == (tiny_run / "instances.parquet").read_bytes()


def test_changed_config_is_refused_unless_overwrite(tiny_run, tmp_path, capsys):
    out = tmp_path / "changed"
    shutil.copytree(tiny_run, out)
    changed = [a if a != "2" else "3" for a in TINY]          # --ics 3
    assert main(changed + ["--backend", "mujoco", "--out", str(out)]) == 2
    assert "different sweep" in capsys.readouterr().err
    assert main(changed + ["--backend", "mujoco", "--out", str(out), "--overwrite"]) == 0
    assert len(pd.read_parquet(out / "instances.parquet")) == 12


@pytest.mark.parametrize("args, message", [
    (["--a", "1.8:1.3"], "below lower end"),
    (["--a", "a:b"], "expected lo:hi"),
    (["--a", "1.3:1.8:0"], "step must be positive"),
    (["--a", "1.5,2.5"], "outside (0, 2]"),
    (["--eps", "0:1.5"], "outside [0, 1]"),
    (["--ics", "0"], "at least 1"),
    (["--model", "nobody"], "unknown model"),
    (["--steps", "20"], "at least 60"),
])
def test_bad_input_writes_nothing(tmp_path, capsys, args, message):
    out = tmp_path / "bad"
    assert main(["grid", "--backend", "mujoco", "--quiet", "--out", str(out)] + args) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err
    assert not out.exists()


def test_unknown_spec_key(tmp_path, capsys):
    spec = tmp_path / "s.toml"
    spec.write_text('a = "1.5"\nbogus = 3\n')
    out = tmp_path / "o"
    assert main(["grid", "--spec", str(spec), "--out", str(out)]) == 2
    assert "unknown key(s) bogus" in capsys.readouterr().err and not out.exists()


def test_spec_and_flags(tmp_path):
    spec = tmp_path / "s.toml"
    spec.write_text('a = "1.5"\neps = "0.3"\nics = 1\nsteps = 60\n')
    out = tmp_path / "o"
    assert main(["grid", "--spec", str(spec), "--a", "1.55,1.6", "--backend", "mujoco", "--quiet",
                 "--no-tangent", "--out", str(out)]) == 0
    df = pd.read_parquet(out / "instances.parquet")
    assert sorted(df["a"]) == [1.55, 1.6] and (df["eps1"] == 0.3).all()
    assert df["lyap_true"].isna().all()


@pytest.mark.filterwarnings("ignore:overflow encountered in cast:RuntimeWarning")   # 1e39 -> float32 inf, on purpose
def test_diverging_instance_is_a_flagged_row(tmp_path, capsys):
    """A gain of 1e39 overflows float32 (s = inf * 0 = NaN): that instance diverges on the MJX
    engine; its row says so, with NaN measures, and the other cell of the chunk is unaffected."""
    out = tmp_path / "div"
    args = ["grid", "--a", "1.6", "--eps", "0.3", "--g-s", "2.0,1e39", "--ics", "1", "--steps", "60",
            "--backend", "mjx", "--no-tangent", "--quiet", "--out", str(out)]
    assert main(args) == 0
    assert "(compile " in capsys.readouterr().out           # the printed line splits the time too
    df = pd.read_parquet(out / "instances.parquet").sort_values("g_s")
    assert list(df["diverged"]) == [False, True]
    bad = df.iloc[1]
    assert np.isnan(bad["lyap_max"]) and not bad["ordered"] and bad["order_class"] == "C"
    good = df.iloc[0]
    assert np.isfinite(good["lyap_x"]) and np.isfinite(good["rhythmicity"])
    # the summary splits the time: compiling (ahead of time, apart), simulating, analysing
    summary = json.loads((out / "run.json").read_text())["summary"]
    parts = [summary[k] for k in ("compile_s", "simulate_s", "analyse_s")]
    assert min(parts) >= 0 and summary["simulate_s"] > 0 and sum(parts) <= summary["wall_s"]


def test_kill_9_mid_sweep_then_resume(tiny_run, tmp_path):
    """A real interruption: the sweep process is killed with SIGKILL once its first chunk is on
    disk; the same command then finishes and gives the files of an uninterrupted run."""
    import os
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "killed"
    cmd = [sys.executable, "-m", "cmsweep"] + TINY + ["--backend", "mujoco", "--chunk", "3", "--out", str(out)]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 120
    while not (out / "chunks" / "chunk-00000.parquet").exists() and time.time() < deadline:
        time.sleep(0.05)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert (out / "chunks" / "chunk-00000.parquet").exists()
    assert not (out / "instances.parquet").exists()
    assert main(TINY + ["--backend", "mujoco", "--out", str(out)]) == 0
    for f in ("instances.parquet", "cells.parquet"):
        assert (out / f).read_bytes() == (tiny_run / f).read_bytes()


def test_fig7_maps_gives_the_tangent_probability_its_own_map_when_cells_are_too_many(tiny_run, tmp_path):
    """Up to 400 cells the tangent probability is printed in the class map; beyond, it gets a
    third panel beside the two (the full-resolution grid has 2,601 cells)."""
    import matplotlib.image as mpimg

    from cmsweep.config.spec import load_spec, resolve
    from cmsweep.reports.plots import fig7_maps

    sweep = resolve(load_spec("sweeps/fig7_full.toml"), {})
    a, eps = np.meshgrid(np.round(np.arange(1.3, 1.51, 0.01), 2), np.round(np.arange(0, 0.21, 0.01), 2))
    big = pd.DataFrame({"a": a.ravel(), "eps1": eps.ravel(), "p_ordered": 0.5, "frac_A": 0.0, "frac_B": 1.0,
                        "frac_C": 0.0, "p_true_ordered": (a.ravel() < 1.4).astype(float)})
    assert len(big) == 441
    widths = {}
    for name, cells in (("small", big[big.a < 1.485]), ("big", big)):   # 19 x 21 = 399 cells
        fig7_maps(cells, sweep, tmp_path / f"{name}.png")
        widths[name] = mpimg.imread(tmp_path / f"{name}.png").shape[1]
    assert widths["big"] > 1.4 * widths["small"]          # the maps stand side by side: a third one


def test_a_grid_that_sweeps_a_draws_its_orbit_diagram(tiny_run, tmp_path):
    import matplotlib.image as mpimg
    assert mpimg.imread(tiny_run / "orbit_diagram.png").shape[1] > 500
    out = tmp_path / "one_a"           # a single a: no diagram to draw
    assert main(["grid", "--a", "1.6", "--eps", "0,0.3", "--ics", "1", "--steps", "60", "--quiet", "--no-explore",
                 "--backend", "mujoco", "--out", str(out)]) == 0
    assert (out / "fig7.png").exists() and not (out / "orbit_diagram.png").exists()


def test_the_class_map_draws_each_cells_majority_class(tiny_run, tmp_path):
    """fig7.png's class panel is cells.parquet's majority_class in every cell (not a rounded mean
    of the class score: 2 A + 1 C is A, not B), and its axes span the swept range."""
    from cmsweep.config.spec import load_spec, resolve
    from cmsweep.reports.plots import fig7_maps

    cells = pd.read_parquet(tiny_run / "cells.parquet")
    sweep = resolve({}, {"a": "1.5,1.6", "eps": "0,0.3", "ics": 2})
    drawn = fig7_maps(cells, sweep, tmp_path / "fig7.png")
    for _, row in cells.iterrows():
        i, j = list(drawn["y"]).index(row["eps1"]), list(drawn["x"]).index(row["a"])
        assert drawn["class"][i, j] == row["majority_class"]
    # a cell of 2 A and 1 C, whose mean class score (4/3) rounds to B
    mixed = cells.iloc[:1].assign(frac_A=2 / 3, frac_B=0.0, frac_C=1 / 3)
    assert fig7_maps(mixed, sweep, tmp_path / "one.png")["class"][0, 0] == "A"


def test_cells_are_the_instances_aggregated(tiny_run):
    """Every cell column recomputed from instances.parquet by a plain groupby."""
    df = pd.read_parquet(tiny_run / "instances.parquet")
    cells = pd.read_parquet(tiny_run / "cells.parquet").set_index("cell").sort_index()
    g = df.groupby("cell")
    pd.testing.assert_series_equal(cells["p_ordered"], g["ordered"].mean(), check_names=False)
    pd.testing.assert_series_equal(cells["p_true_ordered"], g["true_ordered"].mean(), check_names=False)
    pd.testing.assert_series_equal(cells["mean_lyap_true"], g["lyap_true"].mean(), check_names=False)
    pd.testing.assert_series_equal(cells["p_still"], g["still"].mean(), check_names=False)
    for c in "ABC":
        pd.testing.assert_series_equal(cells[f"frac_{c}"], g["order_class"].apply(lambda s: (s == c).mean()),
                                       check_names=False)
    score = g["order_class"].apply(lambda s: s.map({"A": 2, "B": 1, "C": 0}).mean())
    pd.testing.assert_series_equal(cells["class_score"], score, check_names=False)
    counts = g["order_class"].value_counts().unstack(fill_value=0).reindex(columns=list("ABC"), fill_value=0)
    ties_to_ordered = counts.idxmax(axis=1)                     # idxmax keeps the first (more ordered) on ties
    assert (cells["majority_class"] == ties_to_ordered).all()


def test_rank_correlation_needs_three_cells():
    from cmsweep.pipeline.cells import rank_correlation

    cells = pd.DataFrame({"p_ordered": [0.1, 0.5, 0.9, 0.3], "class_score": [0.0, 1.0, 2.0, 0.5]})
    assert rank_correlation(cells) == pytest.approx(1.0)
    assert rank_correlation(cells.assign(class_score=[2.0, 1.0, 0.0, 1.5])) == pytest.approx(-1.0)
    assert np.isnan(rank_correlation(cells.iloc[:2]))


def test_default_chunk_fills_every_gpu_and_stays_small_on_a_cpu():
    """A GPU chunk grows with the local devices (the batch is split over them); the CPU paths,
    and MJX on a CPU, keep chunks that finish in seconds."""
    import os
    from cmsweep.pipeline.sweep import CPU_CHUNK_PER_CORE, GPU_CHUNK_PER_DEVICE, default_chunk
    assert default_chunk("mjx", "gpu", 4) == 4 * GPU_CHUNK_PER_DEVICE >= 4 * 26010
    assert default_chunk("mjx", "gpu", 1) == GPU_CHUNK_PER_DEVICE
    assert default_chunk("mjx", "cpu", 4, cores=16) == default_chunk("mujoco", "gpu", 8, cores=16) == 256
    assert default_chunk("mujoco") == CPU_CHUNK_PER_CORE * os.cpu_count()          # this machine's cores
    assert default_chunk("mujoco", cores=2) == 32        # a small sweep on a laptop still saves as it goes
