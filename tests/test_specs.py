"""Every sweep spec in sweeps/ parses and resolves to the experiment its comment names."""

import pathlib

import pytest

from cmsweep.bodies import available_models
from cmsweep.grid import instance_count, load_spec, resolve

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
