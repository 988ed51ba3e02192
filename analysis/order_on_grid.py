"""How the Table 2 classes of a grid agree with the whole system's exponent, and examples of runs
whose class and exponent disagree.

    python -m analysis.order_on_grid DIR [--before OLD_INSTANCES] [--examples PNG]

DIR: a finished sweep (instances.parquet; traces.parquet for the examples). Prints, for DIR and
for --before (another instances table of the same grid, e.g. under an earlier rule): among moving
runs (not still, not diverged), the share of class C where the exponent is below -0.05 (exactly
periodic or at a fixed point), and the share of class A where it is above 0.1 (chaotic).
"""

import argparse
import pathlib

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from cmsweep.pipeline.traces import read as read_traces  # noqa: E402

ORDERED, CHAOTIC = -0.05, 0.1


def agreement(df):
    moving = ~df["still"].astype(bool) & ~df["diverged"].astype(bool)
    ordered = moving & (df["lyap_true"] < ORDERED)
    chaotic = moving & (df["lyap_true"] > CHAOTIC)
    return {"moving runs": int(moving.sum()),
            f"true exponent < {ORDERED}": int(ordered.sum()),
            "  of which class C": f"{np.mean(df.loc[ordered, 'order_class'] == 'C'):.1%}",
            f"true exponent > {CHAOTIC}": int(chaotic.sum()),
            "  of which class A": f"{np.mean(df.loc[chaotic, 'order_class'] == 'A'):.1%}",
            "  of which class B": f"{np.mean(df.loc[chaotic, 'order_class'] == 'B'):.1%}",
            "classes A / B / C (all runs)": " / ".join(f"{np.mean(df['order_class'] == c):.1%}" for c in "ABC")}


def examples(run_dir, df, path, n=4, seed=0):
    """Trajectories of chaotic runs (true exponent > CHAOTIC) that the rule calls A."""
    traces = read_traces(run_dir / "traces.parquet")
    pick = df.index[(df["lyap_true"] > CHAOTIC) & (df["order_class"] == "A") & ~df["still"]]
    rng = np.random.default_rng(seed)
    pick = rng.choice(pick, size=min(n, len(pick)), replace=False) if len(pick) else []
    fig, axes = plt.subplots(2, max(len(pick), 1), figsize=(3.6 * max(len(pick), 1), 6.4), squeeze=False)
    for j, i in enumerate(pick):
        xy, row = traces["xy"][i], df.loc[i]
        axes[0, j].plot(xy[150:, 0], xy[150:, 1], lw=0.6)
        axes[0, j].set_title(f"a {row['a']:g}, eps {row['eps1']:g}, IC {row['ic']}\ntrue exponent {row['lyap_true']:+.2f}, "
                             f"period {row['period_steps']:.1f}", fontsize=8)
        axes[0, j].set_aspect("equal")
        axes[1, j].plot(np.arange(150, len(xy)), xy[150:, 0], lw=0.6, label="x")
        axes[1, j].plot(np.arange(150, len(xy)), xy[150:, 1], lw=0.6, label="y")
        axes[1, j].set_xlabel("chaos step")
    axes[1, 0].legend(fontsize=7)
    fig.suptitle("class A by the rule, chaotic by the whole system's exponent: steps 150-309", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    return list(pick)


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("run_dir")
    p.add_argument("--before", help="another instances table of the same grid")
    p.add_argument("--examples", help="PNG of chaotic runs called A")
    args = p.parse_args()
    run = pathlib.Path(args.run_dir)
    df = pd.read_parquet(run / "instances.parquet")
    tables = {"after": agreement(df)}
    if args.before:
        tables = {"before": agreement(pd.read_parquet(args.before))} | tables
    print(pd.DataFrame(tables).to_string())
    if args.examples:
        print("examples (instance index):", examples(run, df, args.examples))


if __name__ == "__main__":
    main()
