"""The figures of a finished sweep, drawn by the caller of pipeline.sweep.run_sweep (the grid
command, cmsweep.api.grid) from the files it wrote into the sweep's directory:
  fig7.png            the paper's two maps of Fig. 7 over the sweep's axes (reports.plots)
  orbit_diagram.png   the late x and y of every run against its a, where the sweep varies a and
                      kept its traces
  explore.html        the interactive explorer of the maps and runs (reports.explorer)
"""

import pathlib

from cmsweep.measures.stability import ORBIT_SAMPLES
from cmsweep.pipeline import traces as trace_files
from cmsweep.reports.explorer import write_explorer
from cmsweep.reports.plots import fig7_maps, orbit_diagram


def draw_sweep(out, sweep, instances, cells, explore=True):
    """Draw the sweep's figures into DIR out (module docstring); explore: the explorer too."""
    out = pathlib.Path(out)
    fig7_maps(cells, sweep, out / "fig7.png")
    if (out / "traces.parquet").exists() and "a" in sweep.varied():
        sweep_orbit_diagram(out, sweep, instances)
    if explore:
        write_explorer(out, instances, cells)


def sweep_orbit_diagram(out, sweep, instances):
    """OUT/orbit_diagram.png: the late (x, y) of every run against its a."""
    tr = trace_files.read(out)
    a = instances.set_index(["cell", "ic"])["a"].loc[list(zip(tr["cell"], tr["ic"]))].to_numpy()
    orbit_diagram(a, tr["xy"][:, -ORBIT_SAMPLES:], "a", out / "orbit_diagram.png",
                  title=f"{sweep.name}: {sweep.setup.model}, Type-{sweep.setup.rule}, {sweep.setup.sensor}, "
                        f"the last {ORBIT_SAMPLES} chaos steps of every run")
