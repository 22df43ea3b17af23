"""The run-table formats, by suffix: one module per format, one line each in :data:`FORMATS`.

python-can keeps its log formats the same way (a suffix picks the module). Nothing outside a
format's module branches on its name: the code asks the entry (:func:`by_name`,
:func:`for_path`) and calls its module, imported when first needed (this module imports no
pyarrow or pandas, so the command line can read the names at start-up).

A format's module (``isu_bench.rig.runfiles.NAME``) provides, for reading:

- ``read(path, data, options) -> pandas.DataFrame``: the table, indexed by where each row is in
  the file, the index named after the word for it (``"line"``, with the header as line 1, or
  ``"row"``, counted from 1): :func:`isu_bench.rig.runfiles.checks.place_of` names a row of any
  format in a message. ``options`` is a :class:`ReadOptions`; a format ignores what does not
  apply to it. Errors are :class:`isu_bench.rig.errors.RunFileError` naming the file and place.
- ``count_rows(path, data) -> int``: the number of sample rows (checked against the sidecar's
  ``samples``).

A format that is only read (``writes=False``: a spreadsheet's workbook) provides these two only.
When its entry ``writes``, also:

- ``encode(table) -> bytes``: a whole run's :class:`pyarrow.Table` as the file's bytes;
- ``Stream(fh, schema)``: writes blocks (``write(table)``) to an open ``STEM.SUFFIX.part`` file
  while a run records, each block whole on disk once flushed; ``close()``;
- ``finish(part, data_path, schema) -> str``: the closed ``.part`` becomes the data file (renamed
  or converted, atomically); returns the data file's SHA-256;
- ``recover(path, schema) -> int``: a ``.part`` left by a killed process (already renamed to a
  data file's name) made a whole data file; returns the rows it kept.

To add a format: write ``rig/runfiles/NAME.py`` with those functions and add its line here.
"""

from __future__ import annotations

import os
import stat
from dataclasses import dataclass
from importlib import import_module
from pathlib import Path
from types import ModuleType

from isu_bench.rig.errors import RunFileError

PART = ".part"  # a data file being recorded: STEM.csv.part, STEM.parquet.part


@dataclass(frozen=True)
class Format:
    """One run-table format: its name (``data_format``, ``--format``), suffix, whether runs are written in it, and
    the bytes its files start with (None: no magic bytes)."""

    name: str
    suffix: str
    writes: bool
    magic: bytes | None = None

    @property
    def module(self) -> ModuleType:
        return import_module(f"{__package__}.{self.name}")

    @property
    def part_suffix(self) -> str:
        return self.suffix + PART


WHITESPACE = "whitespace"  # ReadOptions.sep: fields separated by runs of spaces or tabs


@dataclass(frozen=True)
class ReadOptions:
    """How to read a table a bench wrote its own way (formats ignore what does not apply to them).

    ``sep`` and ``decimal``: a text file's field separator (or :data:`WHITESPACE`) and decimal
    mark (``;`` and ``,`` for a spreadsheet's export in a locale with a decimal comma).
    ``names``: the columns' names of a file without a header, in order. ``skip_rows``: lines
    (rows) above the header to skip, where the reader's own detection of a preamble
    (:mod:`isu_bench.rig.runfiles.layout`) is not wanted.
    """

    sep: str = ","
    decimal: str = "."
    names: tuple[str, ...] | None = None
    skip_rows: int | None = None


FORMATS: dict[str, Format] = {f.name: f for f in (
    Format("csv", ".csv", writes=True),
    Format("parquet", ".parquet", writes=True, magic=b"PAR1"),
    Format("xlsx", ".xlsx", writes=False),  # a spreadsheet's workbook: read, never written
)}
DATA_FORMATS = tuple(name for name, f in FORMATS.items() if f.writes)  # what runs are recorded in (--format)
DEFAULT_FORMAT = "csv"  # a file of another suffix, without magic bytes, is read as text
SUFFIXES = {f.suffix: f for f in FORMATS.values()}


def by_name(name: str, *, written: bool = True) -> Format:
    """The format called ``name`` (one runs are written in, unless ``written`` is False), else a one-line error."""
    names = DATA_FORMATS if written else tuple(FORMATS)
    if name not in names:
        raise RunFileError(f"data format {name!r} is not one of {', '.join(names)}")
    return FORMATS[name]


def for_path(path: Path, head: bytes | None = None) -> Format:
    """The format a file is in: by its suffix, else by the magic bytes it starts with (``head``), else text (CSV)."""
    fmt = SUFFIXES.get(Path(path).suffix.lower())
    if fmt is not None:
        return fmt
    if head is None:
        head = _head(path)
    for fmt in FORMATS.values():
        if fmt.magic and head.startswith(fmt.magic):
            return fmt
    return FORMATS[DEFAULT_FORMAT]


def _head(path: Path) -> bytes:
    """The first bytes of a regular file (nothing of a FIFO or a device, which opening could block on)."""
    try:
        if not stat.S_ISREG(os.stat(path).st_mode):
            return b""
        with open(path, "rb") as fh:
            return fh.read(16)
    except OSError:
        return b""
