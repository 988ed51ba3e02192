"""Shared by the searches of the muscle-joint bodies' open choices (analysis.length_search,
analysis.strength_search): run reproduce's claims for each value of one factor on the float64
reference backend, over the report's ICs, scored by each claim's own predicate (the report's
measures), one CSV row a value. Not a command itself; the two searches call its main()."""

import argparse
import time

import pandas as pd

from cmsweep.engine import simulate
from cmsweep.model.body import load_body
from cmsweep.model.params import Setup


def claim_instances(claim, body, ics):
    """The Setup and the ics Params (seeds 0..ics-1) of one claim (experiments.claims) on body."""
    e = claim.experiment()
    setup = Setup(body.name, e.rule, e.sensor, claim.steps)
    return setup, [e.params(s, body.n_elements) for s in range(ics)]


def run_claim(claim, body, ics, backend="reference"):
    """One Trace per IC of the claim on body (one instance at a time on the reference backend)."""
    setup, plist = claim_instances(claim, body, ics)
    return [simulate(body, setup, p, backend) for p in plist]


def judge(claim, modify, f, ics):
    """(share, measured text) of the claim on modify(its body, f); a claim with a baseline body
    (Fig. 10) gets that body modified alike."""
    body = modify(load_body(claim.experiment().model), f)
    baseline = None
    if claim.baseline_model:
        base_body = modify(load_body(claim.baseline_model), f)
        baseline = run_claim(claim, base_body, ics)
    return claim.predicate(body, run_claim(claim, body, ics), baseline)


def search(claims, modify, factors, ics, out):
    """For each f in factors: every claim on its body modified by modify(body, f). Writes out
    (CSV) after each value, returns the rows."""
    rows = []
    for f in factors:
        row, t = {"factor": f}, time.time()
        for claim in claims:
            row[claim.key], row[claim.key + "_text"] = judge(claim, modify, f, ics)
        row["seconds"] = time.time() - t
        rows.append(row)
        print({k: (round(float(v), 3) if not isinstance(v, str) else v) for k, v in row.items()
               if not k.endswith("_text")}, flush=True)
        pd.DataFrame(rows).to_csv(out, index=False)
    return rows


def main(claims, modify, default_factors, description=None):
    """The searches' command line: --out CSV [--ics 32] [--factors a,b,...]."""
    ap = argparse.ArgumentParser(description=description)
    ap.add_argument("--out", required=True)
    ap.add_argument("--ics", type=int, default=32)
    ap.add_argument("--factors", default=default_factors)
    args = ap.parse_args()
    search(claims, modify, [float(v) for v in args.factors.split(",")], args.ics, args.out)
