"""`python -m cmsweep itinerancy`: the rhythmic patterns of a spec's runs, across initial
conditions, and the switches between them (the paper relates Fig. 6's transitions to chaotic
itinerancy).

Per cell of the spec, every rhythmic stretch of every run (measures.order.patterns) is assigned to
a pattern type: the first type whose representative is the same pattern by Table 2's rule, or a
new type. A type is a node (its period, axis or sense of rotation, amplitude, how many stretches
and runs show it, their dwell times); a change from one stretch to the next within a run is an
edge (from, to, count; a return to the same type after disorder is an edge from a type to itself).
Writes DIR/patterns.csv (nodes), DIR/switches.csv (edges) and DIR/switch_graph.png.
"""

import pathlib

import numpy as np
import pandas as pd

from cmsweep.engine import simulate
from cmsweep.measures.order import run_patterns, same_pattern
from cmsweep.model.body import load_body


def pattern_graph(pattern_lists, tc):
    """pattern_lists: per run, its list of Pattern. Returns (nodes, edges) DataFrames."""
    types, members = [], []               # representative Pattern; (run, Pattern) of each type
    labels = []
    for run, pats in enumerate(pattern_lists):
        run_labels = []
        for p in pats:
            k = next((i for i, t in enumerate(types) if same_pattern(t, p)), None)
            if k is None:
                types.append(p)
                members.append([])
                k = len(types) - 1
            members[k].append((run, p))
            run_labels.append(k)
        labels.append(run_labels)
    nodes = pd.DataFrame([{
        "pattern": k, "period_steps": float(np.median([p.period for _, p in m])),
        "axis_deg": t.axis, "rotation": t.sense, "amplitude_m": float(np.median([p.amplitude for _, p in m])),
        "n_stretches": len(m), "n_runs": len({r for r, _ in m}),
        "mean_dwell_s": float(np.mean([p.steps for _, p in m]) * tc),
        "median_dwell_s": float(np.median([p.steps for _, p in m]) * tc),
        "dwell_s": " ".join(f"{p.steps * tc:.1f}" for _, p in m)} for k, (t, m) in enumerate(zip(types, members))],
        columns=["pattern", "period_steps", "axis_deg", "rotation", "amplitude_m", "n_stretches", "n_runs",
                 "mean_dwell_s", "median_dwell_s", "dwell_s"])
    counts = {}
    for run_labels in labels:
        for a, b in zip(run_labels, run_labels[1:]):
            counts[(a, b)] = counts.get((a, b), 0) + 1
    edges = pd.DataFrame([{"from": a, "to": b, "count": c} for (a, b), c in sorted(counts.items())],
                         columns=["from", "to", "count"])
    return nodes, edges


def run_itinerancy(sweep, backend, out):
    """Simulate every instance of the sweep and write the pattern graph of each cell to out.
    Returns (nodes, edges) with a `cell` column and the cells' parameters."""
    body = load_body(sweep.setup.model, sweep.setup.tc)
    rows, params = sweep.instances(body.n_elements)
    trace = simulate(body, sweep.setup, params, backend)
    pats = run_patterns(np.where(np.asarray(trace.diverged)[:, None, None], np.nan, trace.xy))
    frame = pd.DataFrame(rows)
    varied = sweep.varied() or ["a"]                # the cells' own parameters label them
    all_nodes, all_edges, heads = [], [], {}
    for cell, idx in frame.groupby("cell").groups.items():
        nodes, edges = pattern_graph([pats[i] for i in idx], body.tc)
        heads[cell] = ", ".join(f"{k} {frame.loc[idx[0], 'eps1' if k == 'eps' else k]:g}" for k in varied)
        for df in (nodes, edges):
            df.insert(0, "cell", cell)
            for j, key in enumerate(varied):
                df.insert(1 + j, key, frame.loc[idx[0], "eps1" if key == "eps" else key])
        nodes["n_ics"] = len(idx)
        all_nodes.append(nodes)
        all_edges.append(edges)
    nodes, edges = pd.concat(all_nodes, ignore_index=True), pd.concat(all_edges, ignore_index=True)
    out = pathlib.Path(out)
    out.mkdir(parents=True, exist_ok=True)
    nodes.to_csv(out / "patterns.csv", index=False)
    edges.to_csv(out / "switches.csv", index=False)
    plot_graphs(nodes, edges, heads, f"{sweep.name}: {body.name}, Type-{sweep.setup.rule}, {sweep.setup.sensor}, "
                                      f"{sweep.ics} ICs x {sweep.setup.n_steps} steps", out / "switch_graph.png")
    return nodes, edges


def plot_graphs(nodes, edges, heads, title, path):
    """One panel per cell (heads: cell -> its label): pattern types on a circle (area ~
    stretches), switches as arrows (width ~ count); below it the dwell times of each type."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cells = sorted(heads)
    fig, axes = plt.subplots(2, len(cells), figsize=(3.6 * len(cells), 7.0), squeeze=False)
    for j, cell in enumerate(cells):
        ax, hist = axes[0, j], axes[1, j]
        nd, ed = nodes[nodes["cell"] == cell], edges[edges["cell"] == cell]
        ax.set_title(f"{heads[cell]}\n{len(nd)} patterns, {int(ed['count'].sum()) if len(ed) else 0} switches", fontsize=9)
        ax.set_xlim(-1.5, 1.5), ax.set_ylim(-1.5, 1.5), ax.set_aspect("equal"), ax.axis("off")
        angle = 2 * np.pi * np.arange(len(nd)) / max(len(nd), 1)
        pos = {k: (np.cos(a), np.sin(a)) for k, a in zip(nd["pattern"], angle)}
        for _, e in ed.iterrows():
            (x0, y0), (x1, y1) = pos[e["from"]], pos[e["to"]]
            if e["from"] == e["to"]:
                ax.add_patch(plt.Circle((x0 * 1.2, y0 * 1.2), 0.18, fill=False, lw=0.6 + e["count"] ** 0.5))
            else:
                ax.annotate("", xy=(x1, y1), xytext=(x0, y0), arrowprops=dict(arrowstyle="->", lw=0.6 + e["count"] ** 0.5,
                                                                              shrinkA=12, shrinkB=12, connectionstyle="arc3,rad=0.15"))
        for _, n in nd.iterrows():
            x, y = pos[n["pattern"]]
            ax.scatter([x], [y], s=40 + 30 * n["n_stretches"], alpha=0.6)
            shape = f"{round(n['axis_deg']) % 180}°" if n["rotation"] == 0 else ("ccw" if n["rotation"] > 0 else "cw")
            ax.text(x, y, f"{n['pattern']}\nP {n['period_steps']:.1f}, {shape}", ha="center", va="center", fontsize=7)
        for _, n in nd.iterrows():           # the dwell times of each type, one column of dots
            dwell = [float(v) for v in str(n["dwell_s"]).split()]
            hist.scatter(np.full(len(dwell), n["pattern"]) + np.linspace(-0.15, 0.15, len(dwell)), dwell, s=10, alpha=0.7)
        hist.set_xlabel("pattern")
        hist.set_ylabel("dwell time (s)")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
