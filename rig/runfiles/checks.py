"""Checks of a run's table once read, and where a row of it is in its file.

A format's reader indexes its frame by the place of each row, the index named after the word
for it (``line`` for a text file, whose header is line 1; ``row`` for a binary table, counted
from 1: :mod:`isu_bench.rig.runfiles.formats`), so that every check names the place the user
can find in the file, whatever the format.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from isu_bench.rig.errors import RunFileError

PLACES = ("line", "row")  # the index names a format's reader gives its frame


def line_of(frame, i: int) -> int:
    """The file line of positional row i of a frame read from a text file (i + 2 when the frame is not indexed by line)."""
    index = getattr(frame, "index", None)
    if index is not None and index.name == "line":
        return int(index[i])
    return i + 2


def place_of(frame, i: int) -> str:
    """Where positional row i of a frame read by a format's reader is in its file: ``"line 7"`` or ``"row 6"``.

    An array, or a frame not indexed by place, counts lines from 2 (the header is line 1).
    """
    index = getattr(frame, "index", None)
    if index is not None and index.name in PLACES and index.name != "line":
        return f"{index.name} {int(index[i])}"
    return f"line {line_of(frame, i)}"


def check_numeric(df: pd.DataFrame, columns, path: Path) -> pd.DataFrame:
    """Check that the columns exist, are numbers and are finite; errors name the line (CSV) or row (Parquet) and column.

    Returns a copy of the columns as float64. Line numbers count the header as line 1.
    """
    missing = [c for c in columns if c not in df.columns]
    if missing:
        raise RunFileError(
            f"{path}: missing column(s) {', '.join(missing)}; found {', '.join(map(str, df.columns))}"
        )
    out = {}
    for c in columns:
        raw = df[c]
        if isinstance(raw, pd.DataFrame):  # a header that names the column twice
            raise RunFileError(f"{path}: column {c} appears {raw.shape[1]} times; each column must appear once")
        if pd.api.types.is_bool_dtype(raw) or pd.api.types.is_datetime64_any_dtype(raw):
            raise RunFileError(f"{path}: column {c} holds {raw.dtype} values; expected numbers")
        values = pd.to_numeric(raw, errors="coerce")
        bad = values.isna() & raw.notna()
        if bad.any():
            i = int(np.flatnonzero(bad.to_numpy())[0])
            units_row = i == 0 and bad.sum() == 1 and len(df) > 1
            hint = (" (a row of units under the header? delete it: the unit goes in the header, 'Force (N)', or after "
                    "@ in --column)") if units_row else ""
            raise RunFileError(f"{path}: {place_of(df, i)}, column {c}: {raw.iloc[i]!r} is not a number{hint}")
        arr = values.to_numpy(float)
        finite = np.isfinite(arr)
        if not finite.all():
            i = int(np.flatnonzero(~finite)[0])
            what = "empty or NaN" if np.isnan(arr[i]) else "infinite"
            share = float(np.mean(np.isnan(arr)))
            hint = (f"; {share:.0%} of the column is empty: a channel logged at a lower rate than the others? fill it "
                    f"or leave the column out") if np.isnan(arr[i]) and share > 0.2 else ""
            raise RunFileError(f"{path}: {place_of(df, i)}, column {c}: value is {what} (expected a finite number){hint}")
        out[c] = arr
    return pd.DataFrame(out, index=df.index)


def check_time(time, path: Path, column="time_s", *, rounded_ok: bool = False) -> None:
    """Time must increase strictly: names the first line (CSV) or row (Parquet) where it does not.

    ``time`` is a column of a frame read by a format's reader (whose index is the file's line
    or row) or an array (its rows then count from line 2). ``rounded_ok`` accepts a stamp that
    repeats the one before when the stamps are rounded to at least half the sample period (a
    5 kHz logger's millisecond stamps); time running backwards is refused either way, and so
    are stamps that never change.
    """
    values = np.asarray(time, dtype=float)
    if values.size < 2:
        return
    d = np.diff(values)
    if np.all(d == 0):
        raise RunFileError(
            f"{path}: {place_of(time, 1)}, column {column}: time repeats ({values[0]:g} then {values[1]:g} s), and every "
            f"stamp from {place_of(time, 0)} to {place_of(time, values.size - 1)} is {values[0]:g} s: time must increase "
            f"from sample to sample (is {column} the time column?)"
        )
    bad = d < 0
    step = (values[-1] - values[0]) / (values.size - 1)  # the mean period (the median is 0 for 5 kHz in milliseconds)
    if not rounded_ok or not np.any(d == 0) or step <= 0 or stamp_resolution(values) < 0.5 * step:
        bad |= d == 0
    if np.any(bad):
        i = int(np.flatnonzero(bad)[0]) + 1
        what = "repeats" if d[i - 1] == 0 else "runs backwards"
        rule = ("it must increase (a repeated stamp is accepted only when the stamps are rounded to half the sample "
                "period or more)" if rounded_ok else "it must increase strictly")
        raise RunFileError(
            f"{path}: {place_of(time, i)}, column {column}: time {what} ({values[i - 1]:g} then {values[i]:g} s); {rule}"
        )


def stamp_resolution(t) -> float:
    """The coarsest decimal step (10 ms to 1 ns) every stamp is a multiple of [s]; 0 for stamps finer still."""
    t = np.asarray(t, dtype=float)
    for r in (1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9):
        if np.allclose(np.round(t / r) * r, t, atol=r * 1e-3, rtol=0):
            return r
    return 0.0
