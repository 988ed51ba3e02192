"""What a search found, from its candidates table alone: DIR/best.json (the best candidate's
free choices, which `reproduce --choices` takes), DIR/fig7_best.toml (for a muscle-joint search:
its body quantities and reading as a sweep spec of the Fig. 7 grid, for `grid --spec`), DIR/summary.md (the volume
searched and the best trade-off per claim) and DIR/tradeoffs.png (which claims exclude each other).
"""

import json
import pathlib

import numpy as np
import pandas as pd

from cmsweep.experiments.claims import CLAIMS, REPRODUCED
from cmsweep.config.presets import PRESETS
from cmsweep.experiments.search import best_candidates, best_row
from cmsweep.experiments.space import check_choices
from cmsweep.model.body import body_family
from cmsweep.pipeline.output import write_atomic, write_json


def share_columns(table):
    return [c for c in table.columns if c.startswith("share.")]


def exclusion_matrix(table):
    """M[i, j] = the best share of claim j among candidates that reproduce claim i (NaN where no
    candidate reproduces i); the diagonal is the best share of each claim. A low M[i, j] beside a
    high best share of j says that i and j exclude each other in the space searched."""
    cols = share_columns(table)
    shares = table[cols].to_numpy(float)
    m = np.full((len(cols), len(cols)), np.nan)
    for i in range(len(cols)):
        ok = shares[:, i] >= REPRODUCED
        if ok.any():
            m[i] = shares[ok].max(axis=0)
    m[np.diag_indices(len(cols))] = shares.max(axis=0)
    return pd.DataFrame(m, index=[c[6:] for c in cols], columns=[c[6:] for c in cols])


def tradeoff_figure(table, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    m = exclusion_matrix(table)
    fig, ax = plt.subplots(figsize=(1.0 + 0.55 * len(m), 0.8 + 0.5 * len(m)))
    im = ax.imshow(m.to_numpy(), vmin=0, vmax=1, cmap="viridis")
    ax.set_xticks(range(len(m)), m.columns, rotation=60, ha="right")
    ax.set_yticks(range(len(m)), m.index)
    for (i, j), v in np.ndenumerate(m.to_numpy()):
        if np.isfinite(v):
            ax.text(j, i, f"{v:.2f}", ha="center", va="center", fontsize=7, color="w" if v < 0.5 else "k")
    ax.set_xlabel("best share of this claim ...")
    ax.set_ylabel("... among candidates reproducing this claim\n(diagonal: best share at all)")
    ax.set_title(f"{len(table)} candidates: which claims exclude each other")
    fig.colorbar(im, ax=ax, shrink=0.7)
    fig.tight_layout()
    write_atomic(path, lambda tmp: fig.savefig(tmp, dpi=110, format="png"))
    plt.close(fig)


def _volume(space, table, config):
    lines = ["| choice | searched |", "|---|---|"]
    for c in space.choices:
        lines.append(f"| `{c.key}` | {', '.join(map(str, c.values)) if c.categorical else f'{c.low:g} .. {c.high:g}' + (' (log)' if c.log else '')} |")
    for key, value in space.fixed:
        lines.append(f"| `{key}` | fixed at {value:.4g} |" if isinstance(value, float) else f"| `{key}` | fixed: {value} |")
    seeds = config["seeds"]
    diverging = (f" {int((table['diverged'] > 0).sum())} of them had runs that diverged (never the best: "
                 f"the objective pays {len(share_columns(table))} per unit share of diverged runs)."
                 if "diverged" in table else "")
    return [f"{len(table)} candidates in {table['generation'].nunique()} generations of {config['population']} "
            f"(CatCMA), each judged on {len(seeds)} ICs (seeds {seeds[0]}..{seeds[-1]}) on backend "
            f"`{config['backend']}`, over {len(space.choices)} free choices.{diverging}", "", *lines]


def write_summary(out, space, table, config):
    """best.json, tradeoffs.png and summary.md of the search in DIR `out`."""
    out = pathlib.Path(out)
    cols = share_columns(table)
    best, row = best_candidates(table, space)[0], best_row(table)          # one candidate, both ways
    write_json(out / "best.json", {"choices": best, "candidate": int(row["candidate"]),
                                   "shares": {c[6:]: float(row[c]) for c in cols},
                                   "score": float(row["score"]), "seeds": config["seeds"]}, indent=1)
    tradeoff_figure(table, out / "tradeoffs.png")
    fig7_body = PRESETS["fig7"].model          # the best candidate as a Fig. 7 grid, where it is that body's
    if all(body_family(c.experiment().model) == fig7_body for c in CLAIMS if c.key in config["claims"]):
        write_atomic(out / "fig7_best.toml", lambda tmp: pathlib.Path(tmp).write_text(best_spec(best, out)))
    per_claim = ["| claim | best share | candidates reproducing it | best share with the overall best |",
                 "|---|---|---|---|"]
    for c in cols:
        per_claim.append(f"| {c[6:]} | {table[c].max():.2f} | {int((table[c] >= REPRODUCED).sum())} | {row[c]:.2f} |")
    text = ["# Search", "", *_volume(space, table, config), "",
            f"Best candidate (score {row['score']:.2f} of {len(cols)}; claims at >= {REPRODUCED:.0%} of the "
            f"search's ICs: {int(row['n_reproduced'])} of {len(cols)}): " + ", ".join(f"`{k} = {v:.4g}`" if isinstance(v, float)
                                                             else f"`{k} = {v}`" for k, v in best.items()), "",
            "These shares are on the search's own seeds; the verdict is `reproduce --choices best.json` on "
            "held-out seeds.", "", *per_claim, "", "![trade-offs](tradeoffs.png)", ""]
    write_atomic(out / "summary.md", lambda tmp: pathlib.Path(tmp).write_text("\n".join(text)))
    return best


def best_spec(choices, out):
    """A sweep spec of the Fig. 7 grid with a candidate's body quantities and reading (the claim
    settings, CLAIM.rule and so on, concern single claims and are left out; so is tc, which the
    Fig. 7 caption fixes at 0.21 s)."""
    lines = [f"# The best candidate of the search in {out}: its body quantities and reading on Fig. 7's grid.",
             "#   python -m cmsweep grid --spec THIS_FILE --out DIR", 'name = "fig7_best"', 'preset = "fig7"']
    if "reading" in choices:
        lines.append(f'reading = "{choices["reading"]}"')
    body = {k[len("body."):]: v for k, v in choices.items() if k.startswith("body.")}
    if body:
        lines += ["", "[body]"] + [f'"{k}" = {float(v)!r}' for k, v in body.items()]
    return "\n".join(lines) + "\n"


def load_choices(path):
    """A candidate's free choices from a search's best.json (or a plain {key: value} JSON)."""
    from cmsweep.errors import InputError
    path = pathlib.Path(path)
    try:
        doc = json.loads(path.read_text())
    except (OSError, ValueError) as e:
        raise InputError(f"--choices {path}: {e}") from None
    choices = doc.get("choices", doc) if isinstance(doc, dict) else None
    if not isinstance(choices, dict):
        raise InputError(f"--choices {path}: expected a JSON object of free choices")
    from cmsweep.model.body_fields import template
    return check_choices(choices, lambda name: template(name) is not None, f"--choices {path}")
