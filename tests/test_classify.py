"""`python -m cmsweep classify`: any trace file judged by the sweeps' rule."""

import json

import numpy as np
import pandas as pd
import pytest

from cmsweep.cli import main
from cmsweep.pipeline.output import write_parquet

T = 310


def swing(period, angle, n=T, amp=0.1):
    s = amp * np.sin(2 * np.pi * np.arange(n) / period)
    return np.stack([s * np.cos(angle), s * np.sin(angle)], axis=-1)


def test_a_csv_trace_that_turns_half_way(tmp_path, capsys):
    xy = np.concatenate([swing(6.5, 0.2)[:155], swing(6.5, 0.2 + np.pi / 2)[155:]])
    path = tmp_path / "turn.csv"
    pd.DataFrame({"t": np.arange(T), "px": xy[:, 0], "py": xy[:, 1]}).to_csv(path, index=False)
    assert main(["classify", str(path), "--columns", "px,py", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["class"] == "B" and out["switches"] == 1 and out["still"] is False
    assert out["period_steps"] == pytest.approx(6.5, rel=0.03) and len(out["patterns"]) == 2
    assert out["onset_s"] == pytest.approx(10 * 0.21)


def test_a_run_parquet_takes_its_tc_and_a_text_file_its_column_numbers(tmp_path, capsys):
    xy = swing(12, 1.0)
    run = tmp_path / "run.parquet"
    write_parquet(pd.DataFrame({"step": np.arange(T), "x": xy[:, 0], "y": xy[:, 1]}), run, {"tc": 0.5})
    assert main(["classify", str(run), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["class"] == "A" and out["onset_s"] == pytest.approx(10 * 0.5)
    assert out["period_steps"] == pytest.approx(12, rel=0.03) and out["axis_deg"] == pytest.approx(np.degrees(1.0), abs=1)
    text = tmp_path / "still.txt"
    np.savetxt(text, np.column_stack([np.arange(T), np.full(T, 0.3), np.full(T, -0.1)]))
    assert main(["classify", str(text), "--columns", "2,3"]) == 0
    assert capsys.readouterr().out.startswith("class C (still)")


@pytest.mark.parametrize("args, message", [
    (["none.csv"], "no such file"),
    (["bad.csv", "--columns", "x"], "two columns"),
    (["bad.csv", "--columns", "x,q"], "no column(s) q"),
    (["bad.txt", "--columns", "x,y"], "column numbers"),
    (["bad.csv", "--tc", "-1"], "must be positive"),
])
def test_bad_input_is_one_line_exit_2(tmp_path, capsys, monkeypatch, args, message):
    monkeypatch.chdir(tmp_path)
    pd.DataFrame({"x": [0.0, 1.0], "y": [1.0, 0.0]}).to_csv("bad.csv", index=False)
    np.savetxt("bad.txt", np.zeros((4, 2)))
    assert main(["classify", *args]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err
