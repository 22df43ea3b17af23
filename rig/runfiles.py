"""The run file format: one CSV per run, a JSON sidecar with the same stem, and campaign.json.

Written by the offline test programs and by the CAN acquisition client, read by the
identification and the report. See the README's "Run file format" section.

- ``STEM.csv``: a header line of column names (the unit spelled in each name) and one row
  per sample; compression positive for stroke and force.
- ``STEM.json``: the run's conditions and provenance, and ``complete``: false when the run
  was cut short (its CSV then holds every sample received before the cut).
- ``campaign.json``: the list of runs in the folder, updated after every run.

Every file is written to a temporary name in the same folder and renamed into place, so a
reader never sees half a file. :class:`RunWriter` streams a run's CSV as samples arrive
(``STEM.csv.part``) and renames it when the run ends, complete or not.
"""

from __future__ import annotations

import csv
import datetime as _dt
import hashlib
import io
import json
import os
import tempfile
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.csv as pacsv

import rig
from rig.errors import RunFileError
from rig.sensors import CHANNELS, MOTION_COLUMNS, VALVE_COLUMNS

FORMAT = "isu-bench-run"
CAMPAIGN_FORMAT = "isu-bench-campaign"
FORMAT_VERSION = 1
CAMPAIGN_FILE = "campaign.json"
REQUIRED_COLUMNS = {"damping": MOTION_COLUMNS, "stiffness": MOTION_COLUMNS, "valve": VALVE_COLUMNS}
REQUIRED_SIDECAR_KEYS = (
    "program", "amplitude_mm", "frequency_Hz", "current_A", "temperature_C", "precharge_main_MPa",
    "precharge_sub_MPa", "seed", "unit_file", "unit_sha256", "version", "complete",
)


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
class RunWriter:
    """Stream one run's samples to ``STEM.csv.part``; :meth:`close` renames it and writes the sidecar.

    Parameters
    ----------
    directory : Path
        The campaign folder.
    stem : str
        The run's file stem.
    columns : sequence of str
        Column names, in order.
    sidecar : dict
        The sidecar's keys except ``complete``, ``samples`` and the CSV's hash.

    Use as a context manager: an exception inside the block closes the run as incomplete,
    keeping every sample appended so far.
    """

    def __init__(self, directory: Path, stem: str, columns, sidecar: dict):
        self.directory = make_folder(directory)
        self.stem = stem
        self.columns = tuple(columns)
        for name in self.columns:
            if name not in CHANNELS:
                raise RunFileError(f"{stem}: unknown column {name!r}; valid: {', '.join(CHANNELS)}")
        self.sidecar = dict(sidecar)
        self.csv_path = self.directory / f"{stem}.csv"
        self.json_path = self.directory / f"{stem}.json"
        self._part = self.directory / f"{stem}.csv.part"
        # the sidecar first, marked incomplete: a run cut short by a killed process keeps its own metadata
        write_json(self.json_path, {**self.sidecar, "complete": False, "samples": 0, "csv": self.csv_path.name,
                                    "recording": True})
        try:
            self._fh = open(self._part, "wb")
            self._fh.write((",".join(self.columns) + "\n").encode())
        except OSError as exc:
            raise _cannot_write(self._part, exc) from None
        self._schema = pa.schema([(c, pa.float64()) for c in self.columns])
        self._writer = pacsv.CSVWriter(self._fh, self._schema, write_options=pacsv.WriteOptions(include_header=False))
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
        """Finish the run: rename the CSV into place and write the sidecar. Idempotent."""
        if self.closed:
            return self.json_path
        try:
            self._writer.close()
            self._fh.flush()
            os.fsync(self._fh.fileno())
            self._fh.close()
            os.replace(self._part, self.csv_path)
        except OSError as exc:
            raise _cannot_write(self.csv_path, exc) from None
        meta = dict(self.sidecar)
        meta.update(extra or {})
        meta.update(
            {
                "complete": bool(complete),
                "samples": self.samples,
                "csv": self.csv_path.name,
                "csv_sha256": sha256_of(self.csv_path),
                "finished": now_iso(),
            }
        )
        write_json(self.json_path, meta)
        self.closed = True
        return self.json_path

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        self.close(complete=exc_type is None)
        return False


def sidecar_for(spec_conditions: dict, *, unit, seed, rate_hz, noise, source, extra=None) -> dict:
    """The sidecar's common keys for a run."""
    meta = {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "version": rig.__version__,
        **spec_conditions,
        "seed": int(seed),
        "rate_hz": float(rate_hz),
        "noise": float(noise),
        "unit_file": str(unit.path),
        "unit_sha256": unit.sha256,
        "source": source,
        "started": now_iso(),
    }
    meta.update(extra or {})
    return meta


def write_run(directory: Path, stem: str, columns: dict, sidecar: dict) -> Path:
    """Write a whole, complete run at once (CSV and sidecar, each atomically); returns the sidecar's path."""
    with RunWriter(directory, stem, list(columns), sidecar) as writer:
        writer.append(columns)
    return writer.json_path


# --- reading a run -------------------------------------------------------------------------
@dataclass(frozen=True)
class Run:
    """A run read from disk.

    Attributes
    ----------
    path : Path
        The CSV file.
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

    def si(self, column: str) -> np.ndarray:
        """A column converted to SI (``run.si("force_kN")`` in newtons)."""
        return self.data[column].to_numpy(float) / CHANNELS[column].si_factor


def infer_program(columns) -> str:
    """The program a run's columns belong to: valve columns make a valve run, anything else a motion run."""
    cols = set(columns)
    if cols & {"opening_mm", "dp_MPa", "flow_l_min"}:
        return "valve"
    return "damping"


def read_sidecar(csv_path: Path) -> dict:
    """The sidecar of a run's CSV, or {} when there is none."""
    path = Path(csv_path).with_suffix(".json")
    if not path.exists():
        return {}
    try:
        meta = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise RunFileError(f"{path}: not a valid JSON sidecar ({exc})") from None
    if not isinstance(meta, dict):
        raise RunFileError(f"{path}: the sidecar must be a JSON object")
    return meta


def read_csv_table(path: Path) -> pd.DataFrame:
    """Read a CSV file into a DataFrame, with errors that name the file and line.

    The frame's index is each row's line number in the file (the header is line 1), so that
    an error found later names the right line even when the file has blank lines.
    """
    path = Path(path)
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise RunFileError(f"{path}: no such file") from None
    except OSError as exc:
        raise RunFileError(f"{path}: cannot read the file ({exc.strerror})") from None
    if not data.strip():
        raise RunFileError(f"{path}: the file is empty (expected a header line and data rows)")
    try:
        with warnings.catch_warnings():
            # a row longer than the header would silently become an index column: make it an error
            warnings.simplefilter("error", pd.errors.ParserWarning)
            df = pd.read_csv(io.BytesIO(data), skipinitialspace=True, index_col=False)
    except pd.errors.EmptyDataError:
        raise RunFileError(f"{path}: the file is empty (expected a header line and data rows)") from None
    except (pd.errors.ParserError, pd.errors.ParserWarning) as exc:
        raise RunFileError(f"{path}: malformed CSV ({_first_ragged_line(path) or str(exc).strip()})") from None
    except UnicodeDecodeError as exc:
        raise RunFileError(f"{path}: not a text CSV file ({exc.reason} at byte {exc.start})") from None
    if df.empty:
        raise RunFileError(f"{path}: no data rows after the header line")
    df.index = _line_numbers(data, len(df))
    df.index.name = "line"
    return df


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


def _first_ragged_line(path: Path) -> str | None:
    """'line N has K fields, the header M' for the first row whose length differs from the header's."""
    with open(path, newline="", encoding="utf-8", errors="replace") as fh:
        rows = csv.reader(fh)
        header = next(rows, [])
        for number, row in enumerate(rows, start=2):
            if row and len(row) != len(header):
                return f"line {number} has {len(row)} fields, the header {len(header)}"
    return None


def check_numeric(df: pd.DataFrame, columns, path: Path) -> pd.DataFrame:
    """Check that the columns exist, are numbers and are finite; errors name line and column.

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
        values = pd.to_numeric(raw, errors="coerce")
        bad = values.isna() & raw.notna()
        if bad.any():
            i = int(np.flatnonzero(bad.to_numpy())[0])
            raise RunFileError(f"{path}: line {line_of(df, i)}, column {c}: {raw.iloc[i]!r} is not a number")
        arr = values.to_numpy(float)
        finite = np.isfinite(arr)
        if not finite.all():
            i = int(np.flatnonzero(~finite)[0])
            what = "empty or NaN" if np.isnan(arr[i]) else "infinite"
            raise RunFileError(f"{path}: line {line_of(df, i)}, column {c}: value is {what} (expected a finite number)")
        out[c] = arr
    return pd.DataFrame(out, index=df.index)


def check_time(time, path: Path, column="time_s") -> None:
    """Time must increase strictly: names the first line where it does not.

    ``time`` is a column of a frame read by :func:`read_csv_table` (whose index is the file
    line) or an array (its rows then count from line 2).
    """
    values = np.asarray(time, dtype=float)
    d = np.diff(values)
    if np.any(d <= 0):
        i = int(np.flatnonzero(d <= 0)[0]) + 1
        what = "repeats" if d[i - 1] == 0 else "runs backwards"
        raise RunFileError(
            f"{path}: line {line_of(time, i)}, column {column}: time {what} ({values[i - 1]:g} then {values[i]:g} s); "
            "it must increase strictly"
        )


def read_run(csv_path: str | Path) -> Run:
    """Read one run (CSV and sidecar) written in the run file format, checking it.

    Raises
    ------
    RunFileError
        Missing file or columns, non-numeric or non-finite values, time not increasing,
        or a malformed sidecar; the message names the file, line and column.
    """
    path = Path(csv_path)
    meta = read_sidecar(path)
    df = read_csv_table(path)
    program = meta.get("program") or infer_program(df.columns)
    if program not in REQUIRED_COLUMNS:
        raise RunFileError(f"{path}: program {program!r} is not one of {', '.join(REQUIRED_COLUMNS)}")
    known = [c for c in df.columns if c in CHANNELS]
    data = check_numeric(df, list(dict.fromkeys([*REQUIRED_COLUMNS[program], *known])), path)
    if "time_s" in data:
        check_time(data["time_s"], path)
    return Run(path=path, meta=meta, data=data)


# --- campaigns ------------------------------------------------------------------------------
def campaign_path(directory: Path) -> Path:
    return Path(directory) / CAMPAIGN_FILE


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
        if not isinstance(entry, dict) or not isinstance(entry.get("csv"), str) or not entry["csv"]:
            raise RunFileError(f"{path}: runs[{i}] must be an object whose 'csv' names the run's CSV file, found {entry!r}")
    return data


def new_campaign(*, unit, seed, source, command=None, extra=None) -> dict:
    camp = {
        "format": CAMPAIGN_FORMAT,
        "format_version": FORMAT_VERSION,
        "version": rig.__version__,
        "created": now_iso(),
        "source": source,
        "unit_file": str(unit.path),
        "unit_sha256": unit.sha256,
        "seed": int(seed),
        "command": command,
        "runs": [],
    }
    camp.update(extra or {})
    return camp


def record_run(directory: Path, campaign: dict, sidecar_path: Path) -> dict:
    """Add or replace a run's entry in the campaign and rewrite campaign.json atomically."""
    meta = json.loads(Path(sidecar_path).read_text())
    entry = {
        "stem": Path(sidecar_path).stem,
        "csv": meta.get("csv", Path(sidecar_path).with_suffix(".csv").name),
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
    """Expand files, folders and campaign.json files into the run CSVs they name, in order.

    A folder with a campaign.json contributes the runs it lists; a folder without one, every
    ``*.csv`` in it.
    """
    out: list[Path] = []
    for p in map(Path, paths):
        if p.is_dir():
            camp = read_campaign(p)
            if camp is not None:
                out.extend(p / r["csv"] for r in camp["runs"])
            else:
                out.extend(sorted(p.glob("*.csv")))
        elif p.name == CAMPAIGN_FILE:
            camp = read_campaign(p.parent)
            out.extend(p.parent / r["csv"] for r in camp["runs"])
        elif p.exists():
            out.append(p)
        else:
            raise RunFileError(f"{p}: no such file or folder")
    if not out:
        raise RunFileError(f"no run files found in {', '.join(map(str, paths))}")
    return list(dict.fromkeys(out))
