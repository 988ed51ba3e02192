"""Figures in the style of the paper's Figs 3-5: the (x, y) trajectory of the global variable and
the cluster plot of the element outputs u_out against element index."""

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def instance_figure(setup, params, seed, backend, trace, png):
    """`cmsweep run`'s plot of its one instance: trajectory_and_clusters titled with the run."""
    title = (f"{setup.model}, Type-{setup.rule}, {setup.sensor}, a={params.a}, eps1={params.eps1}, "
             f"eps2={params.eps2}, seed={seed}, {backend}")
    trajectory_and_clusters(trace.xy, trace.u_out, title, png)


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


CLASS_COLOURS = {"A": "#1a9850", "B": "#fee08b", "C": "#d73027"}


def map_axes(sweep, axes=None):
    """The (x, y) columns of the maps: `axes` or the sweep's map_axes if given (any two of its
    cells' parameter columns; "eps" for eps1 = eps2), else a against eps (or eps1 / eps2, whichever
    varies), unless other axes vary: then the first two swept axes, a and eps first."""
    def column(k):
        return "eps1" if k == "eps" else k

    if axes or sweep.map_axes:
        return tuple(column(k) for k in (axes or sweep.map_axes))
    eps = "eps2" if "eps2" in sweep.varied() and "eps1" not in sweep.varied() else "eps1"
    varied = [column(k) for k in sweep.varied()]
    if set(varied) <= {"a", eps}:
        return "a", eps
    ordered = [k for k in ("a", eps) if k in varied] + [k for k in varied if k not in ("a", eps)]
    return tuple((ordered + [k for k in ("a", eps) if k not in ordered])[:2])


CLASSES = ("A", "B", "C")          # most ordered first: a tie goes to the more ordered class


def majority_classes(cells, xk, yk):
    """The majority class per (yk, xk) cell over its ICs, as cells.parquet's majority_class (a tie
    goes to the more ordered class); where other swept axes are folded into one map cell, over all
    their ICs together (the mean of the class fractions)."""
    frac = cells.groupby([yk, xk])[[f"frac_{c}" for c in CLASSES]].mean()
    winner = np.array(CLASSES)[np.argmax(frac.to_numpy(), axis=1)]
    return frac.assign(majority=winner)["majority"]


def fig7_maps(cells, sweep, path, axes=None):
    """Fig. 7, its two maps side by side as in the paper: left, the probability that the time
    series' exponent lambda_max <= delta per (a, eps), or per any two of the sweep's axes
    (map_axes; other axes varied are folded in); right, the orderliness class (the majority class
    over ICs, cells.parquet's majority_class: A green, B yellow, C red; a dot where most ICs end at
    rest) with the tangent-space probability of order printed in each cell when it was computed
    and the cells are few enough to print; else a third map of it beside them. Returns what was
    drawn: {"x": values, "y": values, "p": P grid, "class": majority class grid (letters)}."""
    from matplotlib.colors import ListedColormap

    from cmsweep.measures.order import DELTA

    xk, yk = map_axes(sweep, axes)
    grid = cells.groupby([yk, xk]).agg(p=("p_ordered", "mean"), pt=("p_true_ordered", "mean")).reset_index()
    xs, ys = np.sort(grid[xk].unique()), np.sort(grid[yk].unique())
    P = grid.pivot(index=yk, columns=xk, values="p").reindex(index=ys, columns=xs).to_numpy()
    PT = grid.pivot(index=yk, columns=xk, values="pt").reindex(index=ys, columns=xs).to_numpy()
    majority = majority_classes(cells, xk, yk).unstack(xk).reindex(index=ys, columns=xs)
    letters = majority.to_numpy(dtype=object)
    code = {c: 2 - i for i, c in enumerate(CLASSES)}                  # A 2, B 1, C 0 on the colour map
    cls = np.array([[code.get(v, np.nan) for v in row] for row in letters], float)

    def edges(v):
        if len(v) == 1:
            return np.array([v[0] - 0.025, v[0] + 0.025])
        mid = (v[1:] + v[:-1]) / 2
        return np.concatenate([[v[0] - (mid[0] - v[0])], mid, [v[-1] + (v[-1] - mid[-1])]])

    symbol = {"a": "a", "eps1": "ε" if "eps" in sweep.axes else "ε₁", "eps2": "ε₂"}
    xlabel, ylabel = (symbol.get(k, k) for k in (xk, yk))

    def frame(ax, title):
        ax.set(xlabel=xlabel, ylabel=ylabel, title=title)
        if len(xs) > 1:                       # the axes span the swept range, as the paper's
            ax.set_xlim(xs.min(), xs.max())
        if len(ys) > 1:
            ax.set_ylim(ys.min(), ys.max())

    # Beyond about 400 cells the numbers are unreadable: the tangent probability gets its own map.
    has_true = bool(np.isfinite(PT).any())
    numbers = has_true and len(xs) * len(ys) <= 400
    panels = 3 if has_true and not numbers else 2
    fig, axes = plt.subplots(1, panels, figsize=(5.4 * panels, 4.6))
    ax1, ax2 = axes[0], axes[1]
    m1 = ax1.pcolormesh(edges(xs), edges(ys), P, cmap="viridis", vmin=0, vmax=1)
    fig.colorbar(m1, ax=ax1, label=f"P(λ_max ≤ δ), δ = {DELTA:g}")
    frame(ax1, "Lyapunov exponent of the global variable\n(TISEAN-style, from the (x, y) time series)")
    cmap = ListedColormap([CLASS_COLOURS["C"], CLASS_COLOURS["B"], CLASS_COLOURS["A"]])
    ax2.pcolormesh(edges(xs), edges(ys), cls, cmap=cmap, vmin=-0.5, vmax=2.5)
    if numbers:            # in the visible half of the cells on the border (the axes end at the swept range)
        ex, ey = edges(xs), edges(ys)
        tx = np.clip(xs, (xs[0] + ex[1]) / 2, (xs[-1] + ex[-2]) / 2) if len(xs) > 1 else xs
        ty = np.clip(ys, (ys[0] + ey[1]) / 2, (ys[-1] + ey[-2]) / 2) if len(ys) > 1 else ys
        for i, yv in enumerate(ty):
            for j, xv in enumerate(tx):
                if np.isfinite(PT[i, j]):
                    ax2.text(xv, yv, f"{PT[i, j]:.1f}", ha="center", va="center", fontsize=6)
    handles = [plt.Rectangle((0, 0), 1, 1, color=CLASS_COLOURS[c]) for c in CLASSES]
    labels = list(CLASSES)
    if "p_still" in cells:      # class C by the rule, but a body at rest is a fixed point, not chaos
        still = cells.groupby([yk, xk])["p_still"].mean().reset_index()
        still = still[still["p_still"] >= 0.5]
        handles.append(ax2.scatter(still[xk], still[yk], s=2, c="k", marker="."))
        labels.append("at rest")
    ax2.legend(handles, labels, loc="upper right", fontsize=7, title="class", title_fontsize=7)
    frame(ax2, "orderliness of motion (majority class over ICs)" +
          (f"\nnumbers: P(tangent exponent ≤ δ)" if numbers else ""))
    if panels == 3:
        m3 = axes[2].pcolormesh(edges(xs), edges(ys), PT, cmap="viridis", vmin=0, vmax=1)
        fig.colorbar(m3, ax=axes[2], label=f"P(λ_true ≤ δ), δ = {DELTA:g}")
        frame(axes[2], "true exponent of the whole system\n(tangent space)")
    fig.suptitle(f"{sweep.name}: {sweep.setup.model}, Type-{sweep.setup.rule}, {sweep.setup.sensor}, "
                 f"{sweep.ics} ICs per cell", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return {"x": xs, "y": ys, "p": P, "class": letters}


def insect_paths_and_legs(runs, title, path, goal=None, n_paths=8):
    """Left: the body's path on the ground plane for the first n_paths ICs (start at the dot;
    the goal, if any, as a star). Right: leg-phase plot of IC 0, u_out of every leg (rows, in ring
    order) against time: legs that kick together show as equal stripes."""
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4.2))
    for k, t in enumerate(runs[:n_paths]):
        ax1.plot(t.xy[:, 0], t.xy[:, 1], lw=0.8, label=f"IC {k}")
        ax1.plot(t.xy[0, 0], t.xy[0, 1], "k.", ms=4)
    if goal is not None:
        ax1.plot(*goal.xy, "r*", ms=12)
        ax1.add_patch(plt.Circle(goal.xy, goal.radius, color="r", fill=False, lw=0.8))
    ax1.set(xlabel="x [m]", ylabel="y [m]", aspect="equal", title="body centre on the plane")
    ax1.legend(fontsize=6, loc="best")
    u = np.asarray(runs[0].u_out)
    im = ax2.imshow(u.T, aspect="auto", interpolation="nearest", cmap="coolwarm", origin="lower")
    ax2.set(xlabel="chaos step n", ylabel="leg (element) index", title="leg-phase plot, IC 0: u_out")
    fig.colorbar(im, ax=ax2, label="u_out")
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def bifurcation_figure(rows, samples, axis, path, title=""):
    """The figure chaos papers use: above, the leading multiplier |mu| of the rest state (line) and
    of the orbit each run settles near (crosses) against a swept axis, with |mu| = 1 where motion
    sets in; below, the orbit diagram: late x and y samples of each cell's run against the axis.
    rows: measures of reports.stability (the rest rows first, one per cell, then the orbits);
    samples: (cells, n, 2) late (x, y) of each cell's run (NaN: none)."""
    rest = [r for r in rows if r["kind"] == "rest"]
    xs = np.array([r[axis] for r in rest], float)
    order = np.argsort(xs, kind="stable")
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(7, 7), sharex=True)
    top.semilogy(xs[order], np.array([r["multiplier_abs"] for r in rest])[order], "k.-", lw=1, label="rest state")
    orbits = [r for r in rows if r["kind"] == "orbit" and r["converged"]]
    if orbits:        # an orbit's multiplier is per period (k steps): shown per chaos step, |mu|^(1/k)
        per_step = [max(r["multiplier_abs"], 1e-12) ** (1 / r["period"]) for r in orbits]
        top.semilogy([r[axis] for r in orbits], per_step, "x", color="C3",
                     label="orbit of the run, per chaos step |μ|^(1/k) (k labelled)")
        for r, m in zip(orbits, per_step):
            top.annotate(str(r["period"]), (r[axis], m), fontsize=6, color="C3", xytext=(3, 3), textcoords="offset points")
    top.axhline(1.0, color="0.4", lw=0.8, ls="--")
    top.set(ylabel="leading multiplier |μ|", title="rest state and runs' orbits: motion grows above |μ| = 1")
    top.legend(fontsize=7, loc="best")
    _orbit_diagram(bottom, np.array([r[axis] for r in rest], float), np.asarray(samples), axis)
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _orbit_diagram(ax, values, samples, axis):
    """Late x and y samples (runs, n, 2) of each run against its value of the swept axis: one
    artist per coordinate for all runs and a legend in a fixed corner (a full grid's 26,010 runs
    are 2.6 million points, which one artist per run and a legend placed by searching the
    points made minutes to draw)."""
    samples = np.asarray(samples, float)
    at = np.repeat(values, samples.shape[1])
    for c, (name, color) in enumerate((("x", "C0"), ("y", "C1"))):
        coord = samples[:, :, c].ravel()
        keep = np.isfinite(coord)
        ax.plot(at[keep], coord[keep], ".", ms=1.5, color=color, alpha=0.6, label=name, rasterized=True)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.0, 1.0), markerscale=2)
    label = {"a": "a", "eps1": "ε₁", "eps2": "ε₂"}.get(axis, axis)
    ax.set(xlabel=label, ylabel="late x, y of the runs [m]", title="orbit diagram")
    if len(np.unique(values)) > 1:          # the swept range, with room for the first and last runs
        pad = 0.02 * (np.max(values) - np.min(values))
        ax.set_xlim(np.min(values) - pad, np.max(values) + pad)


def orbit_diagram(values, samples, axis, path, title=""):
    """A grid's orbit diagram: the late (x, y) samples of every run against its value of `axis`
    (written by `grid` where a is swept; `stability --out` draws it below the multipliers)."""
    fig, ax = plt.subplots(figsize=(7, 4))
    _orbit_diagram(ax, np.asarray(values, float), np.asarray(samples), axis)
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)

