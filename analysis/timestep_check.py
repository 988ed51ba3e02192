"""The claims of one body family judged at other physics time steps: is a verdict the body's, or
the integrator's?

    python -m analysis.timestep_check --dt 0.01,0.005,0.0025 --seeds 0:32 --out analysis/results/timestep
    python -m analysis.timestep_check --family insect --dt 0.01,0.005 --out analysis/results/timestep_insect
    python -m analysis.timestep_check --family insect --dt 0.01 --option ls_iterations=50 ...

For each time step the family's MJCFs (muscle_joint*: all variants; insect*: the robot and the goal
robot) are copied with that `timestep` into a scratch folder of body descriptions, and each
candidate (the committed body; for the muscle joint also the best of the search at 0.01 s) is
judged on the family's claims there, MuJoCo C float64 (`mujoco`). Tc stays the description's, so
a chaos step is Tc / dt physics steps. `--option KEY=VALUE` also sets another attribute of the
MJCFs' <option> (the solver's line search, say), to tell the step from the solver; the results go
to dt{dt}_{KEY}{VALUE}. One JSON per (dt, candidate, claim), kept: the command resumes.
"""

import json
import pathlib
import tempfile

from analysis.script import parser
from cmsweep.cli.arguments import parse_seeds

CANDIDATE_FILES = {"best_dt0.01": "analysis/results/searches/muscle_joint_stable/best.json"}

def main():
    p = parser(__doc__, "0:32", "timestep")
    p.add_argument("--dt", default="0.01,0.005,0.0025")
    p.add_argument("--family", choices=("muscle_joint", "insect"), default="muscle_joint")
    p.add_argument("--candidate", action="append", default=[], metavar="NAME=PATH",
                   help="also judge the choices of a search's best.json under NAME (repeatable)")
    p.add_argument("--option", action="append", default=[], metavar="KEY=VALUE",
                   help="also set this attribute of the MJCFs' <option> (repeatable)")
    args = p.parse_args()
    options = [tuple(o.split("=", 1)) for o in args.option]
    suffix = "".join(f"_{k}{v}" for k, v in options)
    import cmsweep.model.body as body_module
    from cmsweep.experiments.claims import INSECT_CLAIMS, MUSCLE_CLAIMS
    from cmsweep.experiments.evaluate import evaluate
    from cmsweep.reports.reproduce import CLAIMS

    seeds = parse_seeds(args.seeds)
    out = pathlib.Path(args.out)
    candidates = {"committed": {}}
    if args.family == "muscle_joint":
        candidates |= {k: json.loads(pathlib.Path(v).read_text())["choices"] for k, v in CANDIDATE_FILES.items()}
    for item in args.candidate:
        name, _, path = item.partition("=")
        candidates[name] = json.loads(pathlib.Path(path).read_text())["choices"]
    keys = MUSCLE_CLAIMS if args.family == "muscle_joint" else INSECT_CLAIMS + ("insect_nofb_1.6", "fig16_2legs")
    claims = [c for c in CLAIMS if c.key in keys]
    for dt in args.dt.split(","):
        with tempfile.TemporaryDirectory() as tmp, body_module.descriptions_from(
                body_module.descriptions_at(pathlib.Path(tmp) / "mjcf", args.family, dt, options)):
            for name, cand in candidates.items():
                for c in claims:
                    f = out / f"dt{dt}{suffix}" / f"{name}_{c.key}.json"
                    if f.exists():
                        continue
                    j = evaluate([c], [cand], seeds, "mujoco")[0][c.key]
                    f.parent.mkdir(parents=True, exist_ok=True)
                    f.write_text(json.dumps({"dt": float(dt), "options": dict(options), "candidate": name, "claim": c.key, "share": j.share,
                                             "measured": j.measured, "diverged": j.diverged,
                                             "seeds": [seeds[0], seeds[-1] + 1]}, indent=1))
                    print(dt, name, c.key, f"{j.share:.2f}", j.measured, flush=True)

if __name__ == "__main__":
    main()
