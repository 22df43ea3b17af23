"""The Excel workbook format (``.xlsx``), read only: a spreadsheet's sheet read as a CSV is.

A bench's export or an engineer's own table saved from a spreadsheet. The first sheet is read
(through pandas and openpyxl, imported when a workbook is first read), its cells laid out as a
CSV's fields are (:mod:`isu_bench.rig.runfiles.layout`: a preamble above the header skipped,
a units row under it read, a headerless sheet named by ``ReadOptions.names``), then indexed by
the sheet's own row numbers (index name ``row``, as the spreadsheet shows them), so a message
names the row a user finds. Date and time cells are kept as dates (the time column's stamps);
formulas are read as the values the spreadsheet last computed. Runs are never written in it.
"""

from __future__ import annotations

import datetime as dt
import io
import zipfile
from pathlib import Path

import numpy as np
import pandas as pd

from isu_bench.rig.errors import RunFileError
from isu_bench.rig.fileio import check_memory
from isu_bench.rig.runfiles import layout
from isu_bench.rig.runfiles.formats import ReadOptions

NAME = "xlsx"
CELL_BYTES = 64  # memory per cell read through openpyxl, with margin


def _grid(path: Path, data: bytes) -> pd.DataFrame:
    if not zipfile.is_zipfile(io.BytesIO(data)):
        raise RunFileError(f"{path}: not an Excel workbook (an .xlsx file is a zip archive; save the sheet as .xlsx or "
                           f"as CSV)")
    check_memory(path, len(data) * CELL_BYTES, f"a {len(data) / 2**20:.3g} MB workbook")
    try:
        return pd.read_excel(io.BytesIO(data), sheet_name=0, header=None, dtype=object, engine="openpyxl")
    except ImportError:
        raise RunFileError(f"{path}: reading .xlsx needs openpyxl (pip install openpyxl)") from None
    except (ValueError, KeyError, OSError, zipfile.BadZipFile, TypeError) as exc:
        raise RunFileError(f"{path}: not a readable Excel workbook ({' '.join(str(exc).split())[:200]})") from None
    except MemoryError:
        raise RunFileError(f"{path}: not enough memory to read the workbook") from None


def _text(cell) -> str:
    if cell is None or (isinstance(cell, float) and np.isnan(cell)):
        return ""
    if isinstance(cell, (dt.datetime, dt.date, dt.time, pd.Timestamp)):
        return str(cell)
    if isinstance(cell, float) and cell.is_integer():
        return repr(cell)
    return str(cell)


def count_rows(path: Path, data: bytes) -> int:
    """The data rows of the first sheet (below its header)."""
    return len(read(path, data))


def read(path: Path, data: bytes, options: ReadOptions = ReadOptions()) -> pd.DataFrame:
    """The first sheet as a DataFrame indexed by the sheet's row numbers; the layout's notes and units in ``attrs``."""
    path = Path(path)
    grid = _grid(path, data)
    grid = grid.dropna(how="all", axis=1)
    if grid.empty:
        raise RunFileError(f"{path}: the first sheet is empty (expected a header row and data rows)")
    last = int(np.flatnonzero(grid.notna().any(axis=1).to_numpy())[-1]) + 1
    grid = grid.iloc[:last]
    sample = [[_text(c) for c in row] for row in grid.iloc[: layout.SAMPLE_LINES].itertuples(index=False)]
    shape = layout.find_layout(path, sample, decimal=".", names=options.names, skip_rows=options.skip_rows,
                               place="row", first=1)
    width = grid.shape[1]
    if options.names:
        names = list(options.names) + [f"column {k + 1}" for k in range(len(options.names), width)]
    else:
        names = [_text(c).strip() or f"column {k + 1}" for k, c in enumerate(grid.iloc[shape.header])]
    twice = [n for i, n in enumerate(names) if n in names[:i]]
    if twice:
        raise RunFileError(f"{path}: row {shape.header + 1 if shape.header is not None else '--names'} names column "
                           f"{twice[0]} {names.count(twice[0])} times; each column must appear once")
    body = grid.iloc[shape.data:]
    body = body[body.notna().any(axis=1)]
    if body.empty:
        raise RunFileError(f"{path}: no data rows below the header row")
    df = pd.DataFrame({name: body.iloc[:, k].to_numpy() for k, name in enumerate(names)})
    df = df[[n for n in names if not n.startswith("column ") or df[n].notna().any()]]
    for name in df.columns:  # numbers as numbers (openpyxl gives int and float cells as objects)
        values = df[name]
        if not any(isinstance(v, (dt.datetime, dt.date, dt.time, pd.Timestamp)) for v in values.head(5)):
            converted = pd.to_numeric(values, errors="coerce")
            if converted.notna().sum() == values.notna().sum():
                df[name] = converted.astype(float)
    df.index = pd.Index(body.index.to_numpy() + 1, name="row")
    units = {}
    if shape.units is not None:
        units = {n: _text(c).strip().strip("()[] ") for n, c in zip(names, grid.iloc[shape.units]) if _text(c).strip()}
    df.attrs["notes"] = list(shape.notes)
    df.attrs["units"] = units
    return df
