"""Draw the insect's (a, eps) maps (like Fig. 7) from a sweep's cells.parquet: mean speed and
mean heading stability per cell, and the share of ICs in steady locomotion.

    python -m cmsweep grid --spec sweeps/insect_map.toml --out runs/insect_map
    python -m analysis.insect_map runs/insect_map/cells.parquet --out analysis/results/figures/insect_map_cpu.png
"""

import argparse

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402


def draw(cells, title, out):
    a = np.sort(cells.a.unique())
    e = np.sort(cells.eps1.unique())
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.8), constrained_layout=True)
    for ax, (col, label) in zip(axes, [("mean_speed", "mean speed, 2nd half (m/s)"),
                                        ("mean_heading_stability", "heading stability"),
                                        ("p_steady", "share in steady locomotion")]):
        grid = cells.pivot_table(index="eps1", columns="a", values=col).reindex(index=e, columns=a)
        im = ax.imshow(grid.to_numpy(), origin="lower", aspect="auto",
                       extent=[a[0], a[-1], e[0], e[-1]], cmap="viridis")
        ax.set_xlabel("a")
        ax.set_ylabel("eps1 = eps2")
        ax.set_title(label)
        fig.colorbar(im, ax=ax)
    fig.suptitle(title)
    fig.savefig(out, dpi=110)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("cells")
    ap.add_argument("--out", required=True)
    ap.add_argument("--title", default="insect robot, Type-C (Fig. 14 gains)")
    args = ap.parse_args()
    draw(pd.read_parquet(args.cells), args.title, args.out)


if __name__ == "__main__":
    main()
