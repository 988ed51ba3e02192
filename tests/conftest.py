import numpy as np
import pytest

from cmsweep.model.body import descriptions_at, descriptions_from, load_body
from cmsweep.model.params import Setup
from cmsweep.config.presets import PRESETS

# Short runs keep the suite fast on 2 cores; compiled rollouts are cached per (body, setup)
# inside cmsweep, so tests that use the same setup share one compilation.
SHORT = 12


@pytest.fixture(scope="session", autouse=True)
def own_fastest_table(tmp_path_factory):
    """bench's record of the fastest backends (engine.fastest) goes to a file of the test run,
    never to the user's cache."""
    import os
    os.environ["CMSWEEP_FASTEST"] = str(tmp_path_factory.mktemp("fastest") / "fastest.json")


@pytest.fixture(scope="session")
def coarse_descriptions(tmp_path_factory):
    """mjcf/ with the insect bodies at a 0.01 s physics step (17 a chaos step instead of 68): for
    tests of the insect that compare backends or check plumbing, whose answers do not depend on
    the step, at a quarter of the cost. (What the step changes: docs/model.md, "Time step".)"""
    return descriptions_at(tmp_path_factory.mktemp("coarse") / "mjcf", "insect", 0.01)


@pytest.fixture
def coarse_insect(coarse_descriptions):
    """Within the test, load_body gives the insect bodies of coarse_descriptions."""
    with descriptions_from(coarse_descriptions):
        yield


@pytest.fixture(scope="session")
def body():
    """The muscle joint as its MJCF is written, without the description's chosen body quantities
    (its [body] table): the engine and measure tests compare backends and references on it, and
    their seeds and tolerances were measured on it. Tests of the body cmsweep runs take
    `chosen_body`."""
    return load_body("muscle_joint", as_written=True)


@pytest.fixture(scope="session")
def chosen_body():
    """The muscle joint as cmsweep runs it: the MJCF with its description's [body] choices."""
    return load_body("muscle_joint")


@pytest.fixture(scope="session")
def fig4_setup():
    e = PRESETS["fig4"]
    return Setup(e.model, e.rule, e.sensor, SHORT)


def preset_params(name, seed, body):
    e = PRESETS[name]
    return e.params(seed, body.n_elements)


@pytest.fixture
def rng():
    return np.random.default_rng(1234)


def logistic_series(a, n=300, x0=0.3, skip=1000):
    """n iterates of x -> 1 - a x^2 after `skip` (float64), the reference orbits of the tests."""
    x, out = x0, []
    for i in range(n + skip):
        x = 1 - a * x * x
        if i >= skip:
            out.append(x)
    return np.array(out)


def henon_series(n=300, skip=1000):
    """n values of the Hénon map's x (a = 1.4, b = 0.3) after `skip`."""
    x, y, out = 0.1, 0.1, []
    for i in range(n + skip):
        x, y = 1 - 1.4 * x * x + y, 0.3 * x
        if i >= skip:
            out.append(x)
    return np.array(out)
