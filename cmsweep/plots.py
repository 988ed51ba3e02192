"""Figures in the style of the paper's Figs 3-5: the (x, y) trajectory of the global variable and
the cluster plot of the element outputs u_out against element index."""

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def trajectory_and_clusters(xy, u_out, title, path, skip=10):
    """Left: (x, y) for chaos steps >= skip. Right: u_out_i against i, one line per step n >= skip
    (the paper plots n = 10, 11, 12, ...): clusters show as elements sharing values."""
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(9, 4))
    ax1.plot(xy[skip:, 0], xy[skip:, 1], lw=0.6, color="k")
    lim = max(np.nanmax(np.abs(xy[skip:])) * 1.1, 1e-3) if np.isfinite(xy[skip:]).any() else 1.0
    ax1.set(xlim=(-lim, lim), ylim=(-lim, lim), xlabel="x [m]", ylabel="y [m]", aspect="equal",
            title="centre of mass of the upper link")
    idx = np.arange(u_out.shape[1])
    for row in u_out[skip:]:
        ax2.plot(idx, row, lw=0.3, color="k", alpha=0.4, marker=".", ms=2)
    ax2.set(xlabel="element index i", ylabel="u_out", title="cluster plot")
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
