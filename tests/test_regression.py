"""Results do not move when the code is restructured: rows and traces of fixed small runs equal
those recorded in tests/fixtures/regression (its README says which command made each file).

The float64 backends must give them to the bit; the MJX rows (float32) within a tolerance."""

import json
import pathlib

import numpy as np
import pandas as pd
import pytest

from cmsweep.cli import main

FIXTURES = pathlib.Path(__file__).parent / "fixtures" / "regression"
SWEEPS = pathlib.Path(__file__).parent.parent / "sweeps"
GRIDS = {
    "grid_fig4": ["--preset", "fig4", "--a", "1.5,1.6", "--eps", "0.1,0.3"],
    "grid_fig12": ["--spec", str(SWEEPS / "fig12.toml")],              # a scripted obstacle
    # contacts, the goal controller; recorded on the goal robot with two frozen legs
    "grid_fig16": ["--spec", str(SWEEPS / "fig16.toml"), "--model", "insect_goal_2legs"],
}
RUNS = {"fig4": 3, "fig12": 1, "fig16": 1}
MODEL = {"fig16": "insect_goal_2legs"}          # the body a fixture was recorded on, where not the preset's


def _grid(tmp_path, name, args, backend):
    out = tmp_path / name
    assert main(["grid", *args, "--ics", "2", "--steps", "60", "--backend", backend, "--quiet", "--out", str(out)]) == 0
    return out


@pytest.mark.parametrize("name", GRIDS)
def test_float64_grid_rows_equal_the_fixture_to_the_bit(tmp_path, name):
    out = _grid(tmp_path, name, GRIDS[name], "mujoco")
    want = pd.read_parquet(FIXTURES / f"{name}.parquet")
    got = pd.read_parquet(out / "instances.parquet")
    pd.testing.assert_frame_equal(got[want.columns], want, check_exact=True)
    if name == "grid_fig4":
        cells = pd.read_parquet(FIXTURES / "grid_fig4_cells.parquet")
        pd.testing.assert_frame_equal(pd.read_parquet(out / "cells.parquet")[cells.columns], cells, check_exact=True)


@pytest.mark.parametrize("preset", RUNS)
def test_reference_run_trace_equals_the_fixture_to_the_bit(tmp_path, preset):
    out = tmp_path / "run.parquet"
    model = ["--model", MODEL[preset]] if preset in MODEL else []
    assert main(["run", "--preset", preset, *model, "--seed", str(RUNS[preset]), "--steps", "60", "--backend",
                 "reference", "--no-plot", "--out", str(out)]) == 0
    pd.testing.assert_frame_equal(pd.read_parquet(out), pd.read_parquet(FIXTURES / f"run_{preset}.parquet"),
                                  check_exact=True)


def test_reference_twin_exponent_matches_the_fixture():
    from cmsweep.engine import simulate
    from cmsweep.experiments.presets import PRESETS
    from cmsweep.model.body import load_body
    from cmsweep.model.params import Setup

    want = json.loads((FIXTURES / "reference_twin_lyap.json").read_text())
    for name, seed in (("fig4", 3), ("fig16", 1)):
        e = PRESETS[name]
        model = MODEL.get(name, e.model)
        body = load_body(model)
        trace = simulate(body, Setup(model, e.rule, e.sensor, 60), e.params(seed, body.n_elements), "reference",
                         tangent=True)
        assert float(trace.lyap_true) == pytest.approx(want[name], rel=1e-6)


def test_mjx_grid_rows_match_the_fixture_within_float32(tmp_path):
    out = _grid(tmp_path, "mjx", ["--preset", "fig4", "--a", "1.5,1.6", "--eps", "0.3"], "mjx")
    want = pd.read_parquet(FIXTURES / "grid_fig4_mjx.parquet")
    got = pd.read_parquet(out / "instances.parquet")[want.columns]
    floats = [c for c in want.columns if want[c].dtype.kind == "f"]
    # 60 chaos steps of float32 MJX from the same inputs: the same program gives the same bits on
    # one machine; another XLA may fuse differently, within the tolerances of tests/test_rollout.py
    np.testing.assert_allclose(got[floats].to_numpy(), want[floats].to_numpy(), rtol=1e-3, atol=2e-4)
    others = [c for c in want.columns if c not in floats]
    pd.testing.assert_frame_equal(got[others], want[others])


def test_rows_do_not_depend_on_the_chunk_size(tmp_path):
    """An instance's row, the twin exponent included, is the same whatever chunk it ran in."""
    import pandas as pd
    from cmsweep.cli import main
    args = ["grid", "--preset", "fig4", "--a", "1.5,1.6", "--eps", "0.1,0.3", "--ics", "2", "--steps", "60",
            "--backend", "mujoco", "--quiet", "--no-explore"]
    assert main(args + ["--chunk", "3", "--out", str(tmp_path / "c3")]) == 0
    assert main(args + ["--chunk", "8", "--out", str(tmp_path / "c8")]) == 0
    a, b = (pd.read_parquet(tmp_path / d / "instances.parquet") for d in ("c3", "c8"))
    pd.testing.assert_frame_equal(a, b)
    assert a["lyap_true"].notna().all()
