"""`python -m cmsweep reproduce`: the paper's claims (muscle joint, section 3.1; insect robot,
section 3.2) as measured fractions over many initial conditions, written to DIR/report.md with
figures.

Each claim names its figure, the parameters of its caption, the measure (from order.py,
clusters.py, motion.py) and the share of initial conditions that meets it. Verdict: reproduced
when at least REPRODUCED of the ICs meet the claim, partly when at least PARTLY, else not
reproduced. The measures and thresholds are fixed here, before looking at the outcome.
"""

import dataclasses
import json
import pathlib

import numpy as np

from cmsweep.engine import determinism
from cmsweep.model.body import load_body
from cmsweep.measures import locomotion
from cmsweep.measures.clusters import count_clusters
from cmsweep.engine.reference import run_exact
from cmsweep.measures.motion import angle_between, direction, direction_switches, motion_type, straightness
from cmsweep.measures.order import classify
from cmsweep.pipeline.output import write_json
from cmsweep.model.params import Setup, make_params, stack, unstack
from cmsweep.experiments.presets import PRESETS

REPRODUCED, PARTLY = 0.8, 0.3


@dataclasses.dataclass(frozen=True)
class Claim:
    key: str
    figure: str
    text: str
    preset: str
    model: str
    a: float
    steps: int = 310
    eps: float | None = None


CLAIMS = (
    Claim("fig3", "Fig. 3", "no sensor feedback: chaotic motion, no element clusters", "fig3", "muscle_joint", 1.6),
    Claim("fig4", "Fig. 4", "tension, Type-A: chaotic at first, then rhythmic with clustered elements",
          "fig4", "muscle_joint", 1.55),
    Claim("fig5", "Fig. 5", "length, Type-B: rhythmic from the beginning", "fig5", "muscle_joint", 1.6),
    Claim("fig6", "Fig. 6", "length, Type-A: rhythmic, then the direction of oscillation changes",
          "fig6", "muscle_joint", 1.6),
    Claim("fig9_1.3", "Fig. 9", "askew fibres, a = 1.3: the joint stays leaning with a small oscillation",
          "fig9", "muscle_joint_askew", 1.3),
    Claim("fig9_1.5", "Fig. 9", "askew fibres, a = 1.5: it alternates the direction of oscillation",
          "fig9", "muscle_joint_askew", 1.5),
    Claim("fig9_1.6", "Fig. 9", "askew fibres, a = 1.6: aperiodic motion", "fig9", "muscle_joint_askew", 1.6),
    Claim("fig9_1.75", "Fig. 9", "askew fibres, a = 1.75: orderly rotation", "fig9", "muscle_joint_askew", 1.75),
    Claim("fig10", "Fig. 10", "disproportionate fibres: oscillation always along (-1, 1)-(1, -1), "
          "straighter than without them", "fig10", "muscle_joint_disproportionate", 1.55),
    Claim("fig12", "Fig. 12", "obstacle at t = 3 s: collisions, then within about 3 s a new "
          "collision-free rhythmic motion", "fig12", "muscle_joint_obstacle", 1.6, steps=80),
    Claim("insect_nofb", "Sec. 3.2.2", "insect, no sensor feedback (a = 1.47): no net locomotion, "
          "struggling around the same spot", "insect_nofb", "insect", 1.47, steps=353),
    Claim("insect_nofb_1.6", "Sec. 3.2.2", "insect, no sensor feedback, a = 1.6 (the paper gives no a): "
          "no net locomotion", "insect_nofb", "insect", 1.6, steps=353),
    Claim("fig14", "Fig. 14", "insect, Type-C feedback: after a few seconds steady locomotion in a "
          "stable direction", "fig14", "insect", 1.47, steps=353),
    # the paper gives no duration for Fig. 16; 1765 chaos steps = 300 s (7.07 m at the 0.02-0.06 m/s
    # the walkers reach needs 120-350 s)
    Claim("fig16", "Fig. 16", "goal-directed insect: reaches the goal (-5, -5) from (0, 0)",
          "fig16", "insect_goal", 1.6, steps=1765),
)

# Fig. 14's "after the initial chaotic period (a few seconds)": steady locomotion by 10 s
INSECT_ONSET_S = 10.0


def simulate(claim, n_ics, backend, model=None):
    e = PRESETS[claim.preset]
    model = model or claim.model
    body = load_body(model)
    setup = Setup(model, e.rule, e.sensor, claim.steps)
    eps = e.eps1 if claim.eps is None else claim.eps
    plist = [make_params(claim.a, eps, eps, e.gains, s, body.n_elements) for s in range(n_ics)]
    if backend == "cpu":
        return body, [run_exact(body, setup, p) for p in plist]
    from cmsweep.engine.mjx import make_rollout
    batch = make_rollout(body, setup)(stack(plist))
    return body, [unstack(batch, k) for k in range(n_ics)]


def recovery_time(trace, tc, t_event=3.0):
    """Seconds after t_event until the motion is contact-free and class A to the end, or NaN."""
    contact = np.asarray(trace.contact) > 0
    n_event = int(np.ceil(t_event / tc))
    hits = np.flatnonzero(contact[n_event:])
    if len(hits) == 0:
        return float("nan")                   # never touched: the obstacle did not block it
    last = n_event + hits[-1] + 1
    if last >= len(contact) - 20:
        return float("nan")                   # still colliding near the end
    cls, onset = classify(trace.xy[last:], tc)
    if cls != "A":
        return float("nan")
    return (last * tc + onset) - t_event


def evaluate(claim, body, runs, baseline=None):
    """(share of ICs meeting the claim, measured text)."""
    tc, n = body.tc, len(runs)
    cls = [classify(t.xy, tc) for t in runs]
    if claim.key == "fig3":
        ok = [c == "C" and count_clusters(t.u_out) == body.n_elements for (c, _), t in zip(cls, runs)]
        return np.mean(ok), f"class C and no clusters in {sum(ok)}/{n} ICs"
    if claim.key == "fig4":
        ok = [c == "A" and o >= 1.0 and count_clusters(t.u_out) < body.n_elements for (c, o), t in zip(cls, runs)]
        onsets = [o for (c, o), k in zip(cls, ok) if k]
        med = f", median onset {np.median(onsets):.1f} s" if onsets else ""
        return np.mean(ok), f"chaotic start, then lasting rhythm (class A, onset >= 1 s) with clusters in {sum(ok)}/{n} ICs{med}"
    if claim.key == "fig5":
        ok = [c == "A" and o <= 3.0 for c, o in cls]
        return np.mean(ok), f"class A with onset <= 3 s in {sum(ok)}/{n} ICs"
    if claim.key == "fig6":
        ok = [direction_switches(t.xy) > 0 for t in runs]
        return np.mean(ok), f"rhythmic windows that switch direction in {sum(ok)}/{n} ICs; classes " + \
            "/".join(f"{c}:{sum(1 for k, _ in cls if k == c)}" for c in "ABC")
    if claim.key.startswith("fig9"):
        want = {"fig9_1.3": "leaning", "fig9_1.5": "alternating", "fig9_1.6": "aperiodic", "fig9_1.75": "rotation"}[claim.key]
        types = [motion_type(t.xy) for t in runs]
        counts = {k: types.count(k) for k in sorted(set(types))}
        return types.count(want) / n, f"{want} in {types.count(want)}/{n} ICs (all: {counts})"
    if claim.key == "fig10":
        dirs = [direction(t.xy[150:]) for t in runs]
        ok = [c == "A" and angle_between(d, 135.0) < 20.0 for (c, _), d in zip(cls, dirs)]
        st = np.median([straightness(t.xy[150:]) for t in runs])
        st_base = np.median([straightness(t.xy[150:]) for t in baseline]) if baseline else float("nan")
        return np.mean(ok), (f"rhythmic along 135 +- 20 deg in {sum(ok)}/{n} ICs; median straightness "
                             f"{st:.2f} (without the added fibres {st_base:.2f})")
    if claim.key.startswith("insect_nofb"):
        loc = _locomotion(body, runs)
        ok = (loc["speed"] < locomotion.MIN_SPEED) & ~np.isfinite(loc["locomotion_onset_s"])
        return np.mean(ok), (f"net speed < {locomotion.MIN_SPEED} m/s and no steady locomotion in "
                             f"{int(ok.sum())}/{n} ICs; median speed {np.median(loc['speed']):.3f} m/s")
    if claim.key == "fig14":
        loc = _locomotion(body, runs)
        onset = loc["locomotion_onset_s"]
        ok = onset <= INSECT_ONSET_S
        steady = np.isfinite(onset)
        groups = loc["largest_leg_group"][steady]
        return np.mean(ok), (f"steady locomotion from <= {INSECT_ONSET_S:.0f} s in {int(ok.sum())}/{n} ICs, "
                             f"at any time in {int(steady.sum())}/{n}" +
                             (f" (median onset {np.median(onset[steady]):.1f} s, speed "
                              f"{np.median(loc['speed'][steady]):.3f} m/s, largest synchronised leg "
                              f"group {int(np.median(groups))})" if steady.any() else "") +
                             f"; largest leg group over all ICs: median {int(np.median(loc['largest_leg_group']))}")
    if claim.key == "fig16":
        g = locomotion.analyse_goal(body.goal, np.stack([t.xy for t in runs]), tc)
        ok = np.isfinite(g["goal_reached_s"])
        med = f", median time {np.median(g['goal_reached_s'][ok]):.0f} s" if ok.any() else ""
        return np.mean(ok), (f"within {body.goal.radius} m of the goal in {int(ok.sum())}/{n} ICs within "
                             f"{claim.steps * tc:.0f} s{med}; median final distance "
                             f"{np.median(g['goal_distance_end']):.2f} m (start 7.07 m), median path "
                             f"efficiency {np.nanmedian(g['path_efficiency']):.2f}")
    if claim.key == "fig12":
        rec = np.array([recovery_time(t, tc) for t in runs])
        touched = sum(np.asarray(t.contact[int(np.ceil(3.0 / tc)):]).sum() > 0 for t in runs)
        ok = np.isfinite(rec) & (rec <= 6.0)
        med = f", median recovery {np.nanmedian(rec[ok]):.1f} s" if ok.any() else ""
        return np.mean(ok), (f"obstacle hit in {touched}/{n} ICs; new collision-free lasting rhythm within "
                             f"6 s in {int(ok.sum())}/{n}{med}")
    raise KeyError(claim.key)


def _locomotion(body, runs):
    xy = np.stack([t.xy for t in runs])
    bad = np.array([bool(t.diverged) for t in runs])
    return locomotion.analyse_locomotion(xy, np.stack([t.u_out for t in runs]), body.tc, bad)


# Why a claim fails with the bodies as they are: what was measured when it did (README sections
# "Body variants", "The insect robot"). Printed under the table only for claims not reproduced.
WHY = {
    "fig4": "the tension loop locks into a lasting rhythm in about two thirds of the ICs; the rest stay "
            "chaotic or break up again (class B). The narrower muscle range tried for figs 9 and 12 took it "
            "to 8/32; a 5 g flange on the upper link took it from 7/10 to 1/10 (README): the claim is fragile.",
    "fig6": "with the low length-feedback gains of Fig. 6 (g_u 0.52) the loop gain is below the swing's "
            "threshold: the joint settles into a still co-contraction, so there is no rhythm to switch.",
    "fig9": "as fig6: at g_u 0.52 the askew body stays still at every a. A narrower muscle operating range "
            "(0.95, 1.05) with lmin 0.7 made a = 1.75 oscillate (32/32, not rotate) but took fig4 to 8/32.",
    "fig10": "the four added fibres make the tension loop chaotic: the oscillation is no longer along one axis.",
    "fig12": "at g_u 0.82 the length loop barely swings, so the post at t = 3 s is rarely touched; with the "
             "narrower muscle range it was hit in 32/32 ICs but no collision-free rhythm followed in 0/32.",
    "insect_nofb": "at a = 1.47 (< 1.544, two-band chaos) each leg alternates bands in a fixed phase, a gait "
                   "that drifts; at a = 1.6 (next row) the robot struggles on the spot as the paper says.",
    "fig14": "Type-C pulls 9-12 of the 12 legs into one phase in most ICs (hopping in place or drifting); a "
             "search over 128 leg bodies (analysis/insect_search*.csv) found no radial-swing body with steady "
             "walking in more than 12/32 ICs; legs that all swing along one axis walk steadily in 18-25/32, but "
             "from <= 10 s only in 5-6/32 (README, the insect search).",
    "fig16": "the walk's direction depends on the weight and on how many legs are held: with the paper's 4 "
             "frozen legs no weight of 0.25-1 kg reached the goal in 300 s (README, the goal search).",
}


# Clips linked from the report when DIR/clips holds them (made by `python -m cmsweep render`).
# (file, spec, IC, chaos steps, a frame every N physics steps, caption)
CLIPS = (("fig12_obstacle.gif", "sweeps/fig12.toml", 0, 60, 3, "the obstacle brought in at t = 3 s (muscle joint), IC 0"),
         ("fig14_insect.gif", "sweeps/fig14.toml", 0, 120, 6, "the insect with Type-C feedback, IC 0 (walks)"),
         ("fig16_goal.gif", "sweeps/fig16.toml", 1, 1765, 170,
          "the goal-directed insect, IC 1 (IC 0 is one of the 3 of 32 still on the way at 300 s), "
          "the whole 300 s, a frame every 1.7 s"))


def verdict(share):
    return "reproduced" if share >= REPRODUCED else "partly" if share >= PARTLY else "not reproduced"


def _stored(out, claim, backend, n_ics):
    """A claim's saved result from an earlier (perhaps interrupted) run into the same DIR with the
    same backend and number of ICs, or None."""
    path = out / "claims" / f"{claim.key}.json"
    if not path.exists():
        return None
    saved = json.loads(path.read_text())
    if saved["backend"] != backend or saved["n_ics"] != n_ics or not (out / saved["figure"]).exists():
        return None
    return saved


def _device(backend):
    if backend == "cpu":
        return "CPU (MuJoCo C, float64)"
    import jax
    d = jax.devices()[0]
    ops = ", deterministic ops" if determinism.active() else ""
    return f"{d.platform.upper()} {getattr(d, 'device_kind', '')} (MJX, float32{ops})".strip()


def run_reproduce(out, quick=False, backend="cpu", claims=None, overwrite=False):
    """claims: keys of CLAIMS to run (default all). Each claim's result is saved as it finishes
    (DIR/claims/KEY.json and its figure), so an interrupted run resumes with the claims still
    missing, and a run of a few claims updates their rows; the report lists every claim saved in
    DIR for this backend and number of ICs. overwrite: recompute the selected claims."""
    from cmsweep.reports.plots import insect_paths_and_legs, trajectory_and_clusters

    out = pathlib.Path(out)
    (out / "figures").mkdir(parents=True, exist_ok=True)
    (out / "claims").mkdir(exist_ok=True)
    n_ics = 8 if quick else 32
    for claim in [c for c in CLAIMS if claims is None or c.key in claims]:
        if not overwrite and _stored(out, claim, backend, n_ics):
            continue
        body, runs = simulate(claim, n_ics, backend)
        baseline = simulate(claim, n_ics, backend, model="muscle_joint")[1] if claim.key == "fig10" else None
        share, measured = evaluate(claim, body, runs, baseline)
        fig = out / "figures" / f"{claim.key}.png"
        title = f"{claim.figure} ({claim.key}): {body.name}, a = {claim.a}, IC 0"
        if body.name.startswith("insect"):
            insect_paths_and_legs(runs, title.replace(", IC 0", ""), fig, body.goal)
        else:
            trajectory_and_clusters(runs[0].xy, runs[0].u_out, title, fig)
        saved = {"backend": backend, "device": _device(backend), "n_ics": n_ics, "share": float(share),
                 "measured": measured, "figure": str(fig.relative_to(out))}
        write_json(out / "claims" / f"{claim.key}.json", saved, indent=1)   # a claim is saved whole or not at all
    done = [(c, _stored(out, c, backend, n_ics)) for c in CLAIMS]
    rows = [(c, s["share"], s["measured"], s["figure"]) for c, s in done if s]
    lines = ["# Reproduction of the paper's claims", "",
             f"{n_ics} initial conditions per claim, backend `{backend}`; claims from sections 3.1.2-3.2.3 "
             f"of the paper. Verdict: reproduced if >= {REPRODUCED:.0%} of ICs meet the claim, partly if "
             f">= {PARTLY:.0%}. Measures: `cmsweep/order.py`, `clusters.py`, `motion.py`, `locomotion.py`, "
             f"`reproduce.py`. Run on: {', '.join(sorted({s.get('device', 'not recorded') for _, s in done if s}))}.", "",
             "| claim | paper | measured | verdict | figure |", "|---|---|---|---|---|"]
    for claim, share, measured, fig in rows:
        lines.append(f"| {claim.text} | {claim.figure} | {measured} | {verdict(share)} | ![]({fig}) |")
    missing = [c.key for c, s in done if not s]
    if missing:
        lines += ["", f"Not run yet into this directory: {', '.join(missing)}."]
    why = [(c, WHY.get(c.key, WHY.get(c.key.split("_")[0]))) for c, share, _, _ in rows if verdict(share) != "reproduced"]
    if any(text for _, text in why):
        lines += ["", "## Why the other claims fail (measured, see the README)", ""]
        for text in dict.fromkeys(t for _, t in why if t):          # one line per cause
            keys = ", ".join(c.key for c, t in why if t == text)
            lines.append(f"- **{keys}**: {text}")
    clips = [c for c in CLIPS if (out / "clips" / c[0]).exists()]
    if clips:
        lines += ["", "## Clips", ""]
        lines += [f"- [{name}](clips/{name}): {text} — `python -m cmsweep render --spec {spec} --ic {ic} "
                  f"--steps {steps} --every {every} --out DIR/clips/{name}`" for name, spec, ic, steps, every, text in clips]
    (out / "report.md").write_text("\n".join(lines) + "\n")
    return [r for r in rows if claims is None or r[0].key in claims]
