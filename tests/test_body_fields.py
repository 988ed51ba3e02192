"""Body fields swept per instance (model.body_fields): a swept value runs the same as a body whose
MJCF has that value written in, on every backend; derived constants are recomputed; what a body
cannot express is refused in one line."""

import dataclasses
import pathlib

import mujoco
import numpy as np
import pytest

from cmsweep.engine import simulate
from cmsweep.errors import InputError
from cmsweep.config.presets import PRESETS
from cmsweep.model import body_fields, instance_models
from cmsweep.model.body import SensorSpec, load_body
from cmsweep.model.normalisation import resolve_constant
from cmsweep.model.params import Setup
from cmsweep.model.trace import unstack_trace
from divergence import assert_within_envelope, rounding_envelope

STEPS = 8
XML = pathlib.Path(load_body("muscle_joint").mjcf_path).read_text()


@pytest.fixture(scope="module")
def body():
    """The muscle joint as its MJCF is written (no [body] table): the fields here are compared
    with XMLs that have a value written in."""
    return load_body("muscle_joint", as_written=True)


def baked(body, tmp_path, old, new, count=1, more=()):
    """The body with its MJCF text edited (old -> new, `count` times, then each (old, new, count)
    of `more`) and compiled on its own, the sensor normalisation resolved from that model: what a
    hand-written variant would be."""
    text = XML
    for o, n, c in ((old, new, count), *more):
        assert text.count(o) == c
        text = text.replace(o, n)
    path = tmp_path / "baked.xml"
    path.write_text(text)
    m = mujoco.MjModel.from_xml_path(str(path))
    sensors = {k: dataclasses.replace(s, offset=resolve_constant(m, body.actuator_ids, s.offset_expr),
                                      scale=resolve_constant(m, body.actuator_ids, s.scale_expr))
               for k, s in body.sensors.items()}
    return dataclasses.replace(body, mj_model=m, mjcf_path=str(path), sensors=sensors)


def fig4(body, n=2):
    e = PRESETS["fig4"]
    return Setup(e.model, e.rule, e.sensor, STEPS), [e.params(s, body.n_elements) for s in range(n)]


CASES = {   # field, value, the same value written into the MJCF
    "damping": ("damping", 0.31, ('damping="0.24"', 'damping="0.31"', 2)),     # both hinges
    "fibre.height": ("fibre.height", 0.27, ('0.251"/>', '0.27"/>', 12)),       # geometry: length ranges move
}


@pytest.mark.parametrize("case", CASES)
@pytest.mark.parametrize("backend", ["mujoco", "mjx"])
def test_a_swept_field_runs_as_the_baked_model(body, tmp_path, case, backend):
    name, value, edit = CASES[case]
    other = baked(body, tmp_path, *edit)
    setup, plist = fig4(body)
    # instance 0 the body as compiled, instance 1 with the field: one batch, a model per lane
    swept = simulate(body, setup, [plist[0], dataclasses.replace(plist[1], body={name: value})], backend)
    plain = simulate(body, setup, plist[:1], backend)
    want = simulate(other, setup, plist[1:], backend)
    if backend == "mujoco":        # float64 MuJoCo C: the same model, the same bits
        np.testing.assert_array_equal(swept.xy[0], plain.xy[0])
        np.testing.assert_array_equal(swept.xy[1], want.xy[0])
        np.testing.assert_array_equal(swept.u_out[1], want.u_out[0])
    else:                          # other batch shapes and a batched model leaf fuse float32 ops differently
        assert_within_envelope(unstack_trace(swept, 0), unstack_trace(plain, 0), rounding_envelope(body, setup, plist[0]))
        assert_within_envelope(unstack_trace(swept, 1), unstack_trace(want, 0), rounding_envelope(other, setup, plist[1]))
    assert np.abs(swept.xy[1] - plain.xy[0]).max() > 1e-3           # the field does something


def test_reference_backend_takes_the_field_too(body, tmp_path):
    other = baked(body, tmp_path, *CASES["damping"][2])
    setup, plist = fig4(body, 1)
    got = simulate(body, setup, dataclasses.replace(plist[0], body={"damping": 0.31}), "reference")
    np.testing.assert_array_equal(got.xy, simulate(other, setup, plist[0], "reference").xy)


def test_geometry_recomputes_length_ranges_and_the_length_sensor(body, tmp_path):
    other = baked(body, tmp_path, *CASES["fibre.height"][2])
    key = body_fields.check(body, {"fibre.height": 0.27})
    m = instance_models.instance_model(body, key)
    np.testing.assert_array_equal(m.actuator_lengthrange, other.mj_model.actuator_lengthrange)
    assert not np.allclose(m.actuator_lengthrange, body.mj_model.actuator_lengthrange)
    offset, scale = instance_models.sensor_norm(body, "length", key)
    np.testing.assert_array_equal(offset, other.sensors["length"].offset)     # lmax of the new geometry
    np.testing.assert_array_equal(scale, other.sensors["length"].scale)


def test_a_geometry_field_with_a_model_field_is_the_baked_model(body, tmp_path):
    """A key with both stages starts from its geometry's compile (shared with every key of that
    geometry: the length ranges' simulation is most of a build): the same bits on MuJoCo C as the
    MJCF with both values written in, and the shared compile left as it was."""
    other = baked(body, tmp_path, *CASES["fibre.height"][2], more=[CASES["damping"][2]])
    setup, plist = fig4(body, 1)
    both = dataclasses.replace(plist[0], body={"fibre.height": 0.27, "damping": 0.31})
    got = simulate(body, setup, both, "mujoco")
    np.testing.assert_array_equal(got.xy, simulate(other, setup, plist[0], "mujoco").xy)
    m = instance_models.instance_model(body, body_fields.check(body, {"fibre.height": 0.27, "damping": 0.31}))
    np.testing.assert_array_equal(m.actuator_lengthrange, other.mj_model.actuator_lengthrange)
    geometry = instance_models.instance_model(body, body_fields.check(body, {"fibre.height": 0.27}))
    np.testing.assert_array_equal(geometry.dof_damping, body.mj_model.dof_damping)
    assert geometry.dof_damping[0] == 0.24 and m.dof_damping[0] == 0.31


def test_mass_scale_recomputes_the_derived_constants(body, tmp_path):
    """mass_scale 2 against the MJCF with every mass doubled (the upper link's given mass, the
    base's density): mj_setConst's constants and the solver's mean inertia as compiled."""
    path = tmp_path / "heavy.xml"
    path.write_text(XML.replace('mass="0.134"', 'mass="0.268"')
                    .replace('<geom name="base" type="cylinder"', '<geom name="base" density="2000" type="cylinder"'))
    want = mujoco.MjModel.from_xml_path(str(path))
    m = instance_models.instance_model(body, body_fields.check(body, {"mass_scale": 2.0}))
    for f in ("body_mass", "body_inertia", "body_subtreemass", "dof_M0", "dof_invweight0", "body_invweight0",
              "tendon_invweight0", "actuator_acc0"):
        np.testing.assert_allclose(getattr(m, f), getattr(want, f), rtol=1e-13, err_msg=f)
        assert not np.allclose(getattr(m, f), getattr(body.mj_model, f)) or f == "body_invweight0", f
    assert m.stat.meaninertia == pytest.approx(want.stat.meaninertia, rel=1e-13)
    assert m.stat.meanmass == pytest.approx(want.stat.meanmass, rel=1e-13)
    assert m.stat.meaninertia != body.mj_model.stat.meaninertia       # mj_setConst alone leaves it stale
    assert body.mj_model.body_mass[2] == 0.134                        # the body's own model untouched


def test_mjx_batches_only_the_leaves_that_differ(body):
    from cmsweep.engine.mjx_models import variation
    keys = [(), body_fields.check(body, {"damping": 0.3}), body_fields.check(body, {"sensor.tension.scale": -0.3})]
    changed, (leaves, norms) = variation(body, ("tension", "length"), keys)
    assert len(changed) == 1 and leaves[0].shape == (3, 2)          # dof_damping of the joint's 2 dofs
    np.testing.assert_allclose(leaves[0][:, 0], [0.24, 0.3, 0.24], rtol=1e-7)
    assert set(norms) == {"tension"}                                # the length sensor's norm is the body's
    norm = norms["tension"]
    force = body.mj_model.actuator_gainprm[body.actuator_ids, 2]
    np.testing.assert_allclose(norm[1][2], -0.3 * force, rtol=1e-6)
    np.testing.assert_array_equal(norm[1][0], body.sensors["tension"].scale.astype(np.float32))


def test_sensor_fields(body):
    lr = body.mj_model.actuator_lengthrange[body.actuator_ids]
    spec = body.sensors["length"]
    same = instance_models.sensor_norm(body, "length", body_fields.check(body, {"sensor.length.zero": 1.0}))
    np.testing.assert_array_equal(same[0], spec.offset)               # zero 1 is the description's lmax
    np.testing.assert_array_equal(same[1], spec.scale)
    off, _ = instance_models.sensor_norm(body, "length", body_fields.check(body, {"sensor.length.zero": 0.0}))
    np.testing.assert_array_equal(off, lr[:, 0])                      # s_raw in [0, 1]
    off, sc = instance_models.sensor_norm(body, "length", body_fields.check(body, {"sensor.length.zero": 0.5,
                                                                              "sensor.length.scale": 0.5}))
    np.testing.assert_allclose((lr[:, 1] - off) / sc, 1.0)           # s_raw in [-1, 1]
    _, sc = instance_models.sensor_norm(body, "tension", body_fields.check(body, {"sensor.tension.scale": -0.4}))
    np.testing.assert_array_equal(sc, body.sensors["tension"].scale)


@pytest.mark.parametrize("model, values, message", [
    ("muscle_joint", {"dampin": 0.2}, "unknown body field 'dampin'"),
    ("muscle_joint", {"damping": -1.0}, "outside its range"),
    ("muscle_joint", {"damping": "x"}, "is not a number"),
    ("muscle_joint", {"muscle.range_lo": 1.3}, "must be below muscle.range_hi"),
    ("muscle_joint", {"sensor.length.zero": 0.0, "sensor.length.offset": 1.0}, "give one"),
    ("muscle_joint", {"sensor.angle.scale": 2.0}, "has no sensor 'angle'"),
    ("insect", {"muscle.force": 50.0}, "has no muscles"),
    ("insect", {"fibre.radius": 0.1}, "no tendon fibres"),
    ("insect", {"sensor.angle.zero": 0.5}, "reads no length"),
])
def test_what_a_body_cannot_express_is_refused(model, values, message):
    b = load_body(model)
    e = PRESETS["fig14" if model == "insect" else "fig4"]
    p = dataclasses.replace(e.params(0, b.n_elements), body=values)
    with pytest.raises(InputError, match=message) as err:
        simulate(b, Setup(e.model, e.rule, e.sensor, 2), [p], "mujoco")
    assert "\n" not in str(err.value)


def test_insect_fields_apply_to_the_hips():
    b = load_body("insect")
    m = instance_models.instance_model(b, body_fields.check(b, {"damping": 0.02, "stiffness": 2.0, "gravity": 5.0}))
    hips = b.mj_model.actuator_trnid[b.actuator_ids, 0]
    np.testing.assert_array_equal(m.jnt_stiffness[hips], 2.0)
    np.testing.assert_array_equal(m.dof_damping[b.mj_model.jnt_dofadr[hips]], 0.02)
    assert m.dof_damping[:6].tolist() == b.mj_model.dof_damping[:6].tolist()      # the free root untouched
    assert m.opt.gravity.tolist() == [0.0, 0.0, -5.0]


def test_every_field_is_documented():
    for f in body_fields.FIELDS.values():
        assert f.meaning and f.maps_to and f.valid and f.stage in ("spec", "model", "sensor")
    assert set(instance_models.APPLY) == {n for n, f in body_fields.FIELDS.items() if f.stage != "sensor"}
    assert isinstance(load_body("muscle_joint").sensors["length"], SensorSpec)


def test_grid_sweeps_a_body_field_into_columns_cells_and_maps(tmp_path):
    import json

    import pandas as pd

    from cmsweep.cli import main
    out = tmp_path / "g"
    assert main(["grid", "--preset", "fig4", "--a", "1.5,1.6", "--eps", "0.3", "--body.damping", "0.2,0.3",
                 "--map", "a,body.damping", "--ics", "2", "--steps", "60", "--backend", "mujoco", "--quiet",
                 "--out", str(out)]) == 0
    rows = pd.read_parquet(out / "instances.parquet")
    assert sorted(set(zip(rows["a"], rows["body.damping"]))) == [(1.5, 0.2), (1.5, 0.3), (1.6, 0.2), (1.6, 0.3)]
    cells = pd.read_parquet(out / "cells.parquet")
    assert len(cells) == 4 and (cells["n"] == 2).all() and "body.damping" in cells
    assert json.loads((out / "run.json").read_text())["config"]["axes"]["body.damping"] == [0.2, 0.3]
    # the rows of damping 0.3 are those of a sweep without the axis on the body baked with it
    body = load_body("muscle_joint")
    e = PRESETS["fig4"]
    p = dataclasses.replace(e.params(1, body.n_elements), a=1.6)
    trace = simulate(body, Setup(e.model, e.rule, e.sensor, 60), [dataclasses.replace(p, body={"damping": 0.3})],
                     "mujoco")
    from cmsweep.api import analyse
    want = analyse(trace, body)
    got = rows[(rows["a"] == 1.6) & (rows["body.damping"] == 0.3) & (rows["ic"] == 1)]
    # (the Lyapunov estimator is batched float32 JAX: other batch shapes, other last bits)
    assert got["lyap_max"].iloc[0] == pytest.approx(want["lyap_max"].iloc[0], rel=1e-5)
    assert got["order_class"].iloc[0] == want["order_class"].iloc[0]


def test_a_spec_takes_a_body_table(tmp_path):
    from cmsweep.config.spec import sweep_from
    spec = tmp_path / "s.toml"
    spec.write_text('preset = "fig5"\nsteps = 60\n[body]\nmass_scale = "1,2"\nsensor.length.zero = 0.5\n')
    sweep = sweep_from(spec, {"a": "1.6"})
    assert sweep.axes["body.mass_scale"] == (1.0, 2.0) and sweep.axes["body.sensor.length.zero"] == (0.5,)
    _, params = sweep.instances(12)
    assert params[-1].body == {"mass_scale": 2.0, "sensor.length.zero": 0.5}


@pytest.mark.parametrize("args, message", [
    (["--body.foo", "1"], "unrecognized arguments: --body.foo"),
    (["--body.damping", "x"], "--body.damping 'x'"),
    (["--body.muscle.tau_act", "0"], "outside its range"),
    (["--model", "insect", "--preset", "fig14", "--body.fibre.radius", "0.1"], "no tendon fibres"),
    (["--map", "a,body.damping"], "map 'a,body.damping'"),
])
def test_grid_refuses_a_bad_body_field_in_one_line(tmp_path, capsys, args, message):
    from cmsweep.cli import main
    assert main(["grid", *args, "--ics", "1", "--steps", "60", "--out", str(tmp_path / "g"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1
    assert not (tmp_path / "g").exists()


def test_a_description_body_table_is_the_mjcf_with_those_fields(body, tmp_path, monkeypatch):
    """A description's [body] table (Body.chosen) makes the body its MJCF with those fields, as a
    sweep applies them: the same bits on MuJoCo C; a field given on top replaces one choice and
    keeps the rest; a sensor's offset given replaces the table's zero."""
    from cmsweep.model import body as body_module
    table = {"damping": 0.31, "fibre.height": 0.27, "sensor.length.zero": 0.5}
    desc = (body_module.MJCF_DIR / "muscle_joint.toml").read_text()
    desc = desc[:desc.index("\n[body]")] if "\n[body]" in desc else desc      # the MJCF's own values
    (tmp_path / "chosen_joint.toml").write_text(
        desc.replace('mjcf = "muscle_joint.xml"', f'mjcf = "{body.mjcf_path}"')
        + "\n[body]\n" + "".join(f'"{k}" = {v}\n' for k, v in table.items()))
    monkeypatch.setattr(body_module, "MJCF_DIR", tmp_path)
    chosen = load_body("chosen_joint")
    assert dict(chosen.chosen) == table
    e = PRESETS["fig5"]
    setup = Setup("chosen_joint", e.rule, e.sensor, STEPS)
    plist = [e.params(s, body.n_elements) for s in range(2)]
    own = simulate(chosen, setup, plist, "mujoco")
    swept = simulate(body, setup, [dataclasses.replace(p, body=table) for p in plist], "mujoco")
    np.testing.assert_array_equal(own.xy, swept.xy)
    np.testing.assert_array_equal(own.u_out, swept.u_out)
    on_top = simulate(chosen, setup, [dataclasses.replace(plist[0], body={"damping": 0.4})], "mujoco")
    want = simulate(body, setup, [dataclasses.replace(plist[0], body={**table, "damping": 0.4})], "mujoco")
    np.testing.assert_array_equal(on_top.xy, want.xy)
    key = dict(body_fields.check(chosen, {"sensor.length.offset": 1.0}))
    assert "sensor.length.zero" not in key and key["damping"] == 0.31
    with pytest.raises(Exception, match=r"\[body\]"):       # a bad table is the description's error
        (tmp_path / "bad_joint.toml").write_text(desc.replace('mjcf = "muscle_joint.xml"', f'mjcf = "{body.mjcf_path}"')
                                                 + '\n[body]\n"dampin" = 0.3\n')
        load_body("bad_joint")


def test_instance_models_built_in_workers_are_the_models_built_here():
    """mjx_models.build_missing over two worker processes (processes.map_spread) leaves in the
    caches the same MjModel, bit for bit, and the same mjx.Model leaves as a build in this process
    (the MjModel's signature, which pickling drops, taken from the body); each model built once."""
    import pickle
    from cmsweep import processes
    from cmsweep.engine import mjx_models
    from cmsweep.model import instance_models
    from cmsweep.model.body import load_body
    body = load_body("muscle_joint")
    keys = [body_fields.check(body, {"damping": d, "fibre.radius": r}) for d, r in ((0.2, 0.12), (0.3, 0.15), (0.2, 0.12))]
    for k in keys:
        instance_models._MODELS.pop((body, body_fields.physical(k)), None)
        mjx_models._LEAVES.pop((body, body_fields.physical(k), "jax"), None)
    tasks = []
    mjx_models.build_missing([(body, keys)], lambda fn, t: tasks.extend(t) or processes.map_spread(fn, t, 2),
                             tasks_per_call=2)
    assert sorted(len(k) for _, k, *_ in tasks) == [1, 1]              # two distinct keys, two tasks
    for k in keys[:2]:
        k = body_fields.physical(k)
        there, (leaves, tree) = instance_models.instance_model(body, k), mjx_models.model_leaves(body, k)
        here = instance_models.build(body, k)
        assert pickle.dumps(there) == pickle.dumps(here)
        want, want_tree = mjx_models._leaves_of(body, here, k, "jax", body.mj_model.signature)
        assert tree == want_tree and all(np.array_equal(a, b) for a, b in zip(leaves, want))
    assert instance_models.instance_model(body, keys[0]).dof_damping[0] == pytest.approx(0.2)
    changed, (leaves, _) = mjx_models.variation(body, ("tension",), keys)   # they batch as models built here
    assert changed and len(leaves[0]) == 3
