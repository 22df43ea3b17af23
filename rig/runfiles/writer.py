"""Writing a run: its data file in a run-table format and its sidecar, atomically.

:func:`write_run` writes a whole run at once (the offline campaign); :class:`RunWriter` streams
one as its samples arrive (the CAN session) to ``STEM.SUFFIX.part`` and finishes it when the run
ends, complete or not. Both build the table the same way
(:func:`isu_bench.rig.runfiles.schema.run_table`) and encode it with the same format module, so a
run recorded over CAN and the same run simulated are the same bytes.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

from isu_bench.rig.fileio import cannot_write, check_target, make_folder, write_bytes, write_json
from isu_bench.rig.runfiles import formats
from isu_bench.rig.runfiles.schema import check_columns, run_schema, run_table
from isu_bench.rig.runfiles.sidecar import check_data_format, finished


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
    keeping every sample appended so far. Every appended block is whole on disk after
    :meth:`flush` (a CSV's lines; a Parquet run's Arrow IPC stream, converted when it closes).
    """

    def __init__(self, directory: Path, stem: str, columns, sidecar: dict, data_format: str | None = None):
        self.directory = make_folder(directory)
        self.stem = stem
        self.columns = check_columns(stem, columns)
        self.data_format = check_data_format(data_format or sidecar.get("data_format") or formats.DEFAULT_FORMAT)
        self._format = formats.by_name(self.data_format)
        self.sidecar = {**sidecar, "data_format": self.data_format}
        self.data_path = self.directory / f"{stem}{self._format.suffix}"
        self.json_path = self.directory / f"{stem}.json"
        self._part = self.directory / f"{stem}{self._format.part_suffix}"
        check_target(self.data_path)
        # the sidecar first, marked incomplete: a run cut short by a killed process keeps its own metadata
        write_json(self.json_path, {**self.sidecar, "complete": False, "samples": 0, self.data_format: self.data_path.name,
                                    "recording": True})
        self._schema = run_schema(self.columns)
        try:
            check_target(self._part)
            self._fh = open(self._part, "wb")
            self._stream = self._format.module.Stream(self._fh, self._schema)
        except OSError as exc:
            raise cannot_write(self._part, exc) from None
        self.samples = 0
        self.closed = False

    def append(self, block: dict) -> None:
        """Append samples: column -> 1-D array, all of one length."""
        table = run_table(block, self._schema)
        if table.num_rows:
            try:
                self._stream.write(table)
            except OSError as exc:
                raise cannot_write(self._part, exc) from None
            self.samples += table.num_rows

    def flush(self) -> None:
        """Push what was appended to the operating system (a crash then loses nothing written)."""
        self._fh.flush()

    def close(self, *, complete: bool, extra: dict | None = None) -> Path:
        """Finish the run: the data file into place (renamed or converted) and the sidecar. Idempotent."""
        if self.closed:
            return self.json_path
        try:
            self._stream.close()
            self._fh.flush()
            os.fsync(self._fh.fileno())
            self._fh.close()
            digest = self._format.module.finish(self._part, self.data_path, self._schema)
        except OSError as exc:
            raise cannot_write(self.data_path, exc) from None
        self.closed = True
        write_json(self.json_path, finished(self.sidecar, self.data_format, self.data_path.name, self.samples, digest,
                                            complete=complete, extra=extra))
        return self.json_path

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        self.close(complete=exc_type is None)
        return False


def encode_run(columns: dict, data_format: str, *, stem: str = "run") -> tuple[bytes, int]:
    """A whole run's columns (name -> values) as the bytes of its data file, and its rows."""
    table = run_table(columns, run_schema(check_columns(stem, columns)))
    return formats.by_name(data_format).module.encode(table), table.num_rows


def write_run(directory: Path, stem: str, columns: dict, sidecar: dict, *, data_format: str | None = None) -> Path:
    """Write a whole, complete run at once (data file, then sidecar, each atomically); returns the sidecar's path.

    A process killed between the two leaves a data file without its sidecar, which the next
    attempt sets aside (:func:`isu_bench.rig.campaign.set_aside`): the run is redone, nothing is lost.
    """
    directory = Path(directory)  # write_bytes makes the folder when it is not there
    fmt = check_data_format(data_format or sidecar.get("data_format") or formats.DEFAULT_FORMAT)
    data, rows = encode_run(columns, fmt, stem=stem)
    data_path = directory / f"{stem}{formats.FORMATS[fmt].suffix}"
    json_path = directory / f"{stem}.json"
    write_bytes(data_path, data)
    write_json(json_path, finished({**sidecar, "data_format": fmt}, fmt, data_path.name, rows,
                                   hashlib.sha256(data).hexdigest(), complete=True))
    return json_path
