"""Reading a time series from a file for `lyap`: a text file of numbers or a parquet column."""

import pathlib

import numpy as np

from cmsweep.errors import InputError


def read_series(path, column=None):
    """A 1-D float array: a parquet file's column (by name), or a text file's column (1 = first)."""
    path = pathlib.Path(path)
    if not path.is_file():
        raise InputError(f"cannot read {path}: no such file")
    if path.suffix == ".parquet":
        import pandas as pd
        df = pd.read_parquet(path)
        if column is None or column not in df.columns:
            raise InputError(f"give --column, one of {', '.join(map(str, df.columns))}")
        return df[column].to_numpy(dtype=float)
    try:
        x = np.loadtxt(path, ndmin=2, comments="#")
    except ValueError as e:
        raise InputError(f"cannot read {path} as numbers: {str(e).splitlines()[0]}")
    if column is not None and not str(column).isdigit():
        raise InputError(f"--column for a text file is a column number (1 = first), not {column!r}")
    col = 0 if column is None else int(column) - 1
    if x.size == 0 or not 0 <= col < x.shape[1]:
        raise InputError(f"{path} has no column {col + 1}")
    return x[:, col]


def read_xy(path, columns="x,y"):
    """The (x, y) trace (n_steps, 2) of a file and the chaos period its metadata gives (or None):
    a parquet file (a `run` trace: columns x, y, metadata tc), a CSV file with a header, or a text
    file of numbers (columns by number, 1 = first)."""
    path = pathlib.Path(path)
    if not path.is_file():
        raise InputError(f"cannot read {path}: no such file")
    names = [c.strip() for c in str(columns).split(",")]
    if len(names) != 2:
        raise InputError(f"--columns {columns!r}: expected two columns, e.g. x,y")
    tc = None
    if path.suffix in (".parquet", ".csv"):
        import pandas as pd
        try:
            df = pd.read_parquet(path) if path.suffix == ".parquet" else pd.read_csv(path)
        except Exception as e:                      # pyarrow or the CSV parser: a damaged or foreign file
            raise InputError(f"cannot read {path}: {str(e).splitlines()[0]}") from None
        missing = [c for c in names if c not in df.columns]
        if missing:
            raise InputError(f"{path} has no column(s) {', '.join(missing)}; it has {', '.join(map(str, df.columns))}")
        xy = df[names].to_numpy(dtype=float)
        if path.suffix == ".parquet":
            from cmsweep.pipeline.output import read_metadata
            try:
                tc = read_metadata(path).get("tc")
            except (KeyError, TypeError, ValueError):
                tc = None
    else:
        if not all(c.isdigit() for c in names):
            raise InputError(f"--columns for a text file are column numbers (1 = first), not {columns!r}")
        xy = np.stack([read_series(path, c) for c in names], axis=-1)
    if len(xy) == 0:
        raise InputError(f"{path} holds no rows")
    return xy, tc
