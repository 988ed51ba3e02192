"""The pattern graph of `itinerancy`: pattern types across runs, switches as edges."""

import numpy as np
import pandas as pd

from cmsweep.cli import main
from cmsweep.measures.order import run_patterns
from cmsweep.reports.itinerancy import pattern_graph

T = 310


def swing(period, angle, n):
    s = 0.1 * np.sin(2 * np.pi * np.arange(n) / period)
    return np.stack([s * np.cos(angle), s * np.sin(angle)], axis=-1)


def test_switches_between_two_swings_across_runs():
    """Run 0 swings along 0.2 rad then turns by 90 degrees; run 1 does the reverse; run 2 keeps
    the first swing: two pattern types, one switch each way, and run 2's stretch with type 0."""
    a, b = swing(5, 0.2, T), swing(5, 0.2 + np.pi / 2, T)
    runs = np.stack([np.concatenate([a[:155], b[155:]]), np.concatenate([b[:155], a[155:]]), a])
    nodes, edges = pattern_graph(run_patterns(runs), 0.21)
    assert len(nodes) == 2 and nodes["n_stretches"].tolist() == [3, 2] and nodes["n_runs"].tolist() == [3, 2]
    assert np.allclose(nodes["period_steps"], 5, rtol=0.03) and nodes["rotation"].tolist() == [0, 0]
    assert sorted(zip(edges["from"], edges["to"], edges["count"])) == [(0, 1, 1), (1, 0, 1)]
    assert nodes["dwell_s"].iloc[1].count(" ") == 1          # two dwell times listed


def test_no_rhythm_gives_empty_tables(tmp_path, capsys):
    spec = tmp_path / "tiny.toml"
    spec.write_text('name = "tiny"\npreset = "fig3"\nics = 2\nsteps = 60\n')
    assert main(["itinerancy", "--spec", str(spec), "--out", str(tmp_path / "out")]) == 0
    nodes = pd.read_csv(tmp_path / "out" / "patterns.csv")
    assert len(nodes) == 0 and (tmp_path / "out" / "switch_graph.png").stat().st_size > 1000
    assert "0 pattern types" in capsys.readouterr().out
