"""A candidate's choices as the claims take them (experiments.evaluate.configure: each claim gets its
own keys, the body's, the goal robot's parts only on goal claims, Tc in whole physics steps),
judged alike alone or in a generation; the committed search spaces; and `reproduce` with
--seeds, --choices and --grid (the map claims on cells of known structure)."""

import json
import pathlib

import numpy as np
import pandas as pd
import pytest

from cmsweep.model.body import load_body
from cmsweep.experiments.claims import CLAIMS
from cmsweep.experiments.evaluate import configure, padded_size, split_key


def test_candidate_keys_reach_their_claim_only():
    assert split_key("body.damping") == ("body", "damping")
    assert split_key("fig9_1.3.rule") == ("fig9_1.3", "rule")
    assert split_key("reading") == ("", "reading")
    fig6 = next(c for c in CLAIMS if c.key == "fig6")
    fig5 = next(c for c in CLAIMS if c.key == "fig5")
    cand = {"fig6.rule": "B", "fig6.eps": 0.2, "reading": "older", "body.damping": 0.3}
    _, [p] = configure(fig6, cand).instances(12, [0])
    setup = configure(fig6, cand).setup
    assert (p.eps1, p.eps2, setup.rule, setup.reading, p.body) == (0.2, 0.2, "B", "older", {"damping": 0.3})
    _, [p5] = configure(fig5, cand).instances(12, [0])
    setup5 = configure(fig5, cand).setup
    assert (setup5.rule, p5.eps1) == ("B", 0.0) and setup5.reading == "older"


def test_goal_progress_is_the_share_of_the_way_to_the_goal():
    """Fig. 16's nearness on paths of known progress: halfway to the rim, reached, moving away."""
    from types import SimpleNamespace
    from cmsweep.experiments.claims import goal_progress
    from cmsweep.model.goal import Goal
    goal = Goal((-5.0, -5.0), 0.5, 0, 0, 0, np.arange(12), np.zeros(12), 4)
    body = SimpleNamespace(goal=goal, tc=0.17)
    d = np.array([-1.0, -1.0]) / np.sqrt(2)             # toward the goal
    start = np.hypot(5, 5)

    def run(*dists):          # a straight path with these distances covered toward the goal
        return SimpleNamespace(xy=np.array([d * x for x in (0.0, *dists)]))
    half = (start - 0.5) / 2
    assert goal_progress(body, [run(half / 2, half)], None) == pytest.approx(0.5)
    assert goal_progress(body, [run(start)], None) == pytest.approx(1.0)
    assert goal_progress(body, [run(-1.0, -2.0)], None) == 0.0
    assert goal_progress(body, [run(half), run(-1.0)], None) == pytest.approx(0.25)


def test_the_goal_robots_own_parts_reach_its_claims_only():
    fig14, fig16 = (next(c for c in CLAIMS if c.key == k) for k in ("fig14", "fig16"))
    cand = {"body.goal.weight_mass": 0.8, "body.leg.mass": 0.05}
    assert configure(fig14, cand).instances(12, [0])[1][0].body == {"leg.mass": 0.05}
    assert configure(fig16, cand).instances(12, [0])[1][0].body == {"goal.weight_mass": 0.8, "leg.mass": 0.05}


def test_reproduce_takes_seeds_and_choices_and_records_them(tmp_path):
    from cmsweep.cli import main
    choices = tmp_path / "best.json"
    choices.write_text(json.dumps({"choices": {"fig3.eps": 0.0, "reading": "same"}}))
    assert main(["reproduce", "--claims", "fig3", "--seeds", "5:7", "--backend", "mujoco",
                 "--choices", str(choices), "--out", str(tmp_path / "r")]) == 0
    saved = json.loads((tmp_path / "r" / "claims" / "fig3.json").read_text())
    assert saved["seeds"] == [5, 6] and saved["n_ics"] == 2 and saved["verdict"] in ("reproduced", "partly", "not reproduced")
    assert saved["choices"] == {"fig3.eps": 0.0, "reading": "same"}
    assert "seeds 5..6" in (tmp_path / "r" / "report.md").read_text()
    # the committed model on seeds 5, 6 is the same run as these choices (fig3's own eps, the same reading)
    assert main(["reproduce", "--claims", "fig3", "--seeds", "5:7", "--backend", "mujoco", "--out", str(tmp_path / "c")]) == 0
    plain = json.loads((tmp_path / "c" / "claims" / "fig3.json").read_text())
    assert plain["share"] == saved["share"] and plain["measured"] == saved["measured"]


@pytest.mark.parametrize("seeds", ["0", "7:5", "a:b", "-1:3", "2.5"])
def test_bad_seeds_are_one_line_errors(tmp_path, seeds, capsys):
    from cmsweep.cli import main
    assert main(["reproduce", "--claims", "fig3", f"--seeds={seeds}", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("cmsweep: error: argument --seeds") and err.count("\n") == 1


def test_map_claims_on_cells_of_known_structure():
    from cmsweep.experiments.claims import class_persists, maps_similar
    a, eps = np.meshgrid(np.arange(1.3, 1.8, 0.05), np.arange(0.0, 0.5, 0.05), indexing="ij")
    ordered = (a < 1.55).ravel()                     # two half-planes: the maps agree, classes in regions
    cells = pd.DataFrame({"a": a.ravel(), "eps1": eps.ravel(), "p_ordered": ordered * 0.9 + 0.05,
                          "p_true_ordered": ordered * 1.0, "class_score": ordered * 2.0,
                          "majority_class": np.where(ordered, "A", "C")})
    rho, _, ok = maps_similar(cells)
    assert rho > 0.99 and ok
    share, _, ok = class_persists(cells)
    assert share == 1.0 and ok
    rng = np.random.default_rng(0)                   # a salt-and-pepper map: no structure, no regions
    noisy = cells.assign(majority_class=rng.choice(["A", "B", "C"], len(cells)),
                         p_ordered=rng.uniform(size=len(cells)))
    assert not maps_similar(noisy)[2] and not class_persists(noisy)[2]


def test_a_candidate_is_judged_the_same_alone_or_in_a_generation():
    """A generation is one batch per setup; a candidate's shares must not depend on its neighbours."""
    from cmsweep.experiments.evaluate import evaluate
    claims = [c for c in CLAIMS if c.key in ("fig5", "fig10")]       # fig10 also runs its baseline body
    cands = [{"body.damping": 0.3, "reading": "older"}, {"body.damping": 0.15, "reading": "same"},
             {"body.damping": 0.2, "reading": "older"}]
    together = evaluate(claims, cands, [3, 4], "mujoco")
    alone = evaluate(claims, cands[2:], [3, 4], "mujoco")
    for key in ("fig5", "fig10"):
        assert (together[2][key].share, together[2][key].measured) == (alone[0][key].share, alone[0][key].measured)
    pooled = evaluate(claims, cands, [3, 4], "mujoco", workers=2)       # judged in two worker processes
    assert [{k: (j.share, j.measured, j.diverged) for k, j in r.items()} for r in pooled] == \
        [{k: (j.share, j.measured, j.diverged) for k, j in r.items()} for r in together]
    committed = evaluate(claims, [{}], [3, 4], "mujoco")[0]         # the empty candidate is the committed model:
    chosen = {f"body.{k}": v for k, v in load_body("muscle_joint").chosen}      # its description's choices
    same = evaluate(claims, [chosen | {"reading": "same"}], [3, 4], "mujoco")[0]
    assert {k: j.measured for k, j in committed.items()} == {k: j.measured for k, j in same.items()}


def test_an_engine_call_is_padded_to_an_eighth_of_its_power_of_two():
    assert [padded_size(n) for n in (1, 2, 3, 480, 1024, 1025, 3216, 10240)] == [1, 2, 3, 512, 1024, 1280, 3584, 10240]
    # a size its setup has compiled is reused when it is at most one doubling more than needed
    assert padded_size(52, {128}) == 128 and padded_size(52, {64, 128}) == 64 and padded_size(76, {64}) == 80
    assert padded_size(100, {8192}) == 112 and padded_size(3000, {1024, 8192}) == 8192


def test_a_tc_choice_keeps_whole_physics_steps_and_the_claims_duration():
    fig14 = next(c for c in CLAIMS if c.key == "fig14")
    setup = configure(fig14, {"tc": 0.2349}).setup
    # 94 of the insect's 0.0025 s physics steps (0.23 when it stepped at 0.01 s), for the claim's 60 s
    own = load_body("insect").tc
    assert setup.tc == pytest.approx(0.235) and setup.n_steps == round(fig14.steps * own / 0.235)
    assert setup.n_steps * setup.tc == pytest.approx(60.0, abs=0.235)
    assert configure(fig14, {}).setup.tc is None


def test_reproduce_judges_the_map_claims_on_a_grid(tmp_path, capsys):
    from cmsweep.cli import main
    grid = tmp_path / "grid"
    assert main(["grid", "--a", "1.5,1.6", "--eps", "0,0.3", "--ics", "2", "--steps", "60", "--backend", "mujoco",
                 "--quiet", "--no-explore", "--out", str(grid)]) == 0
    assert main(["reproduce", "--claims", "fig3", "--seeds", "0:2", "--backend", "mujoco", "--grid", str(grid),
                 "--out", str(tmp_path / "r")]) == 0
    maps = json.loads((tmp_path / "r" / "claims" / "maps.json").read_text())
    assert [c["key"] for c in maps["claims"]] == ["fig7_similar", "fig7_persistent"]
    assert "## The (a, eps) maps" in (tmp_path / "r" / "report.md").read_text()
    capsys.readouterr()
    assert main(["reproduce", "--claims", "fig3", "--grid", str(tmp_path / "none"), "--out", str(tmp_path / "x")]) == 2
    assert "no cells.parquet" in capsys.readouterr().err and not (tmp_path / "x").exists()
    gains = tmp_path / "gains"                       # another axis than a and eps: not Fig. 7's maps
    assert main(["grid", "--a", "1.5,1.6", "--eps", "0.1", "--g-u", "1.6,1.7", "--ics", "1", "--steps", "60",
                 "--backend", "mujoco", "--quiet", "--no-explore", "--out", str(gains)]) == 0
    capsys.readouterr()
    assert main(["reproduce", "--claims", "fig3", "--grid", str(gains), "--out", str(tmp_path / "y")]) == 2
    assert "need Fig. 7's grid" in capsys.readouterr().err


@pytest.mark.parametrize("choices, message", [
    ({"readng": "older"}, "unknown choice"), ({"fig6.rul": "A"}, "a claim's choice"), ({"tc": "abc"}, "a finite number"),
    ({"tc": -1}, "must be positive"), ({"fig6.eps": None}, "a finite number"), ({"body.dampin": 0.2}, "unknown body"),
])
def test_bad_choices_are_one_line_errors(tmp_path, choices, message, capsys):
    from cmsweep.cli import main
    path = tmp_path / "c.json"
    path.write_text(json.dumps({"choices": choices}))
    assert main(["reproduce", "--claims", "fig3", "--choices", str(path), "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1 and not (tmp_path / "r").exists()


SPACES = sorted((pathlib.Path(__file__).parent.parent / "sweeps" / "search").glob("*.toml"))


@pytest.mark.parametrize("path", SPACES, ids=[p.stem for p in SPACES])
def test_every_committed_space_loads_and_its_start_is_a_valid_body(path):
    """The spaces in sweeps/search as the command reads them: known fields and claims, and the
    candidate at every start (fixed choices included) a body each of its claims accepts."""
    from cmsweep.experiments.space import load_space
    from cmsweep.model import body_fields
    from cmsweep.model.body_fields import template
    space = load_space(path, lambda name: template(name) is not None)
    claims = [c for c in CLAIMS if c.key in space.claims]
    assert claims and len(claims) == len(space.claims)
    start = dict(space.fixed) | {c.key: (c.values[0] if c.categorical else c.start) for c in space.choices
                                 if c.categorical or c.start is not None}
    for claim in claims:
        sweep = configure(claim, start)
        setup = sweep.setup
        own = load_body(setup.model)
        body_fields.check(own, sweep.instances(own.n_elements, [0])[1][0].body)   # InputError on a field it lacks
        tc = setup.tc or own.tc                             # the claim keeps its duration in seconds
        assert setup.n_steps * tc == pytest.approx(claim.steps * own.tc, abs=tc)


def test_a_claim_under_a_candidate_runs_what_the_same_sweep_runs():
    """configure states a claim and a candidate as options of the one resolver: Fig. 4 with its eps
    and a body field chosen gives the instances of the sweep with those flags."""
    from cmsweep.config.presets import PRESETS
    from cmsweep.config.spec import sweep_from
    fig4 = next(c for c in CLAIMS if c.key == "fig4")
    sweep = configure(fig4, {"fig4.eps": 0.2, "body.damping": 0.3, "reading": "older"})
    same = sweep_from(None, {"preset": "fig4", "eps": "0.2", "body.damping": "0.3", "reading": "older",
                             "steps": fig4.steps})
    assert sweep.setup == same.setup and sweep.setup.reading == "older"
    (rows, [p]), (rows_same, [q]) = sweep.instances(12, [5]), same.instances(12, [5])
    assert rows == rows_same
    assert (p.a, p.eps1, p.eps2, p.gains, p.body) == (q.a, q.eps1, q.eps2, q.gains, q.body) == \
        (PRESETS["fig4"].a, 0.2, 0.2, PRESETS["fig4"].gains, {"damping": 0.3})
    np.testing.assert_array_equal(p.u0, q.u0)


def test_rule_b_runs_under_either_reading_are_one_batch_and_the_same_runs(monkeypatch):
    """Rule B reads this step's sensor whatever the reading, so evaluate batches Fig. 5's runs of a
    "same" and an "older" candidate together (run_setup: one simulate call) and they come out equal."""
    import dataclasses
    from cmsweep.experiments import evaluate as ev
    from cmsweep.experiments.evaluate import evaluate, run_setup
    calls = []
    real = ev.simulate
    monkeypatch.setattr(ev, "simulate", lambda body, setup, plist, *a, **k: calls.append(len(plist)) or
                        real(body, setup, plist, *a, **k))
    fig5, fig4 = (next(c for c in CLAIMS if c.key == k) for k in ("fig5", "fig4"))
    same, older = configure(fig5, {"reading": "same"}).setup, configure(fig5, {"reading": "older"}).setup
    assert same != older and run_setup(same) == run_setup(older) == same
    assert run_setup(configure(fig4, {"reading": "older"}).setup).reading == "older"   # rule A takes it
    short = dataclasses.replace(fig5, steps=200)
    a, b = evaluate([short], [{"reading": "same"}, {"reading": "older"}], range(2), "mujoco", keep_runs=True)
    assert calls == [4]
    for ra, rb in zip(a["fig5"].runs, b["fig5"].runs):
        np.testing.assert_array_equal(ra.xy, rb.xy)
    assert a["fig5"].share == b["fig5"].share
