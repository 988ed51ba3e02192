"""The warp backend (MuJoCo Warp through MJX, engine.mjx impl "warp") against MuJoCo C on the
insect, the body it is for: one chaos step, the horizon of the closed loop, the contact count and
the whole system's exponent (the twin trajectory on warp, MuJoCo C's float64 twin). Warp's
kernels run here on the CPU (LLVM), slowly: short runs, few instances."""

import dataclasses

import numpy as np
import pytest

pytest.importorskip("warp", reason="the warp extra (pip install -e '.[warp]') is not installed")

from cmsweep.engine import simulate                      # noqa: E402
from cmsweep.errors import InputError                    # noqa: E402
from cmsweep.config.presets import PRESETS          # noqa: E402
from cmsweep.model.body import descriptions_from, load_body    # noqa: E402
from cmsweep.model.params import Setup                   # noqa: E402
from cmsweep.reports.verify import XY_TOL, horizon       # noqa: E402

STEPS = 40


@pytest.fixture(scope="module")
def insect_runs(coarse_descriptions):
    """The insect at a 0.01 s step (conftest.coarse_descriptions), a quarter of the physics steps:
    whether warp solves the contacts as MuJoCo C does needs no particular step; the horizon below
    is the one measured at this step."""
    e = PRESETS["fig14"]
    with descriptions_from(coarse_descriptions):
        body = load_body(e.model)
    assert body.substeps == 17
    setup = Setup(e.model, e.rule, e.sensor, STEPS)
    plist = [e.params(s, body.n_elements) for s in range(4)]
    warp = simulate(body, setup, plist, "warp", tangent=True)
    c = simulate(body, setup, plist, "mujoco", tangent=True)
    return body, setup, plist, warp, c


def test_warp_follows_mujoco_c_through_contacts(insect_runs):
    body, setup, plist, warp, c = insect_runs
    assert not warp.diverged.any()
    # float32 through the contact solve: the first chaos step within 1e-4 m (measured 1.2e-7), then
    # the closed loops stay within 1 mm for >= 10 chaos steps (measured 16-27; at the committed
    # 0.0025 s step, four times the physics steps, 8-14)
    np.testing.assert_allclose(warp.xy[:, 0], c.xy[:, 0], atol=1e-4)
    assert min(horizon(c.xy[k], warp.xy[k], XY_TOL) for k in range(len(plist))) >= 10
    # contacts are counted per instance out of warp's pooled contact list: MuJoCo C's counts (the
    # first 12 chaos steps; measured equal for 17, until the closed loops part)
    np.testing.assert_array_equal(warp.contact[:, :12], c.contact[:, :12])
    assert (warp.contact > 0).all()


def test_warp_twin_exponent_agrees_with_mujoco_c(insect_runs):
    """Two independent twin estimates of the walking robot's exponent (float32 twin 1e-4 away
    through MuJoCo Warp, float64 twin 1e-8 away through MuJoCo C): the same sign and, over the
    instances, the same median within 0.15. Measured: 4 ICs of 40 steps, medians 0.36 and 0.39
    (at the committed 0.0025 s step 0.39 and 0.36; there 8 ICs of 120 steps, means 0.42 and
    0.39)."""
    *_, warp, c = insect_runs
    assert np.all(np.isfinite(warp.lyap_true))
    assert np.all(warp.lyap_true > 0) and np.all(c.lyap_true > 0)
    assert np.median(warp.lyap_true) == pytest.approx(np.median(c.lyap_true), abs=0.15)


# The map f(x) = 1 - 1.6 x^2's own exponent per iteration (NumPy float64, 2e5 iterations after 1e3)
MAP_EXPONENT_1_6 = 0.370


def test_the_twin_exponents_without_feedback_are_the_maps(coarse_descriptions):
    """Without feedback (rule A, eps 0) at a = 1.6 the elements are twelve independent maps that
    the body follows but cannot act back on, so the whole system's largest exponent is the map's
    own, 0.370 per chaos step: a known value for both twins. Measured over 40 steps, 4 ICs: MuJoCo
    C 0.33 / 0.44 / 0.37 / 0.43, warp 0.41 / 0.41 / 0.39 / 0.46."""
    e = dataclasses.replace(PRESETS["insect_nofb"], a=1.6)
    with descriptions_from(coarse_descriptions):
        body = load_body(e.model)
    setup = Setup(e.model, e.rule, e.sensor, STEPS)
    plist = [e.params(s, body.n_elements) for s in range(4)]
    for backend in ("mujoco", "warp"):
        np.testing.assert_allclose(simulate(body, setup, plist, backend, tangent=True).lyap_true, MAP_EXPONENT_1_6,
                                   atol=0.1, err_msg=backend)


def test_the_plain_warp_run_is_the_tangent_runs_trace(insect_runs):
    body, setup, plist, warp, _ = insect_runs
    plain = simulate(body, dataclasses.replace(setup, n_steps=10), plist[:2], "warp")     # the first 10 steps
    np.testing.assert_allclose(plain.xy, warp.xy[:2, :10], atol=1e-5)


def test_the_twin_keeps_each_instance_on_its_own_body_fields():
    """The exponent's twin runs in one call with the instances (tangent.twin), so each trajectory
    must keep its own instance's model: with body fields per instance, the paths with the twin are
    those without it (the same bits on the CPU; a GPU rounds twice the worlds differently, 1e-8 m
    after a chaos step), and the exponents are finite."""
    e = PRESETS["fig7"]
    body = load_body(e.model)
    setup = Setup(e.model, e.rule, e.sensor, 12)
    fields = [{}, {"damping": 0.3}, {"damping": 0.2, "sensor.length.scale": 0.9}]
    batch = [dataclasses.replace(e.params(s, body.n_elements), body=f) for s, f in enumerate(fields)]
    twin, plain = simulate(body, setup, batch, "warp", tangent=True), simulate(body, setup, batch, "warp")
    np.testing.assert_allclose(twin.xy[:, :4], plain.xy[:, :4], atol=1e-6)
    assert np.all(np.isfinite(twin.lyap_true))


def test_body_fields_on_warp_run_as_on_mujoco_c(insect_runs):
    """A batch with body fields per instance (a dof field, a geometry field that recompiles the
    MJCF, the sensor's scale): each instance's first chaos step as MuJoCo C's with the same fields,
    and the instance without fields as in the batch without any."""
    body, setup, plist, warp, _ = insect_runs
    short = dataclasses.replace(setup, n_steps=3)
    fields = [{}, {"damping": 0.3}, {"leg.length": 0.17, "sensor.angle.scale": 0.9}]
    batch = [dataclasses.replace(p, body=f) for p, f in zip(plist, fields)]
    got = simulate(body, short, batch, "warp")
    want = simulate(body, short, batch, "mujoco")
    np.testing.assert_allclose(got.xy[:, 0], want.xy[:, 0], atol=1e-4)
    np.testing.assert_allclose(got.u_out[:, :2], want.u_out[:, :2], atol=1e-3)
    assert np.abs(got.xy[1, 0] - got.xy[0, 0]).max() > 1e-4      # the fields do change the runs
    np.testing.assert_allclose(got.xy[0], warp.xy[0, :3], atol=1e-6)


def test_without_warp_lang_the_backend_is_a_one_line_error(monkeypatch):
    import builtins
    real = builtins.__import__

    def no_warp(name, *args, **kwargs):
        if name == "warp" or name.startswith("warp."):
            raise ImportError("No module named 'warp'")
        return real(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_warp)
    from cmsweep.engine.mjx import _require_warp
    with pytest.raises(InputError, match=r"needs warp-lang \(pip install"):
        _require_warp()


def test_one_chaos_step_from_a_shared_state_is_mujoco_cs(insect_runs):
    """verify's one-step check on warp: from the reference backend's state after 5 chaos steps and
    the same commands, one chaos step (21 substeps in contact) within verify's contact-free
    tolerance 1e-4 (measured 2.5e-5 and 7.6e-6 on seeds 0 and 1; MJX's own implementation 9.5e-5
    and 1.7e-3)."""
    from cmsweep.reports.verify import ONE_STEP_TOL, one_step_error
    body, setup, plist, *_ = insect_runs
    assert one_step_error(body, setup, plist[0], backend="warp") <= ONE_STEP_TOL



def test_warp_models_keep_the_pool_warnings_and_drop_the_iteration_caps():
    """Every warp mjx.Model (the rollout's and the instances' leaves) comes from put_model: MuJoCo
    Warp's printed warnings for the solver's and line search's iteration caps are off, those of a
    full contact pool or constraint-row store are on."""
    import jax
    from mujoco.mjx.third_party.mujoco_warp._src.types import OverflowType
    from cmsweep.engine.mjx import make_rollout
    from cmsweep.engine.mjx_models import WARP_SILENT, model_leaves
    body = load_body("muscle_joint")
    rollout = make_rollout(body, Setup("muscle_joint", "A", "length", 2), impl="warp")
    assert jax.tree_util.tree_structure(rollout.mx) == model_leaves(body, (), "warp")[1]
    flags = rollout.mx.opt._impl.warn_overflow
    assert all(not flags & OverflowType[name] for name in WARP_SILENT)
    assert all(flags & OverflowType[name] for name in ("NEFC", "NJMAX_NNZ", "NARROWPHASE", "BROADPHASE"))


def test_a_warp_rollout_runs_with_a_short_thread_switch_interval(monkeypatch):
    """MuJoCo Warp's per-step Python callback waits for the GIL at most the switch interval: a warp
    rollout's calls run with engine.mjx.WARP_SWITCH_S, a jax one's with the interval as it was,
    which is restored after."""
    import sys
    from cmsweep.engine import mjx as engine_mjx
    from cmsweep.model.params import stack
    seen = []
    monkeypatch.setattr(engine_mjx.Rollout, "_run", lambda self, *args: seen.append(sys.getswitchinterval()) or {})
    before = sys.getswitchinterval()
    e = PRESETS["fig3"]
    body = load_body(e.model)
    batch = stack([e.params(0, body.n_elements)])
    for impl in ("warp", "jax"):
        engine_mjx.make_rollout(body, Setup(e.model, e.rule, e.sensor, 2), impl=impl)(batch)
    assert seen == pytest.approx([engine_mjx.WARP_SWITCH_S, before])      # Python keeps it in microseconds
    assert sys.getswitchinterval() == before


def test_warp_instance_models_built_in_workers_are_the_models_built_here(monkeypatch):
    """A search on warp builds its candidates' warp leaves in host workers (evaluate's builds),
    in the parent's graph mode (a static field: GraphMode.WARP on a GPU, forced here), and they
    equal the leaves built here; leaves of another tree (a worker's own mode) are not kept, and
    the parent builds those when asked."""
    import jax
    from mujoco.mjx.warp.types import GraphMode

    from cmsweep import processes
    from cmsweep.engine import mjx_models
    from cmsweep.model import body_fields
    body = load_body("muscle_joint")
    keys = [body_fields.check(body, {"damping": d}) for d in (0.21, 0.33)]
    physical = [body_fields.physical(k) for k in keys]
    monkeypatch.setattr(mjx_models, "warp_graph_mode", lambda: GraphMode.WARP)
    for k in [()] + physical:
        mjx_models._LEAVES.pop((body, k, "warp"), None)
    here = []
    real = mjx_models._leaves_of
    monkeypatch.setattr(mjx_models, "_leaves_of", lambda b, m, k, *a: here.append(k) or real(b, m, k, *a))
    mjx_models.build_missing([(body, keys)], lambda fn, t: processes.map_spread(fn, t, 2), tasks_per_call=2,
                             impl="warp")
    assert here == [()]                       # this process built only the body's own model
    for k in physical:
        leaves, tree = mjx_models._LEAVES[body, k, "warp"]
        want, want_tree = real(body, mjx_models.instance_models.instance_model(body, k), k, "warp",
                               body.mj_model.signature, GraphMode.WARP)
        assert tree == want_tree and all(np.array_equal(a, b) for a, b in zip(leaves, want))
        assert jax.tree_util.tree_unflatten(tree, leaves).opt._impl.graph_mode == GraphMode.WARP
    changed, _ = mjx_models.variation(body, ("tension",), keys, "warp")
    assert changed                            # they batch against the body's model built here
    # a worker's leaves in another mode are another tree: not kept
    mjx_models._LEAVES.pop((body, physical[0], "warp"))
    task = (body, [physical[0]], body.mj_model.signature, "warp", GraphMode.JAX)
    mjx_models.keep_built([task], [mjx_models.build_task(task)])
    assert (body, physical[0], "warp") not in mjx_models._LEAVES
