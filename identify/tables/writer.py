"""The tables' container and their one writer: CSV and Markdown, all files or none.

:func:`markdown_table` formats a DataFrame as a Markdown table (per-column formats, empty cells
for NaN, ``|`` escaped); :func:`write_tables` writes every table of a :class:`Tables` as CSV and
Markdown atomically, all of them or none.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from isu_bench.rig.errors import RunFileError
from isu_bench.rig.fileio import write_bytes


@dataclass
class Tables:
    """The tables as DataFrames and Markdown, and what could not be made (and why)."""

    frames: dict = field(default_factory=dict)  # name -> DataFrame
    markdown: dict = field(default_factory=dict)  # name -> str
    skipped: dict = field(default_factory=dict)  # name -> reason


def table_paths(tables: Tables, directory) -> list[Path]:
    """The files :func:`write_tables` writes for ``tables`` into ``directory``: NAME.csv per frame, NAME.md per text."""
    directory = Path(directory)
    return [*(directory / f"{name}.csv" for name in tables.frames), *(directory / f"{name}.md" for name in tables.markdown)]


def write_tables(tables: Tables, directory) -> list[Path]:
    """Write every table (CSV, and Markdown per table): all of the files, or none.

    Every file's bytes are made first; each is written (atomically) to a staging name beside
    its target, and only when all are there are they renamed into place. A file that cannot
    be written is a one-line :class:`~isu_bench.rig.errors.RunFileError`, and the staged files are
    removed: the folder keeps what it held (earlier tables are not half replaced). What is
    left to fail after that is a rename inside one folder onto a file, which only a failing
    file system does; a folder standing where a file goes is refused before anything.
    """
    contents = [*(frame.to_csv(index=False, float_format="%.6g").encode("utf-8") for frame in tables.frames.values()),
                *(text.encode("utf-8") for text in tables.markdown.values())]
    files = dict(zip(table_paths(tables, directory), contents))
    for path in files:
        if path.is_dir():
            raise RunFileError(f"{path}: cannot write there: it is a folder (give the tables another --out)")
    staged = []
    try:
        for path, data in files.items():
            stage = path.with_name(f".{path.name}.{os.getpid()}.staged")
            write_bytes(stage, data)
            staged.append((stage, path))
        for stage, path in staged:
            try:
                os.replace(stage, path)
            except OSError as exc:
                raise RunFileError(f"{path}: cannot write ({exc.strerror or exc})") from None
    finally:
        for stage, _ in staged:
            stage.unlink(missing_ok=True)
    return list(files)


def nan_if_none(x):
    """NaN for None (a table cell fit.json leaves empty), else the float."""
    return np.nan if x is None else float(x)


def deviation_pct(ours, theirs):
    """100 (ours / theirs - 1), NaN where either is missing or theirs is 0."""
    if ours is None or theirs is None or not np.isfinite(ours) or not np.isfinite(theirs) or theirs == 0:
        return np.nan
    return float(100 * (ours / theirs - 1))


def markdown_table(frame: pd.DataFrame, formats: dict | None = None) -> str:
    """A DataFrame as a Markdown table; ``formats`` maps a column to a format string (``\"{:.3f}\"``)."""
    formats = formats or {}
    head = "| " + " | ".join(frame.columns) + " |"
    rule = "| " + " | ".join("---" for _ in frame.columns) + " |"
    lines = [head, rule]
    for _, row in frame.iterrows():
        cells = []
        for c in frame.columns:
            v = row[c]
            if isinstance(v, (float, np.floating)) and not np.isfinite(v):
                cells.append("")
            elif c in formats and isinstance(v, (int, float, np.integer, np.floating)):
                cells.append(formats[c].format(v))
            elif isinstance(v, (float, np.floating)):
                cells.append(f"{v:g}")
            else:
                cells.append(str(v).replace("|", "\\|"))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)
