"""The paper's claims (muscle joint, section 3.1; insect robot, section 3.2) as data, and the
predicates that judge them.

A claim is a preset of config.presets with small overrides (another a, a body variant, the
number of chaos steps, eps) and a predicate. A predicate is a pure function
`predicate(body, runs, baseline) -> (share, measured)`: runs are the single-instance Traces of
the claim's initial conditions, baseline those of the same claim on `baseline_model`'s body
(None where the claim has none), share the fraction of ICs that meet the claim and measured the
sentence the report prints. Verdict: reproduced when at least REPRODUCED of the ICs meet the
claim, partly when at least PARTLY, else not reproduced. The measures and thresholds are fixed
here, before looking at the outcome.
"""

import dataclasses
import functools
from collections.abc import Callable

import numpy as np

from cmsweep.config.presets import PRESETS
from cmsweep.measures import legs, locomotion
from cmsweep.measures.clusters import count_clusters
from cmsweep.measures.motion import direction, direction_switches, motion_type, straightness
from cmsweep.measures.order import DELTA, angle_between, classify
from cmsweep.model.trace import stack_traces

REPRODUCED, PARTLY = 0.8, 0.3

# Fig. 14, clause by clause: "after the initial chaotic period (a few seconds)" - the legs'
# pattern still changing over at least the first CHAOTIC_START_S (legs.pattern_lock_s); "first
# moved in a direction, then finally ... in a stable direction at a constant speed" - a final
# steady stretch (locomotion.locomotion_onset_s) of at least FINAL_STRETCH_S, whatever came
# before it (a curved start is allowed), whose windows' speeds vary by at most CONSTANT_SPEED_CV
# (s.d. / mean); "synchronizing the 3 or 4 hind legs and kicking the ground with them" - the
# kicking group of 3 or 4 legs, all behind the heading (legs.n_hind_sync, hind_share).
CHAOTIC_START_S = 2.0
FINAL_STRETCH_S = 30.0
CONSTANT_SPEED_CV = 0.25
HIND_LEGS = (3, 4)
# Fig. 12: the obstacle body's scripted event moves the post into the swing at this time
OBSTACLE_S = 3.0
# Fig. 12: "within about 3 seconds" of the complex colliding motion the joint oscillates in a new
# direction; the paper's own panels show the new rhythm from t = 6.93 s, 3.9 s after the obstacle
# came in at 3 s, so "about 3 s" counted from the event is read as at most 4 s
RECOVERY_S = 4.0
# Fig. 4: "chaotic for the initial several steps" before the rhythm: the lasting rhythm starts
# after at least this many chaos steps (several: three or more)
FIG4_CHAOTIC_STEPS = 3
# Sec. 4.1's differentiated leg roles: at most this many groups of legs moving alike (half the legs)
MAX_ROLES = 6
# Fig. 10: direction and straightness from this chaos step on, past the start
SETTLED_STEP = 150


def verdict(share):
    return "reproduced" if share >= REPRODUCED else "partly" if share >= PARTLY else "not reproduced"


def _median(values):
    """The median of the finite values for a verdict's detail; NaN, without NumPy's warning, when
    there are none (every run diverged)."""
    values = np.asarray(values, np.float64)
    return float(np.median(values[np.isfinite(values)])) if np.isfinite(values).any() else float("nan")


@dataclasses.dataclass(frozen=True)
class Claim:
    key: str
    figure: str
    text: str
    preset: str                         # a key of PRESETS
    predicate: Callable                 # (body, runs, baseline) -> (share, measured text)
    model: str | None = None            # a body variant in place of the preset's
    a: float | None = None              # None: the preset's
    eps: float | None = None            # eps1 = eps2; None: the preset's
    steps: int = 310                    # chaos steps
    baseline_model: str | None = None   # also run the claim on this body, for the predicate to compare
    # (body, runs, baseline) -> how near the ICs came to the claim, in [0, 1] (1 for an IC that
    # meets it): a graded signal a search may break ties with where shares are all 0 (None: none)
    nearness: Callable | None = None

    def experiment(self, model=None):
        """The preset with this claim's overrides; model: another body (the baseline's)."""
        e = PRESETS[self.preset]
        eps1, eps2 = (e.eps1, e.eps2) if self.eps is None else (self.eps, self.eps)
        return dataclasses.replace(e, model=model or self.model or e.model,
                                   a=e.a if self.a is None else self.a, eps1=eps1, eps2=eps2)


# --- The muscle joint's predicates (section 3.1): Table 2 classes, motion types, the obstacle ---

def _classes(body, runs):
    return [classify(t.xy, body.tc) for t in runs]


def no_feedback_chaos(body, runs, baseline):
    """Fig. 3: chaotic motion and every element on its own."""
    ok = [c == "C" and count_clusters(t.u_out) == body.n_elements for (c, _), t in zip(_classes(body, runs), runs)]
    return np.mean(ok), f"class C and no clusters in {sum(ok)}/{len(runs)} ICs"


def chaos_then_rhythm(body, runs, baseline):
    """Fig. 4: a lasting rhythm that sets in after a chaotic start of several steps, with
    clustered elements."""
    cls = _classes(body, runs)
    start = FIG4_CHAOTIC_STEPS * body.tc - 1e-9
    ok = [c == "A" and o >= start and count_clusters(t.u_out) < body.n_elements for (c, o), t in zip(cls, runs)]
    onsets = [o for (_, o), k in zip(cls, ok) if k]
    med = f", median onset {np.median(onsets):.1f} s" if onsets else ""
    return np.mean(ok), (f"chaotic start of >= {FIG4_CHAOTIC_STEPS} steps, then lasting rhythm (class A) with "
                         f"clusters in {sum(ok)}/{len(runs)} ICs{med}")


def rhythm_from_start(body, runs, baseline):
    """Fig. 5: class A with the order there within 3 s."""
    ok = [c == "A" and o <= 3.0 for c, o in _classes(body, runs)]
    return np.mean(ok), f"class A with onset <= 3 s in {sum(ok)}/{len(runs)} ICs"


def switches_direction(body, runs, baseline):
    """Fig. 6: rhythmic windows whose direction of oscillation changes."""
    cls = _classes(body, runs)
    ok = [direction_switches(t.xy) > 0 for t in runs]
    counts = "/".join(f"{c}:{sum(1 for k, _ in cls if k == c)}" for c in "ABC")
    return np.mean(ok), f"rhythmic windows that switch direction in {sum(ok)}/{len(runs)} ICs; classes {counts}"


def motion_is(want, body, runs, baseline):
    """Fig. 9: the motion type of measures.motion is `want` (bind it with functools.partial)."""
    types = [motion_type(t.xy) for t in runs]
    counts = {k: types.count(k) for k in sorted(set(types))}
    return types.count(want) / len(runs), f"{want} in {types.count(want)}/{len(runs)} ICs (all: {counts})"


def along_diagonal_straighter(body, runs, baseline):
    """Fig. 10: rhythmic along (-1, 1)-(1, -1), and straighter than the baseline body's (the IC's
    straightness above the baseline's median)."""
    dirs = [direction(t.xy[SETTLED_STEP:]) for t in runs]
    st = np.array([straightness(t.xy[SETTLED_STEP:]) for t in runs])
    st_base = np.median([straightness(t.xy[SETTLED_STEP:]) for t in baseline])   # NaN (a baseline run diverged): unmet
    along = [c == "A" and angle_between(d, 135.0) < 20.0 for (c, _), d in zip(_classes(body, runs), dirs)]
    ok = np.array(along) & (st > st_base)
    return np.mean(ok), (f"rhythmic along 135 +- 20 deg in {sum(along)}/{len(runs)} ICs, and straighter than the "
                         f"body without the added fibres (median {st_base:.2f}) in {int(ok.sum())}/{len(runs)}; "
                         f"median straightness {_median(st):.2f}")


def recovery_time(trace, tc, t_event=OBSTACLE_S):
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


def recovers_from_obstacle(body, runs, baseline):
    """Fig. 12: the post is hit, then a new collision-free lasting rhythm follows."""
    rec = np.array([recovery_time(t, body.tc) for t in runs])
    touched = sum(np.asarray(t.contact[int(np.ceil(OBSTACLE_S / body.tc)):]).sum() > 0 for t in runs)
    ok = np.isfinite(rec) & (rec <= RECOVERY_S)
    med = f", median recovery {_median(rec[ok]):.1f} s" if ok.any() else ""
    return np.mean(ok), (f"obstacle hit in {touched}/{len(runs)} ICs; new collision-free lasting rhythm within "
                         f"{RECOVERY_S:.0f} s in {int(ok.sum())}/{len(runs)}{med}")


# --- The insect's predicates (section 3.2): locomotion, the legs' phases and roles ---

def _locomotion(body, batch):
    """locomotion's columns of a batched Trace (stack_traces of a claim's runs)."""
    return locomotion.analyse_locomotion(batch.xy, batch.u_out, body.tc, np.asarray(batch.diverged, bool))


def no_locomotion(body, runs, baseline):
    """Sec. 3.2.2 without feedback: no net locomotion, struggling around the same spot."""
    batch = stack_traces(runs)
    loc = _locomotion(body, batch)
    ok = (loc["speed"] < locomotion.MIN_SPEED) & ~np.isfinite(loc["locomotion_onset_s"])
    return np.mean(ok), (f"net speed < {locomotion.MIN_SPEED} m/s and no steady locomotion in "
                         f"{int(ok.sum())}/{len(runs)} ICs; median speed {np.median(loc['speed']):.3f} m/s; "
                         f"{_phase_text(runs, body.n_elements)}")


def final_speed_cv(xy, tc, onset):
    """s.d. / mean of the window speeds (locomotion.window_motion) of the windows that start at or
    after `onset` (s) of each run: (B,), NaN where the onset is NaN or no window starts after it."""
    speed, _, starts = locomotion.window_motion(np.asarray(xy, np.float64), tc)
    after = starts[None, :] * tc >= np.asarray(onset)[:, None] - 1e-9
    with np.errstate(invalid="ignore", divide="ignore"):
        s = np.where(after, speed, np.nan)
        n = after.sum(axis=1)
        mean = np.nansum(s, axis=1) / np.where(n > 0, n, np.nan)
        sd = np.sqrt(np.nansum((s - mean[:, None]) ** 2, axis=1) / np.where(n > 0, n, np.nan))
        return sd / mean


def steady_locomotion(body, runs, baseline):
    """Fig. 14, every clause of its sentence (CHAOTIC_START_S ... HIND_LEGS above)."""
    n = len(runs)
    batch = stack_traces(runs)
    bad = np.asarray(batch.diverged, bool)
    loc = _locomotion(body, batch)
    kick = legs.analyse_legs(batch.xy, batch.u_out, body.tc, legs.leg_azimuth(body), bad, yaw=batch.yaw)
    lock = kick["pattern_lock_s"]
    chaotic_start = ~bad & (~np.isfinite(lock) | (lock >= CHAOTIC_START_S - 1e-9))
    onset = loc["locomotion_onset_s"]
    duration = len(runs[0].xy) * body.tc
    final = np.isfinite(onset) & (duration - onset >= FINAL_STRETCH_S - 1e-9)
    cv = final_speed_cv(batch.xy, body.tc, np.where(final, onset, np.nan))
    constant = final & (cv <= CONSTANT_SPEED_CV)
    hind = np.isin(kick["n_hind_sync"], HIND_LEGS) & (kick["hind_share"] == 1)
    ok = chaotic_start & constant & hind
    locked = np.isfinite(lock) & ~bad
    walkers = (f"; walkers' median speed {np.median(loc['speed'][final]):.3f} m/s, median onset of the final stretch "
               f"{np.median(onset[final]):.1f} s" if final.any() else "")
    return np.mean(ok), (f"a chaotic start >= {CHAOTIC_START_S:.0f} s, then a final straight stretch >= "
                         f"{FINAL_STRETCH_S:.0f} s at constant speed, kicking with {HIND_LEGS[0]}-{HIND_LEGS[1]} hind "
                         f"legs in {int(ok.sum())}/{n} ICs (chaotic start {int(chaotic_start.sum())}, final stretch "
                         f"{int(final.sum())}, of them at constant speed {int(constant.sum())}, kicking group of "
                         f"{HIND_LEGS[0]}-{HIND_LEGS[1]} hind legs {int(hind.sum())}); pattern locked in "
                         f"{int(locked.sum())}/{n}, median at {np.median(lock[locked]) if locked.any() else float('nan'):.1f} s"
                         f"{walkers}; {_phase_text(runs, body.n_elements)}")


def _phase_text(runs, n_legs):
    """The phase groups of a claim's runs at their end (legs.phase_groups; diverged runs left
    out), for its measured text."""
    major = [legs.phase_groups(np.asarray(t.u_out))[0] for t in runs
             if not t.diverged and np.isfinite(np.asarray(t.u_out)[-2:]).all()]
    splits = {f"{m}:{n_legs - m}": int(c) for m, c in zip(*np.unique(np.array(major, int), return_counts=True))}
    return f"phase groups at the end (larger:smaller, runs) {splits}"


def legs_differentiate(body, runs, baseline):
    """Sec. 4.1: the legs of the symmetric robot settle into different roles: between 2 and
    MAX_ROLES groups of legs that move alike over the late window (1: all alike; near 12: no
    coordination)."""
    batch = stack_traces(runs)
    roles = legs.analyse_legs(batch.xy, batch.u_out, body.tc, legs.leg_azimuth(body),
                              np.asarray(batch.diverged, bool), yaw=batch.yaw)["n_leg_roles"]
    ok = (roles >= 2) & (roles <= MAX_ROLES)
    counts = {int(k): int(v) for k, v in zip(*np.unique(roles[np.isfinite(roles)], return_counts=True))}
    return np.mean(ok), (f"2-{MAX_ROLES} leg roles in {int(ok.sum())}/{len(runs)} ICs (ICs by number of roles: "
                         f"{counts})")


# --- The goal robot's predicates (section 3.2.3, Fig. 16) ---

def _goal_runs(body, runs):
    """(analyse_goal's columns, the step each run reached the goal or its length (B,), xy, yaw)."""
    batch = stack_traces(runs)
    xy = np.asarray(batch.xy, np.float64)
    yaw = np.zeros(xy.shape[:2]) if batch.yaw is None else np.asarray(batch.yaw, np.float64)
    g = locomotion.analyse_goal(body.goal, xy, body.tc)
    end = np.where(np.isfinite(g["goal_reached_s"]), np.round(np.nan_to_num(g["goal_reached_s"]) / body.tc),
                   xy.shape[1]).astype(int)
    return g, end, xy, yaw, np.asarray(batch.u_out, np.float64)


def reaches_goal(body, runs, baseline):
    """Fig. 16 (the extra two-legged row): within the goal's radius before the run ends."""
    g, *_ = _goal_runs(body, runs)
    ok = np.isfinite(g["goal_reached_s"])
    med = f", median time {np.median(g['goal_reached_s'][ok]):.0f} s" if ok.any() else ""
    duration = len(runs[0].xy) * body.tc
    return np.mean(ok), (f"within {body.goal.radius} m of the goal in {int(ok.sum())}/{len(runs)} ICs within "
                         f"{duration:.0f} s{med}; median final distance {np.median(g['goal_distance_end']):.2f} m "
                         f"(start 7.07 m), median path efficiency {_median(g['path_efficiency']):.2f}")


def reaches_goal_adjusting(body, runs, baseline):
    """Fig. 16, every clause: it reaches the goal; it "lost the direction temporarily" and kept
    "adjusting": at least one heading loss after it first found the goal direction, every loss
    recovered (legs.analyse_heading); "gallop-like locomotion" (legs.gallop_like over the 100
    steps before the goal); the free legs' elements still chaotic then (legs.chaos_persists on
    the legs not frozen over most of that window, model.goal.frozen_legs)."""
    from cmsweep.model.goal import frozen_legs
    n = len(runs)
    g, end, xy, yaw, u_out = _goal_runs(body, runs)
    reached = np.isfinite(g["goal_reached_s"])
    h = legs.analyse_heading(body.goal, xy, body.tc)
    adjusting = (h["n_heading_losses"] >= 1) & h["recovered"]
    gallop = legs.gallop_like(u_out, xy, body.tc, legs.leg_azimuth(body), yaw, end)
    frozen, _ = frozen_legs(body.goal, yaw, xy, np)
    chaotic = np.zeros(n, bool)
    for i in range(n):
        lo = max(0, end[i] - legs.LATE_STEPS)
        free = np.flatnonzero(frozen[i, lo:end[i]].mean(axis=0) < 0.5)
        chaotic[i] = len(free) > 0 and legs.chaos_persists(u_out[i:i + 1, :end[i]], legs=free)[0]
    ok = reached & adjusting & gallop & chaotic
    med = f", median time {np.median(g['goal_reached_s'][reached]):.0f} s" if reached.any() else ""
    return np.mean(ok), (f"reaches the goal, losing and recovering its heading, gallop-like, its free legs chaotic in "
                         f"{int(ok.sum())}/{n} ICs (reaches {int(reached.sum())}{med}; heading lost and recovered "
                         f"{int(adjusting.sum())}, median losses {_median(h['n_heading_losses']):.0f}, median "
                         f"largest heading error {_median(h['max_heading_error_deg']):.0f} deg; gallop-like "
                         f"{int(gallop.sum())}; free legs chaotic {int(chaotic.sum())})")


def misses_goal(body, runs, baseline):
    """Fig. 16's control: the goal robot without sensor feedback does not reach the goal."""
    g, *_ = _goal_runs(body, runs)
    ok = ~np.isfinite(g["goal_reached_s"])
    return np.mean(ok), (f"does not reach the goal in {int(ok.sum())}/{len(runs)} ICs; median final distance "
                         f"{np.median(g['goal_distance_end']):.2f} m (start 7.07 m)")


def goal_progress(body, runs, baseline):
    """Fig. 16's nearness: per IC the share of the way to the goal's rim at the closest approach
    (1: reached, 0: never nearer than the start), averaged over the ICs."""
    xy = np.stack([t.xy for t in runs])
    g = locomotion.analyse_goal(body.goal, xy, body.tc)
    start = np.hypot(xy[:, 0, 0] - body.goal.xy[0], xy[:, 0, 1] - body.goal.xy[1])
    way = (start - g["goal_distance_min"]) / np.maximum(start - body.goal.radius, 1e-9)
    return float(np.mean(np.clip(np.nan_to_num(way), 0.0, 1.0)))


# --- The claims: each run-level sentence of the paper with its setup and predicate ---

CLAIMS = (
    Claim("fig3", "Fig. 3", "no sensor feedback: chaotic motion, no element clusters", "fig3", no_feedback_chaos),
    Claim("fig4", "Fig. 4", "tension, Type-A: chaotic at first, then rhythmic with clustered elements",
          "fig4", chaos_then_rhythm),
    Claim("fig5", "Fig. 5", "length, Type-B: rhythmic from the beginning", "fig5", rhythm_from_start),
    Claim("fig6", "Fig. 6", "length, Type-A: rhythmic, then the direction of oscillation changes",
          "fig6", switches_direction),
    Claim("fig9_1.3", "Fig. 9", "askew fibres, a = 1.3: the joint stays leaning with a small oscillation",
          "fig9", functools.partial(motion_is, "leaning"), model="muscle_joint_askew", a=1.3),
    Claim("fig9_1.5", "Fig. 9", "askew fibres, a = 1.5: it alternates the direction of oscillation",
          "fig9", functools.partial(motion_is, "alternating"), model="muscle_joint_askew", a=1.5),
    Claim("fig9_1.6", "Fig. 9", "askew fibres, a = 1.6: aperiodic motion",
          "fig9", functools.partial(motion_is, "aperiodic"), model="muscle_joint_askew", a=1.6),
    Claim("fig9_1.75", "Fig. 9", "askew fibres, a = 1.75: orderly rotation",
          "fig9", functools.partial(motion_is, "rotation"), model="muscle_joint_askew", a=1.75),
    Claim("fig10", "Fig. 10", "disproportionate fibres: oscillation always along (-1, 1)-(1, -1), "
          "straighter than without them", "fig10", along_diagonal_straighter,
          model="muscle_joint_disproportionate", baseline_model="muscle_joint"),
    Claim("fig12", "Fig. 12", "obstacle at t = 3 s: collisions, then within about 3 s a new "
          "collision-free rhythmic motion", "fig12", recovers_from_obstacle, model="muscle_joint_obstacle",
          steps=80),
    Claim("insect_nofb", "Sec. 3.2.2", "insect, no sensor feedback (a = 1.47): no net locomotion, "
          "struggling around the same spot", "insect_nofb", no_locomotion, steps=353),
    Claim("insect_nofb_1.6", "Sec. 3.2.2", "insect, no sensor feedback, a = 1.6 (the paper gives no a): "
          "no net locomotion", "insect_nofb", no_locomotion, a=1.6, steps=353),
    Claim("insect_roles", "Sec. 4.1", "insect, Type-C feedback: the roles of the symmetric robot's legs "
          "differentiate", "fig14", legs_differentiate, steps=353),
    Claim("fig14", "Fig. 14", "insect, Type-C feedback: after an initial chaotic period of a few seconds, "
          "finally locomotion in a stable direction at a constant speed, kicking with 3 or 4 hind legs",
          "fig14", steady_locomotion, steps=353),
    # the paper gives no duration for Fig. 16; 1765 chaos steps = 300 s (7.07 m at the 0.02-0.06 m/s
    # the walkers reach needs 120-350 s)
    Claim("fig16", "Fig. 16", "goal-directed insect, four legs frozen as the paper's: reaches the goal (-5, -5) "
          "from (0, 0), losing its direction at times and adjusting, gallop-like, with chaos in the free legs",
          "fig16", reaches_goal_adjusting, steps=1765, nearness=goal_progress),
    Claim("fig16_nofb", "Fig. 16", "control: the same goal robot without sensor feedback does not reach the goal",
          "fig16", misses_goal, eps=0.0, steps=1765),
    Claim("fig16_2legs", "Fig. 16", "goal-directed insect with two legs frozen (not the paper's four): reaches "
          "the goal", "fig16", reaches_goal, model="insect_goal_2legs", steps=1765, nearness=goal_progress),
)

# The muscle joint's ten claims (section 3.1) and the insect's three (section 3.2, at the paper's
# a and with its four frozen legs): what the searches are judged on.
MUSCLE_CLAIMS = ("fig3", "fig4", "fig5", "fig6", "fig9_1.3", "fig9_1.5", "fig9_1.6", "fig9_1.75", "fig10", "fig12")
INSECT_CLAIMS = ("insect_nofb", "fig14", "fig16")


# Fig. 7 and section 4's claims about the (a, eps) maps, judged on a grid's cells (pipeline.cells),
# not on runs. "The two graphs show a similar structure": the Spearman correlation over cells of
# the upper map (P(lambda_max <= delta), the time-series measure) with the lower (the mean Table 2
# class score) is at least SIMILAR_RHO, a strong correlation by the usual convention. "Each behavior
# pattern of the system was persistent over a certain range of area in the parameter space": for
# every class that holds at least 5 % of the cells, at least REPRODUCED of its cells share their
# majority class with most of their grid neighbours (class_persists).
SIMILAR_RHO = 0.5


@dataclasses.dataclass(frozen=True)
class MapClaim:
    key: str
    figure: str
    text: str
    judge: Callable                     # cells -> (value, measured text, reproduced: bool)


def maps_similar(cells):
    from cmsweep.pipeline.cells import rank_correlation
    rho, rho_true = rank_correlation(cells, "p_ordered"), rank_correlation(cells, "p_true_ordered")
    return rho, (f"Spearman rho of P(lambda_max <= delta = {DELTA}) with the class score over {len(cells)} cells: {rho:.2f} "
                 f"(of the whole system's exponent: {rho_true:.2f}); similar when >= {SIMILAR_RHO}"), rho >= SIMILAR_RHO


def class_persists(cells):
    """For each class that is the majority of at least 5 % of the cells, the share of its cells
    whose (up to 4) existing neighbours on the a x eps grid mostly hold the same class; the claim
    holds when the least of these shares is at least REPRODUCED ("each behavior pattern")."""
    grid = cells.pivot_table(index="a", columns="eps1", values="majority_class", aggfunc="first")
    cls = grid.to_numpy(object)
    present = lambda c: isinstance(c, str)                       # noqa: E731 (a hole of the grid is NaN)
    agree = {}
    for i, j in np.ndindex(cls.shape):
        if not present(cls[i, j]):
            continue
        nb = [cls[p, q] for p, q in ((i - 1, j), (i + 1, j), (i, j - 1), (i, j + 1))
              if 0 <= p < cls.shape[0] and 0 <= q < cls.shape[1] and present(cls[p, q])]
        agree.setdefault(cls[i, j], []).append(sum(c == cls[i, j] for c in nb) * 2 > len(nb))
    n = sum(map(len, agree.values()))
    shares = {k: float(np.mean(v)) for k, v in sorted(agree.items()) if len(v) >= 0.05 * n}
    least = min(shares.values()) if shares else float("nan")
    text = ", ".join(f"{k} {v:.0%} of {len(agree[k])}" for k, v in shares.items())
    return least, (f"cells whose majority class most grid neighbours share, by class: {text} (classes of >= 5 % "
                   f"of the cells)"), len(shares) >= 2 and least >= REPRODUCED


MAP_CLAIMS = (
    MapClaim("fig7_similar", "Fig. 7", "the map of P(lambda_max <= 0) (here <= delta) and the map of orderliness "
             "show a similar structure", maps_similar),
    MapClaim("fig7_persistent", "Sec. 4", "each behaviour pattern persists over a range of the parameter space",
             class_persists),
)
