"""The muscle joint's bend at every physics step of every claim's runs: does the 0.5 rad cone hold?

    python -m analysis.bend_peak --seeds 0:32 --out analysis/results/joint_limit

`max_bend_rad` (measures.motion.max_bend) reads the bend from the global variable once per chaos
step; the link can swing past that sample within a chaos period. Here each run of each
muscle-joint claim (and of its baseline body) is stepped on the `reference` backend, MuJoCo C
float64, and the angle between the upper link's axis and the base link's axis is taken after
every physics step. Writes OUT/bend_peak.csv (one row per claim, body and seed) and
OUT/bend_peak.md (per claim and body: the largest and median peak, and how many runs pass
0.5 rad by more than 5 %).
"""

import pathlib

import numpy as np
import pandas as pd

from analysis.script import add_claims_option, claim_bodies, parser, write_markdown
from cmsweep.cli.arguments import parse_seeds

LIMIT_RAD, TOLERANCE = 0.5, 0.05

def link_bend(body):
    """on_substep hook and its record: the largest angle between the global body's z axis and its
    parent's over the steps it sees."""
    child, parent = body.global_body_id, body.mj_model.body_parentid[body.global_body_id]
    peak = [0.0]

    def on_substep(data, k):
        zc, zp = data.xmat[child].reshape(3, 3)[:, 2], data.xmat[parent].reshape(3, 3)[:, 2]
        peak[0] = max(peak[0], float(np.arccos(np.clip(zc @ zp, -1.0, 1.0))))

    return on_substep, peak

def main():
    p = parser(__doc__, "0:32", "joint_limit")
    add_claims_option(p)
    args = p.parse_args()
    from cmsweep.engine.reference import run_reference

    seeds = parse_seeds(args.seeds)
    rows = []
    for key, role, sweep, body in claim_bodies(args.claims):
        setup = sweep.setup
        for seed, params in zip(seeds, sweep.instances(body.n_elements, seeds)[1]):
            hook, peak = link_bend(body)
            run_reference(body, setup, [params], on_substep=hook)
            rows.append({"claim": key, "body": setup.model, "role": role, "seed": seed, "peak_bend_rad": peak[0]})
        last = [r["peak_bend_rad"] for r in rows if r["claim"] == key and r["role"] == role]
        print(f"{key:10s} {setup.model:32s} max {max(last):.3f} rad", flush=True)
    table = pd.DataFrame(rows)
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    table.to_csv(out / "bend_peak.csv", index=False)
    over = LIMIT_RAD * (1 + TOLERANCE)
    lines = [f"# Peak bend per physics step (`python -m analysis.bend_peak --seeds {args.seeds}`)", "",
             f"The angle between the upper and the base link's axes after every physics step, MuJoCo C float64; "
             f"a run fails the cone when it passes {over:.3f} rad (0.5 rad + 5 %).", "",
             "| claim | body | runs | largest peak (rad) | median peak (rad) | runs past 0.525 |",
             "|---|---|---|---|---|---|"]
    for (key, model), g in table.groupby(["claim", "body"], sort=False):
        pk = g["peak_bend_rad"]
        lines.append(f"| {key} | {model} | {len(g)} | {pk.max():.3f} | {pk.median():.3f} | {(pk > over).sum()} |")
    write_markdown(out, "bend_peak.md", lines)

if __name__ == "__main__":
    main()
