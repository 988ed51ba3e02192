"""Search of the muscles' peak force F0 (the paper gives no muscle strength) over every
muscle-joint claim of cmsweep/reproduce.py (issue 5).

F0 scales by f in all four muscle bodies alike (MuJoCo muscle gainprm[2] = biasprm[2] = force),
and the tension sensor's normalisation (-0.4 F0, muscle_joint*.toml) with it, so the fed-back
tension stays relative to the muscle's own strength. Each f runs the claims on the exact path
over the report's ICs and is scored by reproduce.evaluate (the report's own measures).

    python analysis/strength_search.py --out analysis/strength_search.csv [--factors 0.5,0.75,1,1.5,2]
"""

import argparse
import copy
import dataclasses
import pathlib
import sys
import time

import pandas as pd

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent.parent))
from cmsweep.bodies import load_body  # noqa: E402
from cmsweep.reproduce import CLAIMS, evaluate  # noqa: E402
from length_search import run_claim  # noqa: E402


def stronger(body, f):
    """The body with every muscle's F0 scaled by f (a copy of its model)."""
    model = copy.copy(body.mj_model)
    model.actuator_gainprm[:, 2] *= f
    model.actuator_biasprm[:, 2] *= f
    spec = body.sensors["tension"]
    sensors = dict(body.sensors, tension=dataclasses.replace(spec, scale=spec.scale * f))
    return dataclasses.replace(body, mj_model=model, sensors=sensors)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", required=True)
    ap.add_argument("--ics", type=int, default=32)
    ap.add_argument("--factors", default="0.5,0.75,1,1.5,2")
    args = ap.parse_args()
    claims = [c for c in CLAIMS if c.model.startswith("muscle_joint")]
    rows = []
    for f in [float(v) for v in args.factors.split(",")]:
        row, t = {"factor": f}, time.time()
        for claim in claims:
            body = stronger(load_body(claim.model), f)
            share, text = evaluate(claim, body, run_claim(claim, body, args.ics))
            row[claim.key], row[claim.key + "_text"] = share, text
        row["seconds"] = time.time() - t
        rows.append(row)
        print({k: (round(float(v), 3) if not isinstance(v, str) else v) for k, v in row.items()
               if not k.endswith("_text")}, flush=True)
        pd.DataFrame(rows).to_csv(args.out, index=False)


if __name__ == "__main__":
    main()
