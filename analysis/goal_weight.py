"""Fig. 16 against the goal robot's weight: does a weight lighter than the robot reach the goal?

    python -m analysis.goal_weight --masses 0.25,0.5,1.0,1.28,1.5 --seeds 0:8 --out analysis/results/goal_weight

Each mass of the weight (body field goal.weight_mass; the committed robot's is 1.5 kg, the robot
itself 1.28 kg) judged on Fig. 16's claim (every clause) and on its no-feedback control, `mujoco`
backend (MuJoCo C float64). Writes OUT/goal_weight.md, a line per mass.
"""


from analysis.script import parser, write_markdown
from cmsweep.cli.arguments import parse_seeds


def main():
    p = parser(__doc__, "0:8", "goal_weight")
    p.add_argument("--masses", default="0.25,0.5,1.0,1.28,1.5")
    args = p.parse_args()
    from cmsweep.experiments.claims import CLAIMS
    from cmsweep.experiments.evaluate import evaluate

    claims = [c for c in CLAIMS if c.key in ("fig16", "fig16_nofb")]
    masses = [float(m) for m in args.masses.split(",")]
    judged = evaluate(claims, [{"body.goal.weight_mass": m} for m in masses], parse_seeds(args.seeds), "mujoco")
    lines = [f"# Fig. 16 against the weight's mass (`python -m analysis.goal_weight --masses {args.masses} "
             f"--seeds {args.seeds}`, `mujoco`)", "", "| weight (kg) | fig16, every clause | fig16_nofb (misses the goal) |",
             "|---|---|---|"]
    for m, r in zip(masses, judged):
        lines.append(f"| {m} | {r['fig16'].measured} | {r['fig16_nofb'].measured} |")
    write_markdown(args.out, "goal_weight.md", lines)


if __name__ == "__main__":
    main()
