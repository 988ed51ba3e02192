"""Shared by the searches of the muscle-joint bodies' open choices (length_search.py,
strength_search.py): run reproduce's claims for each value of one factor on the exact path, over
the report's ICs, scored by reproduce.evaluate (the report's own measures), one CSV row a value."""

import argparse
import pathlib
import sys
import time

import pandas as pd

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent.parent))
from cmsweep.model.body import load_body  # noqa: E402
from cmsweep.engine.reference import run_exact  # noqa: E402
from cmsweep.model.params import Setup, make_params  # noqa: E402
from cmsweep.experiments.presets import PRESETS  # noqa: E402
from cmsweep.reports.reproduce import evaluate  # noqa: E402


def run_claim(claim, body, ics):
    e = PRESETS[claim.preset]
    setup = Setup(body.name, e.rule, e.sensor, claim.steps)
    eps = e.eps1 if claim.eps is None else claim.eps
    plist = [make_params(claim.a, eps, eps, e.gains, s, body.n_elements) for s in range(ics)]
    return [run_exact(body, setup, p) for p in plist]


def search(claims, modify, factors, ics, out):
    """For each f in factors: every claim on modify(load_body(claim.model), f). Writes out (CSV)
    after each value, returns the rows."""
    rows = []
    for f in factors:
        row, t = {"factor": f}, time.time()
        for claim in claims:
            body = modify(load_body(claim.model), f)
            row[claim.key], row[claim.key + "_text"] = evaluate(claim, body, run_claim(claim, body, ics))
        row["seconds"] = time.time() - t
        rows.append(row)
        print({k: (round(float(v), 3) if not isinstance(v, str) else v) for k, v in row.items()
               if not k.endswith("_text")}, flush=True)
        pd.DataFrame(rows).to_csv(out, index=False)
    return rows


def main(claims, modify, default_factors):
    """The searches' command line: --out CSV [--ics 32] [--factors a,b,...]."""
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", required=True)
    ap.add_argument("--ics", type=int, default=32)
    ap.add_argument("--factors", default=default_factors)
    args = ap.parse_args()
    search(claims, modify, [float(v) for v in args.factors.split(",")], args.ics, args.out)
