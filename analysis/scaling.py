"""Scaling plot from a bench table (`python -m cmsweep bench --out FILE` writes FILE.csv):
instance-steps/s against batch size per workload and backend (left), and against the number of
elements, 12 / 24 / 48 fibres, at the largest batch measured for each (right).

    python -m analysis.scaling FILE.csv OUT.png [--title "2-core CPU"]
"""

import argparse
import re

import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pandas as pd  # noqa: E402


def elements(workload):
    m = re.search(r"N=(\d+)", workload)
    return int(m.group(1)) if m else 12


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("csv")
    ap.add_argument("png")
    ap.add_argument("--title", default="")
    args = ap.parse_args()
    df = pd.read_csv(args.csv)
    df = df[df.unit == "instance-steps/s"].copy()
    df["elements"] = df.workload.map(elements)
    fig, (left, right) = plt.subplots(1, 2, figsize=(10, 4))
    for (workload, backend), g in df[df.elements == 12].groupby(["workload", "backend"]):
        g = g.sort_values("batch")
        left.plot(g.batch, g.rate, "o-", label=f"{workload}, {backend}")
    left.set(xscale="log", yscale="log", xlabel="batch (instances)", ylabel="instance-steps / s",
             title="throughput against batch size")
    left.legend(fontsize=7)
    muscle = df[df.workload.str.startswith("rollout") & ~df.workload.str.contains(r"\+tan")]
    for backend, g in muscle.groupby("backend"):
        g = g.loc[g.groupby("elements").batch.idxmax()].sort_values("elements")
        right.plot(g.elements, g.rate, "o-", label=f"{backend} (batch {int(g.batch.max())})")
    right.set(xlabel="elements (fibres)", ylabel="instance-steps / s", xticks=[12, 24, 48], yscale="log",
              title="cost against the number of elements")
    right.legend(fontsize=7)
    fig.suptitle(args.title)
    fig.tight_layout()
    fig.savefig(args.png, dpi=110)


if __name__ == "__main__":
    main()
