"""Redraw the Fig. 7 maps of a finished sweep from its parquet files alone (no simulation).

    python -m analysis.fig7 results/fig7 [--out fig7.png]
"""

import argparse
import json
import pathlib
import sys

import pandas as pd

from cmsweep.config.spec import resolve
from cmsweep.reports.plots import fig7_maps
from cmsweep.pipeline.cells import rank_correlation


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("run_dir")
    p.add_argument("--out", help="PNG path (default RUN_DIR/fig7.png)")
    args = p.parse_args(argv)
    run = pathlib.Path(args.run_dir)
    if not (run / "cells.parquet").exists() or not (run / "run.json").exists():
        print(f"analysis.fig7: error: {run} has no cells.parquet / run.json (not a finished sweep)", file=sys.stderr)
        return 2
    config = json.loads((run / "run.json").read_text())["config"]
    axes = config["axes"]
    flags = {k: ",".join(str(v) for v in vals) for k, vals in axes.items()}
    sweep = resolve({}, flags | {"preset": "fig7", "name": config["name"], "model": config["model"],
                                 "rule": config["rule"], "sensor": config["sensor"],
                                 "steps": config["steps"], "ics": config["ics"]})
    cells = pd.read_parquet(run / "cells.parquet")
    out = pathlib.Path(args.out or run / "fig7.png")
    fig7_maps(cells, sweep, out)
    print(f"wrote {out}; rank correlation of p_ordered with the class per cell: {rank_correlation(cells):.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
