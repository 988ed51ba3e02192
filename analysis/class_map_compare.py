"""Two class maps of one (a, eps) grid side by side, e.g. under two orderliness rules, with the map
of P(true exponent <= delta) that both should follow.

    python -m analysis.class_map_compare BEFORE AFTER --labels "40-step autocorrelation" "recurrence" --out PNG

BEFORE and AFTER: cells tables (cells.parquet, or a cells.csv) of the same grid.
"""

import argparse
import pathlib

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from matplotlib.colors import ListedColormap  # noqa: E402

from cmsweep.pipeline.cells import rank_correlation  # noqa: E402
from cmsweep.reports.plots import CLASS_COLOURS  # noqa: E402


def read_cells(path):
    path = pathlib.Path(path)
    return pd.read_parquet(path) if path.suffix == ".parquet" else pd.read_csv(path)


def _grid(cells, column):
    g = cells.groupby(["eps1", "a"])[column].mean().reset_index()
    xs, ys = np.sort(g["a"].unique()), np.sort(g["eps1"].unique())
    return xs, ys, g.pivot(index="eps1", columns="a", values=column).reindex(index=ys, columns=xs).to_numpy()


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("before")
    p.add_argument("after")
    p.add_argument("--labels", nargs=2, default=("before", "after"))
    p.add_argument("--out", required=True)
    args = p.parse_args()
    tables = [read_cells(args.before), read_cells(args.after)]
    cmap = ListedColormap([CLASS_COLOURS["C"], CLASS_COLOURS["B"], CLASS_COLOURS["A"]])
    fig, axes = plt.subplots(1, 3, figsize=(16, 4.6))
    for ax, cells, label in zip(axes, tables, args.labels):
        xs, ys, score = _grid(cells, "class_score")
        cls = np.where(score >= 1.5, 2, np.where(score >= 0.5, 1, 0))
        ax.pcolormesh(xs, ys, cls, cmap=cmap, vmin=-0.5, vmax=2.5, shading="nearest")
        shares = " / ".join(f"{cells[f'frac_{c}'].mean():.0%}" for c in "ABC")
        ax.set_title(f"{label}: majority class (A green, B yellow, C red)\n"
               f"runs A / B / C {shares}; rank corr. with P(true <= delta) "
               f"{rank_correlation(cells, 'p_true_ordered'):.2f}", fontsize=9)
        ax.set(xlabel="a", ylabel="eps")
    xs, ys, pt = _grid(tables[1], "p_true_ordered")
    m = axes[2].pcolormesh(xs, ys, pt, cmap="viridis", vmin=0, vmax=1, shading="nearest")
    fig.colorbar(m, ax=axes[2], label="P(true exponent <= delta)")
    axes[2].set_title("the whole system's exponent (tangent space)", fontsize=9)
    axes[2].set(xlabel="a", ylabel="eps")
    fig.tight_layout()
    fig.savefig(args.out, dpi=100)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
