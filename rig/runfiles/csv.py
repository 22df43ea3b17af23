"""The CSV run-table format (``STEM.csv``): a header line of the column names, one line per sample.

Writing: every number in the shortest decimal that reads back as the same float64, and every
cell with a decimal point (``0.0``, ``2.0``, never ``0`` or ``2``): polars and DuckDB infer a
column's type from its first cells and would read a valve run's ``opening_mm`` (``0`` for
thousands of rows) as integers, refuse the file or round every opening. Negative zero is
written as ``0.0`` (:func:`isu_bench.rig.runfiles.schema.run_table`). A run that records
streams its lines to ``STEM.csv.part`` (:class:`Stream`), renamed when it ends.

Reading (a run's own files and a bench's exports): UTF-8, Windows-1252, and UTF-16 or UTF-32
with or without a byte-order mark; LF, CRLF or CR-only line ends (an old Mac's export); a
field separator and decimal mark as :class:`isu_bench.rig.runfiles.formats.ReadOptions` says.
The frame is indexed by each row's line in the file (the header is line 1). Before parsing,
the file's shape is checked against the memory there is to read it in.
"""

from __future__ import annotations

import codecs
import csv
import io
import os
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.csv as pacsv

from isu_bench.rig.errors import RunFileError
from isu_bench.rig.fileio import check_memory, sha256_of
from isu_bench.rig.runfiles import layout
from isu_bench.rig.runfiles.formats import ReadOptions

NAME = "csv"
MAX_NAME_CHARS = 1000  # a column name longer than this is not a header
_FIELD_LIMIT = csv.field_size_limit()
_WRITE = pacsv.WriteOptions(include_header=False, quoting_style="none")
_INTEGRAL_BELOW = 1e15  # a whole float64 below this is written as digits by Arrow, so it takes ".0"


# --- writing ---------------------------------------------------------------------------------
def header(names) -> bytes:
    """The header line: the column names, comma-separated, unquoted."""
    return (",".join(names) + "\n").encode()


def _text_column(values: pa.Array) -> pa.Array:
    """A float64 column's cells as text: Arrow's shortest decimal, with ``.0`` after a whole number."""
    text = pc.cast(values, pa.string())
    x = values.to_numpy()
    whole = (np.floor(x) == x) & (np.abs(x) < _INTEGRAL_BELOW)
    n = int(np.count_nonzero(whole))
    if n == len(x):
        text = pc.binary_join_element_wise(text, ".0", "")
    elif n:
        mask = pa.array(whole)
        text = pc.replace_with_mask(text, mask, pc.binary_join_element_wise(text.filter(mask), ".0", ""))
    if n != len(x) and not np.all(np.isfinite(x) & ((np.abs(x) >= 1e-6) | (x == 0)) & (np.abs(x) < _INTEGRAL_BELOW)):
        # exponent forms (1e-7, 1e+21) carry no decimal point either: 1.0e-7
        text = pc.replace_substring_regex(text, r"^(-?[0-9]+)(e[-+]?[0-9]+)$", r"\1.0\2")
    return text


def text_table(table: pa.Table) -> pa.Table:
    """A table of float64 columns as the text cells the CSV holds (every column in one pass: a streamed
    block of a few samples costs a few calls, not a few per column)."""
    n, names = table.num_rows, table.column_names
    if not names:
        return table
    values = np.concatenate([column.to_numpy() for column in table.columns])
    text = _text_column(pa.array(values, type=pa.float64()))
    return pa.Table.from_arrays([text.slice(k * n, n) for k in range(len(names))], names=names)


def encode(table: pa.Table) -> bytes:
    """A whole run's table as the bytes of its CSV file."""
    sink = io.BytesIO()
    sink.write(header(table.column_names))
    if table.num_rows:
        pacsv.write_csv(text_table(table), sink, write_options=_WRITE)
    return sink.getvalue()


class Stream:
    """A run's lines streamed to its open ``.part`` file while it records (each block whole once flushed)."""

    def __init__(self, fh, schema: pa.Schema):
        self._fh = fh
        fh.write(header(schema.names))

    def write(self, table: pa.Table) -> None:
        if table.num_rows:
            pacsv.write_csv(text_table(table), self._fh, write_options=_WRITE)

    def close(self) -> None:
        pass


def finish(part: Path, data_path: Path, schema: pa.Schema) -> str:
    """The closed ``.part`` renamed into place; its SHA-256."""
    os.replace(part, data_path)
    return sha256_of(data_path)


def recover(path: Path, schema: pa.Schema) -> int:
    """Cut a CSV killed mid-write after its last whole line; the number of data rows left."""
    data = path.read_bytes()
    end = data.rfind(b"\n") + 1
    if end < len(data):
        with open(path, "r+b") as fh:
            fh.truncate(end)
    return max(0, data[:end].count(b"\n") - 1)


# --- reading ---------------------------------------------------------------------------------
def count_rows(path: Path, data: bytes) -> int:
    """The data rows of a CSV's bytes (lines that are not blank, less the header)."""
    data = _normalised(path, data)
    lines = data.count(b"\n") + (0 if data.endswith(b"\n") or not data else 1)
    if b"\n\n" in data or b"\n\r\n" in data or data.startswith(b"\n"):
        lines = sum(1 for line in data.split(b"\n") if line.strip())
    return max(0, lines - 1)


_BOMS = ((codecs.BOM_UTF32_LE, "utf-32"), (codecs.BOM_UTF32_BE, "utf-32"), (codecs.BOM_UTF16_LE, "utf-16"),
         (codecs.BOM_UTF16_BE, "utf-16"), (codecs.BOM_UTF8, "utf-8-sig"))
_WIDE = ("utf-32-le", "utf-32-be", "utf-16-le", "utf-16-be")


def text_encoding(data: bytes) -> str | None:
    """The encoding a byte-order mark names, or that NUL bytes between ASCII characters show; None for a byte encoding."""
    for bom, name in _BOMS:
        if data.startswith(bom):
            return name
    head = data[:4096]
    if b"\x00" not in head:
        return None
    for name in _WIDE:
        width = 4 if "32" in name else 2
        try:
            text = head[: len(head) // width * width].decode(name)
        except UnicodeDecodeError:
            continue
        if text and "\x00" not in text and sum(c.isprintable() or c in "\r\n\t" for c in text) >= 0.95 * len(text):
            return name
    return None


def _normalised(path: Path, data: bytes) -> bytes:
    """The bytes as UTF-8 (or the file's byte encoding) with LF line ends: a wide encoding decoded, CR-only ends made LF."""
    wide = text_encoding(data)
    if wide is not None and wide != "utf-8-sig":
        try:
            data = data.decode(wide).encode("utf-8")
        except UnicodeDecodeError as exc:
            raise RunFileError(f"{path}: not a valid {wide.upper()} text file ({exc.reason} at byte {exc.start}); save it "
                               "as UTF-8") from None
        if data.startswith(codecs.BOM_UTF8):
            data = data[len(codecs.BOM_UTF8):]
    elif wide == "utf-8-sig":
        data = data[len(codecs.BOM_UTF8):]
    if b"\r" in data and data.count(b"\r") > data.count(b"\r\n"):  # lone CRs: an old Mac's line ends
        data = data.replace(b"\r\n", b"\n").replace(b"\r", b"\n")
    return data


def _byte_encoding(data: bytes) -> str:
    """UTF-8 when the bytes are; else Windows-1252, what a European bench's export with 'degC' in it most often is."""
    try:
        data.decode("utf-8")
        return "utf-8"
    except UnicodeDecodeError:
        return "cp1252"


def read(path: Path, data: bytes, options: ReadOptions = ReadOptions()) -> pd.DataFrame:
    """Read a CSV file's bytes into a DataFrame, with errors that name the file and line.

    The frame's index is each row's line number in the file, so that an error found later
    names the right line even when the file has blank lines, a preamble or a units row. Where
    the header and the data are, and which separator the rows use, come from the first lines
    (:mod:`isu_bench.rig.runfiles.layout`): a preamble is skipped, a units row is read into
    ``frame.attrs["units"]`` (column -> unit), tabs or runs of spaces are read as such when the
    default ``,`` splits no row, a headerless file takes ``options.names``; what was done is in
    ``frame.attrs["notes"]``. ``sep`` and ``decimal`` read a spreadsheet's export in a locale
    with a decimal comma (``;`` and ``,``); a semicolon file read with the default separator is
    refused, saying so.
    """
    path = Path(path)
    decimal = options.decimal
    data = _normalised(path, data)
    if not data.strip():
        raise RunFileError(f"{path}: the file is empty (expected a header line and data rows)")
    encoding = _byte_encoding(data)
    lines, starts = _first_lines(data, encoding)
    sep, notes = layout.choose_separator(path, lines, options.sep, decimal)
    shape = layout.find_layout(path, layout.split_rows(lines, sep), decimal=decimal, names=options.names,
                               skip_rows=options.skip_rows)
    notes = [*notes, *shape.notes]
    header_line = None if shape.header is None else lines[shape.header]
    names = list(options.names) if options.names else _header(path, header_line, sep, shape.header + 1)
    names = [n.strip() for n in names]
    body = data[starts[shape.data]:] if shape.data < len(starts) else b""
    first_data_line = shape.data + 1  # the file's line of the body's first line
    units = {}
    if shape.units is not None:
        cells = layout.split_rows([lines[shape.units]], sep)[0]
        units = {name: cell.strip().strip("()[] ") for name, cell in zip(names, cells) if cell.strip()}
    twice = [name for i, name in enumerate(names) if name in names[:i]]
    if twice:
        fields = [str(i + 1) for i, name in enumerate(names) if name == twice[0]]
        where = "--names" if options.names else f"line {shape.header + 1}"
        raise RunFileError(f"{path}: {where} names column {twice[0]} {len(fields)} times (fields {', '.join(fields)}); "
                           "each column must appear once")
    _check_memory(path, data, len(names))
    try:
        with warnings.catch_warnings():
            # a row longer than the header would silently become an index column: make it an error
            warnings.simplefilter("error", pd.errors.ParserWarning)
            df = pd.read_csv(io.BytesIO(body), header=None, names=names, skipinitialspace=True, index_col=False,
                             sep=r"\s+" if sep == layout.WHITESPACE else sep, decimal=decimal, encoding=encoding,
                             engine="c")
    except pd.errors.EmptyDataError:
        raise RunFileError(f"{path}: no data rows after the header line") from None
    except (pd.errors.ParserError, pd.errors.ParserWarning, ValueError) as exc:
        ragged = _first_ragged_line(body, sep=sep, fields=len(names), first=first_data_line)
        raise RunFileError(f"{path}: malformed CSV ({ragged or ' '.join(str(exc).split())[:300]})") from None
    except UnicodeDecodeError as exc:
        raise RunFileError(f"{path}: not a text CSV file ({exc.reason} at byte {exc.start})") from None
    except MemoryError:
        raise RunFileError(f"{path}: not enough memory to read {len(data) / 2**30:.3g} GiB of CSV") from None
    if df.empty:
        raise RunFileError(f"{path}: no data rows after the header line")
    df.index = _line_numbers(body, len(df), first_data_line)
    df.index.name = "line"
    df.attrs["notes"] = notes
    df.attrs["units"] = units
    return df


def _first_lines(data: bytes, encoding: str) -> tuple[list[str], list[int]]:
    """The first :data:`isu_bench.rig.runfiles.layout.SAMPLE_LINES` lines as text, and the byte offset each starts at."""
    lines, starts, at = [], [], 0
    while at < len(data) and len(lines) < layout.SAMPLE_LINES:
        end = data.find(b"\n", at)
        end = len(data) if end < 0 else end
        starts.append(at)
        lines.append(data[at:end].decode(encoding, errors="replace").rstrip("\r"))
        at = end + 1
    return lines, starts


def _header(path: Path, first: str, sep: str, number: int = 1) -> list[str]:
    """The header's fields, or a one-line error for a field no header has (too long, a quote that never closes)."""
    if sep == layout.WHITESPACE:
        return first.split()
    long = next((i for i, field in enumerate(first.split(sep)) if len(field) > MAX_NAME_CHARS), None)
    if long is not None:
        raise RunFileError(f"{path}: line {number}, field {long + 1} is {len(first.split(sep)[long]):,} characters long, "
                           f"more than a column name may be ({MAX_NAME_CHARS:,}): line {number} must be the header, the "
                           f"columns' names")
    try:
        return next(csv.reader(io.StringIO(first), delimiter=sep, skipinitialspace=True, strict=True), [])
    except csv.Error as exc:
        raise RunFileError(f"{path}: line {number} is not a valid header line ({exc}): the columns' names, separated by "
                           f"{sep!r}, a name with the separator in it in double quotes") from None


BYTES_PER_CELL = 24  # a float cell parsed (11 bytes measured with a 66 MB file) and checked (8 more), with margin


def _check_memory(path: Path, data: bytes, columns: int) -> None:
    """Refuse, before parsing, a file whose rows and columns need more memory than is available."""
    rows = data.count(b"\n")
    check_memory(path, rows * (max(1, columns) * BYTES_PER_CELL + 16), f"{rows:,} lines x {columns} columns")


def _line_numbers(body: bytes, rows: int, first: int) -> np.ndarray:
    """File line numbers of the data rows (``body`` starts on the file's line ``first``), skipping blank lines as pandas does."""
    if b"\n\n" not in body and b"\n\r\n" not in body and not body.startswith((b"\n", b"\r\n")):
        return np.arange(rows) + first
    numbers = [n for n, line in enumerate(body.split(b"\n"), start=first) if line.strip()]
    return np.asarray(numbers[:rows])


def _first_ragged_line(body: bytes, *, sep: str = ",", fields: int, first: int) -> str | None:
    """What is malformed first: 'line N has K fields, the header M', or a quoted field that never closes."""
    text = body.decode(_byte_encoding(body), errors="replace")
    if sep == layout.WHITESPACE:
        for n, line in enumerate(text.split("\n"), start=first):
            if line.strip() and len(line.split()) != fields:
                return f"line {n} has {len(line.split())} fields, the header {fields}"
        return None
    rows = csv.reader(io.StringIO(text, newline=""), delimiter=sep)
    number = first  # the line the next row starts on
    try:
        for row in rows:
            spans = rows.line_num - (number - first)
            if spans > 1 and any("\n" in field for field in row):
                return f"line {number}: a quoted field runs over {spans} lines (a double quote that never closes?)"
            if row and len(row) != fields:
                return f"line {number} has {len(row)} fields, the header {fields}"
            number = first + rows.line_num
    except csv.Error:
        return (f"line {number}: a field opened by a double quote never closes, or is longer than {_FIELD_LIMIT:,} "
                "characters")
    return None
