"""Per-instance traces of a sweep (traces.parquet): what each run did, for the explorer and for
anyone who wants to look at runs without simulating them again.

One row per instance, in instances.parquet's order, keyed by (cell, ic):
  x, y     the global variable after every chaos step, float32 (steps values each)
  yaw      the global body's heading about z after every chaos step (rad, wrapped to (-pi, pi]:
           Trace.yaw), float32; all null in files written before it was recorded, which read()
           returns as NaN (a traces file of such chunks and newer ones merges: read_table adds
           the null column)
  u_out    the element outputs over the last U_OUT_STEPS chaos steps, float32, step-major
           (U_OUT_STEPS x N values: step k's N outputs, then step k + 1's), the window in which
           n_clusters counts synchronised elements (measures/clusters.py)
A diverged instance's values are NaN from the step it diverged. The file's metadata (key
'cmsweep') holds the sweep's configuration, `steps`, `n_elements` and `u_out_first_step` (the
chaos step of u_out's first row). At full resolution (26,010 instances x 310 steps, 12 elements)
x and y take 26,010 x 310 x 2 x 4 B = 64.5 MB, yaw 32.3 MB and u_out 26,010 x 50 x 12 x 4 B =
62.4 MB before compression.

A sweep writes one traces file per chunk beside the chunk's rows (chunks/traces-NNNNN.parquet,
before the chunk file itself, so that a finished chunk always has its traces) and merges them.
"""

import json
import pathlib

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from cmsweep.errors import InputError
from cmsweep.pipeline.output import write_atomic

U_OUT_STEPS = 50        # = the window of clusters.count_clusters


def table(rows, trace):
    """The traces of one batch: rows (the instances' row dicts, with cell and ic) and their
    batched Trace -> a pyarrow Table."""
    xy = np.asarray(trace.xy, dtype=np.float32)
    u = np.asarray(trace.u_out, dtype=np.float32)
    n, steps, n_el = u.shape
    w = min(U_OUT_STEPS, steps)
    tail = np.ascontiguousarray(u[:, steps - w:, :]).reshape(n, w * n_el)

    def fixed(values):
        values = np.ascontiguousarray(values)
        return pa.FixedSizeListArray.from_arrays(pa.array(values.reshape(-1)), values.shape[1])

    yaw = (np.full((n, steps), np.nan, np.float32) if getattr(trace, "yaw", None) is None
           else np.asarray(trace.yaw, dtype=np.float32))
    return pa.table({"cell": pa.array([r["cell"] for r in rows], pa.int32()),
                     "ic": pa.array([r["ic"] for r in rows], pa.int32()),
                     "x": fixed(xy[:, :, 0]), "y": fixed(xy[:, :, 1]), "yaw": fixed(yaw), "u_out": fixed(tail)})


def metadata(tab, **extra):
    """The shape facts of a traces table, plus extra (configuration, chunk index)."""
    steps = tab.schema.field("x").type.list_size
    width = tab.schema.field("u_out").type.list_size
    w = min(U_OUT_STEPS, steps)
    return {"steps": steps, "n_elements": width // w, "u_out_first_step": steps - w} | extra


def write(tab, path, meta):
    """tab to path atomically, with meta (JSON-able) under the key 'cmsweep'."""
    tab = tab.replace_schema_metadata({b"cmsweep": json.dumps(meta, sort_keys=True).encode()})
    write_atomic(path, lambda tmp: pq.write_table(tab, tmp, compression="zstd"))


def read_table(path):
    """(pyarrow Table, its metadata dict); OSError or pyarrow/JSON errors if it is not one. A
    file written before yaw was recorded gets a null yaw column (after y), so that its table
    concatenates with newer ones."""
    tab = pq.read_table(path)
    meta = json.loads((tab.schema.metadata or {})[b"cmsweep"])
    if "yaw" not in tab.column_names and "x" in tab.column_names:
        kind = tab.schema.field("x").type
        tab = tab.add_column(tab.column_names.index("y") + 1, "yaw", pa.nulls(tab.num_rows, kind))
    return tab, meta


def read(path):
    """traces.parquet as arrays: {cell, ic: (n,), xy: (n, steps, 2), yaw: (n, steps), u_out: (n, W, N),
    u_out_first_step, meta}. A missing or unreadable file is an InputError."""
    path = pathlib.Path(path)
    if path.is_dir():
        path = path / "traces.parquet"
    try:
        tab, meta = read_table(path)
        return arrays(tab, meta)
    except (OSError, KeyError, ValueError, pa.ArrowException) as err:
        first = str(err).splitlines()[0] if str(err) else type(err).__name__
        raise InputError(f"cannot read traces {path}: {first}") from None


def arrays(tab, meta):
    """read()'s dict from a traces Table and its metadata."""
    n, steps, n_el = tab.num_rows, meta["steps"], meta["n_elements"]

    def values(name):
        return tab.column(name).combine_chunks().flatten().to_numpy(zero_copy_only=False)

    xy = np.stack([values("x").reshape(n, steps), values("y").reshape(n, steps)], axis=-1)
    yaw = np.full((n, steps), np.nan, np.float32)
    if "yaw" in tab.column_names:
        col = tab.column("yaw").combine_chunks()
        rows = np.asarray(col.is_valid())          # null rows: files written before yaw was recorded
        if rows.any():
            yaw[rows] = col.filter(col.is_valid()).flatten().to_numpy(zero_copy_only=False).reshape(-1, steps)
    return {"cell": tab.column("cell").to_numpy(), "ic": tab.column("ic").to_numpy(), "xy": xy, "yaw": yaw,
            "u_out": values("u_out").reshape(n, -1, n_el), "u_out_first_step": meta["u_out_first_step"],
            "meta": meta}
