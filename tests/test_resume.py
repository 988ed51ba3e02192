"""Resuming a sweep checks the chunk files it finds: a damaged one is recomputed with a warning,
the others are kept, and the merged files equal those of an undamaged run."""

import shutil

import pandas as pd
import pytest

from cmsweep.config.spec import resolve
from cmsweep.pipeline.output import read_metadata, write_parquet
from cmsweep.pipeline.sweep import run_sweep

# 2 cells x 3 ics in chunks of 2: chunk i holds instances 2i, 2i + 1. The mujoco backend is
# fast and float64, so a recomputed chunk equals the first one to the bit.
FLAGS = {"preset": "fig4", "a": "1.5,1.6", "eps": "0.3", "ics": 3, "steps": 60}
CHUNK = 2


def _run(out, **kw):
    return run_sweep(resolve({}, FLAGS), out, "mujoco", CHUNK, quiet=kw.pop("quiet", True), **kw)


@pytest.fixture(scope="module")
def undamaged(tmp_path_factory):
    out = tmp_path_factory.mktemp("resume") / "undamaged"
    _run(out)
    assert len(list((out / "chunks").glob("chunk-*.parquet"))) == 3
    return out


def _copy(undamaged, dest):
    """The undamaged run's chunks and run.json, without the merged files (so that a comparison
    with them cannot pass on files left from before)."""
    shutil.copytree(undamaged, dest, ignore=shutil.ignore_patterns("instances.parquet", "cells.parquet", "fig7.png"))
    return dest / "chunks"


def _chunk(chunks, i):
    return chunks / f"chunk-{i:05d}.parquet"


def _truncate(path):
    data = path.read_bytes()
    path.write_bytes(data[:len(data) // 2])


def _rewrite(path, change, metadata=None):
    """Rewrite a chunk file with change(df) as its rows and the given (else its own) metadata."""
    df = pd.read_parquet(path)
    write_parquet(change(df), path, read_metadata(path) if metadata is None else metadata)


def _assert_merged_equal(out, undamaged):
    for name in ("instances.parquet", "cells.parquet"):
        pd.testing.assert_frame_equal(pd.read_parquet(out / name), pd.read_parquet(undamaged / name))


def test_truncated_and_wrong_rows_are_recomputed_the_rest_kept(undamaged, tmp_path, capsys):
    out = tmp_path / "damaged"
    chunks = _copy(undamaged, out)
    _truncate(_chunk(chunks, 0))
    _rewrite(_chunk(chunks, 2), lambda df: df.assign(seed=df["seed"] + 100))
    with pytest.raises(Exception):                     # the damage is real
        pd.read_parquet(_chunk(chunks, 0))
    kept = _chunk(chunks, 1).stat().st_mtime_ns

    _run(out, quiet=False)
    err = capsys.readouterr().err
    warnings = [line for line in err.splitlines() if "warning" in line]
    assert len(warnings) == 2, err
    assert warnings[0].startswith("cmsweep: warning: chunk 0 is damaged (cannot be read: ")
    assert warnings[0].endswith("); recomputing it")
    assert warnings[1] == "cmsweep: warning: chunk 2 is damaged (its seed column is not this chunk's); recomputing it"
    assert "2/6 instances, 2 resumed from chunks on disk" in err     # chunk 1, counted as done
    assert _chunk(chunks, 1).stat().st_mtime_ns == kept               # not recomputed
    _assert_merged_equal(out, undamaged)
    for i in (0, 2):                                   # the recomputed files are whole again
        pd.testing.assert_frame_equal(pd.read_parquet(_chunk(chunks, i)),
                                      pd.read_parquet(_chunk(undamaged / "chunks", i)))


def _other_config(path):
    meta = read_metadata(path)
    return meta | {"config": meta["config"] | {"seed": 7}}


@pytest.mark.parametrize("damage, reason", [
    (lambda p: _rewrite(p, lambda df: df.iloc[:1]), "row count 1, expected 2"),
    (lambda p: _rewrite(p, lambda df: df.assign(ic=df["ic"][::-1].to_numpy())), "its ic column is not this chunk's"),
    (lambda p: _rewrite(p, lambda df: df.drop(columns="cell")), "its cell column is not this chunk's"),
    (lambda p: shutil.copy(p.with_name("chunk-00000.parquet"), p), "its metadata says chunk 0"),
    (lambda p: _rewrite(p, lambda df: df, _other_config(p)), "not written by this sweep's configuration"),
    (lambda p: pd.read_parquet(p).to_parquet(p), "not written by this sweep's configuration"),   # no metadata
    (lambda p: p.write_bytes(b""), "cannot be read: "),
])
def test_each_kind_of_damage_is_recomputed(undamaged, tmp_path, capsys, damage, reason):
    out = tmp_path / "damaged"
    chunks = _copy(undamaged, out)
    damage(_chunk(chunks, 1))
    _run(out)
    err = capsys.readouterr().err
    assert err.startswith(f"cmsweep: warning: chunk 1 is damaged ({reason}") and err.count("\n") == 1, err
    _assert_merged_equal(out, undamaged)


