"""A run's JSON sidecar (``STEM.json``): its keys, reading it, and checking the data file against it.

The sidecar holds the run's conditions and provenance, what was written (``samples`` and the
data file's SHA-256, checked on every read: :func:`check_recorded`) and ``complete``.
``docs/formats.md`` documents every key; ``rig/data/schemas/run-sidecar.schema.json`` is its schema.
A file a sidecar or campaign.json names is a name in the campaign folder: one that reaches
outside it (``../../etc/hostname``, an absolute path) is refused (:func:`confined_name`).
"""

from __future__ import annotations

import hashlib
import json
import re
from pathlib import Path, PurePosixPath, PureWindowsPath

from isu_bench import __version__
from isu_bench.rig.errors import RunFileError
from isu_bench.rig.fileio import check_input, now_iso, read_bytes
from isu_bench.rig.runfiles import formats
from isu_bench.rig.runfiles.schema import FORMAT, FORMAT_VERSION

_SHA256 = re.compile(r"[0-9a-f]{64}")


def check_data_format(data_format: str) -> str:
    """``data_format`` if runs are written in it (:data:`isu_bench.rig.runfiles.formats.DATA_FORMATS`), else a one-line error."""
    return formats.by_name(data_format).name


def data_format_of(meta: dict, path: Path | None = None) -> str:
    """The data format a sidecar records (a sidecar of format version 1 recorded none: then the data file's format)."""
    fmt = meta.get("data_format")
    if fmt is None:
        return formats.for_path(path, b"").name if path is not None else formats.DEFAULT_FORMAT
    if fmt not in formats.DATA_FORMATS:
        where = "the sidecar" if path is None else str(Path(path).with_suffix(".json"))
        raise RunFileError(f"{where}: [data_format] is {fmt!r}; valid: {', '.join(formats.DATA_FORMATS)}")
    return fmt


def confined_name(name, where: Path, key: str) -> str:
    """``name`` if it names a file inside the folder of ``where`` (relative, no ``..``), else a one-line error."""
    if not isinstance(name, str) or not name:
        raise RunFileError(f"{where}: [{key}] is {name!r}; expected the name of a file in the campaign folder")
    parts = PurePosixPath(name).parts
    if PurePosixPath(name).is_absolute() or PureWindowsPath(name).is_absolute() or ".." in parts or "\\" in name:
        raise RunFileError(f"{where}: [{key}] is {name!r}, outside the campaign folder; a run's files are named by their "
                           "file name in the folder (STEM.csv)")
    return name


def data_file_of(entry: dict, where: Path | None = None, key: str | None = None) -> str | None:
    """The data file a sidecar or a campaign entry names (its ``csv`` or ``parquet`` key), or None.

    The name is checked to stay inside the campaign folder (:func:`confined_name`); ``where``
    (the file that names it) and ``key`` (``runs[3]``) place the error.
    """
    for fmt in formats.DATA_FORMATS:
        name = entry.get(fmt)
        if isinstance(name, str) and name:
            label = f"{key}.{fmt}" if key else fmt
            return confined_name(name, where if where is not None else Path("the sidecar"), label)
    return None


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


def finished(sidecar: dict, data_format: str, name: str, samples: int, digest: str, *, complete: bool,
             extra: dict | None = None) -> dict:
    """The final sidecar of a run whose data file ``name`` holds ``samples`` rows hashing to ``digest``."""
    return {**sidecar, **(extra or {}), "data_format": data_format, "complete": bool(complete), "samples": int(samples),
            data_format: name, f"{data_format}_sha256": digest, "finished": now_iso()}


def read_sidecar(data_path: Path) -> dict:
    """The sidecar of a run's data file (``STEM.csv`` or ``STEM.parquet`` -> ``STEM.json``), or {} when there is none."""
    path = Path(data_path).with_suffix(".json")
    if not path.exists():
        return {}
    check_input(path, what="JSON sidecar")
    try:
        meta = json.loads(read_bytes(path, what="JSON sidecar").decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError, RecursionError) as exc:
        raise RunFileError(f"{path}: not a valid JSON sidecar ({exc})") from None
    if not isinstance(meta, dict):
        raise RunFileError(f"{path}: the sidecar must be a JSON object")
    version = meta.get("format_version")
    if version is not None and (isinstance(version, bool) or not isinstance(version, int) or version > FORMAT_VERSION):
        raise RunFileError(f"{path}: [format_version] is {version!r}; this isu-bench {__version__} reads run files of "
                           f"format version 1 to {FORMAT_VERSION} (a newer isu-bench wrote it?)")
    return meta


def check_recorded(data_path: str | Path, meta: dict, *, data: bytes | None = None) -> None:
    """The data file must be what its sidecar says was written: ``samples`` rows and the recorded SHA-256.

    A sidecar without ``samples`` or without the hash (a bench's own sidecar) is checked for
    what it has. A sidecar still marked ``recording`` (its process was killed before it
    finished) records nothing yet and is not checked.

    Parameters
    ----------
    data_path : str or Path
        The run's data file.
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
        rows = formats.for_path(path, data[:16]).module.count_rows(path, data)
        if rows != samples:
            raise RunFileError(f"{path}: holds {rows} sample row(s), its sidecar {sidecar.name} records samples = {samples}: "
                               "the file was cut or changed after it was written (record the run again; a resumed "
                               "campaign redoes it)")
    if recorded_hash is not None and hashlib.sha256(data).hexdigest() != recorded_hash:
        raise RunFileError(f"{path}: its SHA-256 is not the {key} its sidecar {sidecar.name} records: the file was changed "
                           "after it was written (record the run again; a resumed campaign redoes it)")
