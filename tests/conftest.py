import numpy as np
import pytest

from cmsweep.bodies import load_body
from cmsweep.params import Setup, make_params
from cmsweep.presets import PRESETS

# Short runs keep the suite fast on 2 cores; compiled rollouts are cached per (body, setup)
# inside cmsweep, so tests that use the same setup share one compilation.
SHORT = 12


@pytest.fixture(scope="session")
def body():
    return load_body("muscle_joint")


@pytest.fixture(scope="session")
def fig4_setup():
    e = PRESETS["fig4"]
    return Setup(e.model, e.rule, e.sensor, SHORT)


def preset_params(name, seed, body):
    e = PRESETS[name]
    return make_params(e.a, e.eps1, e.eps2, e.gains, seed, body.n_elements)


@pytest.fixture
def rng():
    return np.random.default_rng(1234)
