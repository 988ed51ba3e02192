"""Is the MJX path run-to-run deterministic on a GPU? The same batch twice in one process (the
compiled executable reused) and in two processes (each compiles, and autotunes, on its own),
with XLA's default GPU ops and with --xla_gpu_deterministic_ops (XLA reads its flags once, so
every run is a child process).

    python -m analysis.gpu_determinism [--steps 60] [--small]

Run from the repository root. Prompted by the Fig. 16 claim (`reproduce --backend mjx --claims
fig16`), which ran twice on the same H200 at the same commit and gave 29/32 and then 31/32 ICs at
the goal. Prints, per body and setting: seconds per run and, between the two runs of one process
and between the two processes, how many ICs differ at all, the largest |x, y| difference, and the
first chaos step at which any IC differs. The run on one H100 (`--steps 40`):
analysis/results/determinism/gpu_determinism_h100.txt, docs/performance.md "Determinism".
"""

import argparse
import dataclasses
import json
import os
import pathlib
import subprocess
import sys
import tempfile
import time

import numpy as np

from cmsweep.engine.determinism import FLAG    # sets nothing by itself: the children get it through XLA_FLAGS

KEYS = ("fig4", "fig16")            # muscle joint (no contacts), goal-directed insect (contacts)
ROOT = pathlib.Path(__file__).resolve().parent.parent     # the children run `python -m` from here


def simulate_twice(steps, n_ics, out):
    """Both claims twice in this process; the xy traces to out (npz), seconds per run returned."""
    from cmsweep.engine import simulate
    from cmsweep.experiments.claims import CLAIMS
    from cmsweep.model.body import load_body

    from analysis.claim_search import claim_instances
    claims = {c.key: c for c in CLAIMS}
    arrays, seconds = {}, {}
    for key in KEYS:
        claim = dataclasses.replace(claims[key], steps=min(steps, claims[key].steps))
        body = load_body(claim.experiment().model)
        setup, plist = claim_instances(claim, body, n_ics)
        simulate(body, setup, plist, "mjx")          # compile outside the timing
        for run in (0, 1):
            t = time.time()
            trace = simulate(body, setup, plist, "mjx")
            seconds[f"{key}_{run}"] = round(time.time() - t, 2)
            arrays[f"{key}_{run}"] = np.asarray(trace.xy)
    np.savez(out, **arrays)
    return seconds


def compare(a, b):
    """How two (ic, step, 2) xy traces differ: ICs differing, largest |difference|, first step."""
    diff = np.abs(a.astype(np.float64) - b).reshape(a.shape[0], a.shape[1], -1).max(axis=2)
    steps = np.flatnonzero((diff > 0).any(axis=0))
    return {"ics_differing": int((diff > 0).any(axis=1).sum()), "max_xy_diff_m": float(diff.max()),
            "first_differing_step": int(steps[0]) if len(steps) else None}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=60, help="chaos steps per run (at most each claim's own)")
    ap.add_argument("--small", action="store_true", help="4 ICs, 8 steps: to check the script on a CPU")
    ap.add_argument("--child", help=argparse.SUPPRESS)
    args = ap.parse_args()
    steps, n_ics = (8, 4) if args.small else (args.steps, 32)
    if args.child:
        print("SECONDS", json.dumps(simulate_twice(steps, n_ics, args.child)), flush=True)
        return
    flags = os.environ.get("XLA_FLAGS", "")
    with tempfile.TemporaryDirectory() as tmp:
        for setting, extra in (("default", ""), ("deterministic_ops", FLAG)):
            env = os.environ | {"XLA_FLAGS": f"{flags} {extra}".strip()}
            done = []
            for proc in (0, 1):
                path = f"{tmp}/{setting}_{proc}.npz"
                p = subprocess.run([sys.executable, "-m", "analysis.gpu_determinism", "--child", path,
                                    "--steps", str(steps)] + (["--small"] if args.small else []),
                                   env=env, cwd=ROOT, capture_output=True, text=True)
                found = [ln[8:] for ln in p.stdout.splitlines() if ln.startswith("SECONDS ")]
                if p.returncode or not found:
                    print(setting, "FAILED", p.returncode, (p.stderr or p.stdout)[-800:], flush=True)
                    break
                done.append((json.loads(found[0]), np.load(path)))
            if len(done) < 2:
                continue
            (sec, a), (_, b) = done
            for key in KEYS:
                row = {"setting": setting, "claim": key, "steps": min(steps, a[f"{key}_0"].shape[1]), "ics": n_ics,
                       "s_per_run": [sec[f"{key}_0"], sec[f"{key}_1"]]}
                print("DETERMINISM", json.dumps(row | {"same_process": compare(a[f"{key}_0"], a[f"{key}_1"]),
                                                       "two_processes": compare(a[f"{key}_0"], b[f"{key}_0"])}),
                      flush=True)


if __name__ == "__main__":
    main()
