"""MuJoCo Warp's twin exponent, timed, and whether the instance's own trajectory keeps to the run
without its twin.

    python -m analysis.warp_twin_check TAG [--sizes 2816,26010] [--steps 40] [--ics 64]

Prints one `TWINPAIR TAG {bench row}` line per batch size (cmsweep.reports.bench.bench_rollout
with the exponent on `warp`, the muscle joint's Fig. 7 preset) and, unless --no-same, one
`TWINSAME preset {...}` line per body (Fig. 7's muscle joint, Fig. 14's insect): the main
trajectory with the twin against the same runs without it, equal to the bit or how far apart
(after the first chaos step and over the run). To time another version of the engine side by
side, run it in its own process with that version's `cmsweep` first on PYTHONPATH."""

import argparse
import json

import numpy as np


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("tag")
    p.add_argument("--sizes", default="2816,26010")
    p.add_argument("--steps", type=int, default=40)
    p.add_argument("--ics", type=int, default=64)
    p.add_argument("--no-same", action="store_true")
    args = p.parse_args()
    from cmsweep.reports.bench import bench_rollout
    for row in bench_rollout([int(s) for s in args.sizes.split(",")], args.steps, tangent=True, impl="warp"):
        print("TWINPAIR", args.tag, json.dumps(row), flush=True)
    if args.no_same:
        return
    from cmsweep.config.presets import PRESETS
    from cmsweep.engine import simulate
    from cmsweep.model.body import load_body
    from cmsweep.model.params import Setup
    for preset, steps in (("fig7", args.steps), ("fig14", max(args.steps // 4, 2))):
        e = PRESETS[preset]
        body = load_body(e.model)
        setup = Setup(e.model, e.rule, e.sensor, steps)
        plist = [e.params(s, body.n_elements) for s in range(args.ics)]
        twin, plain = simulate(body, setup, plist, "warp", tangent=True), simulate(body, setup, plist, "warp")
        gap = np.abs(twin.xy - plain.xy)
        print("TWINSAME", preset, json.dumps({"equal": bool(np.array_equal(twin.xy, plain.xy)), "max_abs": float(gap.max()),
                                              "first_step_max": float(gap[:, 0].max())}), flush=True)


if __name__ == "__main__":
    main()
