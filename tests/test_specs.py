"""Every sweep spec in sweeps/ parses and resolves to the experiment its comment names."""

import pathlib

import pytest

from cmsweep.model.body import available_models
from cmsweep.config.spec import instance_count, load_spec, resolve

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
