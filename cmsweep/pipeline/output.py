"""Writing results: parquet files written atomically (temp file + rename) with the run's
configuration in the file metadata, so an interrupted write never leaves a half-written file."""

import json
import os
import pathlib

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from cmsweep.atomic import write_atomic, write_json  # noqa: F401  (re-exported: the writers of results)
from cmsweep.model.params import InputError


def check_writable(path):
    """Fail early, before any simulation, if `path` cannot be created."""
    path = pathlib.Path(path)
    parent = path.parent if str(path.parent) else pathlib.Path(".")
    if path.is_dir():
        raise InputError(f"cannot write {path}: it is a directory")
    if not parent.is_dir():
        raise InputError(f"cannot write {path}: directory {parent} does not exist")
    if not os.access(parent, os.W_OK):
        raise InputError(f"cannot write {path}: directory {parent} is not writable")
    return path


def write_parquet(df, path, metadata):
    """Write df to path atomically, with metadata (a JSON-able dict) under the key 'cmsweep'."""
    table = pa.Table.from_pandas(df, preserve_index=False)
    meta = dict(table.schema.metadata or {})
    meta[b"cmsweep"] = json.dumps(metadata, sort_keys=True).encode()
    table = table.replace_schema_metadata(meta)
    write_atomic(path, lambda tmp: pq.write_table(table, tmp))


def read_sweep_parquet(path, what):
    """A parquet file of a sweep's output directory, or a one-line InputError naming what it is."""
    path = pathlib.Path(path)
    if not path.exists():
        raise InputError(f"{path.parent} has no {path.name} ({what}); is it a sweep's output directory?")
    try:
        return pd.read_parquet(path)
    except (OSError, ValueError, pa.ArrowException) as err:
        raise InputError(f"cannot read {path}: {str(err).splitlines()[0]}") from None


def read_metadata(path):
    return json.loads(pq.read_schema(path).metadata[b"cmsweep"])


def trace_frame(trace, tc):
    """Per-step table of one run: step, t (end of the step), x, y, u_out_0..u_out_{N-1}."""
    n_steps, n = trace.u_out.shape
    cols = {"step": range(n_steps), "t": [(k + 1) * tc for k in range(n_steps)],
            "x": trace.xy[:, 0], "y": trace.xy[:, 1]}
    cols.update({f"u_out_{i}": trace.u_out[:, i] for i in range(n)})
    return pd.DataFrame(cols)
