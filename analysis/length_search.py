"""Search of the length sensor's normalisation for the muscle-joint claims that use it (issue 5).

The paper gives no sensor normalisation. The bodies map fibre length to s_raw = (L - lmax) / lspan
in [-1, 0] (mjcf/muscle_joint*.toml). Figs 6, 9 and 12 run the length feedback with lower gains
(g_u 0.52-0.82) than Fig. 5 (1.7), and the bodies then settle to a still co-contraction. A narrower
normalisation, s_raw = (L - lmax) / (f * lspan) with f < 1, raises the loop gain of every length
claim alike. Each f runs the claims of cmsweep/reproduce.py that use the length sensor, scored
by reproduce.evaluate (the report's own measures), over the same ICs as the report, on the exact
path as the report. The tension claims (Figs 3, 4, 10) do not read this sensor.

    python analysis/length_search.py --out analysis/length_search.csv [--ics 32]
"""

import argparse
import dataclasses
import pathlib
import sys
import time

import numpy as np
import pandas as pd

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent.parent))
from cmsweep.bodies import load_body  # noqa: E402
from cmsweep.exact import run_exact  # noqa: E402
from cmsweep.params import Setup, make_params  # noqa: E402
from cmsweep.presets import PRESETS  # noqa: E402
from cmsweep.reproduce import CLAIMS, evaluate  # noqa: E402


def narrower(body, f):
    """The body with its length sensor's span scaled by f (offset kept at lmax)."""
    spec = body.sensors["length"]
    sensors = dict(body.sensors, length=dataclasses.replace(spec, scale=spec.scale * f))
    return dataclasses.replace(body, sensors=sensors)


def run_claim(claim, body, ics):
    e = PRESETS[claim.preset]
    setup = Setup(body.name, e.rule, e.sensor, claim.steps)
    eps = e.eps1 if claim.eps is None else claim.eps
    plist = [make_params(claim.a, eps, eps, e.gains, s, body.n_elements) for s in range(ics)]
    return [run_exact(body, setup, p) for p in plist]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", required=True)
    ap.add_argument("--ics", type=int, default=32)
    ap.add_argument("--factors", default="1,0.75,0.5,0.35,0.25")
    args = ap.parse_args()
    claims = [c for c in CLAIMS if PRESETS[c.preset].sensor == "length"]
    rows = []
    for f in [float(v) for v in args.factors.split(",")]:
        row, t = {"factor": f}, time.time()
        for claim in claims:
            body = narrower(load_body(claim.model), f)
            share, text = evaluate(claim, body, run_claim(claim, body, args.ics))
            row[claim.key] = share
            row[claim.key + "_text"] = text
        row["seconds"] = time.time() - t
        rows.append(row)
        print({k: (round(v, 3) if isinstance(v, float) else v) for k, v in row.items() if not k.endswith("_text")},
              flush=True)
        pd.DataFrame(rows).to_csv(args.out, index=False)


if __name__ == "__main__":
    main()
