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
