"""How many Newton iterations and line-search evaluations the muscle joint's constraint solver needs.

    python -m analysis.solver_convergence --seeds 0:8 --out analysis/results/solver_convergence

The muscle-joint MJCFs cap the solver at 4 Newton iterations and 8 line-search steps, and under
vmap MJX runs every instance to the batch's slowest (the constraint solver is half of MJX's
kernel time on this body: docs/performance.md). Here each run of each muscle-joint claim (and of
its baseline body) is stepped on the `reference` backend, MuJoCo C float64, with the caps raised
to 100 and 50, and MuJoCo's own solver statistics are read after every physics step with an
active constraint row: the iterations it took to converge (solver_niter) and the most
line-search evaluations of one iteration (MjSolverStat.neval). Writes OUT/solver_convergence.csv
(per claim, body, seed, iterations and evaluations: the number of such steps) and
OUT/solver_convergence.md.
"""

import copy
import dataclasses
import pathlib

import numpy as np
import pandas as pd

from analysis.script import add_claims_option, claim_bodies, parser, write_markdown
from cmsweep.cli.arguments import parse_seeds

ITERATIONS, LS_ITERATIONS = 100, 50      # far above what the solver needs: it stops on its tolerance


def uncapped(body):
    """The body with its solver caps raised to ITERATIONS and LS_ITERATIONS."""
    m = copy.copy(body.mj_model)
    m.opt.iterations, m.opt.ls_iterations = ITERATIONS, LS_ITERATIONS
    return dataclasses.replace(body, mj_model=m)


def solver_counts():
    """on_substep hook and its record: per physics step with an active constraint row, the Newton
    iterations and the most line-search evaluations of one iteration."""
    counts = []

    def on_substep(data, k):
        if data.nefc:
            n = int(data.solver_niter[0])
            counts.append((n, max((int(data.solver[i].neval) for i in range(min(n, len(data.solver)))), default=0)))

    return on_substep, counts


def histogram_lines(table, column, caption):
    top = int(table[column].max())
    lines = [f"| claim | body | active steps | " + " | ".join(str(k) for k in range(top + 1)) + f" | past the MJCF's cap |",
             "|---|---|---|" + "---|" * (top + 2)]
    cap = {"iterations": 4, "evaluations": 8}[column]
    for (key, model), g in table.groupby(["claim", "body"], sort=False):
        h = np.bincount(g[column], minlength=top + 1)
        lines.append(f"| {key} | {model} | {len(g)} | " + " | ".join(str(v) for v in h) + f" | {(g[column] > cap).sum()} |")
    return [caption, ""] + lines + [""]


def main():
    p = parser(__doc__, "0:8", "solver_convergence")
    add_claims_option(p)
    args = p.parse_args()
    from cmsweep.engine.reference import run_reference

    seeds = parse_seeds(args.seeds)
    rows = []
    for key, role, sweep, body in claim_bodies(args.claims):
        setup, body = sweep.setup, uncapped(body)
        for seed, params in zip(seeds, sweep.instances(body.n_elements, seeds)[1]):
            hook, counts = solver_counts()
            run_reference(body, setup, [params], on_substep=hook)
            rows += [{"claim": key, "body": setup.model, "role": role, "seed": seed,
                      "iterations": n, "evaluations": e} for n, e in counts]
        g = [r for r in rows if r["claim"] == key and r["role"] == role]
        print(f"{key:10s} {setup.model:32s} {len(g)} active steps, at most {max((r['iterations'] for r in g), default=0)} "
              f"iterations and {max((r['evaluations'] for r in g), default=0)} evaluations", flush=True)
    table = pd.DataFrame(rows, columns=["claim", "body", "role", "seed", "iterations", "evaluations"])
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    counts = table.groupby(["claim", "body", "role", "seed", "iterations", "evaluations"], sort=False).size()
    counts.rename("steps").reset_index().to_csv(out / "solver_convergence.csv", index=False)
    lines = [f"# The constraint solver's needs (`python -m analysis.solver_convergence --seeds {args.seeds}`)", "",
             f"MuJoCo C float64, the solver capped at {ITERATIONS} Newton iterations and {LS_ITERATIONS} line-search "
             "steps; counted over the physics steps with an active constraint row (the MJCF caps at 4 and 8).", ""]
    if len(table):
        lines += histogram_lines(table, "iterations", "Newton iterations to converge (steps taking each count):")
        lines += histogram_lines(table, "evaluations", "The most line-search evaluations of one iteration (steps):")
    write_markdown(out, "solver_convergence.md", lines)


if __name__ == "__main__":
    main()
