"""A batch split over several devices (4 simulated CPU devices in a fresh process) gives the
single-device result."""

import json
import os
import subprocess
import sys
import textwrap
from types import SimpleNamespace

import numpy as np

from cmsweep.model.params import stack
from cmsweep.engine.mjx import make_rollout
from cmsweep.model.trace import unstack_trace
from conftest import preset_params
from divergence import assert_within_envelope, rounding_envelope

CHILD = textwrap.dedent("""
    import json, sys
    import jax, numpy as np
    sys.path.insert(0, "tests")
    from conftest import preset_params, SHORT
    from cmsweep.model.body import load_body
    from cmsweep.model.params import Setup, stack
    from cmsweep.config.presets import PRESETS
    from cmsweep.engine.mjx import make_rollout
    body = load_body("muscle_joint", as_written=True)      # the `body` fixture's
    e = PRESETS["fig4"]
    setup = Setup(e.model, e.rule, e.sensor, SHORT)
    out = make_rollout(body, setup)(stack([preset_params("fig4", s, body) for s in range(6)]))
    print(json.dumps({"devices": len(jax.local_devices()), "xy": out.xy.tolist(), "u_out": out.u_out.tolist()}))
""")


def test_four_devices_equal_one(body, fig4_setup):
    env = dict(os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=4", JAX_PLATFORMS="cpu")
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    r = subprocess.run([sys.executable, "-c", CHILD], capture_output=True, text=True, cwd=root, env=env, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    child = json.loads(r.stdout.strip().splitlines()[-1])
    assert child["devices"] == 4            # 6 instances: padded to 8, two per device
    plist = [preset_params("fig4", s, body) for s in range(6)]
    one = make_rollout(body, fig4_setup)(stack(plist))
    # same lanes, other shapes: XLA's CPU code rounds differently per batch shape, and the chaos
    # grows it; the lanes agree within what rounding can make of each run
    for k, p in enumerate(plist):
        four = SimpleNamespace(xy=np.array(child["xy"][k]), u_out=np.array(child["u_out"][k]))
        assert_within_envelope(four, unstack_trace(one, k), rounding_envelope(body, fig4_setup, p))
