import mujoco
import numpy as np
import pytest

from cmsweep.model import chaos_np
from cmsweep.engine import reference as exact
from cmsweep.model.body import BodyError, load_body
from cmsweep.model.interface import motor_command, sensor_value
from conftest import preset_params
from cmsweep.config.presets import PRESETS


def test_muscle_joint_structure(body):
    m = body.mj_model
    assert body.n_elements == 12 and body.substeps == 42
    assert m.opt.timestep == 0.005
    # a universal joint (hinges about x and y, no twist) whose bend is limited by a polygon of
    # fixed tendons, each the hinge angles along one direction, limited to 0.5 rad
    assert list(m.jnt_type) == [mujoco.mjtJoint.mjJNT_HINGE] * 2 and not m.jnt_limited.any()
    np.testing.assert_allclose(m.jnt_axis, [[1, 0, 0], [0, 1, 0]])
    cones = [t for t in range(m.ntendon) if m.tendon(t).name.startswith("cone")]
    assert len(cones) == 16 and all(m.tendon_limited[cones]) and np.allclose(m.tendon_range[cones, 1], 0.5)
    assert all(m.actuator_gaintype[body.actuator_ids] == mujoco.mjtGain.mjGAIN_MUSCLE)
    # isotropic: fibre attachment azimuths 30 degrees apart
    upper = [m.site(f"t{i}").pos for i in range(12)]
    az = np.degrees(np.arctan2([p[1] for p in upper], [p[0] for p in upper])) % 360
    np.testing.assert_allclose(np.diff(az), 30.0, atol=0.01)


def _tilt(theta, phi):
    """Hinge angles (about x, then y) that bend the link by theta toward azimuth phi: its axis
    R_x(a_x) R_y(a_y) e_z = (sin a_y, -sin a_x cos a_y, cos a_x cos a_y)."""
    ay = np.arcsin(np.sin(theta) * np.cos(phi))
    return [np.arcsin(-np.sin(theta) * np.sin(phi) / np.cos(ay)), ay]


def test_the_bend_limit_is_a_cone(body):
    """Pushed by full activation of the fibres on one side, in any of 16 directions, the link comes
    to rest on the cone's soft stop, which engages from 0.35 rad (margin 0.15: docs/model.md, "The
    joint"); measured 0.353-0.357 rad on the MJCF as written, the same in every direction."""
    m = body.mj_model
    g = body.global_body_id
    azimuth = np.radians(30 * np.arange(body.n_elements))
    for phi in np.radians(np.arange(0, 360, 22.5) + 5):
        d = mujoco.MjData(m)
        d.ctrl[body.actuator_ids] = (np.cos(azimuth - phi) > 0.3).astype(float)
        for _ in range(400):
            mujoco.mj_step(m, d)
        assert 0.35 < np.arccos(d.xmat[g][8]) < 0.37, np.degrees(phi)
        assert np.abs(d.qvel).max() < 1e-3                      # at rest on it, no chatter


def test_length_sensor_spans_minus_one_to_zero_over_the_cone(body):
    """MuJoCo's muscle length ranges, and with them the length sensor, are calibrated on the cone
    the link reaches under the compiler's steady muscle force, where the stop engages (0.35 rad):
    s_raw spans [-1, 0] up to that bend, and past it, out to the 0.5 rad the swings reach, the clip
    of footnote 1 engages (measured -1.17 and +0.22 at 0.5 rad)."""
    d = mujoco.MjData(body.mj_model)

    def raws(thetas):
        out = []
        for theta in thetas:
            for phi in np.linspace(0, 2 * np.pi, 24, endpoint=False):
                d.qpos[:] = _tilt(theta, phi)
                mujoco.mj_forward(body.mj_model, d)
                out.append(body.sensor_raw(d, "length"))
        return np.array(out)

    inside = raws(np.linspace(0, 0.35, 6))
    assert inside.min() >= -1.01 and inside.max() <= 0.01
    assert inside.min() < -0.95 and inside.max() > -0.05     # the whole range is used
    edge = raws([0.5])
    assert -1.25 < edge.min() < -1.1 and 0.1 < edge.max() < 0.3


def test_global_variable_is_upper_com_on_base_plane(body):
    d = mujoco.MjData(body.mj_model)
    d.qpos[:] = _tilt(0.5, 0.0)          # tilt toward +x
    mujoco.mj_forward(body.mj_model, d)
    x, y = body.global_xy(d)
    com_height = body.mj_model.body_ipos[body.global_body_id][2]
    assert x == pytest.approx(com_height * np.sin(0.5), rel=1e-6) and abs(y) < 1e-9


def test_tension_readings_fall_in_the_gains_window(body):
    """The tension gains (-2.5, 3.0) respond to s_raw in (0.8, 1.6); a Fig. 4 run must use that
    window and both clamps, or the normalisation is wrong for the paper's gains."""
    e = PRESETS["fig4"]
    raws = []
    for seed in range(3):
        p = preset_params("fig4", seed, body)
        d, u = exact.new_data(body), p.u0.copy()
        for _ in range(60):
            exact.physics_chaos_step(body, d, motor_command(u, e.gains))
            raw = body.sensor_raw(d, "tension")
            raws.append(raw)
            u = chaos_np.update("A", u, sensor_value(raw, e.gains, True), e.a, e.eps1, e.eps2)
    raws = np.concatenate(raws)
    assert np.mean((raws > 0.8) & (raws < 1.6)) > 0.1
    assert np.mean(raws <= 0.8) > 0.05 and np.mean(raws >= 1.6) > 0.05


def test_unknown_model():
    with pytest.raises(BodyError, match="unknown model"):
        load_body("no_such_body")


def test_descriptions_at_another_step_give_the_same_body_integrated_otherwise(tmp_path):
    """descriptions_at copies mjcf/ with one family's physics step changed (and other <option>
    attributes); inside descriptions_from load_body reads that copy, and outside it the committed
    bodies again, each folder's bodies cached apart."""
    from cmsweep.model.body import descriptions_at, descriptions_from
    own = load_body("insect")
    folder = descriptions_at(tmp_path / "mjcf", "insect", 0.01, options=[("iterations", "7")])
    with descriptions_from(folder):
        coarse, goal, joint = load_body("insect"), load_body("insect_goal"), load_body("muscle_joint")
    assert (coarse.mj_model.opt.timestep, coarse.substeps, coarse.mj_model.opt.iterations) == (0.01, 17, 7)
    assert goal.substeps == 17 and joint.substeps == load_body("muscle_joint").substeps == 42   # another family
    assert own.substeps == 68 and load_body("insect") is own
    # the same body otherwise: its chosen quantities applied, the same masses
    assert coarse.chosen == own.chosen
    np.testing.assert_array_equal(coarse.mj_model.body_mass, own.mj_model.body_mass)
    with pytest.raises(BodyError, match="no MJCF of family"):
        descriptions_at(tmp_path / "none", "spider", 0.01)
