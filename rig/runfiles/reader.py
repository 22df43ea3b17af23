"""Reading a run: its data file in any run-table format, checked against its sidecar and its columns.

:func:`read_table` reads a data file (a run's, or a bench's own) with the format its suffix or
its first bytes name (:func:`isu_bench.rig.runfiles.formats.for_path`); :func:`read_run` reads a
run of the project's format whole: the sidecar, the data file checked against it, the columns
checked as numbers and time increasing.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from isu_bench.rig.errors import ProgramError, RunFileError
from isu_bench.rig.fileio import read_bytes
from isu_bench.rig.programs import registry as programs
from isu_bench.rig.runfiles import formats
from isu_bench.rig.runfiles.checks import check_numeric, check_time
from isu_bench.rig.runfiles.schema import infer_program
from isu_bench.rig.runfiles.sidecar import check_recorded, data_format_of, read_sidecar
from isu_bench.rig.sensors import CHANNELS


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


def read_table(path: str | Path, *, data: bytes | None = None,
               options: formats.ReadOptions = formats.ReadOptions()) -> pd.DataFrame:
    """Read a data file into a DataFrame indexed by place (line or row), with errors that name the file and place.

    The format is the one the file's suffix names, else the one its first bytes show, else
    text (CSV). ``data`` is the file's bytes when already read (:func:`isu_bench.rig.fileio.read_bytes`).
    """
    path = Path(path)
    data = read_bytes(path) if data is None else data
    return formats.for_path(path, data[:16]).module.read(path, data, options)


def read_run(data_path: str | Path) -> Run:
    """Read one run (its data file and its sidecar) written in the run file format, checking it.

    Raises
    ------
    RunFileError
        Missing file or columns, non-numeric or non-finite values, time not increasing, a
        malformed sidecar, or a data file that is not what its sidecar recorded (its
        ``samples`` and SHA-256, :func:`isu_bench.rig.runfiles.sidecar.check_recorded`); the
        message names the file and the line (CSV), row (Parquet) and column.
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
