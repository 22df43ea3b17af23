"""The run file format: one data table per run (CSV or Parquet), a JSON sidecar with the same stem, and campaign.json.

Written by the offline test programs and by the CAN acquisition client, read by the
identification and the report. ``docs/formats.md`` documents every key; the JSON Schemas
of the sidecar and of campaign.json ship in ``rig/data/schemas``.

- ``STEM.csv`` or ``STEM.parquet`` (``data_format``): the run's samples, one column per
  channel, the unit spelled in each name (Parquet also keeps it in the schema's metadata);
  compression positive for stroke and force.
- ``STEM.json``: the run's conditions and provenance, what was written (``samples`` and the
  data file's SHA-256, checked on every read), and ``complete``: false when the run was cut
  short (its data file then holds every sample received before the cut).
- ``campaign.json``: the list of runs in the folder, updated after every run; a campaign
  holds one data format.

Every file is written to a temporary name in the same folder and renamed into place, so a
reader never sees half a file. :class:`RunWriter` streams a run as samples arrive
(``STEM.csv.part``, or an Arrow IPC stream ``STEM.parquet.part`` that becomes the Parquet
file) and renames or converts it when the run ends, complete or not.
"""

from __future__ import annotations

import csv
import datetime as _dt
import hashlib
import io
import json
import os
import re
import tempfile
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.csv as pacsv
import pyarrow.ipc as paipc
import pyarrow.parquet as pq

from isu_bench import __version__
from isu_bench.rig.errors import ProgramError, RunFileError
from isu_bench.rig.layout import DATA_FORMATS
from isu_bench.rig.programs import registry as programs
from isu_bench.rig.sensors import CHANNELS

FORMAT = "isu-bench-run"
CAMPAIGN_FORMAT = "isu-bench-campaign"
FORMAT_VERSION = 2  # 2: data_format (csv or parquet), unit_name, unit_file relative to the folder or null
CAMPAIGN_FILE = "campaign.json"
REQUIRED_COLUMNS = {name: programs.get(name).required for name in programs.names()}
SUFFIXES = {"csv": ".csv", "parquet": ".parquet"}
PARQUET_METADATA_KEY = b"isu-bench"
# the unit each channel's name spells (rig.quantities' spelling), kept in a Parquet file's schema
COLUMN_UNITS = {
    "time_s": "s", "stroke_mm": "mm", "force_kN": "kN", "velocity_mm_s": "mm/s", "temperature_C": "C",
    "current_A": "A", "p_main_MPa": "MPa", "p_sub_MPa": "MPa", "opening_mm": "mm", "dp_MPa": "MPa",
    "flow_l_min": "l/min",
}
_SHA256 = re.compile(r"[0-9a-f]{64}")


def check_data_format(data_format: str) -> str:
    """``data_format`` if it is one of :data:`isu_bench.rig.layout.DATA_FORMATS`, else a one-line error."""
    if data_format not in DATA_FORMATS:
        raise RunFileError(f"data format {data_format!r} is not one of {', '.join(DATA_FORMATS)}")
    return data_format


def data_format_of(meta: dict, path: Path | None = None) -> str:
    """The data format a sidecar records (``csv`` for a sidecar of format version 1), else the file's suffix."""
    fmt = meta.get("data_format")
    if fmt is None:
        fmt = "parquet" if path is not None and Path(path).suffix == ".parquet" else "csv"
    if fmt not in DATA_FORMATS:
        raise RunFileError(f"{_sidecar_name(path)}: [data_format] is {fmt!r}; valid: {', '.join(DATA_FORMATS)}")
    return fmt


def _sidecar_name(path) -> str:
    return "the sidecar" if path is None else str(Path(path).with_suffix(".json"))


# --- atomic writes ----------------------------------------------------------------------
_UMASK = os.umask(0)
os.umask(_UMASK)
_FILE_MODE = 0o666 & ~_UMASK


def _cannot_write(path: Path, exc: OSError) -> RunFileError:
    if isinstance(exc, (FileExistsError, NotADirectoryError)):
        return RunFileError(f"{path}: cannot write there: a file stands where a folder is needed ({exc.strerror})")
    if isinstance(exc, IsADirectoryError):
        return RunFileError(f"{path}: cannot write there: it is a folder (give a file name)")
    return RunFileError(f"{path}: cannot write ({exc.strerror or exc})")


def make_folder(directory: Path) -> Path:
    """Create an output folder, with a one-line error when it cannot be."""
    directory = Path(directory)
    try:
        directory.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise _cannot_write(directory, exc) from None
    return directory


def write_bytes(path: Path, data: bytes) -> None:
    """Write bytes atomically: a temporary file in the same folder, then a rename."""
    path = Path(path)
    make_folder(path.parent)
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    except OSError as exc:
        raise _cannot_write(path, exc) from None
    try:
        os.fchmod(fd, _FILE_MODE)  # mkstemp makes 0600; a user's files follow their umask
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException as exc:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        if isinstance(exc, OSError):
            raise _cannot_write(path, exc) from None
        raise


def write_json(path: Path, obj) -> None:
    """Write JSON atomically (temporary file, then rename)."""
    write_bytes(path, (json.dumps(obj, indent=2, sort_keys=False, allow_nan=False) + "\n").encode())


def write_text(path: Path, text: str) -> None:
    """Write text atomically (temporary file, then rename)."""
    write_bytes(path, text.encode("utf-8"))


def sha256_of(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def now_iso() -> str:
    return _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")


# --- writing a run ------------------------------------------------------------------------
def run_schema(columns) -> pa.Schema:
    """The run's Arrow schema: float64 columns, each with its unit; the units also in the schema's metadata."""
    fields = [pa.field(c, pa.float64(), metadata={b"unit": COLUMN_UNITS[c].encode()}) for c in columns]
    meta = {"format": FORMAT, "format_version": FORMAT_VERSION, "units": {c: COLUMN_UNITS[c] for c in columns}}
    return pa.schema(fields, metadata={PARQUET_METADATA_KEY: json.dumps(meta).encode()})


def _csv_header(columns) -> bytes:
    return (",".join(columns) + "\n").encode()


def encode_table(table: pa.Table, data_format: str) -> bytes:
    """A run's table as the bytes of its data file.

    CSV: the shortest decimal that reads back as the same float64. Parquet: plain-encoded
    float64 pages compressed with snappy (dictionary pages and zstd make files half as large
    and writing two to three times slower; benchmarks/bench_formats.py).
    """
    if data_format == "csv":
        sink = io.BytesIO()
        sink.write(_csv_header(table.column_names))
        pacsv.write_csv(table, sink, write_options=pacsv.WriteOptions(include_header=False))
        return sink.getvalue()
    sink = pa.BufferOutputStream()
    pq.write_table(table, sink, compression="snappy", use_dictionary=False, write_statistics=False)
    return sink.getvalue().to_pybytes()


class RunWriter:
    """Stream one run's samples to ``STEM.csv.part`` (or ``STEM.parquet.part``); :meth:`close` finishes it and writes the sidecar.

    Parameters
    ----------
    directory : Path
        The campaign folder.
    stem : str
        The run's file stem.
    columns : sequence of str
        Column names, in order.
    sidecar : dict
        The sidecar's keys except ``complete``, ``samples`` and the data file's name and hash.
    data_format : {"csv", "parquet"}, optional
        The data file's format; default the sidecar's ``data_format``, else CSV.

    Use as a context manager: an exception inside the block closes the run as incomplete,
    keeping every sample appended so far. A Parquet run streams an Arrow IPC file while it
    records (every appended block is whole on disk after :meth:`flush`, as a CSV's lines
    are) and is converted to Parquet when it closes.
    """

    def __init__(self, directory: Path, stem: str, columns, sidecar: dict, data_format: str | None = None):
        self.directory = make_folder(directory)
        self.stem = stem
        self.columns = tuple(columns)
        for name in self.columns:
            if name not in CHANNELS:
                raise RunFileError(f"{stem}: unknown column {name!r}; valid: {', '.join(CHANNELS)}")
        self.data_format = check_data_format(data_format or sidecar.get("data_format") or "csv")
        self.sidecar = {**sidecar, "data_format": self.data_format}
        self.data_path = self.directory / f"{stem}{SUFFIXES[self.data_format]}"
        self.json_path = self.directory / f"{stem}.json"
        self._part = self.data_path.with_name(self.data_path.name + ".part")
        # the sidecar first, marked incomplete: a run cut short by a killed process keeps its own metadata
        write_json(self.json_path, {**self.sidecar, "complete": False, "samples": 0, self.data_format: self.data_path.name,
                                    "recording": True})
        self._schema = run_schema(self.columns)
        try:
            self._fh = open(self._part, "wb")
            if self.data_format == "csv":
                self._fh.write(_csv_header(self.columns))
                self._writer = pacsv.CSVWriter(self._fh, self._schema, write_options=pacsv.WriteOptions(include_header=False))
            else:
                self._writer = paipc.new_stream(self._fh, self._schema)
        except OSError as exc:
            raise _cannot_write(self._part, exc) from None
        self.samples = 0
        self.closed = False

    def append(self, block: dict) -> None:
        """Append samples: column -> 1-D array, all of one length."""
        arrays = [np.asarray(block[c], dtype=np.float64) for c in self.columns]
        n = len(arrays[0]) if arrays else 0
        if any(len(a) != n for a in arrays):
            raise ValueError("all columns of a block must have the same length")
        if n:
            try:
                self._writer.write_table(pa.Table.from_arrays(arrays, schema=self._schema))
            except OSError as exc:
                raise _cannot_write(self._part, exc) from None
            self.samples += n

    def flush(self) -> None:
        """Push what was appended to the operating system (a crash then loses nothing written)."""
        self._fh.flush()

    def close(self, *, complete: bool, extra: dict | None = None) -> Path:
        """Finish the run: rename (CSV) or convert (Parquet) the data file into place and write the sidecar. Idempotent."""
        if self.closed:
            return self.json_path
        try:
            self._writer.close()
            self._fh.flush()
            os.fsync(self._fh.fileno())
            self._fh.close()
            if self.data_format == "csv":
                os.replace(self._part, self.data_path)
                digest = sha256_of(self.data_path)
            else:
                data = encode_table(read_ipc_stream(self._part, self._schema), "parquet")
                write_bytes(self.data_path, data)
                self._part.unlink()
                digest = hashlib.sha256(data).hexdigest()
        except OSError as exc:
            raise _cannot_write(self.data_path, exc) from None
        self.closed = True
        return _finish(self.json_path, self.sidecar, self.data_format, self.data_path.name, self.samples, digest,
                       complete=complete, extra=extra)

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        self.close(complete=exc_type is None)
        return False


def _finish(json_path: Path, sidecar: dict, data_format: str, name: str, samples: int, digest: str, *, complete: bool,
            extra: dict | None) -> Path:
    meta = {**sidecar, **(extra or {}), "data_format": data_format, "complete": bool(complete), "samples": int(samples),
            data_format: name, f"{data_format}_sha256": digest, "finished": now_iso()}
    write_json(json_path, meta)
    return json_path


def read_ipc_stream(path: Path, schema: pa.Schema | None = None) -> pa.Table:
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


def sidecar_for(spec_conditions: dict, *, unit, seed, rate_hz, noise, source, extra=None, directory=None,
                data_format: str = "csv") -> dict:
    """The sidecar's common keys for a run.

    ``directory`` is the campaign folder, to which a user's own unit file is named relatively
    (:func:`isu_bench.rig.unit.unit_reference`); the current folder when omitted.
    """
    meta = {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "version": __version__,
        "data_format": check_data_format(data_format),
        **spec_conditions,
        "seed": int(seed),
        "rate_hz": float(rate_hz),
        "noise": float(noise),
        **unit_keys(unit, directory),
        "source": source,
        "started": now_iso(),
    }
    meta.update(extra or {})
    return meta


def unit_keys(unit, directory=None) -> dict:
    """``unit_name``, ``unit_sha256`` and ``unit_file`` of a sidecar or campaign.json (see :func:`isu_bench.rig.unit.unit_reference`)."""
    from isu_bench.rig.unit import unit_reference

    ref = unit_reference(unit, Path.cwd() if directory is None else directory)
    return {"unit_name": ref["name"], "unit_sha256": ref["sha256"], "unit_file": ref["file"]}


def write_run(directory: Path, stem: str, columns: dict, sidecar: dict, *, data_format: str | None = None) -> Path:
    """Write a whole, complete run at once (data file, then sidecar, each atomically); returns the sidecar's path.

    A process killed between the two leaves a data file without its sidecar, which the next
    attempt sets aside (:func:`isu_bench.rig.campaign.set_aside`): the run is redone, nothing is lost.
    """
    directory = make_folder(directory)
    fmt = check_data_format(data_format or sidecar.get("data_format") or "csv")
    names = list(columns)
    for name in names:
        if name not in CHANNELS:
            raise RunFileError(f"{stem}: unknown column {name!r}; valid: {', '.join(CHANNELS)}")
    arrays = [np.asarray(columns[c], dtype=np.float64) for c in names]
    if any(len(a) != len(arrays[0]) for a in arrays):
        raise ValueError("all columns of a run must have the same length")
    table = pa.Table.from_arrays(arrays, schema=run_schema(names))
    sidecar = {**sidecar, "data_format": fmt}
    data_path = directory / f"{stem}{SUFFIXES[fmt]}"
    json_path = directory / f"{stem}.json"
    data = encode_table(table, fmt)
    write_bytes(data_path, data)
    return _finish(json_path, sidecar, fmt, data_path.name, table.num_rows, hashlib.sha256(data).hexdigest(),
                   complete=True, extra=None)


# --- reading a run -------------------------------------------------------------------------
@dataclass(frozen=True)
class Run:
    """A run read from disk.

    Attributes
    ----------
    path : Path
        The data file (CSV or Parquet).
    meta : dict
        The sidecar (empty when there is none).
    data : pandas.DataFrame
        The columns, in the units their names spell.
    """

    path: Path
    meta: dict
    data: pd.DataFrame

    @property
    def program(self) -> str:
        return self.meta.get("program") or infer_program(self.data.columns)

    @property
    def complete(self) -> bool:
        return bool(self.meta.get("complete", True))

    @property
    def data_format(self) -> str:
        return data_format_of(self.meta, self.path)

    def si(self, column: str) -> np.ndarray:
        """A column converted to SI (``run.si("force_kN")`` in newtons)."""
        return self.data[column].to_numpy(float) / CHANNELS[column].si_factor


def infer_program(columns) -> str:
    """The program a run's columns belong to when its sidecar does not say (:func:`isu_bench.rig.programs.registry.infer`)."""
    return programs.infer(columns)


def read_sidecar(data_path: Path) -> dict:
    """The sidecar of a run's data file (``STEM.csv`` or ``STEM.parquet`` -> ``STEM.json``), or {} when there is none."""
    path = Path(data_path).with_suffix(".json")
    if not path.exists():
        return {}
    try:
        meta = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise RunFileError(f"{path}: not a valid JSON sidecar ({exc})") from None
    if not isinstance(meta, dict):
        raise RunFileError(f"{path}: the sidecar must be a JSON object")
    version = meta.get("format_version")
    if version is not None and (isinstance(version, bool) or not isinstance(version, int) or version > FORMAT_VERSION):
        raise RunFileError(f"{path}: [format_version] is {version!r}; this isu-bench {__version__} reads run files of "
                           f"format version 1 to {FORMAT_VERSION} (a newer isu-bench wrote it?)")
    return meta


def read_bytes(path: Path) -> bytes:
    """A data file's bytes, with a one-line error when there is no such file."""
    try:
        return Path(path).read_bytes()
    except FileNotFoundError:
        raise RunFileError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise RunFileError(f"{path}: is a folder, not a run's data file") from None
    except OSError as exc:
        raise RunFileError(f"{path}: cannot read the file ({exc.strerror})") from None


def is_parquet(path: Path, data: bytes | None = None) -> bool:
    """A Parquet file: its suffix is ``.parquet``, or it starts with Parquet's magic bytes."""
    if Path(path).suffix.lower() == ".parquet":
        return True
    head = data[:4] if data is not None else _head(path)
    return head == b"PAR1"


def _head(path: Path) -> bytes:
    try:
        with open(path, "rb") as fh:
            return fh.read(4)
    except OSError:
        return b""


def check_recorded(data_path: str | Path, meta: dict, *, data: bytes | None = None) -> None:
    """The data file must be what its sidecar says was written: ``samples`` rows and the recorded SHA-256.

    A sidecar without ``samples`` or without the hash (a bench's own sidecar) is checked for
    what it has. A sidecar still marked ``recording`` (its process was killed before it
    finished) records nothing yet and is not checked.

    Parameters
    ----------
    data_path : str or Path
        The run's CSV or Parquet file.
    meta : dict
        Its sidecar (:func:`read_sidecar`).
    data : bytes, optional
        The file's bytes, when already read.

    Raises
    ------
    RunFileError
        The sidecar's ``samples`` or hash is malformed, or the file does not match them
        (cut, appended to or edited after it was written); the message names the file.
    """
    path = Path(data_path)
    if not meta or meta.get("recording"):
        return
    fmt = data_format_of(meta, path)
    key = f"{fmt}_sha256"
    sidecar = path.with_suffix(".json")
    recorded_hash, samples = meta.get(key), meta.get("samples")
    if recorded_hash is not None and not (isinstance(recorded_hash, str) and _SHA256.fullmatch(recorded_hash)):
        raise RunFileError(f"{sidecar}: [{key}] is {recorded_hash!r}; expected the data file's SHA-256 (64 hex digits)")
    if samples is not None and (isinstance(samples, bool) or not isinstance(samples, int) or samples < 0):
        raise RunFileError(f"{sidecar}: [samples] is {samples!r}; expected the number of sample rows (a whole number >= 0)")
    if recorded_hash is None and samples is None:
        return
    data = read_bytes(path) if data is None else data
    if samples is not None:
        rows = _count_rows(path, data, fmt)
        if rows != samples:
            raise RunFileError(f"{path}: holds {rows} sample row(s), its sidecar {sidecar.name} records samples = {samples}: "
                               "the file was cut or changed after it was written (record the run again; a resumed "
                               "campaign redoes it)")
    if recorded_hash is not None and hashlib.sha256(data).hexdigest() != recorded_hash:
        raise RunFileError(f"{path}: its SHA-256 is not the {key} its sidecar {sidecar.name} records: the file was changed "
                           "after it was written (record the run again; a resumed campaign redoes it)")


def _count_rows(path: Path, data: bytes, fmt: str) -> int:
    if fmt == "parquet" or is_parquet(path, data):
        try:
            return pq.ParquetFile(io.BytesIO(data)).metadata.num_rows
        except (pa.ArrowException, OSError) as exc:
            raise RunFileError(f"{path}: not a readable Parquet file ({_one_line(exc)})") from None
    lines = data.count(b"\n") + (0 if data.endswith(b"\n") or not data else 1)
    if b"\n\n" in data or b"\n\r\n" in data or data.startswith(b"\n"):
        lines = sum(1 for line in data.split(b"\n") if line.strip())
    return max(0, lines - 1)


def read_table(path: str | Path, *, data: bytes | None = None, sep: str = ",", decimal: str = ".") -> pd.DataFrame:
    """Read a run's data file, CSV or Parquet, into a DataFrame, with errors that name the file and place.

    A CSV's frame is indexed by each row's line in the file (:func:`read_csv_table`); a
    Parquet file's by its row number, counted from 1 (index name ``row``). :func:`place_of`
    names a row of either in a message. Parquet columns keep their units in the schema's
    metadata; a unit there that contradicts the one the column's name spells is an error.
    """
    path = Path(path)
    data = read_bytes(path) if data is None else data
    if is_parquet(path, data):
        return read_parquet_table(path, data=data)
    return read_csv_table(path, data=data, sep=sep, decimal=decimal)


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split())[:300]


def read_parquet_table(path: str | Path, *, data: bytes | None = None) -> pd.DataFrame:
    """Read a Parquet file into a DataFrame indexed by row number (from 1), checking its columns and units."""
    path = Path(path)
    data = read_bytes(path) if data is None else data
    try:
        table = pq.ParquetFile(io.BytesIO(data)).read()
    except (pa.ArrowException, OSError) as exc:
        raise RunFileError(f"{path}: not a readable Parquet file ({_one_line(exc)})") from None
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


def parquet_units(path: str | Path) -> dict:
    """Column -> unit, as a Parquet run file's schema metadata records them."""
    schema = pq.read_schema(path)
    return {f.name: (f.metadata or {}).get(b"unit", b"").decode() for f in schema}


def read_csv_table(path: Path, *, data: bytes | None = None, sep: str = ",", decimal: str = ".") -> pd.DataFrame:
    """Read a CSV file into a DataFrame, with errors that name the file and line.

    The frame's index is each row's line number in the file (the header is line 1), so that
    an error found later names the right line even when the file has blank lines. ``sep`` and
    ``decimal`` read a spreadsheet's export in a locale with a decimal comma (``;`` and ``,``);
    a semicolon file read with the default separator is refused, saying so.
    """
    path = Path(path)
    data = read_bytes(path) if data is None else data
    if not data.strip():
        raise RunFileError(f"{path}: the file is empty (expected a header line and data rows)")
    encoding = _encoding(data)
    first = data.lstrip(b"\r\n").split(b"\n", 1)[0].decode(encoding, errors="replace")
    if sep == "," and "," not in first and ";" in first:
        raise RunFileError(f"{path}: line 1 is separated by ';', not ',' (a spreadsheet's export in a locale with a "
                           f"decimal comma): give --sep ';' (and --decimal ',' where the numbers use a decimal comma)")
    if sep == "," and "," not in first and "\t" in first:
        raise RunFileError(f"{path}: line 1 is separated by tabs, not ',': give --sep $'\\t' (a tab)")
    try:
        with warnings.catch_warnings():
            # a row longer than the header would silently become an index column: make it an error
            warnings.simplefilter("error", pd.errors.ParserWarning)
            df = pd.read_csv(io.BytesIO(data), skipinitialspace=True, index_col=False, sep=sep, decimal=decimal,
                             encoding=encoding)
    except pd.errors.EmptyDataError:
        raise RunFileError(f"{path}: the file is empty (expected a header line and data rows)") from None
    except (pd.errors.ParserError, pd.errors.ParserWarning) as exc:
        ragged = _first_ragged_line(data, sep=sep)
        preamble = (" (lines above the header, a logger's preamble? delete them, so that the header is line 1)"
                    if ragged and ragged.endswith(", the header 1") else "")
        raise RunFileError(f"{path}: malformed CSV ({ragged or str(exc).strip()}){preamble}") from None
    except UnicodeDecodeError as exc:
        raise RunFileError(f"{path}: not a text CSV file ({exc.reason} at byte {exc.start})") from None
    if df.empty:
        raise RunFileError(f"{path}: no data rows after the header line")
    header = next(csv.reader(io.StringIO(first), delimiter=sep, skipinitialspace=True), [])
    twice = [name for i, name in enumerate(header) if name in header[:i]]
    if twice:
        fields = [str(i + 1) for i, name in enumerate(header) if name == twice[0]]
        raise RunFileError(f"{path}: line 1 names column {twice[0]} {len(fields)} times (fields {', '.join(fields)}); "
                           "each column must appear once")
    df.index = _line_numbers(data, len(df))
    df.index.name = "line"
    return df


def _encoding(data: bytes) -> str:
    """UTF-8 when the bytes are; else Windows-1252, what a European bench's export with 'degC' in it most often is."""
    try:
        data.decode("utf-8")
        return "utf-8"
    except UnicodeDecodeError:
        return "cp1252"


def _line_numbers(data: bytes, rows: int) -> np.ndarray:
    """File line numbers of the data rows, skipping blank lines as pandas does."""
    if b"\n\n" not in data and b"\n\r\n" not in data:
        return np.arange(rows) + 2
    numbers = [n for n, line in enumerate(data.split(b"\n"), start=1) if line.strip()]
    return np.asarray(numbers[1 : rows + 1])


def line_of(frame, i: int) -> int:
    """The file line of positional row i of a frame read by :func:`read_csv_table` (i + 2 otherwise)."""
    index = getattr(frame, "index", None)
    if index is not None and index.name == "line":
        return int(index[i])
    return i + 2


def place_of(frame, i: int) -> str:
    """Where positional row i of a frame read by :func:`read_table` is in its file: ``"line 7"`` (CSV) or ``"row 6"`` (Parquet)."""
    index = getattr(frame, "index", None)
    if index is not None and index.name == "row":
        return f"row {int(index[i])}"
    return f"line {line_of(frame, i)}"


def _first_ragged_line(data: bytes, *, sep: str = ",") -> str | None:
    """'line N has K fields, the header M' for the first row whose length differs from the header's."""
    rows = csv.reader(io.StringIO(data.decode(_encoding(data), errors="replace"), newline=""), delimiter=sep)
    header = next(rows, [])
    for number, row in enumerate(rows, start=2):
        if row and len(row) != len(header):
            return f"line {number} has {len(row)} fields, the header {len(header)}"
    return None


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

    ``time`` is a column of a frame read by :func:`read_table` (whose index is the file's
    line or row) or an array (its rows then count from line 2). ``rounded_ok`` accepts a stamp
    that repeats the one before when the stamps are rounded to at least half the sample period
    (a 1 kHz logger's millisecond stamps); time running backwards is refused either way.
    """
    values = np.asarray(time, dtype=float)
    d = np.diff(values)
    bad = d < 0
    if not rounded_ok or not np.any(d == 0) or stamp_resolution(values) < 0.5 * float(np.median(d)):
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


def read_run(data_path: str | Path) -> Run:
    """Read one run (CSV or Parquet, and its sidecar) written in the run file format, checking it.

    Raises
    ------
    RunFileError
        Missing file or columns, non-numeric or non-finite values, time not increasing, a
        malformed sidecar, or a data file that is not what its sidecar recorded (its
        ``samples`` and SHA-256, :func:`check_recorded`); the message names the file and
        the line (CSV), row (Parquet) and column.
    """
    path = Path(data_path)
    meta = read_sidecar(path)
    data = read_bytes(path)
    check_recorded(path, meta, data=data)
    df = read_table(path, data=data)
    program = meta.get("program") or infer_program(df.columns)
    try:
        required = programs.get(program).required
    except ProgramError as exc:
        raise RunFileError(f"{path}: {exc}") from None
    known = [c for c in dict.fromkeys(df.columns) if c in CHANNELS]
    data = check_numeric(df, list(dict.fromkeys([*required, *known])), path)
    if "time_s" in data:
        check_time(data["time_s"], path)
    return Run(path=path, meta=meta, data=data)


# --- campaigns ------------------------------------------------------------------------------
def campaign_path(directory: Path) -> Path:
    return Path(directory) / CAMPAIGN_FILE


def data_file_of(entry: dict) -> str | None:
    """The data file a sidecar or a campaign entry names (its ``csv`` or ``parquet`` key), or None."""
    for fmt in DATA_FORMATS:
        name = entry.get(fmt)
        if isinstance(name, str) and name:
            return name
    return None


def read_campaign(directory: Path) -> dict | None:
    """campaign.json of a folder, or None when there is none."""
    path = campaign_path(directory)
    if not path.exists():
        return None
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise RunFileError(f"{path}: not a valid campaign file ({exc})") from None
    if not isinstance(data, dict) or not isinstance(data.get("runs"), list):
        raise RunFileError(f"{path}: a campaign file needs a list 'runs'")
    for i, entry in enumerate(data["runs"]):
        if not isinstance(entry, dict) or data_file_of(entry) is None:
            raise RunFileError(f"{path}: runs[{i}] must be an object whose 'csv' names the run's CSV file (or whose "
                               f"'parquet' names its Parquet file), found {entry!r}")
    return data


def new_campaign(*, unit, seed, source, command=None, extra=None, directory=None, data_format: str = "csv") -> dict:
    """A new campaign.json's keys; ``directory`` is the campaign folder (see :func:`sidecar_for`)."""
    camp = {
        "format": CAMPAIGN_FORMAT,
        "format_version": FORMAT_VERSION,
        "version": __version__,
        "created": now_iso(),
        "source": source,
        "data_format": check_data_format(data_format),
        **unit_keys(unit, directory),
        "seed": int(seed),
        "command": command,
        "runs": [],
    }
    camp.update(extra or {})
    return camp


def open_campaign(directory: Path, *, unit, seed, source, command=None, data_format: str = "csv") -> dict:
    """The folder's campaign.json, or a new one; a campaign holds runs of one data format.

    Raises
    ------
    RunFileError
        campaign.json is malformed, or records another data format than ``data_format``.
    """
    campaign = read_campaign(directory)
    if campaign is None:
        return new_campaign(unit=unit, seed=seed, source=source, command=command, directory=directory,
                            data_format=data_format)
    have = campaign.get("data_format", "csv")
    if have != data_format:
        raise RunFileError(f"{campaign_path(directory)}: this campaign's runs are {have} files and a campaign holds one "
                           f"data format; record --format {data_format} into another --out (or use --format {have})")
    return campaign


def record_run(directory: Path, campaign: dict, sidecar_path: Path) -> dict:
    """Add or replace a run's entry in the campaign and rewrite campaign.json atomically."""
    meta = json.loads(Path(sidecar_path).read_text())
    fmt = data_format_of(meta)
    entry = {
        "stem": Path(sidecar_path).stem,
        fmt: data_file_of(meta) or Path(sidecar_path).with_suffix(SUFFIXES[fmt]).name,
        "sidecar": Path(sidecar_path).name,
        "program": meta.get("program"),
        "complete": bool(meta.get("complete")),
        "samples": meta.get("samples"),
    }
    runs = [r for r in campaign["runs"] if r.get("stem") != entry["stem"]]
    runs.append(entry)
    campaign["runs"] = runs
    campaign["updated"] = now_iso()
    write_json(campaign_path(directory), campaign)
    return campaign


def run_paths(paths) -> list[Path]:
    """Expand files, folders and campaign.json files into the run data files (CSV, Parquet) they name, in order.

    A folder with a campaign.json contributes the runs it lists; a folder without one, every
    ``*.csv`` and ``*.parquet`` in it.
    """
    out: list[Path] = []
    for p in map(Path, paths):
        if p.is_dir():
            camp = read_campaign(p)
            if camp is not None:
                out.extend(p / data_file_of(r) for r in camp["runs"])
            else:
                out.extend(sorted([*p.glob("*.csv"), *p.glob("*.parquet")]))
        elif p.name == CAMPAIGN_FILE:
            camp = read_campaign(p.parent)
            out.extend(p.parent / data_file_of(r) for r in camp["runs"])
        elif p.exists():
            out.append(p)
        else:
            raise RunFileError(f"{p}: no such file or folder")
    if not out:
        raise RunFileError(f"no run files found in {', '.join(map(str, paths))}")
    return list(dict.fromkeys(out))


# --- schemas ------------------------------------------------------------------------------
def load_schema(name: str) -> dict:
    """A shipped JSON Schema (``rig/data/schemas/NAME.schema.json``): ``"run-sidecar"``, ``"campaign"``, ``"fit"``."""
    from isu_bench.rig.layout import SCHEMAS

    names = sorted(p.name.removesuffix(".schema.json") for p in SCHEMAS.iterdir() if p.name.endswith(".schema.json"))
    if name not in names:
        raise RunFileError(f"schema {name!r}: no such schema; shipped: {', '.join(names)}")
    return json.loads((SCHEMAS / f"{name}.schema.json").read_text(encoding="utf-8"))
