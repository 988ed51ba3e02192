"""The command line: one instance to parquet + PNG on both backends, verify, bad input."""

import json

import numpy as np
import pandas as pd
import pytest

from cmsweep.cli import main
from cmsweep.pipeline.output import read_metadata
from conftest import SHORT, henon_series

RUN = ["run", "--model", "muscle_joint", "--rule", "A", "--sensor", "tension", "--a", "1.55",
       "--eps1", "0.3", "--eps2", "0.3", "--seed", "0", "--steps", str(SHORT)]


@pytest.mark.parametrize("backend", ["reference", "mujoco", "mjx"])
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
    """The run command on both precisions: the same run within what float32's rounding can make of
    it (tests/divergence.py)."""
    from types import SimpleNamespace
    from divergence import PRECISION_SEED, assert_within_envelope, rounding_envelope
    from cmsweep.cli.arguments import parser
    from cmsweep.cli.commands import _experiment_options
    from cmsweep.config.spec import SPEC_KEYS, sweep_from
    from cmsweep.model.body import load_body
    for b in ("reference", "mjx"):
        assert main(RUN + ["--backend", b, "--no-plot", "--out", str(tmp_path / f"{b}.parquet")]) == 0
    ref, mjx = (pd.read_parquet(tmp_path / f"{b}.parquet") for b in ("reference", "mjx"))
    sweep = sweep_from(None, _experiment_options(parser().parse_args(RUN + ["--out", "x"]), SPEC_KEYS), default_preset="fig4")
    body = load_body(sweep.setup.model)
    runs = [SimpleNamespace(xy=d[["x", "y"]].to_numpy(), u_out=d[[f"u_out_{i}" for i in range(12)]].to_numpy())
            for d in (ref, mjx)]
    # Fig. 4's rest state multiplies a perturbation by 15.6 a step: a horizon of 3 steps at this seed
    assert_within_envelope(runs[1], runs[0], rounding_envelope(body, sweep.setup, sweep.instance(0, 0, 12), seed=PRECISION_SEED),
                           min_horizon=3)



def test_run_flags_reach_the_simulation(tmp_path):
    """Values unlike every default (a, eps1 != eps2, seed, a gain, the length sensor's gain switch
    and the rule): the written trace is the exact path's run of those parameters, bit for bit."""
    from cmsweep.model.body import load_body
    from cmsweep.engine import simulate
    from cmsweep.model.params import Setup, gains_with, initial_u, make_params
    from cmsweep.config.presets import PRESETS

    out = tmp_path / "b.parquet"
    assert main(["run", "--rule", "B", "--sensor", "length", "--a", "1.62", "--eps1", "0.2", "--eps2", "0.4",
                 "--seed", "3", "--g-u", "1.5", "--steps", str(SHORT), "--backend", "reference", "--no-plot",
                 "--out", str(out)]) == 0
    body = load_body("muscle_joint")
    gains = gains_with(PRESETS["fig5"].gains, g_u=1.5)            # the length gains, one overridden
    want = simulate(body, Setup("muscle_joint", "B", "length", SHORT), make_params(1.62, 0.2, 0.4, gains, 3, 12), "reference")
    df = pd.read_parquet(out)
    np.testing.assert_array_equal(df[["x", "y"]].to_numpy(), want.xy)
    np.testing.assert_array_equal(df[[f"u_out_{i}" for i in range(12)]].to_numpy(), want.u_out)
    meta = read_metadata(out)
    assert meta["u0"] == pytest.approx(initial_u(3, 12).tolist()) and meta["eps2"] == 0.4
    assert meta["gains"]["g_u"] == 1.5 and meta["gains"]["g_s"] == PRESETS["fig5"].gains.g_s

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
    assert main(["run", "--backend", "reference", "--out", str(out)] + args) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err and "Traceback" not in err
    assert not out.exists()


def test_unwritable_output_is_refused(tmp_path, capsys):
    assert main(["run", "--backend", "reference", "--out", str(tmp_path / "missing" / "x.parquet")]) == 2
    assert "does not exist" in capsys.readouterr().err
    assert main(["run", "--backend", "reference", "--out", str(tmp_path)]) == 2


def test_verify_passes_on_a_tiny_case(capsys):
    assert main(["verify", "--cases", "fig5", "--seeds", "1", "--steps", str(SHORT)]) == 0
    out = capsys.readouterr().out
    assert "agreement: PASS" in out and "fig5" in out


def test_bench_table_and_files(tmp_path, capsys):
    """The bench prints its table and writes the same rows as CSV and JSON; --skip leaves
    workloads out; the lyap rate is series per second."""
    out = tmp_path / "bench"
    assert main(["bench", "--quick", "--skip", "reference,mujoco,rollout,tangent,elements,analyse,insect,warp", "--out", str(out)]) == 0
    printed = capsys.readouterr()
    table = printed.out
    assert "lyap m=2 k=30" in table and "series/s" in table and "XLA cost" in table
    assert printed.err.count("bench: lyap m=2 k=30, ") == 1          # each workload's rows as they finish
    rows = pd.read_csv(f"{out}.csv")
    assert list(rows["workload"]) == ["lyap m=2 k=30"] and (rows["rate"] > 0).all()


def test_a_bench_cut_short_keeps_the_rows_it_measured(tmp_path, monkeypatch):
    from cmsweep.reports import bench

    def cut(*args, **kwargs):
        raise KeyboardInterrupt          # a time limit's signal, during the second workload
    monkeypatch.setattr(bench, "bench_lyap", cut)
    out = tmp_path / "bench"
    with pytest.raises(KeyboardInterrupt):
        bench.run_bench(True, str(out), steps=2, skip=("mujoco", "rollout", "tangent", "elements", "analyse", "insect", "warp"))
    rows = pd.read_csv(f"{out}.csv")
    assert list(rows["workload"]) == ["rollout"] and list(rows["backend"]) == ["reference (1 core)"]
    assert len(json.loads((tmp_path / "bench.json").read_text())) == 1


@pytest.mark.parametrize("args, message", [
    (["--skip", "rollout,gpu"], "unknown workload(s) gpu"),
    (["--sizes", "4,x"], "comma list of integers"),
    (["--steps", "0"], "must be positive"),
])
def test_bench_bad_flags_are_one_line_exit_2(capsys, args, message):
    assert main(["bench", "--quick"] + args) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err


def test_lyap_prints_the_spectrum_of_a_file(tmp_path, capsys):
    """Hénon x, 300 points, m = 2: the NumPy float64 reference's spectrum, largest first, near
    the known 0.42 (REFERENCE.md; 300 points give 0.39); the JAX backend within float32."""
    from cmsweep.measures.lyapunov import lyap_spec_np

    series = henon_series()
    path = tmp_path / "henon.txt"
    np.savetxt(path, series)
    ref, _ = lyap_spec_np(series, 2, 30)
    for backend, tol in (("numpy", 1e-6), ("jax", 5e-3)):
        assert main(["lyap", str(path), "--backend", backend]) == 0
        printed = [float(v) for v in capsys.readouterr().out.split()[1:]]
        np.testing.assert_allclose(printed, ref, atol=tol)
    assert abs(ref[0] - 0.42) < 0.06


def test_lyap_bad_input_and_singular_series(tmp_path, capsys):
    text = tmp_path / "p2.txt"
    np.savetxt(text, np.tile([0.2, 0.8], 150))
    assert main(["lyap", str(text)]) == 1                  # exactly periodic: singular, said so
    assert "singular" in capsys.readouterr().err
    table = tmp_path / "xy.parquet"
    pd.DataFrame({"x": henon_series(), "y": henon_series()}).to_parquet(table)
    for args, message in (([str(text), "--column", "x"], "column number"),
                          ([str(text), "--column", "3"], "no column 3"),
                          ([str(table)], "give --column"),
                          ([str(tmp_path / "none.txt")], "no such file")):
        assert main(["lyap"] + args) == 2
        err = capsys.readouterr().err
        assert message in err and err.count("\n") == 1 and "Traceback" not in err


def test_gcm_reports_the_coherent_phase_and_refuses_bad_a(capsys):
    assert main(["gcm", "--a", "2.0", "--eps", "0.6", "--n", "12", "--ics", "3"]) == 0
    assert "clusters per IC 1 1 1; phase: coherent" in capsys.readouterr().out
    assert main(["gcm", "--a", "2.5", "--eps", "0.6"]) == 2
    assert "outside (0, 2]" in capsys.readouterr().err


def test_verify_criteria_fail_where_they_should():
    """The pass rule of `verify`, on constructed results: a large one-step error, a short
    horizon or ensemble statistics more than 25 % apart each fail it."""
    from cmsweep.reports.verify import Agreement, all_ok, statistics_agree

    stats = {"range_x": 0.1, "range_y": 0.05, "mean_abs_x": 0.03, "mean_abs_y": 0.02, "rhythmicity": 0.9, "period": 3}

    def result(one_step=1e-6, horizon=40, contacts=False, mjx=stats):
        return Agreement("fig4", 0, one_step, horizon, 310, stats, mjx, contacts)

    assert result().ok and all_ok([result()])
    assert not result(one_step=2e-4).ok and not all_ok([result(), result(one_step=2e-4)])
    assert not result(horizon=9).ok
    assert result(one_step=5e-3, horizon=5, contacts=True).ok          # contact bodies: 1e-2, 5
    assert not result(one_step=2e-2, contacts=True).ok
    assert not statistics_agree(stats, stats | {"range_x": 0.14})              # 25 % of the larger
    assert not statistics_agree(stats, stats | {"period": 2})
    assert statistics_agree(stats, stats | {"range_x": 0.11})
    assert not all_ok([result(mjx=stats | {"range_y": 0.08})])


def test_every_command_has_a_description_and_every_flag_its_help_and_default():
    """A walk over the parsers: each command describes itself, each flag has help, and each flag
    that takes a value says its default (written, or appended by the formatter)."""
    import argparse
    from cmsweep.cli.arguments import parser
    top = parser()
    commands = next(a for a in top._actions if isinstance(a, argparse._SubParsersAction)).choices
    assert {"grid", "run", "stability", "gcm", "cml", "lyap", "verify", "behaviour", "bench"} <= set(commands)
    flagged = (argparse._StoreTrueAction, argparse._StoreFalseAction, argparse._StoreConstAction,
               argparse._HelpAction, argparse._VersionAction)
    for name, cmd in commands.items():
        assert cmd.description, f"{name} has no description"
        formatter = cmd._get_formatter()
        for action in cmd._actions:
            if not action.option_strings or isinstance(action, argparse._HelpAction):
                continue
            assert action.help, f"{name} {action.option_strings[0]} has no help"
            if action.required or isinstance(action, flagged):
                continue
            assert "default" in formatter._get_help_string(action), f"{name} {action.option_strings[0]}: no default"


def test_one_spelling_for_seeds_and_eps_on_run():
    from cmsweep.cli.arguments import parse_seeds, parser
    assert parse_seeds("4") == range(4) and parse_seeds("1000:1008") == range(1000, 1008)
    args = parser().parse_args(["run", "--eps", "0.1", "--out", "x.parquet"])      # not "ambiguous"
    assert args.eps == 0.1
    for command in (["verify"], ["behaviour"], ["reproduce", "--out", "d"], ["search", "--space", "s", "--budget", "1", "--out", "d"]):
        assert parser().parse_args(command + ["--seeds", "2:5"]).seeds == range(2, 5)
