"""Search of the insect robot's open physical choices with batched MuJoCo C (backend "mujoco").

Each candidate edits mjcf/insect.xml (or insect_goal.xml) through MjSpec: hip damping and
armature, leg mass and length, splay angle, the swing axis (radial, tangential, parallel,
oblique), the goal weight, the leg locks and which legs freeze. Every candidate runs the paper's
cases over many initial conditions at once (cmsweep.engine.simulate on the "mujoco" backend, all
cores; the first goal search, insect_search_goal.csv, ran on the float64 reference backend before
the batched engine ran the goal controller) and is scored by the shares the reproduction report
uses (cmsweep.measures.locomotion). Results go to a CSV, one row per candidate, so the search can
be read and re-ranked later.

    python -m analysis.insect_search --out analysis/results/searches/insect_search.csv [--ics 32]
    python -m analysis.insect_search --out analysis/results/searches/insect_search_refine.csv --refine
    python -m analysis.insect_search --out analysis/results/searches/insect_search_goal.csv --goal
    python -m analysis.insect_search --out analysis/results/searches/insect_search_goal_long.csv --goal-long
    python -m analysis.insect_search --out analysis/results/searches/insect_search_goal_splay.csv --goal-splay
    python -m analysis.insect_search --out analysis/results/searches/insect_search_goal_refine.csv --goal-refine --seed 32
    python -m analysis.insect_search --out analysis/results/searches/insect_search_scale.csv --scale
    python -m analysis.insect_search --out analysis/results/searches/insect_search_torque.csv --torque
    python -m analysis.insect_search --out analysis/results/searches/insect_search_swing.csv --swing
    python -m analysis.insect_search --out analysis/results/searches/insect_search_goal_parallel.csv --goal-parallel
    python -m analysis.insect_search --out analysis/results/searches/insect_search_goal_steer.csv --goal-steer
    python -m analysis.insect_search --out analysis/results/searches/insect_search_goal_steer_refine.csv --goal-steer-refine --seed 32
"""

import argparse
import dataclasses
import itertools
import math
import pathlib
import tempfile
import time

import mujoco
import numpy as np
import pandas as pd

from cmsweep.engine import simulate
from cmsweep.config.presets import PRESETS
from cmsweep.measures.table import analyse
from cmsweep.model.body import load_body
from cmsweep.model.params import Setup, make_params

TMP = pathlib.Path(tempfile.mkdtemp(prefix="insect_search_"))


def variant(model, damping=None, armature=None, leg_mass=None, leg_length=None, splay=None,
            axis=None, weight_mass=None, lock_kp=None, n_frozen=None, torso_mass=None, gear=None, freeze=None):
    """A Body like load_body(model) with the edited MJCF (written to a temporary file)."""
    base = load_body(model)
    spec = mujoco.MjSpec.from_file(base.mjcf_path)
    for j in spec.joints:
        if j.name.startswith("hip"):
            if damping is not None:
                j.damping = [damping, 0.0, 0.0]   # 3.17: polynomial damping coefficients
            if armature is not None:
                j.armature = armature
            if axis is not None:
                j.axis = _hip_axis(spec, j, axis)
    for g in spec.geoms:
        if g.name.startswith("leg"):
            if leg_mass is not None:
                g.mass = leg_mass
            if leg_length is not None or splay is not None:
                length = leg_length if leg_length is not None else math.hypot(g.fromto[3], g.fromto[5])
                sp = splay if splay is not None else math.atan2(g.fromto[3], -g.fromto[5])
                g.fromto = [0, 0, 0, length * math.sin(sp), 0, -length * math.cos(sp)]
                foot_depth = length * math.cos(sp)
        if g.name == "weight" and weight_mass is not None:
            g.mass = weight_mass
        if g.name == "torso" and torso_mass is not None:
            g.mass = torso_mass
    if leg_length is not None:           # start with the feet just touching the floor, as the MJCF does
        torso = spec.body("torso")
        torso.pos = [torso.pos[0], torso.pos[1], foot_depth + 0.0104]
    for a in spec.actuators:
        if a.name.startswith("tau") and gear is not None:      # torque = gear * m
            a.gear[0] = gear
        if a.name.startswith("lock") and lock_kp is not None:
            a.gainprm[1], a.gainprm[2] = -lock_kp, -0.02 * lock_kp
    model_c = spec.compile()
    path = TMP / f"v{id(spec)}.xml"
    path.write_text(spec.to_xml())
    goal = base.goal
    if n_frozen is not None:
        goal = dataclasses.replace(goal, n_frozen=n_frozen)
    if freeze is not None:
        goal = dataclasses.replace(goal, freeze=freeze)
    sensors = base.sensors
    if gear is not None:     # the motor's actuator length is gear * theta: keep s_raw = theta
        angle = base.sensors["angle"]
        sensors = dict(sensors, angle=dataclasses.replace(angle, scale=angle.scale * gear))
    return dataclasses.replace(base, mj_model=model_c, mjcf_path=str(path), goal=goal, sensors=sensors)


def _hip_axis(spec, joint, swing):
    """The hinge axis in the leg's frame (local x radial, local y along the rim): radial and
    tangential swing as in FEASIBILITY.md; parallel = every leg swings in the same global x-z
    plane (hinge along global y, as an insect's legs swing fore and aft); oblique = halfway
    between radial and tangential swing (the same turn in every leg's frame)."""
    if swing == "radial":
        return [0, 1, 0]
    if swing == "tangential":
        return [1, 0, 0]
    if swing == "oblique":
        return [math.sqrt(0.5), math.sqrt(0.5), 0]
    if swing == "parallel":
        leg = spec.body("leg" + joint.name[len("hip"):])
        azimuth = math.atan2(leg.pos[1], leg.pos[0])
        return [math.sin(azimuth), math.cos(azimuth), 0]     # global y in the leg's frame
    raise ValueError(f"unknown swing {swing!r}")


def run_case(body, preset, a, steps, ics, seed=0):
    e = PRESETS[preset]
    setup = Setup(body.name, e.rule, e.sensor, steps)
    plist = [make_params(a, e.eps1, e.eps2, e.gains, s, body.n_elements) for s in range(seed, seed + ics)]
    trace = simulate(body, setup, plist, "mujoco")
    return pd.DataFrame(analyse(trace, body.tc, body))


def summary(df, tag):
    steady = np.isfinite(df.locomotion_onset_s)
    out = {f"{tag}_steady": steady.mean(), f"{tag}_speed": df.speed.median(),
           f"{tag}_stability": df.heading_stability.median(),
           f"{tag}_onset": df.locomotion_onset_s[steady].median() if steady.any() else np.nan,
           f"{tag}_group": df.largest_leg_group.median()}
    if "goal_reached_s" in df:
        out |= {f"{tag}_reached": np.isfinite(df.goal_reached_s).mean(),
                f"{tag}_reached_120s": (df.goal_reached_s <= 120.0).mean(),
                f"{tag}_reached_s": df.goal_reached_s.median(),
                f"{tag}_dist_end": df.goal_distance_end.median(), f"{tag}_eff": df.path_efficiency.median()}
    return out


# The plain insect's cases: (tag, preset, a, chaos steps = 60 s)
CASES = [("fig14", "fig14", 1.47, 353), ("nofb", "insect_nofb", 1.47, 353), ("nofb16", "insect_nofb", 1.6, 353)]
LEG_KEYS = ("damping", "armature", "leg_mass", "splay", "axis")
GOAL_KEYS = ("freeze", "n_frozen", "weight_mass", "lock_kp", "a", "axis")


@dataclasses.dataclass(frozen=True)
class Search:
    help: str
    keys: tuple               # the variant() arguments (and 'a' for goal searches) the grid's values fill
    grid: tuple               # one list of values per key
    cases: tuple = ()         # plain-insect cases; empty = a goal search (Fig. 16 over 300 s)


# One entry per command-line flag (--name); the default search is "legs" (stage 1).
SEARCHES = {
    "legs": Search("stage 1: damping x armature x leg mass x splay x radial/tangential swing", LEG_KEYS,
                   ([0.005, 0.011, 0.025], [0.001, 0.0025, 0.006], [0.067, 0.15], [0.18, 0.35], ["radial", "tangential"]),
                   CASES),
    "refine": Search("a finer grid around the best radial-swing leg", LEG_KEYS,
                     ([0.008, 0.011, 0.015], [0.0015, 0.002, 0.0025, 0.003], [0.067], [0.1, 0.18], ["radial"]), CASES[:2]),
    "scale": Search("leg length and torso mass (the robot's scale and load) for Fig. 14 and no feedback",
                    ("leg_length", "torso_mass"), ([0.10, 0.15, 0.20], [0.25, 0.47, 1.0]), CASES),
    "torque": Search("the hip motors' gear (torque per unit command) for Fig. 14 and no feedback", ("gear",),
                     ([0.5, 1.0, 1.5, 2.0, 3.0],), CASES),
    "swing": Search("parallel and oblique swing axes (besides radial) x hip damping and armature", LEG_KEYS,
                    ([0.008, 0.011, 0.015], [0.0015, 0.0025], [0.067], [0.18], ["parallel", "oblique", "radial"]), CASES),
    "goal": Search("the goal-directed robot over 120 s: weight x lock stiffness x a", ("weight_mass", "lock_kp", "a"),
                   ([0.1, 0.25, 0.5], [1.0, 4.0], [1.47, 1.6])),
    "goal-long": Search("the goal robot over 300 s: weight, legs frozen, lock stiffness",
                        ("weight_mass", "n_frozen", "lock_kp", "a"), ([0.25, 0.5, 1.0], [2, 4, 6], [1.0, 4.0], [1.6])),
    "goal-splay": Search("leg splay (inward, vertical, outward) for the goal robot over 300 s, and its effect on "
                         "the Fig. 14 and no-feedback cases", ("splay", "weight_mass", "n_frozen", "lock_kp", "a"),
                         ([-0.18, 0.0, 0.18], [0.25, 0.5, 1.0], [2, 4], [4.0], [1.6])),
    "goal-refine": Search("the goal robot with 2 frozen legs: weight 0.75-1.5 kg, lock stiffness 4 / 8",
                          ("weight_mass", "n_frozen", "lock_kp", "a"), ([0.75, 1.0, 1.5], [2], [4.0, 8.0], [1.6])),
    "goal-parallel": Search("the goal robot with parallel-swing legs: weight x frozen legs x lock stiffness",
                            ("weight_mass", "n_frozen", "lock_kp", "a", "axis"),
                            ([0.5, 1.0, 1.5, 2.5], [2, 4], [8.0], [1.6], ["parallel"])),
    "goal-steer": Search("the goal robot with parallel-swing legs steered by freezing the legs on the goal's side "
                         "or the far side (a differential drive): rule x frozen legs x weight", GOAL_KEYS,
                         (["goal_side", "away_side"], [2, 4], [0.1, 1.5], [8.0], [1.6], ["parallel"])),
    "goal-steer-refine": Search("around the best steering: far-side legs frozen 3-6 x weight 0.05-0.3 kg", GOAL_KEYS,
                                (["away_side"], [3, 4, 5, 6], [0.05, 0.1, 0.3], [8.0], [1.6], ["parallel"])),
}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True)
    ap.add_argument("--ics", type=int, default=32)
    ap.add_argument("--seed", type=int, default=0, help="first IC seed (fresh seeds check a choice)")
    for name, search in SEARCHES.items():
        if name != "legs":
            ap.add_argument("--" + name, action="store_true", help=search.help)
    args = ap.parse_args()
    chosen = [n for n in SEARCHES if n != "legs" and getattr(args, n.replace("-", "_"))] or ["legs"]
    if len(chosen) > 1:
        ap.error("choose one search")
    name = chosen[0]
    search = SEARCHES[name]
    rows = []
    for values in itertools.product(*search.grid):
        choice = dict(zip(search.keys, values))
        t = time.time()
        row = dict(choice)
        if not search.cases:          # a goal search: Fig. 16 at the grid's a
            a = choice.pop("a")
            body = variant("insect_goal", **choice)
            row |= summary(run_case(body, "fig16", a, 706 if name == "goal" else 1765, args.ics, args.seed), "goal")
            if name == "goal-splay":           # the same legs on the plain insect
                legs = variant("insect", splay=choice["splay"])
                for tag, preset, a_case, steps in CASES:
                    row |= summary(run_case(legs, preset, a_case, steps, args.ics), tag)
        else:
            body = variant("insect", **choice)
            for tag, preset, a, steps in search.cases:
                row |= summary(run_case(body, preset, a, steps, args.ics), tag)
        row["seconds"] = time.time() - t
        rows.append(row)
        print({k: (round(v, 3) if isinstance(v, float) else v) for k, v in row.items()}, flush=True)
        pd.DataFrame(rows).to_csv(args.out, index=False)


if __name__ == "__main__":
    main()
