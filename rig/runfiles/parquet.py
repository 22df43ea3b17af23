"""The Parquet run-table format (``STEM.parquet``): float64 columns, each with its unit in the field metadata.

Written as plain-encoded float64 pages compressed with snappy (dictionary pages and zstd make
files half as large and writing two to three times slower; benchmarks/bench_formats.py). A run
that records streams an Arrow IPC stream to ``STEM.parquet.part`` (:class:`Stream`: every block
is whole on disk once flushed, as a CSV's lines are), converted to Parquet when it ends.

Read with pyarrow; the frame is indexed by row number, counted from 1 (index name ``row``). A
unit in a field's metadata that contradicts the one the column's name spells is an error.
"""

from __future__ import annotations

import hashlib
import io
from pathlib import Path

import pandas as pd
import pyarrow as pa
import pyarrow.ipc as paipc
import pyarrow.parquet as pq

from isu_bench.rig.errors import RunFileError
from isu_bench.rig.fileio import check_memory, one_line, write_bytes
from isu_bench.rig.runfiles.formats import ReadOptions
from isu_bench.rig.runfiles.schema import COLUMN_UNITS

NAME = "parquet"


# --- writing ---------------------------------------------------------------------------------
def encode(table: pa.Table) -> bytes:
    """A whole run's table as the bytes of its Parquet file."""
    sink = pa.BufferOutputStream()
    pq.write_table(table, sink, compression="snappy", use_dictionary=False, write_statistics=False)
    return sink.getvalue().to_pybytes()


class Stream:
    """A run's blocks streamed as an Arrow IPC stream to its open ``.part`` file while it records."""

    def __init__(self, fh, schema: pa.Schema):
        self._writer = paipc.new_stream(fh, schema)

    def write(self, table: pa.Table) -> None:
        self._writer.write_table(table)

    def close(self) -> None:
        self._writer.close()


def finish(part: Path, data_path: Path, schema: pa.Schema) -> str:
    """The closed IPC stream converted to the Parquet data file (atomically), the stream removed; the file's SHA-256."""
    data = encode(read_stream(part, schema))
    write_bytes(data_path, data)
    part.unlink()
    return hashlib.sha256(data).hexdigest()


def recover(path: Path, schema: pa.Schema) -> int:
    """Rewrite a killed run's Arrow IPC stream as a Parquet file; the rows it kept."""
    table = read_stream(path, schema)
    write_bytes(path, encode(table))
    return table.num_rows


def read_stream(path: Path, schema: pa.Schema | None = None) -> pa.Table:
    """Every whole record batch of an Arrow IPC stream (a Parquet run's ``.part``), a killed writer's last one dropped."""
    batches = []
    with open(path, "rb") as fh:
        try:
            reader = paipc.open_stream(fh)
        except (pa.ArrowInvalid, OSError):
            if schema is None:
                raise RunFileError(f"{path}: not an Arrow IPC stream (no schema was written)") from None
            return schema.empty_table()
        schema = reader.schema
        while True:
            try:
                batches.append(reader.read_next_batch())
            except StopIteration:
                break
            except (pa.ArrowInvalid, OSError):  # cut mid-batch: what came before is whole
                break
    return pa.Table.from_batches(batches, schema=schema)


# --- reading ---------------------------------------------------------------------------------
def _file(path: Path, data: bytes) -> pq.ParquetFile:
    try:
        return pq.ParquetFile(io.BytesIO(data))
    except (pa.ArrowException, OSError) as exc:
        raise RunFileError(f"{path}: not a readable Parquet file ({one_line(exc)})") from None


def count_rows(path: Path, data: bytes) -> int:
    """The rows its footer records."""
    return _file(path, data).metadata.num_rows


def read(path: Path, data: bytes, options: ReadOptions = ReadOptions()) -> pd.DataFrame:
    """Read a Parquet file's bytes into a DataFrame indexed by row number (from 1), checking its columns and units."""
    path = Path(path)
    pf = _file(path, data)
    meta = pf.metadata
    check_memory(path, meta.num_rows * meta.num_columns * 16, f"{meta.num_rows:,} rows x {meta.num_columns} columns")
    try:
        table = pf.read()
    except (pa.ArrowException, OSError) as exc:
        raise RunFileError(f"{path}: not a readable Parquet file ({one_line(exc)})") from None
    except MemoryError:
        raise RunFileError(f"{path}: not enough memory to read the Parquet file") from None
    names = table.column_names
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise RunFileError(f"{path}: column {twice[0]} appears {names.count(twice[0])} times; each column must appear once")
    for field in table.schema:
        t = field.type
        if not (pa.types.is_integer(t) or pa.types.is_floating(t) or pa.types.is_decimal(t) or pa.types.is_boolean(t)
                or pa.types.is_string(t) or pa.types.is_large_string(t) or pa.types.is_null(t)
                or pa.types.is_timestamp(t)):
            raise RunFileError(f"{path}: column {field.name} is of type {t}; expected numbers")
        unit = (field.metadata or {}).get(b"unit")
        if unit is not None and field.name in COLUMN_UNITS and unit.decode(errors="replace") != COLUMN_UNITS[field.name]:
            raise RunFileError(f"{path}: column {field.name}: the file's metadata gives the unit "
                               f"{unit.decode(errors='replace')!r}, the name spells {COLUMN_UNITS[field.name]!r}")
    if table.num_rows == 0:
        raise RunFileError(f"{path}: no data rows")
    df = table.to_pandas()
    df.index = pd.RangeIndex(1, len(df) + 1, name="row")
    return df


def units(path: str | Path) -> dict:
    """Column -> unit, as a Parquet run file's schema metadata records them."""
    schema = pq.read_schema(path)
    return {f.name: (f.metadata or {}).get(b"unit", b"").decode() for f in schema}
