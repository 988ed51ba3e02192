"""Results do not move when the code is restructured: rows and traces of fixed small runs equal
those recorded in tests/fixtures/regression (its README says which command made each file).

The float64 backends must give them to float64's rounding: one program gives the same bits on one
machine, but MuJoCo's and NumPy's vector code differs between processors (AVX-512 or not), which
moves the last bits (1e-13 m in x after 60 chaos steps of the insect, measured between an Intel
and an AMD machine). Columns that come from float32 (the rhythm, computed in JAX) or from a twin
started 1e-8 away (lyap_true) get their own tolerances; integer, boolean and text columns are
equal. The MJX path (float32) is compared over its first chaos steps, before chaos has grown the
processors' rounding differences (a whole 60-step run of a chaotic body on another processor is
another sample)."""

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


FLOAT64 = (1e-9, 1e-12)       # (rtol, atol)
# lyap_true, from a twin 1e-8 away: the processors' 1e-13 in the run moves the insect goal robot's
# estimate by 9.5e-6 per chaos step (AMD EPYC against Intel Xeon)
TWIN = (1e-5, 5e-5)
FLOAT32 = (1e-5, 1e-5)         # the rhythm's scores and periods


def _tolerance(column):
    if "lyap_true" in column:
        return TWIN
    return FLOAT32 if "rhythm" in column or "period" in column else FLOAT64

MJX_STEPS = 8       # chaos steps of the MJX trace compared: exponents near 0.5 grow 1e-7 to 1e-5


def _assert_rows_equal(got, want):
    """Rows equal to float64's rounding (_tolerance), non-float columns exactly."""
    for c in want.columns:
        if want[c].dtype.kind == "f":
            rtol, atol = _tolerance(c)
            np.testing.assert_allclose(got[c].to_numpy(), want[c].to_numpy(), rtol=rtol, atol=atol,
                                       equal_nan=True, err_msg=c)
        else:
            pd.testing.assert_series_equal(got[c], want[c], check_exact=True)


def _grid(tmp_path, name, args, backend):
    out = tmp_path / name
    assert main(["grid", *args, "--ics", "2", "--steps", "60", "--backend", backend, "--quiet", "--out", str(out)]) == 0
    return out


@pytest.mark.parametrize("name", GRIDS)
def test_float64_grid_rows_equal_the_fixture(tmp_path, name):
    out = _grid(tmp_path, name, GRIDS[name], "mujoco")
    _assert_rows_equal(pd.read_parquet(out / "instances.parquet"), pd.read_parquet(FIXTURES / f"{name}.parquet"))
    if name == "grid_fig4":
        _assert_rows_equal(pd.read_parquet(out / "cells.parquet"), pd.read_parquet(FIXTURES / "grid_fig4_cells.parquet"))


@pytest.mark.parametrize("preset", RUNS)
def test_reference_run_trace_equals_the_fixture(tmp_path, preset):
    out = tmp_path / "run.parquet"
    model = ["--model", MODEL[preset]] if preset in MODEL else []
    assert main(["run", "--preset", preset, *model, "--seed", str(RUNS[preset]), "--steps", "60", "--backend",
                 "reference", "--no-plot", "--out", str(out)]) == 0
    _assert_rows_equal(pd.read_parquet(out), pd.read_parquet(FIXTURES / f"run_{preset}.parquet"))


def test_reference_twin_exponent_matches_the_fixture():
    from cmsweep.engine import simulate
    from cmsweep.config.presets import PRESETS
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


def test_mjx_grid_matches_the_fixture_within_float32(tmp_path):
    out = _grid(tmp_path, "mjx", ["--preset", "fig4", "--a", "1.5,1.6", "--eps", "0.3"], "mjx")
    want = pd.read_parquet(FIXTURES / "grid_fig4_mjx_trace.parquet")
    got = pd.read_parquet(out / "traces.parquet")
    pd.testing.assert_frame_equal(got[["cell", "ic"]], want[["cell", "ic"]])
    for c in ("x", "y"):     # within tests/test_rollout.py's tolerances of MJX against MuJoCo C
        early = np.stack([np.asarray(v)[:MJX_STEPS] for v in got[c]])
        np.testing.assert_allclose(early, np.stack(want[c]), rtol=1e-3, atol=1e-5, err_msg=c)
    rows = pd.read_parquet(out / "instances.parquet")
    want_rows = pd.read_parquet(FIXTURES / "grid_fig4_mjx.parquet")
    inputs = list(want_rows.columns[:list(want_rows.columns).index("lyap_x")])     # the instances' parameters
    pd.testing.assert_frame_equal(rows[inputs], want_rows[inputs])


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
