"""The insect's leg and torso quantities as swept body fields (model.body_fields: leg.*, torso.*,
and the generic stiffness K): a swept value gives the model an MJCF with that value written in
compiles to, every array of it to the bit, and runs the same on every backend; the goal body takes
the same leg fields; what does not apply is refused in one line."""

import dataclasses
import math
import pathlib
import re

import mujoco
import numpy as np
import pytest

from cmsweep.engine import simulate
from cmsweep.errors import InputError
from cmsweep.config.presets import PRESETS
from cmsweep.model import body_fields, instance_models
from cmsweep.model.body import MJCF_DIR, load_body
from cmsweep.model.normalisation import resolve_constant
from cmsweep.model.params import Setup

STEPS = 6
LEGS_XML = (MJCF_DIR / "insect_legs.xml").read_text()
FROMTO = 'fromto="0 0 0 0.02685 0 -0.14758"'
OWN_LENGTH = math.hypot(0.02685, 0.0, -0.14758)       # the MJCF's numbers, rounded to 5 digits
OWN_SPLAY = math.atan2(0.02685, 0.14758)


def _fromto(length, splay):
    return f'fromto="0 0 0 {length * math.sin(splay)!r} 0 {-length * math.cos(splay)!r}"'


def _leg_shape(length, splay):
    """Edits of (main file, legs file): the capsules, and the torso's start so that the feet keep
    the 0.158 - (0.14758 + 0.01) m clearance of the committed body."""
    z = 0.158 + (length * math.cos(splay) - 0.14758)
    return [('pos="0 0 0.158"', f'pos="0 0 {z!r}"', 1)], [(FROMTO, _fromto(length, splay), 12)]


def _radius(r):
    legs = []
    for x, y in re.findall(r'pos="(\S+) (\S+) 0"', LEGS_XML):
        rho = math.hypot(float(x), float(y))
        legs.append((f'pos="{x} {y} 0"', f'pos="{float(x) * r / rho!r} {float(y) * r / rho!r} 0"', 1))
    return [('size="0.2 0.01"', f'size="{r!r} 0.01"', 1)], legs


# field -> (value, (edits of the main MJCF, edits of insect_legs.xml)): (old, new, occurrences)
CASES = {
    "leg.length": (0.17, _leg_shape(0.17, OWN_SPLAY)),
    "leg.splay": (0.3, _leg_shape(OWN_LENGTH, 0.3)),
    "leg.mass": (0.09, ([('mass="0.067"', 'mass="0.09"', 1)], [])),
    "leg.axis_angle": (0.7, ([('axis="0 1 0"', f'axis="{math.sin(0.7)!r} {math.cos(0.7)!r} 0"', 1)], [])),
    "leg.armature": (0.004, ([('armature="0.0025"', 'armature="0.004"', 1)], [])),
    "leg.limit": (0.6, ([('range="-0.8 0.8"', 'range="-0.6 0.6"', 1)], [])),
    "leg.gear": (1.5, ([('gear="1"', 'gear="1.5"', 1)], [])),
    "torso.mass": (0.6, ([('mass="0.47"', 'mass="0.6"', 1)], [])),
    "torso.radius": (0.25, _radius(0.25)),
    "stiffness": (1.7, ([('stiffness="1.0"', 'stiffness="1.7"', 1)], [])),       # K of Table 3
}


def baked(body, tmp_path, edits):
    """The body with its MJCF (and the legs file it includes) edited and compiled on its own, the
    sensor normalisation resolved from that model: what a hand-written variant would be."""
    main_edits, leg_edits = edits
    main = pathlib.Path(body.mjcf_path).read_text()
    legs = LEGS_XML
    for old, new, count in main_edits:
        assert main.count(old) == count, old
        main = main.replace(old, new)
    for old, new, count in leg_edits:
        assert legs.count(old) == count, old
        legs = legs.replace(old, new)
    (tmp_path / "insect_legs.xml").write_text(legs)
    path = tmp_path / pathlib.Path(body.mjcf_path).name
    path.write_text(main)
    m = mujoco.MjModel.from_xml_path(str(path))
    sensors = {k: dataclasses.replace(s, offset=resolve_constant(m, body.actuator_ids, s.offset_expr),
                                      scale=resolve_constant(m, body.actuator_ids, s.scale_expr))
               for k, s in body.sensors.items()}
    return dataclasses.replace(body, mj_model=m, mjcf_path=str(path), sensors=sensors)


def model_differences(a, b):
    """Names of the MjModel arrays (and option / statistic fields) that are not the same bits."""
    out = []
    for name in dir(a):
        if name.startswith("_"):
            continue
        x = getattr(a, name)
        if isinstance(x, np.ndarray) and not (x.shape == getattr(b, name).shape
                                              and x.tobytes() == getattr(b, name).tobytes()):
            out.append(name)
    for group in ("opt", "stat"):
        for name in dir(getattr(a, group)):
            x = getattr(getattr(a, group), name)
            if not name.startswith("_") and isinstance(x, (float, int, np.ndarray)):
                if np.asarray(x).tobytes() != np.asarray(getattr(getattr(b, group), name)).tobytes():
                    out.append(f"{group}.{name}")
    return out


def fig14(body, n=2):
    e = PRESETS["fig14"]
    return Setup(e.model, e.rule, e.sensor, STEPS), [e.params(s, body.n_elements) for s in range(n)]


@pytest.mark.parametrize("field", CASES)
def test_a_swept_insect_field_compiles_as_the_baked_mjcf(tmp_path, field):
    body = load_body("insect", as_written=True)
    value, edits = CASES[field]
    other = baked(body, tmp_path, edits)
    m = instance_models.instance_model(body, body_fields.check(body, {field: value}))
    assert model_differences(m, other.mj_model) == []
    assert model_differences(m, body.mj_model) != []                  # the field changes the model


@pytest.mark.parametrize("field", ["leg.length", "leg.axis_angle", "leg.limit", "torso.radius"])
def test_a_swept_insect_field_runs_as_the_baked_model(tmp_path, field):
    body = load_body("insect", as_written=True)
    value, edits = CASES[field]
    other = baked(body, tmp_path, edits)
    setup, plist = fig14(body)
    for backend in ("mujoco", "reference"):     # float64 MuJoCo C: the same model, the same bits
        swept = simulate(body, setup, [plist[0], dataclasses.replace(plist[1], body={field: value})], backend)
        want = simulate(other, setup, plist[1:], backend)
        np.testing.assert_array_equal(swept.xy[1], want.xy[0])
        np.testing.assert_array_equal(swept.u_out[1], want.u_out[0])
        np.testing.assert_array_equal(swept.yaw[1], want.yaw[0])
        np.testing.assert_array_equal(swept.xy[0], simulate(body, setup, plist[:1], backend).xy[0])
        assert np.abs(swept.xy[1] - swept.xy[0]).max() > 1e-4                  # the field does something


def test_leg_length_and_splay_together_in_either_order(tmp_path):
    body = load_body("insect", as_written=True)
    other = baked(body, tmp_path, _leg_shape(0.13, 0.25))
    m = instance_models.instance_model(body, body_fields.check(body, {"leg.splay": 0.25, "leg.length": 0.13}))
    assert model_differences(m, other.mj_model) == []
    spec = mujoco.MjSpec.from_file(body.mjcf_path)
    for n in ("leg.splay", "leg.length"):                  # the other order of the calls: the same spec
        instance_models.APPLY[n](body, spec, None, {"leg.splay": 0.25, "leg.length": 0.13})
    assert model_differences(spec.compile(), other.mj_model) == []


@pytest.mark.parametrize("field", ["leg.length", "torso.radius", "leg.axis_angle"])
def test_the_goal_body_takes_the_leg_fields(tmp_path, field):
    body = load_body("insect_goal", as_written=True)
    value, edits = CASES[field]
    other = baked(body, tmp_path, edits)
    m = instance_models.instance_model(body, body_fields.check(body, {field: value}))
    assert model_differences(m, other.mj_model) == []
    if field == "leg.length":
        e = PRESETS["fig16"]
        setup = Setup(e.model, e.rule, e.sensor, STEPS)
        p = e.params(0, body.n_elements)
        got = simulate(body, setup, [dataclasses.replace(p, body={field: value})], "mujoco")
        want = simulate(other, setup, [p], "mujoco")
        np.testing.assert_array_equal(got.xy, want.xy)
        np.testing.assert_array_equal(got.yaw, want.yaw)


# the goal robot's own parts: field -> (value, edits of insect_goal.xml)
GOAL_CASES = {
    "goal.weight_mass": (0.8, [('mass="1.5"', 'mass="0.8"', 1)]),
    "goal.weight_arm": (0.07, [('pos="0.12 0 0"', 'pos="0.07 0 0"', 1),
                               ('fromto="0 0 0 0.12 0 0"', 'fromto="0 0 0 0.07 0 0"', 1)]),
    "goal.lock_kp": (3.0, [('gainprm="0 -8 -0.16"', 'gainprm="0 -3 -0.16"', 1)]),
    "goal.lock_kd": (0.4, [('gainprm="0 -8 -0.16"', 'gainprm="0 -8 -0.4"', 1)]),
}


@pytest.mark.parametrize("field", GOAL_CASES)
def test_a_goal_part_compiles_as_the_baked_mjcf(tmp_path, field):
    body = load_body("insect_goal", as_written=True)
    value, edits = GOAL_CASES[field]
    other = baked(body, tmp_path, (edits, []))
    m = instance_models.instance_model(body, body_fields.check(body, {field: value}))
    assert model_differences(m, other.mj_model) == []
    assert model_differences(m, body.mj_model) != []


def test_a_goal_part_runs_as_the_baked_model(tmp_path):
    body = load_body("insect_goal", as_written=True)
    value, edits = GOAL_CASES["goal.weight_mass"]
    other = baked(body, tmp_path, (edits, []))
    e = PRESETS["fig16"]
    setup, p = Setup(e.model, e.rule, e.sensor, STEPS), e.params(0, body.n_elements)
    got = simulate(body, setup, [p, dataclasses.replace(p, body={"goal.weight_mass": value})], "mujoco")
    want = simulate(other, setup, [p], "mujoco")
    np.testing.assert_array_equal(got.xy[1], want.xy[0])
    assert np.abs(got.xy[1] - got.xy[0]).max() > 1e-4


def test_goal_parts_are_refused_on_a_robot_without_them():
    with pytest.raises(InputError, match="no goal-directed robot"):
        body_fields.check(load_body("insect", as_written=True), {"goal.lock_kp": 3.0})


def test_mjx_batches_every_insect_field_as_leaves():
    """No insect field changes a static leaf of mjx.Model (the collision set, the geom types, the
    joint structure): each is a batched leaf of unchanged shape."""
    from cmsweep.engine.mjx_models import model_leaves, variation
    for name, cases in (("insect", CASES), ("insect_goal", GOAL_CASES)):
        body = load_body(name)
        base, _ = model_leaves(body, ())
        keys = [()] + [body_fields.check(body, {f: v}) for f, (v, _) in cases.items()]
        changed, (leaves, _) = variation(body, ("angle",), keys)
        assert changed
        for j, leaf in zip(changed, leaves):
            assert leaf.shape == (len(keys),) + base[j].shape
            np.testing.assert_array_equal(leaf[0], base[j])


def test_mjx_runs_a_leg_field_as_the_baked_model(tmp_path):
    body = load_body("insect", as_written=True)
    value, edits = CASES["leg.length"]
    other = baked(body, tmp_path, edits)
    setup, plist = fig14(body)
    swept = simulate(body, setup, [plist[0], dataclasses.replace(plist[1], body={"leg.length": value})], "mjx")
    # the same batch shape: the insect's float32 contacts amplify fusion differences (a 1-lane
    # batch of the baked model left the 2-lane one by 1e-3 m within 3 steps, as a contact onset
    # flipped; the 2-lane ones are equal)
    want = simulate(other, setup, plist, "mjx")
    c = simulate(body, setup, [plist[0], dataclasses.replace(plist[1], body={"leg.length": value})], "mujoco")
    np.testing.assert_allclose(swept.xy[1], want.xy[1], atol=1e-5)
    np.testing.assert_allclose(swept.yaw[1], want.yaw[1], atol=1e-5)
    # and float64 MuJoCo C of the field over the first chaos step (68 physics steps). Later the
    # processor shows: on an AMD EPYC both lanes stayed within 6e-6 m for five chaos steps, on an
    # Intel Xeon the field's lane was 1.7e-5 m off in the second and 5.6e-4 m in the fourth, where
    # XLA's float32 code moved a contact onset. The field moves that first step by 3.3e-4 m (xy) and
    # 1.4e-3 rad (yaw), so a field left out still fails here
    np.testing.assert_allclose(swept.xy[:, :1], c.xy[:, :1], atol=1e-5)
    np.testing.assert_allclose(swept.yaw[:, :1], c.yaw[:, :1], atol=1e-4)
    assert np.abs(swept.xy[1] - swept.xy[0]).max() > 1e-4


@pytest.mark.parametrize("model, values, message", [
    ("muscle_joint", {"leg.length": 0.2}, "has no insect legs"),
    ("muscle_joint", {"torso.radius": 0.2}, "has no insect legs"),
    ("insect", {"leg.length": 0.0}, "outside its range"),
    ("insect", {"leg.splay": 1.6}, "outside its range"),
    ("insect", {"leg.limit": 4.0}, "outside its range"),
    ("insect", {"leg.gear": -1.0}, "outside its range"),
    ("insect", {"leg.armature": -0.1}, "outside its range"),
])
def test_what_does_not_apply_is_refused(model, values, message):
    b = load_body(model)
    with pytest.raises(InputError, match=message) as err:
        body_fields.check(b, values)
    assert "\n" not in str(err.value)
