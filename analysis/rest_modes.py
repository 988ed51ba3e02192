"""Which motions can grow from rest, claim by claim, over a search space's whole volume: the rest
state's leading multiplier and mode under each claim's setup, for a quasi-random sample of the
space (or for a search's candidates, their shares beside), and which claims' conditions hold
together on one body.

    python -m analysis.rest_modes --space sweeps/search/muscle_joint.toml --samples 512 \
        [--out analysis/results/rest_modes/muscle_joint]
    python -m analysis.rest_modes --space sweeps/search/muscle_joint.toml \
        --candidates analysis/results/searches/muscle_joint_stop/candidates.parquet --out DIR
    ... --judge 5 [--seeds 1000:1008] [--backend mujoco]   (the claims judged on the 5 bodies
                                                            meeting the most conditions)

The sample is scrambled Sobol over the space's unit cube (continuous choices decoded as the
search decodes them, log ranges included; each categorical choice from one more coordinate),
with the committed model as row 0. Each row: `stability`'s rest-state Newton and Jacobian under
the claim's setup with the candidate's choices (experiments.stability.claim_rest_rows: central
differences in float64 on MuJoCo C). Resumable: DIR/rows.parquet grows by batches, a rerun skips
the candidates it holds.

What each claim needs of the rest state if its motion is to grow from rest (NEEDS): the mode the
paper's sentence describes, read as `stability` names modes (swing: a real multiplier below -1,
period doubling; rotation: a complex pair outside the unit circle; lean: a real multiplier above
+1). These conditions are sufficient for the motion to start from rest, not necessary for the
claim: an orbit beside a stable rest state can be reached from a run's random u (Fig. 12's
swing from a ~ 1.38, docs/reproduction.md). Writes DIR/summary.md (the modes per claim, each
claim's condition, the pairs of conditions met together, all the Type-B conditions together) and
DIR/modes.png (the mode of each claim whose condition some body misses, over the length sensor's zero and span scale).
"""

import argparse
import pathlib
import sys

import numpy as np
import pandas as pd

# condition name -> (the modes that meet it, how the paper's sentence reads as a rest-state mode)
CONDITIONS = {
    "moves": ({"swing", "rotation", "lean"}, "any unstable mode: the joint moves from rest"),
    "swing": ({"swing"}, "a swing (real multiplier < -1): an oscillation about upright"),
    "oscillates": ({"swing", "rotation"}, "a swing or a rotation: an oscillation whose direction can change"),
    "lean": ({"lean"}, "a lean (real multiplier > +1): the joint tips away from upright"),
    "rotation": ({"rotation"}, "a rotation (complex pair outside the unit circle)"),
}
NEEDS = {
    "fig3": "moves", "fig4": "moves", "fig10": "moves",      # Type-A: the logistic map's own slope
    "fig5": "moves",          # "rhythmic from the start": from a swing or a lean (the searched
                              # candidates reproduce it from either: docs/reproduction.md)
    "fig6": "moves",          # a rhythm whose direction changes
    "fig9_1.3": "lean",       # "remained leaning with a small oscillation"
    "fig9_1.5": "oscillates",  # "alternated the direction of oscillation"
    "fig9_1.6": "moves",      # "an aperiodic motion"
    "fig9_1.75": "rotation",  # "rotated orderly"
    "fig12": "moves",         # the joint must reach the post to collide with it
}
BATCH = 16


def sobol_candidates(space, n, seed):
    """The committed model ({}) and n scrambled-Sobol candidates of the space."""
    from scipy.stats import qmc
    cont, cat = space.continuous, space.categorical
    z = qmc.Sobol(len(cont) + len(cat), scramble=True, seed=seed).random(n)
    cands = [{}]
    for row in z:
        cand = dict(space.fixed) | {c.key: c.decode(v) for c, v in zip(cont, row)}
        for c, v in zip(cat, row[len(cont):]):
            cand[c.key] = c.values[min(int(v * len(c.values)), len(c.values) - 1)]
        cands.append(cand)
    return cands


def table_candidates(path, space):
    """A search's candidates.parquet as candidate dicts, and their shares per claim."""
    d = pd.read_parquet(path)
    keys = [c.key for c in space.choices]
    cands = [{k: (v.item() if hasattr(v, "item") else v) for k, v in r.items()} for r in d[keys].to_dict("records")]
    return cands, d.filter(like="share.").reset_index(drop=True)


def measure(claims, cands, idx):
    """One row per candidate (numbered as in idx) x claim."""
    from cmsweep.experiments.stability import claim_rest_rows
    out = []
    for claim in claims:
        for i, row in zip(idx, claim_rest_rows(claim, [cands[i] for i in idx])):
            if row is None:
                continue
            out.append({"candidate": i, "claim": claim.key, "mode": row["mode"],
                        "leading_kind": row["leading_kind"], "multiplier_abs": row["multiplier_abs"],
                        "multiplier_re": row["multiplier"][0], "multiplier_im": row["multiplier"][1],
                        "unstable_multipliers": row["unstable_multipliers"], "converged": row["converged"]})
    return out


def run(claims, cands, path):
    """Measure the candidates not yet in `path`, BATCH at a time, appending each batch."""
    done = pd.read_parquet(path) if path.exists() else pd.DataFrame(columns=["candidate"])
    have = set(done["candidate"])
    todo = [i for i in range(len(cands)) if i not in have]
    for lo in range(0, len(todo), BATCH):
        idx = todo[lo:lo + BATCH]
        rows = measure(claims, cands, idx)
        done = pd.concat([done, pd.DataFrame(rows)], ignore_index=True) if len(done) else pd.DataFrame(rows)
        tmp = path.with_suffix(".tmp")
        done.to_parquet(tmp, index=False)
        tmp.replace(path)                       # atomic: an interrupted batch is measured again
        print(f"rest_modes: {done['candidate'].nunique()} of {len(cands)} candidates", flush=True)
    return done


def meets(rows):
    """candidate x claim -> bool: the claim's condition holds at the rest state (False where its
    Newton did not converge: no fixed point, no mode)."""
    need = rows["claim"].map(lambda k: CONDITIONS[NEEDS[k]][0])
    rows = rows.assign(meets=[bool(c) and m in s for m, s, c in zip(rows["mode"], need, rows["converged"])])
    return rows.pivot(index="candidate", columns="claim", values="meets").astype(bool)


def summary(rows, cands, shares, claims, title):
    keys = [c.key for c in claims]
    table = meets(rows)[keys]
    n = len(table)
    first = " (row 0 the committed model)" if shares is None else ""
    lines = [f"# {title}", "", f"{n} bodies{first}, each claim's rest state by "
             "`stability`'s Newton and central-difference Jacobian (float64, MuJoCo C).", "",
             "| claim | needs | rest states meeting it | swing | rotation | lean | stable (none) | largest abs(mu) |",
             "|---|---|---|---|---|---|---|---|"]
    for k in keys:
        r = rows[(rows["claim"] == k) & rows["converged"].astype(bool)]
        counts = r["mode"].value_counts()
        lines.append(f"| {k} | {NEEDS[k]} | {int(table[k].sum())} | " +
                     " | ".join(str(int(counts.get(m, 0))) for m in ("swing", "rotation", "lean", "none")) +
                     f" | {r['multiplier_abs'].max():.2f} |")
    lost = rows[~rows["converged"].astype(bool)]
    lines += ["", f"Rest states whose Newton did not converge (left out of the modes, meeting no condition): "
              f"{len(lost)}" + (f" ({', '.join(f'{c} {n}' for c, n in lost['claim'].value_counts().items())})"
                                if len(lost) else "") + ".",
              "", "Conditions: " + "; ".join(f"**{k}**: {v[1]}" for k, v in CONDITIONS.items()) + ".", "",
              "Pairs: bodies whose rest states meet both claims' conditions (diagonal: each alone).", "",
              "| | " + " | ".join(keys) + " |", "|---" * (len(keys) + 1) + "|"]
    for a in keys:
        lines.append(f"| {a} | " + " | ".join(str(int((table[a] & table[b]).sum())) for b in keys) + " |")
    type_b = [k for k in keys if not table[k].all()]      # the claims whose condition some body misses
    every = table[type_b].all(axis=1)
    lines += ["", f"Met by every body: {', '.join(k for k in keys if k not in type_b) or 'none'}.",
              f"All of {', '.join(type_b)} at once: **{int(every.sum())} of {n}**."]
    best = table[type_b].sum(axis=1)
    lines.append(f"Most of them met by one body: {int(best.max())} of {len(type_b)} "
                 f"({int((best == best.max()).sum())} bodies).")
    if shares is not None:
        lines += ["", "The search's own verdicts beside (shares on its seeds): of the candidates reproducing a claim "
                  "(share >= 0.8), how many have a rest state meeting its condition.", "",
                  "| claim | reproduced | of them meeting the condition |", "|---|---|---|"]
        for k in keys:
            col = f"share.{k}"
            if col in shares:
                rep = shares.index[shares[col] >= 0.8]
                lines.append(f"| {k} | {len(rep)} | {int(table.reindex(rep)[k].fillna(False).sum())} |")
    return lines, type_b


def judge(rows, cands, claims, type_b, n, seeds, backend):
    """The claims' verdicts (experiments.evaluate, the search's judging) on the n bodies whose
    rest states meet the most of the conditions that some body misses (among equals, those
    meeting the rarest conditions: each met condition counts the share of bodies that miss it):
    whether meeting them gives the motion the claims describe. Markdown lines."""
    from cmsweep.experiments.evaluate import evaluate
    table = meets(rows)[type_b]
    met = table.sum(axis=1)
    rarity = (table * (1.0 - table.mean())).sum(axis=1) / (len(type_b) + 1)      # < 1: orders equals only
    ids = [int(i) for i in (met + rarity).sort_values(ascending=False, kind="stable").index[:n]]
    verdicts = evaluate(claims, [cands[i] for i in ids], seeds, backend)
    keys = [c.key for c in claims]
    lines = ["", f"## The {len(ids)} bodies meeting the most conditions, judged", "",
             f"Each claim's share of ICs (seeds {seeds[0]}..{seeds[-1]}, `{backend}`; `experiments.evaluate`, as a "
             "search judges), beside the number of conditions its rest states meet.", "",
             "| body | conditions met | " + " | ".join(keys) + " |", "|---" * (len(keys) + 2) + "|"]
    for i, v in zip(ids, verdicts):
        lines.append(f"| {i} | {int(met[i])} of {len(type_b)} | " + " | ".join(f"{v[k].share:.2f}" for k in keys) + " |")
    lines += ["", "What the runs show (each body's measured line per claim):", ""]
    for i, v in zip(ids, verdicts):
        lines.append(f"- body {i}: " + "; ".join(f"{k}: {v[k].measured}" for k in keys if k in type_b))
    return lines


def figure(rows, cands, claims, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    colours = {"swing": "tab:red", "rotation": "tab:purple", "lean": "tab:orange", "none": "lightgrey"}
    keys = [c.key for c in claims]
    zero = np.array([c.get("body.sensor.length.zero", np.nan) for c in cands])
    scale = np.array([c.get("body.sensor.length.scale", np.nan) for c in cands])
    cols = min(4, len(keys))
    rows_n = -(-len(keys) // cols)
    fig, axes = plt.subplots(rows_n, cols, figsize=(3.4 * cols, 3.1 * rows_n), sharex=True, sharey=True,
                             squeeze=False)
    axes = axes.ravel()
    for ax in axes[len(keys):]:
        ax.set_visible(False)
    for ax, k in zip(axes, keys):
        r = rows[rows["claim"] == k]
        for mode, colour in colours.items():
            sel = r["candidate"][r["mode"] == mode].to_numpy()
            ax.scatter(zero[sel], scale[sel], s=7, c=colour, label=mode)
        ax.set_title(f"{k} (needs {NEEDS[k]})", fontsize=9)
        ax.set_xlabel("sensor.length.zero")
        ax.set_ylabel("sensor.length.scale")
    axes[0].legend(fontsize=7, markerscale=2)
    fig.suptitle("the rest state's mode under each claim's setup", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--space", required=True, help="a search space TOML (its claims and choices)")
    p.add_argument("--samples", type=int, default=512, help="Sobol candidates (a power of two; default 512)")
    p.add_argument("--seed", type=int, default=0, help="the Sobol scramble's seed")
    p.add_argument("--candidates", help="a search's candidates.parquet instead of a Sobol sample")
    p.add_argument("--out", help="the folder written (default analysis/results/rest_modes/SPACE)")
    p.add_argument("--judge", type=int, default=0, metavar="N",
                   help="also judge the claims on the N bodies meeting the most conditions")
    p.add_argument("--seeds", default="1000:1008", help="--judge's initial conditions, lo:hi (default %(default)s)")
    p.add_argument("--backend", default="mujoco", help="--judge's backend (default %(default)s)")
    args = p.parse_args(argv)
    from cmsweep.errors import InputError
    from cmsweep.experiments.claims import CLAIMS
    from cmsweep.experiments.space import load_space
    try:
        space = load_space(args.space)
    except InputError as e:
        sys.exit(f"rest_modes: {e}")
    claims = [c for c in CLAIMS if c.key in space.claims and c.key in NEEDS]
    if args.candidates:
        cands, shares = table_candidates(args.candidates, space)
        title = f"Rest-state modes of the {len(cands)} candidates in {args.candidates}"
    else:
        cands, shares = sobol_candidates(space, args.samples, args.seed), None
        title = f"Rest-state modes over {args.space}: {args.samples} Sobol samples (seed {args.seed})"
    out = pathlib.Path(args.out or f"analysis/results/rest_modes/{pathlib.Path(args.space).stem}")
    out.mkdir(parents=True, exist_ok=True)
    rows = run(claims, cands, out / "rows.parquet")
    lines, type_b = summary(rows, cands, shares, claims, title)
    figure(rows, cands, [c for c in claims if c.key in type_b], out / "modes.png")
    if args.judge:
        lo, hi = (int(x) for x in args.seeds.split(":"))
        lines += judge(rows, cands, claims, type_b, args.judge, list(range(lo, hi)), args.backend)
    (out / "summary.md").write_text("\n".join(lines + ["", "![modes](modes.png)"]) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
