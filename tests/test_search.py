"""The search: its space file, the optimiser on a toy objective of known optimum (fixed choices,
sigma, the nearness tie-break, divergence), resuming, best.json and the summary."""

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pandas as pd
import pytest

from cmsweep.errors import InputError
from cmsweep.experiments.claims import CLAIMS
from cmsweep.experiments.search import best_candidates, run_search
from cmsweep.experiments.space import parse_space

TOY = {"choice": {"body.damping": {"range": [0.0, 1.0]}, "body.mass_scale": {"range": [0.1, 10.0], "log": True},
                  "reading": {"values": ["same", "older"]}}}
CLAIMS2 = [c for c in CLAIMS if c.key in ("fig3", "fig4")]


def toy_judge(cands):
    """Two claims of known optimum: fig3 wants damping 0.7 and the older reading, fig4 mass
    scale 2 (log-distance); both are reachable together (score 2)."""
    out = []
    for c in cands:
        s1 = np.exp(-((c["body.damping"] - 0.7) / 0.15) ** 2) * (1.0 if c["reading"] == "older" else 0.5)
        s2 = np.exp(-(np.log(c["body.mass_scale"] / 2.0) / 0.4) ** 2)
        out.append({"fig3": s1, "fig4": s2})
    return out


def test_the_optimiser_improves_a_toy_objective(tmp_path):
    space = parse_space(TOY)
    table = run_search(space, CLAIMS2, [0], budget=16 * 20, out=tmp_path, population=16, seed=3,
                       judge=toy_judge, log=lambda *_: None)
    first = table[table.generation == 0]["score"].max()
    last = table[table.generation == table.generation.max()]["score"].mean()
    assert first < 1.8                      # a random start does not already sit on the optimum
    assert last > 1.8                       # most of the last generation scores near the ceiling (2)
    best = best_candidates(table, space)[0]
    assert best["reading"] == "older"
    assert abs(best["body.damping"] - 0.7) < 0.08
    assert abs(np.log(best["body.mass_scale"] / 2.0)) < 0.2


def test_a_body_that_diverges_is_neither_sought_nor_best(tmp_path):
    """The toy's optimum diverges in some runs: the optimiser settles off it, and best_candidates
    never names a candidate with a diverged run while one without exists."""
    def judge(cands):
        out = toy_judge(cands)
        for c, s in zip(cands, out):
            s["_diverged"] = 0.25 if c["body.damping"] > 0.6 else 0.0
        return out
    space = parse_space(TOY)
    table = run_search(space, CLAIMS2, [0], budget=16 * 20, out=tmp_path, population=16, seed=3,
                       judge=judge, log=lambda *_: None)
    assert (table["diverged"] > 0).any() and (table["diverged"] == 0).any()
    last = table[table.generation == table.generation.max()]
    assert (last["diverged"] == 0).mean() > 0.8                  # steered off the diverging optimum
    best = best_candidates(table, space)[0]
    assert best["body.damping"] <= 0.6
    assert table["score"].max() > table[table["diverged"] == 0]["score"].max()   # it did pass a better-scoring one by


def test_a_search_resumes_where_it_stopped(tmp_path):
    space = parse_space(TOY)
    whole = run_search(space, CLAIMS2, [0], 8 * 10, tmp_path / "a", population=8, judge=toy_judge, log=lambda *_: None)
    run_search(space, CLAIMS2, [0], 8 * 2, tmp_path / "b", population=8, judge=toy_judge, log=lambda *_: None)
    seen = []
    resumed = run_search(space, CLAIMS2, [0], 8 * 10, tmp_path / "b", population=8,
                         judge=lambda c: seen.append(len(c)) or toy_judge(c), log=lambda *_: None)
    assert seen == [8] * 8                  # only the missing generations ran
    pd.testing.assert_frame_equal(whole, resumed, check_exact=True)       # to the bit: chaos grows any ulp
    pd.testing.assert_frame_equal(whole, pd.read_parquet(tmp_path / "b" / "candidates.parquet"), check_exact=True)


def test_a_search_of_another_configuration_is_refused(tmp_path):
    space = parse_space(TOY)
    run_search(space, CLAIMS2, [0], 8, tmp_path, population=8, judge=toy_judge, log=lambda *_: None)
    with pytest.raises(InputError, match="another configuration"):
        run_search(space, CLAIMS2, [1], 8, tmp_path, population=8, judge=toy_judge, log=lambda *_: None)


@pytest.mark.parametrize("doc, message", [
    ({"choice": {"colour": {"values": ["red", "blue"]}}}, "unknown choice"),
    ({"choice": {"fig99.rule": {"values": ["A", "B"]}}}, "names no claim"),
    ({"choice": {"fig6.gain": {"range": [0, 1]}}}, "a claim's choice"),
    ({"choice": {"body.damping": {"range": [1, 0]}}}, "low < high"),
    ({"choice": {"body.damping": {"range": [0, 1], "log": True}}}, "low > 0"),
    ({"choice": {"reading": {"values": ["same", "later"]}}}, "expected one of"),
    ({"choice": {"reading": {"range": [0, 1]}}}, "give `values"),
    ({"choice": {"fig6.rule": {"values": "AB"}}}, "give `values"),
    ({"choice": {"fig6.eps": {"range": [0, 1, 2]}}}, "give `range"),
    ({"choice": {"fig6.eps": {"range": ["a", 1]}}}, "is not a number"),
    ({"choice": {"fig6.eps": {"range": [0, 2]}}}, "eps is in"),
    ({"choice": {"tc": {"range": [0, 0.3]}}}, "must be positive"),
    ({"choice": {"body.damping": 3}}, "expected a"),
    ({"choice": ["body.damping"]}, "must be a table"),
    ({"choice": {"body.damping": {"range": [0, 1]}, "body.mass_scale": {"range": [1, 2]}}, "population": 1},
     "population"),
    ({"choice": {"reading": {"values": ["same", "older"]}}}, "at least two continuous"),
    ({"choice": {"body.damping": {"range": [0, 1]}}}, "at least two continuous"),
    ({"choice": {"body.damping": {"range": [0, 1], "start": 2}}}, "outside its range"),
    ({**TOY, "fixed": {"body.damping": 0.3}}, "both fixed and searched"),
    ({**TOY, "fixed": {"readng": "older"}}, "unknown choice"),
    ({**TOY, "fixed": ["tc"]}, "must be a table"),
    ({"choice": {**TOY["choice"], "tc": {"range": [0.1, 0.3], "step": -0.02}}}, "step must be positive"),
    ({"choice": {**TOY["choice"], "tc": {"range": [0.1, 0.3], "step": 0.5}}}, "at most the range"),
    ({"choice": {**TOY["choice"], "tc": {"range": [0.1, 0.3], "step": 0.02, "log": True}}}, "not with log"),
])
def test_bad_spaces_are_refused(doc, message):
    with pytest.raises(InputError, match=message):
        parse_space(doc)


def test_a_stepped_choice_takes_only_its_grid_values(tmp_path):
    """tc with step 0.02 on [0.1, 0.3]: every candidate's tc is one of the 11 values 0.10 .. 0.30
    (written exactly: 0.16, not 0.16000000000000003), the grid's ends included; a choice without a
    step takes values off any grid, and the configuration names the step only where there is one."""
    doc = {"choice": {**TOY["choice"], "tc": {"range": [0.1, 0.3], "step": 0.02}}}
    space = parse_space(doc)
    seen = []
    run_search(space, CLAIMS2, [0], 16 * 3, tmp_path, population=16,
               judge=lambda c: seen.extend(c) or toy_judge(c), log=lambda *_: None)
    grid = {round(0.1 + 0.02 * k, 12) for k in range(11)}
    assert {c["tc"] for c in seen} <= grid and len({c["tc"] for c in seen}) > 3
    tc = next(c for c in space.choices if c.key == "tc")
    assert (tc.decode(0.0), tc.decode(1.0), tc.decode(0.3)) == (0.1, 0.3, 0.16)
    assert len({round(c["body.damping"], 6) for c in seen}) == len(seen)
    saved = {c["key"]: c for c in json.loads((tmp_path / "search.json").read_text())["choices"]}
    assert saved["tc"]["step"] == 0.02 and "step" not in saved["body.damping"]


def test_a_space_on_a_base_takes_its_choices_field_by_field(tmp_path):
    """`base`: the base file's keys with this file's over them; a choice this file names takes the
    base's fields it does not give. A base that leads back to the file is refused."""
    from cmsweep.experiments.space import load_space
    (tmp_path / "under.toml").write_text('claims = ["fig3"]\npopulation = 8\n'
                                        '[choice."body.damping"]\nrange = [0.0, 1.0]\nstart = 0.3\n'
                                        '[choice.tc]\nrange = [0.1, 0.3]\nstart = 0.17\n')
    (tmp_path / "over.toml").write_text('base = "under"\npopulation = 64\n[choice.tc]\nstep = 0.02\n')
    space = load_space(tmp_path / "over.toml")
    choices = {c.key: c for c in space.choices}
    assert space.claims == ("fig3",) and space.population == 64
    assert (choices["tc"].low, choices["tc"].high, choices["tc"].start, choices["tc"].step) == (0.1, 0.3, 0.17, 0.02)
    assert choices["body.damping"].start == 0.3 and choices["body.damping"].step == 0.0
    (tmp_path / "loop.toml").write_text('base = "loop"\n')
    with pytest.raises(InputError, match="lead back"):
        load_space(tmp_path / "loop.toml")


def test_every_shipped_space_loads_and_keeps_its_configuration():
    """The shipped space files load (a base resolved beside its file), and a space without steps
    writes the configuration it wrote before steps existed (committed searches resume)."""
    import dataclasses
    from cmsweep.config.spec import SPECS_DIR
    from cmsweep.experiments.search import _config
    from cmsweep.experiments.space import load_space
    for path in sorted((SPECS_DIR / "search").glob("*.toml")):
        space = load_space(path)
        config = _config(space, list(space.claims), [0], "mujoco", 8, 0)
        for choice, saved in zip(space.choices, config["choices"]):
            fields = {f.name for f in dataclasses.fields(choice)} - ({"step"} if not choice.step else set())
            assert set(saved) == fields, path.name


def test_fixed_choices_are_in_every_candidate_and_the_best(tmp_path):
    """A space's [fixed] choices (a robot held while its goal parts are searched) reach every
    candidate the judge sees, the table and best.json, and are part of the configuration."""
    doc = {"choice": {"body.damping": {"range": [0.0, 1.0]}, "body.mass_scale": {"range": [0.1, 10.0], "log": True}},
           "fixed": {"reading": "older", "tc": 0.2}}
    space = parse_space(doc)
    seen = []
    table = run_search(space, CLAIMS2, [0], 8 * 2, tmp_path, population=8,
                       judge=lambda c: seen.extend(c) or toy_judge(c), log=lambda *_: None)
    assert len(seen) == 16 and all(c["reading"] == "older" and c["tc"] == 0.2 for c in seen)
    assert (table["reading"] == "older").all()
    best = best_candidates(table, space)[0]
    assert best["reading"] == "older" and best["tc"] == 0.2 and 0 <= best["body.damping"] <= 1
    with pytest.raises(InputError, match="another configuration"):       # other fixed values: another search
        run_search(parse_space({**doc, "fixed": {"reading": "same", "tc": 0.2}}), CLAIMS2, [0], 8, tmp_path,
                   population=8, judge=toy_judge, log=lambda *_: None)


def test_nearness_breaks_ties_where_every_share_is_zero(tmp_path):
    """No candidate meets the claim in any IC; with tie_break = "nearness" the optimiser climbs the
    graded signal (toward damping 0.7), the table records it (only then), and nearness never
    outranks a higher score."""
    def judge(cands):
        return [{"fig3": 0.0, "fig4": 0.0, "_near": float(np.exp(-((c["body.damping"] - 0.7) / 0.2) ** 2))}
                for c in cands]
    doc = {"choice": {k: v for k, v in TOY["choice"].items() if k != "reading"}}
    runs = {}
    for tie in (None, "nearness"):
        space = parse_space({**doc, **({"tie_break": tie} if tie else {})})
        runs[tie] = run_search(space, CLAIMS2, [0], 16 * 12, tmp_path / str(tie), population=16, seed=3,
                               judge=judge, log=lambda *_: None)
    last = runs["nearness"][runs["nearness"].generation == 11]
    assert abs(last["body.damping"].mean() - 0.7) < 0.1
    assert "nearness" in runs["nearness"] and "nearness" not in runs[None]
    assert best_candidates(runs["nearness"], parse_space({**doc, "tie_break": "nearness"}))[0]["body.damping"] \
        == pytest.approx(0.7, abs=0.1)
    from cmsweep.experiments.search import ranked
    table = pd.DataFrame({"candidate": [0, 1], "score": [0.2, 0.0], "share.fig3": [0.125, 0.0], "nearness": [0.0, 1.0]})
    assert list(ranked(table)["candidate"]) == [0, 1]          # a share beats any nearness
    with pytest.raises(InputError, match="tie_break = 'distance'"):
        parse_space({**doc, "tie_break": "distance"})


TINY_SPACE = """
[choice."fig3.eps"]
range = [0.0, 0.3]
[choice."body.damping"]
range = [0.1, 0.4]
[choice.reading]
values = ["same", "older"]
"""


def _search_cmd(space, out):
    return [sys.executable, "-m", "cmsweep", "search", "--space", str(space), "--claims", "fig3,fig5", "--budget", "12",
            "--population", "4", "--seeds", "1000:1002", "--backend", "mujoco", "--out", str(out)]


def test_search_command_resumes_after_kill_9(tmp_path):
    space = tmp_path / "space.toml"
    space.write_text(TINY_SPACE)
    env = {**os.environ, "JAX_PLATFORMS": "cpu"}
    assert subprocess.run(_search_cmd(space, tmp_path / "whole"), env=env, capture_output=True).returncode == 0
    proc = subprocess.Popen(_search_cmd(space, tmp_path / "cut"), env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    state = tmp_path / "cut" / "state.pkl"
    deadline = time.time() + 120
    while not state.exists() and time.time() < deadline and proc.poll() is None:
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)                      # after the first generation, before the last
    proc.wait()
    first = pd.read_parquet(tmp_path / "cut" / "candidates.parquet")
    assert first["generation"].max() < 2
    done = subprocess.run(_search_cmd(space, tmp_path / "cut"), env=env, capture_output=True, text=True)
    assert done.returncode == 0 and "resuming after generation" in done.stdout
    whole, cut = (pd.read_parquet(tmp_path / d / "candidates.parquet") for d in ("whole", "cut"))
    pd.testing.assert_frame_equal(whole, cut, check_exact=True)
    assert len(whole) == 12 and {"share.fig3", "share.fig5", "fig3.eps", "reading"} <= set(whole.columns)
    best = json.loads((tmp_path / "cut" / "best.json").read_text())
    assert set(best["choices"]) == {"fig3.eps", "body.damping", "reading"} and best["seeds"] == [1000, 1001]
    assert (tmp_path / "cut" / "tradeoffs.png").stat().st_size > 0
    spec = (tmp_path / "cut" / "fig7_best.toml").read_text()
    assert "[body]" in spec and f"damping\" = {best['choices']['body.damping']!r}" in spec


def test_the_first_generation_is_centred_on_the_start(tmp_path):
    doc = {"choice": {"body.damping": {"range": [0.05, 1.0], "log": True, "start": 0.24},
                      "body.mass_scale": {"range": [0.3, 3.0], "start": 2.5}}}
    space = parse_space(doc)
    assert space.continuous[0].decode(space.continuous[0].encode(0.24)) == pytest.approx(0.24)
    table = run_search(space, CLAIMS2, [0], 64, tmp_path, population=64, overwrite=True,
                       judge=lambda c: [{"fig3": 0.0, "fig4": 0.0}] * len(c), log=lambda *_: None)
    assert np.median(np.log(table["body.damping"])) == pytest.approx(np.log(0.24), abs=0.4)
    assert np.median(table["body.mass_scale"]) == pytest.approx(2.5, abs=0.4)


def test_sigma_sets_the_first_generations_spread(tmp_path):
    doc = {"choice": {"body.damping": {"range": [0.0, 1.0], "start": 0.5},
                      "body.mass_scale": {"range": [0.0, 1.0], "start": 0.5}}}
    spread = {}
    for sigma in (0.3, 0.05):
        table = run_search(parse_space({**doc, "sigma": sigma}), CLAIMS2, [0], 64, tmp_path / str(sigma),
                           population=64, judge=lambda c: [{"fig3": 0.0, "fig4": 0.0}] * len(c), log=lambda *_: None)
        spread[sigma] = table["body.damping"].std()
    assert spread[0.05] == pytest.approx(0.05, rel=0.3) and spread[0.3] > 4 * spread[0.05]
    with pytest.raises(InputError, match="sigma"):
        parse_space({**doc, "sigma": 0})


def test_best_json_and_the_summary_name_one_candidate(tmp_path):
    """Tied scores are common (shares are multiples of 1/ICs, the score is capped): the choices and
    the shares written must come from the same row."""
    from cmsweep.reports.search import write_summary
    space = parse_space(TOY)
    table = pd.DataFrame({"generation": [0, 0], "candidate": [0, 1], "body.damping": [0.2, 0.5],
                          "body.mass_scale": [1.0, 2.0], "reading": ["same", "older"], "share.fig3": [1.0, 0.9],
                          "share.fig4": [0.7, 0.9], "score": [1.875, 1.875], "n_reproduced": [1, 1]})
    write_summary(tmp_path, space, table, {"seeds": [0], "population": 2, "backend": "mujoco", "claims": ["fig3", "fig4"]})
    best = json.loads((tmp_path / "best.json").read_text())
    assert best["candidate"] == 1 and best["choices"]["body.damping"] == 0.5 and best["shares"]["fig4"] == 0.9
