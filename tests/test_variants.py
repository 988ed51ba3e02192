"""Body variants of sections 3.1.4-3.1.5: each loads and runs on both backends; the obstacle is
absent before t = 3 s and present after."""

import mujoco
import numpy as np
import pytest

from cmsweep.engine import reference as exact
from cmsweep.model.body import load_body
from cmsweep.engine import simulate
from cmsweep.model.params import Setup, make_params
from cmsweep.config.presets import PRESETS
from cmsweep.engine.loop import chaos_step, columns

VARIANTS = {"muscle_joint_askew": 24, "muscle_joint_disproportionate": 16, "muscle_joint_obstacle": 12}
STEPS = 18     # 3.78 s: past the obstacle's entry at 3 s


@pytest.mark.parametrize("name, n", VARIANTS.items())
def test_variant_runs_on_both_backends(name, n):
    body = load_body(name)
    assert body.n_elements == n
    e = PRESETS["fig5"]
    setup = Setup(name, e.rule, e.sensor, STEPS)
    p = make_params(e.a, e.eps1, e.eps2, e.gains, 0, n)
    cpu = simulate(body, setup, p, "reference")
    gpu = simulate(body, setup, p, "mjx")
    assert not cpu.diverged and not gpu.diverged
    assert np.abs(cpu.xy).max() > 1e-3                              # the link moves
    np.testing.assert_allclose(gpu.xy[:10], cpu.xy[:10], atol=1e-3)  # and the engines agree early


def test_obstacle_absent_before_3s_present_after():
    body = load_body("muscle_joint_obstacle")
    base = load_body("muscle_joint")
    e = PRESETS["fig5"]
    p = make_params(e.a, e.eps1, e.eps2, e.gains, 0, 12)
    with_obs = simulate(body, Setup(body.name, e.rule, e.sensor, STEPS), p, "reference")
    without = simulate(base, Setup(base.name, e.rule, e.sensor, STEPS), p, "reference")
    first = int(np.ceil(3.0 / body.tc))            # the chaos step that starts at or after 3 s
    np.testing.assert_allclose(with_obs.xy[:first], without.xy[:first], atol=1e-12)
    assert np.abs(with_obs.xy[first:] - without.xy[first:]).max() > 0.01
    assert with_obs.contact[:first].sum() == 0 and with_obs.contact[first:].sum() > 0
    assert without.contact.sum() == 0

    # where the post is: far away before, beside the joint after
    phys = exact.ReferencePhysics(body)
    state = phys.initial_state(1)
    data = state.datas[0]
    ev = body.events[0]
    assert data.mocap_pos[ev.mocap][2] < -5
    u = np.asarray(p.u0)[None]
    contacts = []
    for n in range(STEPS):
        state, u, _ = chaos_step(phys, body, Setup(body.name, e.rule, e.sensor, STEPS), columns([p]), state, u)
        contacts.append(data.ncon)
        placed = np.linalg.norm(data.mocap_pos[ev.mocap][:2])
        if n < first:
            assert data.mocap_pos[ev.mocap][2] < -5 and contacts[-1] == 0
        else:
            assert placed == pytest.approx(ev.distance, rel=1e-6) and data.mocap_pos[ev.mocap][2] == 0.0
    mujoco.mj_forward(body.mj_model, data)


def test_mjx_places_the_obstacle_like_the_exact_path():
    body = load_body("muscle_joint_obstacle")
    e = PRESETS["fig5"]
    setup = Setup(body.name, e.rule, e.sensor, STEPS)
    p = make_params(e.a, e.eps1, e.eps2, e.gains, 0, 12)
    cpu = simulate(body, setup, p, "reference")
    gpu = simulate(body, setup, p, "mjx")
    first = int(np.ceil(3.0 / body.tc))
    np.testing.assert_allclose(gpu.xy[:first], cpu.xy[:first], atol=1e-4)
    # the first impact: float32 contact (MJX) vs float64 (MuJoCo C) measured ~1e-3 rad apart
    np.testing.assert_allclose(gpu.xy[first], cpu.xy[first], atol=5e-3)


def test_reproduce_quick_writes_a_full_report(tmp_path, coarse_insect):
    """The report's making: every claim a row, a verdict, a figure; resumable. (The insect's
    claims at a 0.01 s step, conftest.coarse_insect: their fig16 runs are 300 s; 3 ICs, the
    verdicts' wording is checked, not their statistics.)"""
    from cmsweep.cli import main
    from cmsweep.reports.reproduce import CLAIMS

    assert main(["reproduce", "--quick", "--seeds", "0:3", "--out", str(tmp_path)]) == 0
    report = (tmp_path / "report.md").read_text()
    rows = [line for line in report.splitlines() if line.startswith("| ") and "---" not in line][1:]
    assert len(rows) == len(CLAIMS)
    for row, claim in zip(rows, CLAIMS):
        assert claim.figure in row and any(v in row for v in ("| reproduced |", "| partly |", "| not reproduced |"))
        assert (tmp_path / "figures" / f"{claim.key}.png").exists()
    # the no-feedback claim holds on this body in every IC, and Type-B length is rhythmic at once
    assert "class C and no clusters in 3/3 ICs | reproduced" in report
    assert "class A with onset <= 3 s in 3/3 ICs | reproduced" in report
    # the claims that fail link the document that explains them
    import re
    link = re.search(r"\]\(([^)#]*reproduction\.md)#why-some-claims-fail\)", report)
    assert link and "## Why some claims fail" in (tmp_path / link.group(1)).read_text()

    # resumable: a claim saved in DIR is kept, a missing one is computed, the report lists both
    import json
    (tmp_path / "claims" / "fig3.json").unlink()
    fig5 = tmp_path / "claims" / "fig5.json"
    fig5.write_text(json.dumps(json.loads(fig5.read_text()) | {"measured": "kept from the first run"}))
    # a clip found in DIR/clips is linked beside the paper's description of what it shows
    (tmp_path / "clips").mkdir()
    (tmp_path / "clips" / "fig14_insect.gif").write_bytes(b"GIF89a")
    assert main(["reproduce", "--quick", "--seeds", "0:3", "--claims", "fig3", "--out", str(tmp_path)]) == 0
    report = (tmp_path / "report.md").read_text()
    assert "kept from the first run" in report and "class C and no clusters in 3/3 ICs" in report
    assert (tmp_path / "claims" / "fig3.json").exists() and "Not run yet" not in report
    clip_rows = [line for line in report.split("## Clips")[1].splitlines() if line.startswith("| [")]
    assert len(clip_rows) == 1 and "(clips/fig14_insect.gif)" in clip_rows[0]
    assert "a constant speed in a stable direction" in clip_rows[0] and "--spec sweeps/fig14.toml" in clip_rows[0]


def test_render_writes_a_gif(tmp_path):
    """Offscreen rendering (OSMesa; .ci/run installs libosmesa6) in a fresh process, since MuJoCo
    picks its OpenGL platform when first imported."""
    import pathlib
    import subprocess
    import sys

    from PIL import Image

    out = tmp_path / "fig5.gif"
    spec = pathlib.Path(__file__).parent.parent / "sweeps" / "fig5.toml"
    r = subprocess.run([sys.executable, "-m", "cmsweep", "render", "--spec", str(spec), "--steps", "60",
                        "--every", "42", "--out", str(out)], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    with Image.open(out) as im:
        assert im.n_frames == 60 and im.size == (320, 240)
        frames = []
        for i in (0, 1):
            im.seek(i)
            frames.append(np.asarray(im.convert("L"), dtype=float))
    assert frames[0].std() > 5 and np.abs(frames[0] - frames[1]).mean() > 0.1   # a picture, and it moves


def test_verdict_thresholds():
    from cmsweep.reports.reproduce import verdict

    assert [verdict(s) for s in (1.0, 0.8, 0.79, 0.3, 0.29, 0.0)] == [
        "reproduced", "reproduced", "partly", "partly", "not reproduced", "not reproduced"]


def test_a_claim_is_its_preset_with_overrides():
    """A claim runs its preset's experiment with only the fields it overrides changed; fig10's
    baseline is the same experiment on the plain body."""
    import dataclasses

    from cmsweep.experiments.claims import CLAIMS

    claims = {c.key: c for c in CLAIMS}
    askew = claims["fig9_1.3"].experiment()
    assert (askew.model, askew.a) == ("muscle_joint_askew", 1.3)
    assert dataclasses.replace(askew, model="muscle_joint", a=PRESETS["fig9"].a) == PRESETS["fig9"]
    assert claims["fig3"].experiment() == PRESETS["fig3"]
    fig10 = claims["fig10"]
    assert fig10.experiment().model == "muscle_joint_disproportionate"
    assert fig10.experiment(fig10.baseline_model) == PRESETS["fig10"]
    eps = dataclasses.replace(claims["fig4"], eps=0.1).experiment()
    assert (eps.eps1, eps.eps2) == (0.1, 0.1)


def test_a_verdicts_median_over_diverged_runs_is_nan_without_a_warning():
    """The medians in a verdict's detail skip the runs that diverged (NaN), and are NaN, silently,
    where every run did (a search's generation prints no NumPy warning per such candidate)."""
    import warnings

    from cmsweep.experiments.claims import _median

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert np.isnan(_median([np.nan, np.nan]))
        assert _median([1.0, np.nan, 3.0]) == 2.0
