"""The insect without feedback at a below 1.544: each leg alternates between the two bands of the
logistic map's attractor in the phase its initial condition gave it, so the legs fall into two
phase groups, and an unequal split drives the disc like a vibration conveyor. Speed against the
split, per IC:

    python -m analysis.phase_split --claim insect_nofb --seeds 0:32 --out analysis/results/phase_split

For each run of the claim (its preset, a and steps; `mujoco` backend, MuJoCo C float64): the two
phase groups from the signs of the legs' last change of u_out (measures.legs.phase_split, the
rows' legs.phase_majority; legs.pattern_lock_s tells whether it ever changed), their sizes, the imbalance
|n_up - n_down|, whether the minority group is one contiguous arc of the rim, and the net speed
over the second half of the run (measures.locomotion). Writes OUT/phase_split.csv and
OUT/phase_split.md (speed by imbalance).
"""

import pathlib

import numpy as np
import pandas as pd

from analysis.script import parser, write_markdown
from cmsweep.cli.arguments import parse_seeds


def main():
    p = parser(__doc__, "0:32", "phase_split")
    p.add_argument("--claim", default="insect_nofb")
    args = p.parse_args()
    from cmsweep.experiments.claims import CLAIMS
    from cmsweep.experiments.evaluate import evaluate
    from cmsweep.measures import legs, locomotion
    from cmsweep.model.body import load_body
    from cmsweep.model.trace import stack_traces

    claim = next(c for c in CLAIMS if c.key == args.claim)
    seeds = parse_seeds(args.seeds)
    judged = evaluate([claim], [{}], seeds, "mujoco", keep_runs=True)[0][claim.key]
    e = claim.experiment()
    body = load_body(e.model)
    batch = stack_traces(judged.runs)
    u = np.asarray(batch.u_out, np.float64)
    loc = locomotion.analyse_locomotion(batch.xy, u, body.tc, np.asarray(batch.diverged, bool))
    lock = legs.pattern_lock(u, body.tc)
    rows = []
    for i, seed in enumerate(seeds):
        up, minority = legs.phase_split(u[i])
        rows.append({"seed": seed, "a": e.a, "n_up": int(up.sum()), "n_down": int((~up).sum()),
                     "imbalance": int(abs(up.sum() - (~up).sum())), "minority_contiguous": legs.one_arc(minority),
                     "pattern_lock_s": float(lock[i]), "speed": float(loc["speed"][i])})
    table = pd.DataFrame(rows)
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    table.to_csv(out / "phase_split.csv", index=False)
    lines = [f"# Speed against the legs' phase split: {claim.key}, a = {e.a} (`python -m analysis.phase_split "
             f"--claim {claim.key} --seeds {args.seeds}`, `mujoco` backend)", "",
             f"Pattern never changed (pattern_lock_s 0) in {int((table['pattern_lock_s'] == 0).sum())}/{len(table)} runs.", "",
             "| imbalance \\|n_up - n_down\\| | runs | minority one arc | median speed (m/s) | max speed (m/s) |",
             "|---|---|---|---|---|"]
    for k, g in table.groupby("imbalance"):
        lines.append(f"| {k} | {len(g)} | {int(g['minority_contiguous'].sum())} | {g['speed'].median():.3f} | "
                     f"{g['speed'].max():.3f} |")
    write_markdown(out, "phase_split.md", lines)


if __name__ == "__main__":
    main()
