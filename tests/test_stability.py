"""Fixed points, periodic orbits and multipliers of the chaos-step map (engine.step_map,
measures.stability, `cmsweep stability`): against analytic answers, and against runs started
near the fixed points they classify."""

import dataclasses
import json
import subprocess
import sys

import numpy as np
import pytest

from cmsweep.engine import simulate
from cmsweep.engine.step_map import StepMap
from cmsweep.config.presets import PRESETS
from cmsweep.measures import stability as st
from cmsweep.model.params import Setup


def linear_map(A, b):
    """F(z) = A z + b on (blocks, n, dim): a map whose fixed point and multipliers are known."""
    def F(z, k=1):
        for _ in range(k):
            z = z @ A.T + b
        return z
    return F


def test_newton_and_the_jacobian_on_a_linear_map(rng):
    A = rng.normal(size=(5, 5)) * 0.6
    b = rng.normal(size=5)
    fp = st.newton(linear_map(A, b), np.zeros((2, 5)))
    want = np.linalg.solve(np.eye(5) - A, b)
    np.testing.assert_allclose(fp.z, np.stack([want, want]), atol=1e-9)
    assert fp.converged.all()
    np.testing.assert_allclose(fp.jacobian[0], A, atol=1e-8)
    np.testing.assert_allclose(np.sort(np.abs(st.multipliers(fp.jacobian[0]).values)),
                               np.sort(np.abs(np.linalg.eigvals(A))), atol=1e-8)
    # period 2: the Jacobian of F^2 is A^2
    fp2 = st.newton(linear_map(A, b), np.zeros((1, 5)), k=2)
    np.testing.assert_allclose(fp2.jacobian[0], A @ A, atol=1e-8)

    # another estimate of the Jacobian (the jvp path's role): Newton converges with it, and the
    # fixed point's Jacobian is that estimate
    fp3 = st.newton(linear_map(A, b), np.zeros((1, 5)), derivative=lambda z, k: np.repeat(A[None] * 1.001, len(z), 0))
    np.testing.assert_allclose(fp3.z[0], want, atol=1e-9)
    np.testing.assert_allclose(fp3.jacobian[0], A * 1.001)


def test_the_jvp_jacobian_on_mjx_matches_central_differences_on_mujoco_c(chosen_body):
    """Fig. 5's rest state (Type-B, length sensor: a swing, mu < -1): forward-mode autodiff of the
    chaos step on MJX (float32) against the float64 central differences on MuJoCo C, at the fixed
    point Newton found; measured 0.15 % apart in the largest entry and 0.8 % in |mu|."""
    from cmsweep.engine.mjx import step_map_jacobian
    e = PRESETS["fig5"]
    setup = Setup(e.model, e.rule, e.sensor, 10)
    plist = [e.params(0, chosen_body.n_elements)]
    F = StepMap(chosen_body, setup, plist)
    fp = st.newton(F, F.rest(np.full((1, chosen_body.n_elements), (-1 + np.sqrt(1 + 4 * plist[0].a)) / (2 * plist[0].a))))
    assert fp.converged.all()
    J, fz = step_map_jacobian(chosen_body, setup, plist, fp.z)
    np.testing.assert_allclose(fz, fp.z, atol=1e-5)               # float32's rounding of one step
    assert np.abs(J - fp.jacobian).max() <= 0.01 * np.abs(fp.jacobian).max()
    got, want = st.multipliers(J[0]).values[0], st.multipliers(fp.jacobian[0]).values[0]
    assert abs(got) == pytest.approx(abs(want), rel=0.02) and abs(want) > 1.2
    assert st.mode_of(got) == st.mode_of(want) == "swing"


def test_the_jvp_jacobian_refuses_bodies_with_free_joints():
    from cmsweep.engine.mjx import step_map_jacobian
    from cmsweep.errors import InputError
    from cmsweep.model.body import load_body
    e = PRESETS["fig14"]
    body = load_body(e.model)
    with pytest.raises(InputError, match="hinge and slide"):
        step_map_jacobian(body, Setup(e.model, e.rule, e.sensor, 1), [e.params(0, body.n_elements)], np.zeros((1, 3)))

def test_modes_by_where_the_leading_multiplier_leaves_the_unit_circle():
    assert st.mode_of(complex(-1.3, 0)) == "swing"
    assert st.mode_of(complex(0.9, 0.8)) == "rotation"
    assert st.mode_of(complex(1.2, 0)) == "lean"
    assert st.mode_of(complex(-0.9, 0)) == "none"
    assert st.kind_of(complex(-0.9, 0)) == "swing"


def test_period_of_a_periodic_signal():
    t = np.arange(200)
    states = np.stack([np.sin(2 * np.pi * t / 5), np.cos(2 * np.pi * t / 5)], axis=1)
    assert st.period_of(states, 16)[0] == 5
    assert st.period_of(states[:, :1] * 0 + 0.3, 16)[0] == 1          # a fixed point: period 1


def test_the_step_map_runs_the_closed_loop_as_simulate_does(chosen_body):
    """From rest with no activation, F's trajectory is the mujoco backend's run, bit for bit."""
    e = PRESETS["fig4"]
    setup = Setup(e.model, e.rule, e.sensor, 15)
    plist = [e.params(s, chosen_body.n_elements) for s in range(2)]
    F = StepMap(chosen_body, setup, plist)
    z = F.rest(np.stack([p.u0 for p in plist]))
    z[:, F.layout.part("act")] = 0.0
    _, xy = F.trajectory(z[None], 15)
    run = simulate(chosen_body, setup, plist, "mujoco")
    np.testing.assert_array_equal(xy[:, 0].transpose(1, 0, 2), run.xy)


def test_without_feedback_the_leading_multiplier_is_the_logistic_maps(chosen_body):
    """Fig. 3 (no coupling): every element is the logistic map on its own, and the damped body
    adds nothing that grows, so the leading multiplier of the rest state is f'(u*) = -2 a u*, the
    map's own at its fixed point u* = (-1 + sqrt(1 + 4a)) / 2a."""
    e = PRESETS["fig3"]
    setup = Setup(e.model, e.rule, e.sensor, 10)
    plist = [dataclasses.replace(e.params(0, chosen_body.n_elements), a=a) for a in (1.3, 1.6, 1.8)]
    F = StepMap(chosen_body, setup, plist)
    a = np.array([p.a for p in plist])
    ustar = (-1 + np.sqrt(1 + 4 * a)) / (2 * a)
    fp = st.newton(F, F.rest(np.repeat(ustar[:, None], chosen_body.n_elements, axis=1)))
    assert fp.converged.all()
    for i in range(len(plist)):
        mu = st.multipliers(fp.jacobian[i]).values
        assert mu[0].real == pytest.approx(-2 * a[i] * ustar[i], abs=1e-6)
        assert np.sum(np.abs(mu + 2 * a[i] * ustar[i]) < 1e-5) == chosen_body.n_elements
        assert st.mode_of(mu[0]) == "swing"


MUSCLE_PRESETS = ["fig3", "fig4", "fig5", "fig6", "fig9", "fig12"]


@pytest.mark.parametrize("name", MUSCLE_PRESETS)
def test_runs_near_a_fixed_point_return_to_it_when_stable_and_leave_it_when_not(chosen_body, name):
    """Every muscle-joint preset at a = 1.3 and its own a: started 1e-7 from the rest state's fixed
    point, a run is back within a tenth of that after 30 chaos steps where `stability` calls the
    point stable, and ten times further away where it does not."""
    e = PRESETS[name]
    setup = Setup(e.model, e.rule, e.sensor, 10)
    plist = [dataclasses.replace(e.params(0, chosen_body.n_elements), a=a) for a in (1.3, e.a)]
    F = StepMap(chosen_body, setup, plist)
    a = np.array([p.a for p in plist])
    ustar = (-1 + np.sqrt(1 + 4 * a)) / (2 * a)
    fp = st.newton(F, F.rest(np.repeat(ustar[:, None], chosen_body.n_elements, axis=1)))
    assert fp.converged.all()
    v = np.random.default_rng(7).normal(size=fp.z.shape)
    v *= 1e-7 / np.abs(v).max(axis=1, keepdims=True)
    later = F(fp.z[None] + v[None], 30)[0]
    distance = np.abs(later - fp.z).max(axis=1) / 1e-7
    for i in range(len(plist)):
        mu = st.multipliers(fp.jacobian[i]).values
        stable = bool(np.all(np.abs(mu) < 1))
        if stable:
            assert distance[i] < 0.1, (name, a[i], abs(mu[0]), distance[i])
        else:
            assert distance[i] > 10, (name, a[i], abs(mu[0]), distance[i])


def cli(*args):
    return subprocess.run([sys.executable, "-m", "cmsweep", "stability", *args], capture_output=True, text=True,
                          timeout=600)


def test_stability_command_json_rows_and_the_figure(tmp_path):
    r = cli("--preset", "fig9", "--a", "1.3,1.75", "--json", "--max-period", "4", "--out", str(tmp_path / "s"))
    assert r.returncode == 0, r.stderr
    rows = [json.loads(line) for line in r.stdout.splitlines()]
    rest = [row for row in rows if row["kind"] == "rest"]
    assert [row["a"] for row in rest] == [1.3, 1.75]
    for row in rows:
        assert {"a", "multiplier_abs", "multiplier", "mode", "stable", "bend_rad", "mean_activation"} <= set(row)
        assert row["mode"] in st.MODES and len(row["multiplier"]) == 2
        assert row["multiplier_abs"] == pytest.approx(np.hypot(*row["multiplier"]))
    # Fig. 9's gains leave the rest state stable (docs/reproduction.md): nothing can grow from it
    assert all(row["stable"] and row["mode"] == "none" and row["bend_rad"] == 0.0 for row in rest)
    assert (tmp_path / "s" / "bifurcation.png").stat().st_size > 10_000
    assert len((tmp_path / "s" / "stability.jsonl").read_text().splitlines()) == len(rows)


def test_stability_command_refuses_bad_input_in_one_line(tmp_path):
    for args in (["--preset", "fig9", "--axis", "damping", "--no-orbits"], ["--settle", "5"],
                 ["--preset", "fig9", "--a", "x"], ["--out", str(tmp_path / "no" / "such")]):
        r = cli(*args)
        assert r.returncode != 0 and "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1, (args, r.stderr)


def test_a_claims_rest_state_is_the_stability_of_its_setup(tmp_path):
    """reproduce's rest-state column: under Fig. 5's setup the rest state swings (|mu| > 1, as the
    stability command finds on the preset); under Fig. 9's at a = 1.3 it is stable; the insect,
    a free body, has none."""
    from cmsweep.experiments.claims import CLAIMS
    from cmsweep.experiments.stability import claim_rest_row
    claims = {c.key: c for c in CLAIMS}
    fig5 = claim_rest_row(claims["fig5"])
    r = cli("--preset", "fig5", "--json", "--no-orbits")
    assert r.returncode == 0, r.stderr
    assert fig5["multiplier_abs"] == pytest.approx(json.loads(r.stdout.splitlines()[0])["multiplier_abs"], rel=1e-9)
    assert fig5["mode"] == "swing" and fig5["multiplier"][0] < -1
    fig9 = claim_rest_row(claims["fig9_1.3"])
    assert fig9["stable"] and fig9["mode"] == "none" and fig9["a"] == 1.3
    assert claim_rest_row(claims["fig16"]) is None          # the goal robot steers: no rest state


def test_the_insect_standing_on_the_floor():
    """The free robot's rest state, read in its own frame (engine.step_map): moved along the floor
    and turned about the vertical it maps to the same state; without feedback its leading
    multipliers are the free logistic map's, f'(u*) = -(sqrt(1 + 4a) - 1), one per element; with
    Fig. 14's Type-C feedback it is stable, led by the feet's slow creep (real, just below 1)."""
    import mujoco
    from cmsweep.experiments.claims import CLAIMS
    from cmsweep.experiments.stability import claim_rest_row, rest_fixed_point
    from cmsweep.experiments.evaluate import configure
    from cmsweep.model.body import load_body
    claims = {c.key: c for c in CLAIMS}
    sweep = configure(claims["fig14"], {})
    setup = sweep.setup
    body = load_body(setup.model, setup.tc)
    F, fp = rest_fixed_point(body, setup, sweep.instances(body.n_elements, [0])[1])
    assert fp.converged[0]
    z = fp.z[0]
    q = F.qpos(z[None])[0]
    moved = q.copy()
    moved[:2] += (0.7, -0.4)                                  # along the floor, then turned by 1 rad
    turn = np.array([np.cos(0.5), 0.0, 0.0, np.sin(0.5)])
    mujoco.mju_mulQuat(moved[3:7], turn, q[3:7].copy())
    zm = z.copy()
    mujoco.mj_differentiatePos(body.mj_model, zm[F.layout.part("dq")], 1.0, F.qpos0, moved)
    one, other = F(np.stack([z, zm])[:, None])[:, 0]
    assert np.abs(zm - z).max() > 0.5 and np.abs(one - other).max() < 1e-9
    row = claim_rest_row(claims["fig14"])
    assert row["stable"] and row["mode"] == "none" and 0.9 < row["multiplier"][0] < 1.0
    nofb = claim_rest_row(claims["insect_nofb"])
    a = nofb["a"]
    assert nofb["multiplier"][0] == pytest.approx(-(np.sqrt(1 + 4 * a) - 1), rel=1e-4) and nofb["mode"] == "swing"


def test_the_search_breaks_ties_by_the_rest_states_multipliers():
    """tie_break = "multiplier": each candidate gets its claims' rest |mu| (rest_mu.CLAIM) and, as
    its tie-break, their mean of min(|mu|, 1): Fig. 5's rest state swings (1), Fig. 9's at a = 1.3
    is stable (0.21); a length sensor of a smaller span raises Fig. 9's. Computed beside the
    judge, in one-core host processes (a search on a JAX backend), they are the same numbers."""
    from cmsweep.experiments.claims import CLAIMS
    from cmsweep.experiments.search import NEAR, REST_MU, _with_rest_multipliers
    claims = [c for c in CLAIMS if c.key in ("fig5", "fig9_1.3")]
    cands = [{}, {"body.sensor.length.scale": 0.6}, {"body.damping": 0.5}]
    results = {beside: _with_rest_multipliers(lambda cs: [{"fig5": 0.0, "fig9_1.3": 0.0} for _ in cs], claims,
                                              beside=beside)(cands) for beside in (False, True)}
    plain, narrow, damped = results[False]
    assert plain[REST_MU + "fig5"] > 1 and plain[REST_MU + "fig9_1.3"] < 1
    assert plain[NEAR] == pytest.approx((1 + plain[REST_MU + "fig9_1.3"]) / 2)
    assert narrow[REST_MU + "fig9_1.3"] > plain[REST_MU + "fig9_1.3"] and narrow[NEAR] > plain[NEAR]
    assert damped[REST_MU + "fig9_1.3"] != plain[REST_MU + "fig9_1.3"]
    assert results[True] == results[False]       # in order: three candidates over two workers' parts


def test_the_older_reading_is_part_of_the_state(chosen_body):
    """Under reading = "older" the earlier reading drives the next update, so the state carries it
    (N more coordinates) and the rest state's fixed point holds it too; it changes the multiplier."""
    from cmsweep.experiments.stability import rest_fixed_point
    e = PRESETS["fig4"]
    params = [e.params(0, chosen_body.n_elements)]
    same = rest_fixed_point(chosen_body, Setup(e.model, e.rule, e.sensor, 10), params)
    older = rest_fixed_point(chosen_body, Setup(e.model, e.rule, e.sensor, 10, reading="older"), params)
    N = chosen_body.n_elements
    assert older[0].layout.dim == same[0].layout.dim + N
    assert same[1].converged.all() and older[1].converged.all()
    mu_same, mu_older = (st.multipliers(fp.jacobian[0]).values[0] for _, fp in (same, older))
    assert abs(mu_same - mu_older) > 1.0


def test_the_jvp_jacobian_is_taken_where_the_body_can_take_it():
    """A search on the device asks for jvp Jacobians (experiments.search); the insect, with its
    free joint, takes the central differences instead of refusing."""
    from cmsweep.experiments.stability import jacobian_for
    from cmsweep.model.body import load_body
    assert jacobian_for(load_body("muscle_joint"), "jvp") == "jvp"
    assert jacobian_for(load_body("insect"), "jvp") == "fd" and jacobian_for(load_body("muscle_joint"), "fd") == "fd"
