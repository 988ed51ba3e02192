"""`python -m cmsweep reproduce`: the paper's claims (experiments.claims) as measured fractions
over many initial conditions, written to DIR/report.md with figures.

Each claim is run on one backend of cmsweep.engine, judged by its predicate and saved as it
finishes (DIR/claims/KEY.json and its figure), so an interrupted run resumes with the claims
still missing. Why the claims that fail do so is in docs/reproduction.md, which the report links.
"""

import dataclasses
import json
import os
import pathlib

import pandas as pd

from cmsweep.engine import determinism, resolve_backend
from cmsweep.experiments.claims import CLAIMS, MAP_CLAIMS, PARTLY, REPRODUCED, Claim, verdict
from cmsweep.experiments.evaluate import evaluate
from cmsweep.errors import InputError
from cmsweep.model.body import load_body
from cmsweep.pipeline.output import write_json
from cmsweep.experiments.stability import claim_rest_row
from cmsweep.measures.table import is_mobile

# what a claim's saved result keeps of its rest state's stability (reports.stability)
REST_KEYS = ("multiplier_abs", "multiplier", "mode", "leading_kind", "stable", "bend_rad")

__all__ = ["CLAIMS", "Claim", "run_claim", "run_reproduce", "verdict"]

DOC = pathlib.Path(__file__).resolve().parents[2] / "docs" / "reproduction.md"
DOC_SECTION = "#why-some-claims-fail"

# Clips linked from the report when DIR/clips holds them (made by `python -m cmsweep render`).
# (file, spec, IC, chaos steps, a frame every N physics steps, caption, the paper's description)
CLIPS = (("fig12_obstacle.gif", "sweeps/fig12.toml", 0, 60, 3, "the obstacle brought in at t = 3 s (muscle joint), IC 0",
          "a few seconds of struggling followed by a transition to a new collision-free motion pattern"),
         ("fig14_insect.gif", "sweeps/fig14.toml", 0, 120, 24, "the insect with Type-C feedback, IC 0 (walks)",
          "after the initial chaotic period (a few seconds), the robot started to move in a certain direction, "
          "and then finally showed a stable locomotive behavior with a constant speed in a stable direction"),
         ("fig16_goal.gif", "sweeps/fig16.toml", 0, 1765, 680,
          "the goal-directed insect with four legs frozen, IC 0, the whole 300 s, a frame every 1.7 s",
          "The robot approached the goal with a gallop-like locomotion."))


def run_claim(claim, seeds, backend, candidate=None):
    """Run and judge one claim on ICs `seeds` (the committed model, or it under `candidate`'s free
    choices: experiments.evaluate): (body, runs, share, measured text)."""
    judged = evaluate([claim], [candidate or {}], seeds, backend, keep_runs=True)[0][claim.key]
    return load_body(claim.experiment().model), judged.runs, judged.share, judged.measured


def _stored(out, claim, backend, seeds, choices):
    """A claim's saved result from an earlier (perhaps interrupted) run into the same DIR with the
    same backend, seeds and free choices, or None."""
    path = out / "claims" / f"{claim.key}.json"
    if not path.exists():
        return None
    try:
        saved = json.loads(path.read_text())
        same = (saved["backend"] == backend and saved["seeds"] == list(seeds)
                and saved.get("choices", {}) == (choices or {}))
    except (ValueError, KeyError, TypeError):
        return None                                     # damaged or from an older layout: run it again
    return saved if same and (out / saved["figure"]).exists() else None


def _device(backend):
    if backend == "reference":
        return "CPU (MuJoCo C, float64)"
    if backend == "mujoco":
        return f"CPU (MuJoCo C batched on {os.cpu_count()} threads, float64)"
    import jax
    d = jax.devices()[0]
    ops = ", deterministic ops" if determinism.active() else ""
    return f"{d.platform.upper()} {getattr(d, 'device_kind', '')} (MJX, float32{ops})".strip()


def _figure(claim, body, runs, path):
    from cmsweep.reports.plots import insect_paths_and_legs, trajectory_and_clusters
    title = f"{claim.figure} ({claim.key}): {body.name}, a = {claim.experiment().a}"
    if is_mobile(body):                  # a robot walking on the floor: its paths and legs
        insect_paths_and_legs(runs, title, path, body.goal)
    else:
        trajectory_and_clusters(runs[0].xy, runs[0].u_out, title + ", IC 0", path)


def run_reproduce(out, quick=False, backend="reference", claims=None, overwrite=False, ray=None, seeds=None,
                  choices=None, grid=None):
    """claims: keys of CLAIMS to run (default all); backend: one of cmsweep.engine.BACKENDS or
    "auto"; seeds: the ICs (default 0..31, 0..7 with quick; a search never uses these, so they are
    held out); choices: free choices applied to every claim (a candidate of experiments.search,
    e.g. the best of a search's DIR/best.json); grid: a Fig. 7 grid's output directory, on whose
    cells the map claims (experiments.claims.MAP_CLAIMS) are judged and saved beside the others. Each claim's result is saved as it finishes, so an interrupted run resumes with the
    claims still missing, and a run of a few claims updates their rows; the report lists every
    claim saved in DIR for this backend and number of ICs. overwrite: recompute the selected
    claims. ray: the address of a Ray cluster (pipeline.ray_tasks) to run the claims on, one
    task each (a GPU for mjx on a cluster with GPUs, else a core), saving into DIR (a shared
    filesystem) as here. Returns (claim, share, measured, figure) for the selected claims saved in DIR."""
    backend = resolve_backend(backend)
    cells = _cells(grid) if grid is not None else None        # a bad --grid fails before any run
    out = pathlib.Path(out)
    (out / "figures").mkdir(parents=True, exist_ok=True)
    (out / "claims").mkdir(exist_ok=True)
    seeds = list(seeds if seeds is not None else range(8 if quick else 32))
    todo = [c.key for c in CLAIMS if (claims is None or c.key in claims)
            and (overwrite or not _stored(out, c, backend, seeds, choices))]
    job = ClaimJob(str(out.resolve()), tuple(seeds), backend, choices or {})   # a Ray task's cwd is not ours
    if ray is None:
        for key in todo:
            job(key)
    else:
        from cmsweep.pipeline import ray_tasks
        with ray_tasks.connect(ray):
            gpu = backend == "mjx" and ray_tasks.cluster_gpus()
            for _ in ray_tasks.map_tasks(job, todo, {"num_gpus": 1} if gpu else {"num_cpus": 1},
                                         name=lambda key: f"claim {key}"):
                pass
    if grid is not None:
        judge_maps(out, grid, cells)
    done = [(c, _stored(out, c, backend, seeds, choices)) for c in CLAIMS]
    rows = [(c, s["share"], s["measured"], s["figure"], s.get("rest_state")) for c, s in done if s]
    (out / "report.md").write_text(_report(out, backend, seeds, choices, done, rows) + _map_rows(out))
    return [r[:4] for r in rows if claims is None or r[0].key in claims]


@dataclasses.dataclass(frozen=True)
class ClaimJob:
    """Running, judging and saving one claim into DIR: job(key). A Ray task's function too."""

    out: str
    seeds: tuple
    backend: str
    choices: dict

    def __call__(self, key):
        out = pathlib.Path(self.out)
        claim = next(c for c in CLAIMS if c.key == key)
        body, runs, share, measured = run_claim(claim, self.seeds, self.backend, self.choices)
        fig = out / "figures" / f"{claim.key}.png"
        _figure(claim, body, runs, fig)
        rest = claim_rest_row(claim, self.choices)
        saved = {"backend": self.backend, "device": _device(self.backend), "n_ics": len(self.seeds),
                 "seeds": list(self.seeds), "choices": self.choices, "share": share, "verdict": verdict(share),
                 "measured": measured, "figure": str(fig.relative_to(out)),
                 "rest_state": rest and {k: rest[k] for k in REST_KEYS}}
        write_json(out / "claims" / f"{claim.key}.json", saved, indent=1)   # a claim is saved whole or not at all


def _cells(grid):
    """A Fig. 7 grid's cells: the muscle joint over a x eps (eps1 = eps2) and nothing else varied."""
    from cmsweep.pipeline.cells import parameter_columns
    grid = pathlib.Path(grid)
    found = [(grid / n, read) for n, read in (("cells.parquet", pd.read_parquet), ("cells.csv", pd.read_csv))
             if (grid / n).exists()]
    if not found:
        raise InputError(f"--grid {grid}: no cells.parquet or cells.csv there (give a grid's output directory)")
    path, read = found[0]
    cells = read(path)
    need = {"a", "eps1", "eps2", "p_ordered", "p_true_ordered", "class_score", "majority_class"}
    if need - set(cells.columns):
        raise InputError(f"--grid {path}: not a sweep's cells (no {', '.join(sorted(need - set(cells.columns)))})")
    varied = {k for k in parameter_columns(cells) if cells[k].nunique() > 1}
    if varied != {"a", "eps1", "eps2"} or not (cells["eps1"] == cells["eps2"]).all() or \
            ("model" in cells and set(cells["model"]) != {"muscle_joint"}):
        raise InputError(f"--grid {path}: the map claims need Fig. 7's grid (the muscle joint over a and "
                         f"eps1 = eps2 alone); this one varies {', '.join(sorted(varied)) or 'nothing'}")
    return cells


def judge_maps(out, grid, cells):
    """The map claims on a grid's cells, saved as DIR/claims/maps.json."""
    rows = []
    for claim in MAP_CLAIMS:
        value, measured, ok = claim.judge(cells)
        rows.append({"key": claim.key, "figure": claim.figure, "text": claim.text, "value": float(value),
                     "measured": measured, "verdict": "reproduced" if ok else "not reproduced"})
    write_json(out / "claims" / "maps.json", {"grid": str(grid), "claims": rows}, indent=1)


def _map_rows(out):
    path = out / "claims" / "maps.json"
    if not path.exists():
        return ""
    saved = json.loads(path.read_text())
    lines = ["", "## The (a, eps) maps", "", f"Judged on the cells of the grid in `{saved['grid']}`.", "",
             "| claim | paper | measured | verdict |", "|---|---|---|---|"]
    lines += [f"| {r['text']} | {r['figure']} | {r['measured']} | {r['verdict']} |" for r in saved["claims"]]
    return "\n".join(lines) + "\n"


def _seed_text(seeds):
    seeds = list(seeds)
    if seeds == list(range(seeds[0], seeds[-1] + 1)):
        return f"seeds {seeds[0]}..{seeds[-1]}"
    return "seeds " + ", ".join(map(str, seeds))


def _rest_text(rest):
    if not rest:
        return "–"
    mu = complex(*rest["multiplier"])
    value = f"{mu.real:.2f}" if abs(mu.imag) < 1e-9 else f"{mu.real:.2f}{mu.imag:+.2f}i"
    return f"{rest['multiplier_abs']:.2f} ({value}), {rest['mode'] if not rest['stable'] else 'none: stable'}"


def _report(out, backend, seeds, choices, done, rows):
    devices = ", ".join(sorted({s.get("device", "not recorded") for _, s in done if s}))
    model = ("the committed model" if not choices else
             "the committed model with these free choices: " + ", ".join(f"`{k} = {v}`" for k, v in choices.items()))
    lines = ["# Reproduction of the paper's claims", "",
             f"{len(seeds)} initial conditions per claim ({_seed_text(seeds)}), {model}, backend `{backend}`; claims from sections 3.1.2-3.2.3 "
             f"of the paper. Verdict: reproduced if >= {REPRODUCED:.0%} of ICs meet the claim, partly if "
             f">= {PARTLY:.0%}. Claims and their measures: `cmsweep/experiments/claims.py` (on "
             f"`cmsweep/measures/`). Run on: {devices}.", "",
             "The rest state: its leading multiplier μ under the claim's setup (`python -m cmsweep stability`): "
             "with |μ| < 1 (mode none) nothing grows from rest, so a claim of motion can appear only from "
             "initial conditions far from it; swing, rotation and lean name the motion that grows where "
             "|μ| > 1. The insect's is read in its own frame (its place and heading on the floor are neutral); "
             "the goal robot, which steers by both, has none.", "",
             "| claim | paper | measured | verdict | rest state: abs(μ), mode | figure |", "|---|---|---|---|---|---|"]
    for claim, share, measured, fig, rest in rows:
        lines.append(f"| {claim.text} | {claim.figure} | {measured} | {verdict(share)} | {_rest_text(rest)} | ![]({fig}) |")
    missing = [c.key for c, s in done if not s]
    if missing:
        lines += ["", f"Not run yet into this directory: {', '.join(missing)}."]
    failed = [c.key for c, share, *_ in rows if verdict(share) != "reproduced"]
    if failed:
        doc = pathlib.Path(os.path.relpath(DOC, out.resolve())).as_posix()
        lines += ["", f"Partly or not reproduced: {', '.join(failed)}. Why, as measured: "
                  f"[docs/reproduction.md]({doc}{DOC_SECTION})."]
    clips = [c for c in CLIPS if (out / "clips" / c[0]).exists()]
    if clips:
        lines += ["", "## Clips", ""]
        lines += ["| clip | the paper | how it was made |", "|---|---|---|"]
        lines += [f"| [{name}](clips/{name}): {text} | “{paper}” | `python -m cmsweep render --spec {spec} --ic {ic} "
                  f"--steps {steps} --every {every} --out DIR/clips/{name}` |"
                  for name, spec, ic, steps, every, text, paper in clips]
    return "\n".join(lines) + "\n"
