"""Every sweep spec in sweeps/ parses and resolves to the experiment its comment names."""

import pathlib

import numpy as np
import pytest

from cmsweep.model.body import available_models
from cmsweep.config.spec import instance_count, load_spec, resolve, sweep_from

SPECS = sorted((pathlib.Path(__file__).parent.parent / "sweeps").glob("*.toml"))


@pytest.mark.parametrize("path", SPECS, ids=lambda p: p.stem)
def test_spec_resolves(path):
    sweep = resolve(load_spec(path), {})
    assert sweep.setup.model in available_models()
    assert instance_count(sweep) >= 32 or path.stem.startswith("fig7")


def test_fig7_specs_are_the_paper_grid():
    full = resolve(load_spec(SPECS[0].parent / "fig7_full.toml"), {})
    assert instance_count(full) == 26010
    small = resolve(load_spec(SPECS[0].parent / "fig7.toml"), {})
    assert instance_count(small) == 1210 and small.setup.rule == "A" and small.setup.sensor == "tension"
    cell = small.cells()[0]
    assert (cell["g_u"], cell["o_u"], cell["g_s"], cell["o_s"]) == (1.7, -0.65, 2.0, -1.0)


@pytest.mark.parametrize("path", [p for p in SPECS if not p.stem.startswith("fig7")], ids=lambda p: p.stem)
def test_spec_runs_its_presets_experiment(path):
    """A spec with `preset = X` runs X's model (unless it names another body), rule, sensor and
    caption parameters in every cell, except the keys the spec itself sets."""
    from cmsweep.config.presets import PRESETS

    spec = load_spec(path)
    e = PRESETS[spec["preset"]]
    sweep = resolve(spec, {})
    assert (sweep.setup.model, sweep.setup.rule, sweep.setup.sensor) == (
        spec.get("model", e.model), spec.get("rule", e.rule), spec.get("sensor", e.sensor))
    caption = {"a": e.a, "eps1": e.eps1, "eps2": e.eps2} | {k: getattr(e.gains, k) for k in ("g_u", "o_u", "g_s", "o_s")}
    for cell in sweep.cells():
        for key, value in caption.items():
            if key not in spec and not (key.startswith("eps") and "eps" in spec):
                assert cell[key] == pytest.approx(value), (key, cell)
    assert sweep.ics == spec["ics"] >= 32 or path.stem == "insect_map"


def test_rows_are_read_from_the_params_that_run():
    """A sweep's row states the instance that runs (Sweep.row_of of its Params), and explicit
    seeds (a claim's held-out ICs) replace seed .. seed + ics - 1."""
    from cmsweep.model.params import initial_u
    sweep = sweep_from(None, {"a": "1.5,1.6", "eps": "0.1", "body.damping": "0.2,0.3", "ics": 2, "steps": 60})
    rows, params = sweep.instances(12)
    assert len(rows) == len(params) == 8
    assert {(r["a"], r["body.damping"]) for r in rows} == {(a, d) for a in (1.5, 1.6) for d in (0.2, 0.3)}
    for r, p in zip(rows, params):
        assert (r["a"], r["eps1"], r["eps2"], r["g_u"], r["body.damping"]) == (p.a, p.eps1, p.eps2, p.gains.g_u,
                                                                             p.body["damping"])
        assert r["seed"] == sweep.seed + r["ic"] and np.array_equal(p.u0, initial_u(r["seed"], 12))
    rows, held = sweep.instances(12, seeds=[1000, 1001])
    assert [r["seed"] for r in rows[:2]] == [1000, 1001] and np.array_equal(held[1].u0, initial_u(1001, 12))
