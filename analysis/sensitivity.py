"""How the Fig. 7 class map and the reproduction report's verdicts move when the thresholds of the
order measures move by their margins.

    python -m analysis.sensitivity --grid DIR [--claims-cache DIR] [--ics 32] --out FILE.md

--grid: a finished sweep directory with traces.parquet (the full Fig. 7 grid: `python -m cmsweep
grid --spec sweeps/fig7_full.toml --backend mujoco --out DIR`); its runs are classified again from
their traces under each rule (float32 traces, so the default row is recomputed the same way rather
than read from instances.parquet). The claims of the report are simulated once on the reference
backend (cached as .npz in --claims-cache) and judged under each rule by their own predicates.
Variants: delta (the exponent threshold of P(lambda <= delta): maps only, no claim uses it), and
each field of measures.order.Rule one step below and above its default.
"""

import argparse
import dataclasses
import pathlib
import time
from unittest import mock

import numpy as np
import pandas as pd

from cmsweep.engine import simulate
from cmsweep.experiments.claims import CLAIMS, verdict
from cmsweep.measures import order
from cmsweep.model.body import load_body
from cmsweep.model.params import Setup
from cmsweep.model.trace import Trace, unstack_trace
from cmsweep.pipeline.cells import CLASS_SCORE
from cmsweep.pipeline.traces import read as read_traces

DELTAS = (0.0, 0.01, 0.02, 0.05)
STEPS = {"threshold": 0.05, "period_match": 0.05, "angle_tol": 5.0, "round_": 0.1, "amp_ratio": 0.5,
         "min_stretch": 10, "max_gap": 10, "min_lasting": 20}


def variants():
    base = order.Rule()
    yield "default", base
    for field, step in STEPS.items():
        for sign in (-1, 1):
            value = getattr(base, field) + sign * step
            if field == "max_gap" and value < 0:
                continue
            yield f"{field} {value:g}", dataclasses.replace(base, **{field: type(getattr(base, field))(value)})


def grid_classes(xy, tc, rules):
    """name -> classes (B,) of every run under each rule; window features once per threshold."""
    out, features = {}, {}
    for name, rule in rules:
        if rule.threshold not in features:
            t = time.time()
            features[rule.threshold] = [order.window_features(xy[s:s + 512], rule) for s in range(0, len(xy), 512)]
            print(f"  window features at threshold {rule.threshold}: {time.time() - t:.0f} s", flush=True)
        cls = []
        for f in features[rule.threshold]:
            for b in range(len(f.rhythmicity)):
                cls.append(order.order_of(order.patterns(order._instance(f, b), rule), tc, rule)[0])
        out[name] = np.array(cls)
    return out


def cell_maps(instances, classes):
    """Per cell: the majority class and the class score of the classes of its runs."""
    df = pd.DataFrame({"cell": instances["cell"].to_numpy(), "cls": classes})
    frac = pd.crosstab(df["cell"], df["cls"], normalize="index").reindex(columns=list(CLASS_SCORE), fill_value=0.0)
    score = frac.to_numpy() @ np.array([float(v) for v in CLASS_SCORE.values()])
    majority = np.array(list(CLASS_SCORE))[np.argmax(frac.to_numpy(), axis=1)]
    return pd.DataFrame({"majority": majority, "class_score": score}, index=frac.index)


def claim_runs(cache, n_ics):
    """Per claim: (body, runs, baseline runs) on the reference backend, cached."""
    cache.mkdir(parents=True, exist_ok=True)
    out = {}
    for claim in CLAIMS:
        def run(model=None, tag=""):
            path = cache / f"{claim.key}{tag}_{n_ics}.npz"
            e = claim.experiment(model)
            body = load_body(e.model)
            if path.exists():
                z = np.load(path)
                trace = Trace(**{k: z[k] for k in z.files})
            else:
                trace = simulate(body, Setup(e.model, e.rule, e.sensor, claim.steps),
                                 [e.params(s, body.n_elements) for s in range(n_ics)], "reference")
                np.savez_compressed(path, **dataclasses.asdict(trace))
            return body, [unstack_trace(trace, i) for i in range(n_ics)]
        body, runs = run()
        baseline = run(claim.baseline_model, "_baseline")[1] if claim.baseline_model else None
        out[claim.key] = (claim, body, runs, baseline)
        print(f"  claim {claim.key}: {n_ics} runs", flush=True)
    return out


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--grid", required=True, help="sweep directory with instances.parquet and traces.parquet")
    p.add_argument("--claims-cache", default="results/sensitivity_claims", help="where the claims' runs are kept")
    p.add_argument("--ics", type=int, default=32, help="initial conditions per claim")
    p.add_argument("--out", required=True, help="the Markdown table to write")
    args = p.parse_args()

    grid = pathlib.Path(args.grid)
    instances = pd.read_parquet(grid / "instances.parquet")
    traces = read_traces(grid / "traces.parquet")
    assert (traces["cell"] == instances["cell"].to_numpy()).all() and (traces["ic"] == instances["ic"].to_numpy()).all()
    xy = traces["xy"].astype(np.float64)
    xy = np.where(instances["diverged"].to_numpy()[:, None, None], np.nan, xy)
    tc = load_body(instances["model"].iloc[0]).tc
    print(f"grid: {len(xy)} runs of {xy.shape[1]} steps", flush=True)

    rules = list(variants())
    classes = grid_classes(xy, tc, rules)
    default_cells = cell_maps(instances, classes["default"])
    moving = ~instances["still"].to_numpy() & ~instances["diverged"].to_numpy()
    true_ordered = instances["lyap_true"].to_numpy() < -0.05

    claims = claim_runs(pathlib.Path(args.claims_cache), args.ics)
    verdicts = {}
    for name, rule in rules:
        with mock.patch.object(order, "RULE", rule):
            verdicts[name] = {key: verdict(float(c.predicate(body, runs, base)[0])) for key, (c, body, runs, base) in claims.items()}

    lines = ["| rule | A / B / C of moving runs | cells whose majority class moves | rank corr. P(true <= delta) vs class | "
             "C among moving runs with true exponent < -0.05 | claims whose verdict moves |", "|---|---|---|---|---|---|"]
    cells_true = instances.assign(t=(instances["lyap_true"] <= order.DELTA).astype(float)).groupby("cell")["t"].mean()
    for name, _ in rules:
        cls = classes[name]
        share = " / ".join(f"{np.mean(cls[moving] == c):.1%}" for c in CLASS_SCORE)
        cells = cell_maps(instances, cls)
        moved = np.mean(cells["majority"].to_numpy() != default_cells["majority"].to_numpy())
        corr = pd.concat([cells_true, cells["class_score"]], axis=1).rank().corr().iloc[0, 1]
        c_share = np.mean(cls[moving & true_ordered] == "C")
        changed = [k for k, v in verdicts[name].items() if v != verdicts["default"][k]]
        lines.append(f"| {name} | {share} | {moved:.1%} | {corr:.2f} | {c_share:.1%} | "
                     f"{', '.join(f'{k} ({verdicts[name][k]})' for k in changed) or 'none'} |")
    lines += ["", "| delta | cells with P(lambda_max <= delta) > 0.5 | cells with P(true exponent <= delta) > 0.5 |", "|---|---|---|"]
    for delta in DELTAS:
        # the paper's measure: ordered when lambda_max <= delta, or both series singular (NaN)
        g = instances.assign(p=(instances["lyap_max"] <= delta) | (instances["lyap_max"].isna() & instances["lyap_singular"]),
                             t=instances["lyap_true"] <= delta).groupby("cell")
        lines.append(f"| {delta:g} | {np.mean(g['p'].mean() > 0.5):.1%} | {np.mean(g['t'].mean() > 0.5):.1%} |")
    lines += ["", "Default verdicts: " + ", ".join(f"{k} {v}" for k, v in verdicts["default"].items())]
    pathlib.Path(args.out).write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
