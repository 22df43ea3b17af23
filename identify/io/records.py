"""Loading and checking the runs a fit reads: run files of the project or a bench's own CSV.

:func:`load_records` turns files, folders or ``campaign.json`` into :class:`Record` s: the
columns in SI (temperatures in C), the run's conditions with where each came from, and the
file's SHA-256. Everything a user can get wrong is refused with a :class:`InputError` or
:class:`ConditionError` that names the file, the line or column, and what would be valid:

- an empty file, a missing column, a value that is not a finite number;
- time that runs backwards or repeats;
- values outside the unit's physical range (stroke beyond the travel, a force of megatons,
  a current the valve cannot take), with a hint when the column is in another unit
  (a stroke in metres in a millimetre column is caught by its size against the run's motion);
- a run with no motion;
- conditions that contradict each other: a flag against the sidecar, either against the
  measured column (a steady current column that reads another current, a temperature
  column that never comes near the stated temperature).

Conditions come, in that order of authority, from the flags (``--current-a``, ...), the
sidecar or the columns (a steady current column, a temperature column, a setting column);
the frequency and amplitude a file does not state are estimated from its steady cycles by the
conditioning (:mod:`isu_bench.identify.io.conditioning`), which also checks the stated ones against the
stroke. The unit supplies the pre-charges when nothing else does (for a damping run; a
stiffness run's main pre-charge is its test condition and must be stated). Each record says
which. Without a unit (a damper dyno's files) the physical ranges are generic ones.

A control current is needed only by the ISU's vane damper model, an oil temperature only where
the model's coefficients are per temperature; a run without either is read, and the model that
needs it refuses, naming the files.
"""

from __future__ import annotations

import dataclasses
import hashlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from isu_bench.identify.io import parts as splitting
from isu_bench.identify.io import quality
from isu_bench.identify.io.columns import ColumnMapping, Source, is_label, quantity, unit_hint
from isu_bench.identify.errors import ConditionError, InputError
from isu_bench.rig.campaign import run_paths
from isu_bench.rig.errors import ProgramError
from isu_bench.rig.fileio import read_bytes
from isu_bench.rig.programs import registry as programs
from isu_bench.rig.runfiles.checks import check_numeric, check_time, place_of
from isu_bench.rig.runfiles.reader import read_table
from isu_bench.rig.runfiles.sidecar import check_recorded, read_sidecar
from isu_bench.rig.unit import Unit, load_unit, shipped_units

FORCE_LIMIT = 1e6  # N: far above any ISU's force, far below a force written in newtons in a kN column
TRAVEL_MARGIN = 0.02  # m beyond the unit's travel before a stroke is refused
MIN_AMPLITUDE = 0.25e-3  # m: a damping or stiffness run must sweep more than this each way (0.5 mm peak to peak)
MIN_FORCE = 2.0  # N: a damper on a bench pushes back harder than this at its peak
PRESSURE_LIMIT = 200e6  # Pa: far above any gas pressure of the unit, far below pascals in an MPa column
STROKE_LIMIT = 1.0  # m: without a unit, no damper dyno strokes further
VELOCITY_LIMIT = 100.0  # m/s: far beyond any bench's stroke velocity
CURRENT_LIMIT = 10.0  # A: without a unit, no proportional valve's current goes higher
TIME_LIMIT = 1e6  # s: a run lasts less than twelve days
RATE_LIMIT = 1e6  # Hz: no bench logs a run faster (the twin's fastest is a tenth of it)
SECONDS_RATE = 1e5  # Hz: stamps stepping faster than this that read as Excel serial days are days
CURRENT_TOLERANCE = 0.02  # A between a stated current and the column's mean
STEADY_CURRENT = 0.05  # A: largest 5-95 % spread of a steady current column
UNDERSAMPLED_TONE = 0.25  # of a stroke's power in one tone: a motion, not noise, however it changes sample to sample


@dataclass(frozen=True)
class ConditionFlags:
    """Conditions given on the command line; None where not given."""

    program: str | None = None
    current_A: float | None = None
    temperature_C: float | None = None
    frequency_Hz: float | None = None
    amplitude_mm: float | None = None
    precharge_main_MPa: float | None = None
    precharge_sub_MPa: float | None = None
    setting: str | None = None


# the command line's flag of each condition, for messages
FLAGS = {"current_A": "--current-a", "temperature_C": "--temperature-c", "frequency_Hz": "--frequency-hz",
         "amplitude_mm": "--amplitude-mm", "precharge_main_MPa": "--precharge-main-mpa",
         "precharge_sub_MPa": "--precharge-sub-mpa", "setting": "--setting"}


def merge_flags(a: ConditionFlags, b: ConditionFlags, *, this: str, that: str) -> ConditionFlags:
    """``a`` with what ``b`` adds; a condition both give differently is refused, naming ``this`` and ``that``."""
    out = {}
    for key, mine in dataclasses.asdict(a).items():
        theirs = getattr(b, key)
        if mine is not None and theirs is not None and not _same(mine, theirs):
            flag = FLAGS.get(key, "--" + key)
            raise ConditionError(f"{that} gives {flag} {_shown(theirs)} but {this} gives {_shown(mine)}: give it in one "
                                 f"place")
        out[key] = mine if mine is not None else theirs
    return ConditionFlags(**out)


def _same(a, b) -> bool:
    if isinstance(a, float) and isinstance(b, float):
        return abs(a - b) <= 1e-9 * max(1.0, abs(a), abs(b))
    return str(a).strip() == str(b).strip()


def _shown(value) -> str:
    return f"{value:g}" if isinstance(value, float) else repr(value)


@dataclass(frozen=True)
class FileReading:
    """How one file is read: one entry of a reading plan (:func:`isu_bench.identify.io.manifest.reading_plan`).

    Attributes
    ----------
    path : Path
        The data file.
    mapping : ColumnMapping
        Its columns, units, calibrations and reading options.
    flags : ConditionFlags
        The conditions given for the whole file.
    parts : tuple of (int, ConditionFlags)
        Conditions given per part of the file (parts count from 1); a file with parts given, or
        with ``split_at``, is cut into parts when read, each a :class:`Record` of its own
        (``file.csv[part k]``) read with the file's conditions and its own.
    split_at : tuple of float
        Seconds from the file's first sample at which to cut it (``--split-at-s``).
    split_gaps : bool
        Cut it at the gaps in its time stamps too (``--allow-gaps``, when parts are given).
    flips : tuple of str
        Quantities reversed in this file (a manifest's ``flip``), besides ``--flip``.
    origin : str or None
        Where the file's values came from (``archive.csv line 4``, ``its name (--from-name)``), for messages.
    """

    path: Path
    mapping: ColumnMapping = field(default_factory=ColumnMapping)
    flags: ConditionFlags = field(default_factory=ConditionFlags)
    parts: tuple = ()
    split_at: tuple = ()
    split_gaps: bool = False
    flips: tuple = ()
    origin: str | None = None
    part_count: int | None = None  # conditions given once per part (the command line's): the parts there must be
    part_origins: tuple = ()  # (part, where its values came from)

    @property
    def splits(self) -> bool:
        """Whether the file is cut into parts when read."""
        return bool(self.parts or self.split_at)

    def part_flags(self, k: int) -> ConditionFlags:
        """The conditions of part ``k`` (from 1): the file's, with the part's own."""
        own = dict(self.parts).get(k)
        if own is None:
            return self.flags
        return merge_flags(self.flags, own, this=f"{self.origin or 'the file'} (for the whole file)",
                           that=f"{self.origin or 'the file'} (for part {k})")

    def to_dict(self, path: str | None = None) -> dict:
        """fit.json's record of how the file was read (``reading.flags``), from which :meth:`from_dict` reads it again."""
        out = {"path": str(self.path) if path is None else path,
               **{k: v for k, v in dataclasses.asdict(self.flags).items() if v is not None}}
        if self.parts:
            out["parts"] = [{"part": k, **{n: v for n, v in dataclasses.asdict(f).items() if v is not None}}
                            for k, f in self.parts]
        if self.split_at:
            out["split_at_s"] = list(self.split_at)
        if self.split_gaps and self.splits:
            out["split_gaps"] = True
        if self.flips:
            out["flips"] = list(self.flips)
        if self.origin:
            out["from"] = self.origin
        if self.part_count is not None:
            out["part_count"] = self.part_count
        return out

    @classmethod
    def from_dict(cls, d: dict, *, path: Path, mapping: ColumnMapping) -> "FileReading":
        names = {f.name for f in dataclasses.fields(ConditionFlags)}
        parts = tuple((int(p["part"]), ConditionFlags(**{k: v for k, v in p.items() if k in names}))
                      for p in d.get("parts", ()))
        return cls(Path(path), mapping=mapping, flags=ConditionFlags(**{k: v for k, v in d.items() if k in names}),
                   parts=parts, split_at=tuple(d.get("split_at_s", ())), split_gaps=bool(d.get("split_gaps")),
                   flips=tuple(d.get("flips", ())), origin=d.get("from"), part_count=d.get("part_count"))


def flags_per_file(paths, *, program: str | None = None, **given) -> ConditionFlags | list[ConditionFlags]:
    """Conditions from flags given once for every file, or once per file in the order the inputs list them.

    ``given`` maps a :class:`ConditionFlags` field to the list of values given for it (empty:
    not given). A list of one value holds for every file; a list as long as the inputs' run
    files holds one value per file; any other length is refused, naming the flag, and so is a
    list per file when an input is a folder (its files come in sorted order, ``click_10``
    before ``click_2``: name the files one by one).
    """
    lists = {k: list(v or ()) for k, v in given.items()}
    unknown = sorted(set(lists) - set(FLAGS))
    if unknown:
        raise ValueError(f"not a condition: {', '.join(unknown)}")
    if all(len(v) <= 1 for v in lists.values()):
        return ConditionFlags(program=program, **{k: (v[0] if v else None) for k, v in lists.items()})
    files = run_paths(paths)
    n = len(files)
    order = ", ".join(p.name for p in files[:6]) + (f" and {n - 6} more" if n > 6 else "")
    for key, values in lists.items():
        if len(values) not in (0, 1, n):
            raise ConditionError(f"{FLAGS[key]} given {len(values)} times for {n} run file(s): give it once for all "
                                 f"files, or once per file ({n} times) in the order the inputs list them: {order}")
    folders = [str(p) for p in paths if Path(p).is_dir() or Path(p).suffix == ".json"]
    if folders:
        key = next(k for k, v in lists.items() if len(v) > 1)
        raise ConditionError(
            f"{FLAGS[key]} given once per file, but {folders[0]} is a folder (or campaign.json) whose files would take "
            f"the values in their sorted order ({order}), which is easily not the one meant: name the files one by "
            f"one, or give each its value in its sidecar"
        )
    return [ConditionFlags(program=program, **{k: (v[i] if len(v) == n else (v[0] if v else None))
                                               for k, v in lists.items()}) for i in range(n)]


@dataclass(frozen=True, eq=False)
class Record:
    """One run, checked, in SI.

    Attributes
    ----------
    path : Path
    sha256 : str
        SHA-256 of the CSV file.
    program : str
        The run's program (its entry: :func:`isu_bench.rig.programs.registry.get`).
    data : dict
        Quantity (``time``, ``stroke``, ``force``, ``velocity``, ``temperature``, ``current``,
        ``p_main``, ``p_sub``, ``opening``, ``dp``, ``flow``) -> values in SI (temperature in C).
    conditions : dict
        ``temperature_C`` (stated set point or None), ``current_A``, ``frequency_Hz``,
        ``amplitude_mm``, ``precharge_main_MPa``, ``precharge_sub_MPa``.
    sources : dict
        Condition -> where it came from (``flag``, ``sidecar``, ``column``, ``estimated``, ``unit``).
    columns : dict
        Canonical column -> how it was read (header and unit).
    complete : bool
        False when the sidecar marks the run as cut short.
    notes : tuple of str
    unit_sha256 : str or None
        The unit file the sidecar names.
    lines : numpy.ndarray or None
        The file's line (CSV) or row (Parquet) number of each sample, for messages (:meth:`place`).
    speed : isu_bench.identify.io.signals.SpeedEstimate or None
        The wheel speed conditioning estimated (:mod:`isu_bench.identify.io.conditioning`).
    cycles : numpy.ndarray or None
        Where each steady cycle starts (sample index), and the end of the last, once conditioned.
    """

    path: Path
    sha256: str
    program: str
    data: dict
    conditions: dict
    sources: dict
    columns: dict
    complete: bool = True
    notes: tuple = field(default=())
    unit_sha256: str | None = None
    lines: np.ndarray | None = field(default=None, repr=False)
    speed: object = field(default=None, repr=False)
    cycles: np.ndarray | None = field(default=None, repr=False)
    place_word: str = "line"
    part: int | None = None  # the part of its file (from 1) when the file was cut into parts on reading

    @property
    def samples(self) -> int:
        return len(next(iter(self.data.values())))

    def has(self, name: str) -> bool:
        return name in self.data

    def place(self, i: int) -> str:
        """Where sample i is in the file: ``line N`` of a CSV, ``row N`` of a Parquet file."""
        return f"{self.place_word} {int(self.lines[i]) if self.lines is not None else i + 2}"


def unit_for_runs(paths, asked: str | None):
    """The unit a fit reads the runs with: the one asked for (``none``: no unit), else, when the runs are
    isu-bench's own (the twin's or a CAN session's: their sidecars name a unit), the shipped unit their
    sidecar names (the default one when it names a user's file: :func:`check_unit_match` warns), else none.

    A conventional damper dyno's files carry no sidecar of ours, so they are read without a unit:
    no gas spring, no valve, generic ranges.
    """
    if asked is not None and str(asked).lower() == "none":
        return None
    if asked is not None:
        return load_unit(asked)
    for path in run_paths(paths):
        meta = read_sidecar(path)
        if meta.get("format") == "isu-bench-run" or meta.get("unit_sha256"):
            named = meta.get("unit_name")
            return load_unit(named if named in shipped_units() else None)
    return None


def load_records(paths=None, *, unit: Unit | None, mapping: ColumnMapping | None = None, flags=None, plan=None):
    """Read and check every run in ``paths`` (files, folders, campaign.json), or of a reading ``plan``.

    Parameters
    ----------
    flags : ConditionFlags or list of ConditionFlags, optional
        Conditions for every file, or one per file in the order :func:`isu_bench.rig.campaign.run_paths`
        lists them.
    plan : sequence of FileReading, optional
        How each file is read (a manifest's, :func:`isu_bench.identify.io.manifest.reading_plan`):
        instead of ``paths``, ``mapping`` and ``flags``. A file cut into parts gives a record per part.

    Returns
    -------
    list of Record
    """
    records = []
    for entry in file_readings(paths, mapping=mapping, flags=flags, plan=plan):
        records.extend(read_file(entry, unit=unit))
    return records


def file_readings(paths=None, *, mapping: ColumnMapping | None = None, flags=None, plan=None) -> list[FileReading]:
    """How each file is read: the ``plan``'s entries, or one per file of ``paths`` with ``mapping`` and ``flags``."""
    if plan is not None:
        return list(plan)
    mapping = mapping or ColumnMapping()
    files = run_paths(paths)
    if flags is None or isinstance(flags, ConditionFlags):
        per_file = [flags or ConditionFlags()] * len(files)
    else:
        per_file = list(flags)
        if len(per_file) != len(files):
            raise ConditionError(f"conditions for {len(per_file)} file(s) given, but the inputs hold {len(files)} run "
                                 f"file(s)")
    return [FileReading(path, mapping=mapping, flags=f) for path, f in zip(files, per_file)]


def read_file(entry: FileReading, *, unit: Unit | None) -> list[Record]:
    """One file of a plan read and checked, with its sidecar: its record, or one per part."""
    meta = read_sidecar(entry.path)
    return read_records(entry, meta=meta, program=_program(entry.path, meta, entry.flags), unit=unit)


def read_records(entry: FileReading, *, meta: dict, program: str | None, unit: Unit | None) -> list[Record]:
    """One file read as ``entry`` says: one :class:`Record`, or one per part when the file is cut into parts."""
    if not entry.splits:
        return [read_record(entry.path, meta=meta, program=program, unit=unit, mapping=entry.mapping, flags=entry.flags)]
    path = Path(entry.path)
    data = read_bytes(path)
    check_recorded(path, meta, data=data)
    table = read_table(path, data=data, options=entry.mapping.options)
    sha = hashlib.sha256(data).hexdigest()
    sources = entry.mapping.sources(list(table.columns), path, table.attrs.get("units"))
    if "time_s" not in sources:
        raise InputError(f"{path}: cutting the file into parts needs its time column (map it: --column time_s=NAME)")
    time = _columns_si(table, [sources["time_s"]], path)["time"].to_numpy()
    cuts, how = splitting.cuts(time, split_at=entry.split_at, gaps=entry.split_gaps)
    count = len(cuts) - 1
    given = [k for k, _ in entry.parts]
    if entry.part_count is not None and entry.part_count != count:
        raise ConditionError(f"{path}: conditions given for {entry.part_count} part(s) on the command line, but the file "
                             f"has {count} part(s) ({how}): give each flag once per part, in order")
    if given and max(given) > count:
        where = entry.origin or "the command line"
        raise ConditionError(f"{path}: {where} gives part {max(given)}, but the file has {count} part(s) ({how}); parts "
                             f"count from 1")
    out = []
    for k, (a, b) in enumerate(zip(cuts[:-1], cuts[1:]), 1):
        piece = table.iloc[a:b]
        piece.attrs = dict(table.attrs)
        record = record_from_frame(piece, path=path.with_name(f"{path.name}[part {k}]"), sha256=sha, meta=meta,
                                   program=program, unit=unit, mapping=entry.mapping, flags=entry.part_flags(k))
        first, last = record.place(0), record.place(record.samples - 1)
        note = f"part {k} of {count} ({first} to {last}; {how})"
        out.append(dataclasses.replace(record, part=k, notes=(note, *record.notes)))
    return out


def _program(path: Path, meta: dict, flags: ConditionFlags) -> str | None:
    stated = meta.get("program")
    if stated is not None and flags.program is not None and stated != flags.program:
        raise ConditionError(f"{path}: conflicting conditions: --program {flags.program} but the sidecar says program = {stated}")
    program = flags.program or stated
    if program is not None:
        try:
            programs.get(program)
        except ProgramError as exc:
            raise ConditionError(f"{path}: {exc}") from None
    return program


def read_record(path: Path, *, meta: dict, program: str | None, unit: Unit | None, mapping: ColumnMapping,
                flags: ConditionFlags) -> Record:
    """Read one CSV with its sidecar into a checked :class:`Record` (see the module notes)."""
    path = Path(path)
    data = read_bytes(path)  # read once: checked against the sidecar, parsed and hashed
    check_recorded(path, meta, data=data)  # a cut or edited run is not what its sidecar recorded
    table = read_table(path, data=data, options=mapping.options)
    return record_from_frame(table, path=path, sha256=hashlib.sha256(data).hexdigest(), meta=meta, program=program,
                             unit=unit, mapping=mapping, flags=flags)


def record_from_frame(df: pd.DataFrame, *, path: Path, sha256: str, meta: dict, program: str | None, unit: Unit | None,
                      mapping: ColumnMapping | None = None, flags: ConditionFlags | None = None) -> Record:
    """A checked :class:`Record` from a table already read (``path`` names it in messages)."""
    mapping = mapping or ColumnMapping()
    flags = flags or ConditionFlags()
    path = Path(path)
    sources = mapping.sources(list(df.columns), path, df.attrs.get("units"))
    if program is None:
        program = programs.infer(sources)
    entry = programs.get(program)
    missing = [c for c in entry.bench_columns if c not in sources]
    if missing:
        raise InputError(
            f"{path}: missing column(s) {', '.join(missing)} for a {program} run; found {', '.join(map(str, df.columns))} "
            f"(map a column of another name with --column {missing[0]}=NAME)"
        )
    used = [s for s in sources.values() if s.target in entry.fit_columns and not is_label(s.target)]
    frame = _columns_si(df, used, path)  # indexed as df: errors name the file's line (isu_bench.rig.runfiles.checks.line_of)
    data = {name: frame[name].to_numpy(copy=True) for name in frame.columns}
    columns = {s.target: s for s in used}
    data_setting = None
    if "setting" in sources and "setting" in entry.fit_columns:
        columns["setting"] = sources["setting"]
        data_setting = _label_column(df, sources["setting"].header, path)
    clock = []
    if "time" in data:
        clock = _serial_days(frame, data, columns["time_s"], entry)
        _check_duplicate_rows(path, frame)
        check_time(frame["time"], path, column=columns["time_s"].header, rounded_ok=True)
        _check_rate(path, data["time"], columns["time_s"], entry)
    _check_ranges(path, frame, data, columns, unit, entry)
    conditions, how, notes = _conditions(path, data, columns, meta, flags, unit, data_setting, entry)
    notes = [*df.attrs.get("notes", ()), *clock, *notes]
    if meta and not meta.get("complete", True):
        notes = (*notes, "the sidecar marks the run as incomplete (cut short); its samples are used")
    return Record(
        path=path, sha256=sha256, program=program, data=data, conditions=conditions, sources=how,
        columns=columns, complete=bool(meta.get("complete", True)), notes=tuple(notes), unit_sha256=meta.get("unit_sha256"),
        lines=np.asarray(frame.index, dtype=np.int64) if frame.index.name in ("line", "row") else None,
        place_word="row" if frame.index.name == "row" else "line",
    )


def setting_label(record: Record) -> str | None:
    """The test setting a damping run names: its setting label, else its control current (``0.50 A``), else None."""
    s = record.conditions.get("setting")
    if s is None and record.conditions.get("current_A") is not None:
        return f"{record.conditions['current_A']:.2f} A"
    return None if s is None else str(s)



def _columns_si(df: pd.DataFrame, used: list[Source], path: Path) -> pd.DataFrame:
    """The used columns in SI, named by quantity, with ``df``'s index (the file's line numbers)."""
    out = {}
    numeric = [s for s in used if not (s.target == "time_s" and _is_datetime(df[s.header]))]
    checked = check_numeric(df, [s.header for s in numeric], path)
    for s in numeric:
        out[quantity(s.target)] = s.to_si(checked[s.header].to_numpy(float))
    for s in used:
        if s not in numeric:
            if s.unit_from == "explicit":
                raise InputError(f"{path}: column {s.header} holds dates and times, which carry their own unit: drop "
                                 f"the @{s.unit} from --column time_s={s.header}@{s.unit}")
            out["time"] = _datetime_seconds(df[s.header], s.header, path)
    return pd.DataFrame(out, index=df.index)


def _label_column(df: pd.DataFrame, header: str, path: Path) -> str:
    """A file's one label from a text column (a setting); it must not change within the file."""
    raw = df[header]
    text = raw.astype(str).str.strip()
    empty = raw.isna() | (text == "")
    if empty.any():
        i = int(np.flatnonzero(empty.to_numpy())[0])
        raise InputError(f"{path}: {place_of(df, i)}, column {header}: empty (every row needs the run's setting)")
    first = text.iloc[0]
    other = np.flatnonzero((text != first).to_numpy())
    if other.size:
        i = int(other[0])
        raise InputError(f"{path}: {place_of(df, i)}, column {header}: {text.iloc[i]!r} after {first!r}; a file holds "
                         f"one test setting (split the file by setting)")
    return first


def _is_datetime(raw: pd.Series) -> bool:
    if pd.api.types.is_numeric_dtype(raw):
        return False
    first = raw.dropna().astype(str).head(5)
    if first.empty:
        return False
    numbers = pd.to_numeric(first, errors="coerce")
    return bool(numbers.isna().all())


def _datetime_seconds(raw: pd.Series, header: str, path: Path) -> np.ndarray:
    stamps = pd.to_datetime(raw, errors="coerce", format="mixed", utc=True)  # offsets (a DST change) to one clock
    bad = stamps.isna()
    if bad.any():
        i = int(np.flatnonzero(bad.to_numpy())[0])
        raise InputError(
            f"{path}: {place_of(raw, i)}, column {header}: {raw.iloc[i]!r} is neither a number of seconds nor a date and time "
            f"(e.g. 2024-05-01 10:00:00.001)"
        )
    ns = stamps.to_numpy(dtype="datetime64[ns]").astype(np.int64)
    return (ns - ns[0]) * 1e-9


def _first_outside(values, lo, hi):
    bad = (values < lo) | (values > hi)
    return int(np.flatnonzero(bad)[0]) if bad.any() else None


def _range_error(path, place: str, source: Source, value_si, text):
    return InputError(f"{path}: {place}, column {source.header}: {source.from_si(value_si):.6g} {source.unit} {text}")


def _check_ranges(path: Path, frame: pd.DataFrame, data: dict, columns: dict, unit: Unit | None, entry) -> None:
    """Values outside the unit's physical range (generic ones without a unit); ``frame`` names the line."""
    lo_T, hi_T = -40.0, 250.0
    if "temperature" in data:
        i = _first_outside(data["temperature"], lo_T, hi_T)
        if i is not None:
            src = columns["temperature_C"]
            hint = unit_hint(src, data["temperature"][i], lo_T, hi_T, what="oil temperature", typical=40.0, linear=True)
            raise _range_error(path, place_of(frame, i), src, data["temperature"][i],
                               f"is outside {lo_T:g} to {hi_T:g} C (an oil temperature; {hint})")
    if not entry.motion:
        _check_valve_ranges(path, frame, data, columns, unit)
        return
    if "time" in data:
        span = float(data["time"][-1] - data["time"][0])
        if span > TIME_LIMIT:
            i = int(np.argmax(data["time"] - data["time"][0] > TIME_LIMIT))
            hint = unit_hint(columns["time_s"], data["time"][i] - data["time"][0] + columns["time_s"].conversion[1], 1.0,
                             TIME_LIMIT, what="time", typical=60.0)
            raise _range_error(path, place_of(frame, i), columns["time_s"], data["time"][i],
                               f"is {span:.3g} s after the first sample; a run lasts at most {TIME_LIMIT:g} s ({hint})")
    stroke, s_src = data["stroke"], columns["stroke_mm"]
    i = _first_outside(stroke, -STROKE_LIMIT, STROKE_LIMIT)
    if i is not None:
        hint = unit_hint(s_src, stroke[i], MIN_AMPLITUDE, STROKE_LIMIT, what="stroke", typical=0.05)
        raise _range_error(path, place_of(frame, i), s_src, stroke[i],
                           f"is outside any damper's stroke, +-{STROKE_LIMIT * 1e3:g} mm ({hint})")
    if unit is not None:  # the span here; where it lies once zeroed, in the conditioning (an absolute pot is offset)
        lo, hi = unit.travel_range
        span = float(np.ptp(stroke))
        if span > hi - lo + 2 * TRAVEL_MARGIN:
            i = int(np.argmax(np.abs(stroke - np.median(stroke))))
            hint = _span_hint(s_src, span, 2 * MIN_AMPLITUDE, hi - lo, what="stroke", typical=0.5 * (hi - lo))
            raise _range_error(path, place_of(frame, i), s_src, stroke[i],
                               f"makes the stroke sweep {s_src.from_si(span):.4g} {s_src.unit} peak to peak, more than "
                               f"the unit's travel of {(hi - lo) * 1e3:g} mm ({lo * 1e3:g} to {hi * 1e3:g} mm; {hint})")
    _check_motion(path, data, s_src, entry.name)
    _check_force_size(path, data, columns["force_kN"], entry.name)
    for name, column, limit, what, typical in (("velocity", "velocity_mm_s", VELOCITY_LIMIT, "stroke velocity", 0.5),
                                               ("force", "force_kN", FORCE_LIMIT, "force", 3e3)):
        i = _first_outside(data[name], -limit, limit) if name in data else None
        if i is not None:
            src = columns[column]
            shown = f"{limit:g} m/s, no stroke velocity of a bench" if name == "velocity" else \
                f"{limit / 1e3:g} kN, no bench's force"
            floor = 1e-4 if name == "velocity" else MIN_FORCE
            raise _range_error(path, place_of(frame, i), src, data[name][i], f"is beyond +-{shown} "
                               f"({unit_hint(src, data[name][i], floor, limit, what=what, typical=typical)})")
    if "current" in data:
        top = unit.valve.max_current if unit is not None else CURRENT_LIMIT
        i = _first_outside(data["current"], -0.05, top + 0.05)
        if i is not None:
            src = columns["current_A"]
            hint = unit_hint(src, data["current"][i], 1e-3, top, what="control current", typical=0.5 * top)
            raise _range_error(path, place_of(frame, i), src, data["current"][i],
                               f"is outside the valve's 0 to {top:g} A ({hint})")
    for name, column in (("p_main", "p_main_MPa"), ("p_sub", "p_sub_MPa")):
        if name in data:
            i = _first_outside(data[name], 0.0, PRESSURE_LIMIT)
            if i is not None:
                hint = unit_hint(columns[column], data[name][i], 1e4, PRESSURE_LIMIT, what="gas pressure", typical=5e6)
                raise _range_error(path, place_of(frame, i), columns[column], data[name][i],
                                   f"is outside 0 to {PRESSURE_LIMIT / 1e6:g} MPa, no gas pressure of the unit ({hint})")


def _span_hint(source: Source, span_si: float, lo: float, hi: float, *, what: str, typical: float) -> str:
    """A unit hint for a peak-to-peak span (a difference: no unit's offset in it)."""
    return unit_hint(source, span_si + source.conversion[1], lo, hi, what=what, typical=typical)


def _check_duplicate_rows(path: Path, frame: pd.DataFrame) -> None:
    """A row that repeats the one before in every column, its stamp too: a logger's duplicated write."""
    values = frame.to_numpy(float)
    same = np.all(values[1:] == values[:-1], axis=1)
    if same.any():
        i = int(np.flatnonzero(same)[0]) + 1
        raise InputError(f"{path}: {place_of(frame, i)} repeats the row before it in every column, its time stamp too "
                         f"({int(same.sum())} such row(s)): a logger's duplicated write; delete the repeated rows")


def _serial_days(frame: pd.DataFrame, data: dict, source: Source, entry) -> list[str]:
    """A numeric time column of Excel serial days (its stamps are dates, 45426.0 is 2024-05-14) read as days.

    Read as seconds, such stamps step a few microseconds (a 300 Hz logger becomes 26 MHz). They
    are days when the column states no unit, every stamp is a date in a bench's lifetime
    (:data:`isu_bench.identify.io.quality.EXCEL_DAYS`), the stamps read as seconds step faster than
    :data:`SECONDS_RATE` and read as days at a rate a run is logged at: then they are converted to
    seconds from the first row (as date-time stamps are), with a note. ``frame`` and ``data`` are
    changed in place.
    """
    t = data["time"]
    if source.unit_from == "explicit" or source.unit != "s" or t.size < 3 or not quality.serial_days(t):
        return []
    step = float(np.median(np.diff(t)))
    lowest = entry.min_rate_hz or 0.0
    if step <= 0 or 1.0 / step <= SECONDS_RATE or not lowest <= 1.0 / (step * quality.SECONDS_PER_DAY) <= RATE_LIMIT:
        return []
    seconds = (t - t[0]) * quality.SECONDS_PER_DAY
    data["time"] = seconds
    frame["time"] = seconds
    return [f"column {source.header} holds Excel serial days (the first, {t[0]:.6f}, is {quality.serial_date(t[0])}): read "
            f"as days and converted to seconds from the first row, a sample rate of "
            f"{1.0 / (step * quality.SECONDS_PER_DAY):.5g} Hz"]


def _check_rate(path: Path, time, source: Source, entry) -> None:
    """A sample rate no bench logs a run at: stamps in milliseconds read as seconds, or in days, or in microseconds."""
    limit = entry.min_rate_hz
    step = float(np.median(np.diff(time))) if time.size > 1 else 0.0
    if step > 0 and 1.0 / step > RATE_LIMIT:
        if quality.serial_days(source.from_si(time)) and source.unit_from == "explicit":
            hint = f"Excel serial days? they are read as days when the column states no unit: drop the @{source.unit}"
        else:
            hint = f"are the stamps in a longer unit (minutes, days)? declare it, e.g. --column 'time_s={source.header}@min'"
        raise InputError(f"{path}: column {source.header}: the stamps step {source.from_si(step):.4g} {source.unit}, a "
                         f"sample rate of {1.0 / step:.4g} Hz; no bench logs a run faster than {RATE_LIMIT:g} Hz: {hint}")
    if limit is None or step <= 0 or 1.0 / step >= limit:
        return
    hint = "; " + unit_hint(source, step + source.conversion[1], 1e-6, 1.0 / limit, what="time", typical=1e-3)
    raise InputError(f"{path}: column {source.header}: the stamps step {source.from_si(step):.4g} {source.unit}, a sample "
                     f"rate of {1.0 / step:.3g} Hz; a {entry.name} run is logged at {limit:g} Hz or more{hint}")


def _check_force_size(path: Path, data: dict, source: Source, program: str) -> None:
    peak = float(np.max(np.abs(data["force"])))
    if peak >= MIN_FORCE:
        return
    hint = unit_hint(source, peak, MIN_FORCE, FORCE_LIMIT, what="force", typical=3e3)
    if not source.calibrated and source.unit not in ("V", "mV"):
        hint += (f"; a DAQ's signal in volts is not a force: declare it @V with its calibration, --gain "
                 "'force_kN=GAIN N/V'")
    raise InputError(
        f"{path}: column {source.header}: the force peaks at {source.from_si(peak):.4g} {source.unit} ({peak:.3g} N); a "
        f"damper on a {program} run pushes back with more than {MIN_FORCE:g} N: {hint}"
    )


def _check_motion(path: Path, data: dict, source: Source, program: str) -> None:
    stroke = data["stroke"]
    x = stroke - np.mean(stroke)
    spread = float(np.max(stroke) - np.min(stroke))
    rms = float(np.sqrt(np.mean(x * x)))
    # a driven sinusoid changes little from sample to sample; sensor noise changes by its whole size
    coherent = rms > 0 and float(np.sqrt(np.mean(np.diff(x) ** 2))) < 0.3 * rms
    if spread >= 2 * MIN_AMPLITUDE and coherent:
        return
    shown = f"{source.from_si(spread):.4g} {source.unit}"
    if coherent:
        hint = _span_hint(source, spread, 2 * MIN_AMPLITUDE, 2 * STROKE_LIMIT, what="stroke", typical=0.05)
        raise InputError(
            f"{path}: column {source.header}: the stroke sweeps only {shown} peak to peak; a {program} run sweeps tens of "
            f"millimetres (more than {2 * MIN_AMPLITUDE * 1e3:g} mm): {hint}"
        )
    time = data.get("time")
    step = float(time[-1] - time[0]) / (time.size - 1) if time is not None and time.size > 1 else 0.0
    if step > 0 and spread >= 2 * MIN_AMPLITUDE:
        # a tone too fast for the sample rate changes by its whole size from sample to sample, as noise does
        frequency, share = quality.dominant_tone(stroke, step)
        per_cycle = 1.0 / (frequency * step) if frequency > 0 else np.inf
        if share >= UNDERSAMPLED_TONE and per_cycle < quality.MIN_SAMPLES_PER_CYCLE:
            rate = 1.0 / step
            raise InputError(
                f"{path}: column {source.header}: under-sampled: the stroke ({shown} peak to peak) oscillates at about "
                f"{frequency:.4g} Hz ({share:.0%} of its power), sampled at {rate:.5g} Hz: {per_cycle:.3g} samples per "
                f"cycle, too few to follow it (or a faster motion aliased down to {frequency:.4g} Hz); reading a speed "
                f"and the force at it needs {quality.MIN_SAMPLES_PER_CYCLE} or more: record at "
                f"{quality.MIN_SAMPLES_PER_CYCLE * frequency:.4g} Hz or more"
            )
    if spread >= 2 * MIN_AMPLITUDE and step > 0:
        raise InputError(
            f"{path}: column {source.header}: the stroke spans {shown} but changes from one sample to the next by as much "
            f"as it varies overall: sensor noise, or a motion too fast for the {1.0 / step:.5g} Hz sample rate "
            f"(under-sampled: a {program} run needs {quality.MIN_SAMPLES_PER_CYCLE} samples per cycle or more)"
        )
    raise InputError(
        f"{path}: column {source.header}: the run has no motion (the stroke spans {shown}, sensor noise only); "
        f"a {program} run must move the wheel through a cycle"
    )


def _check_valve_ranges(path: Path, frame: pd.DataFrame, data: dict, columns: dict, unit: Unit | None) -> None:
    if unit is None:
        raise ConditionError(f"{path}: a valve run is read against a unit's valve (its openings and current map): "
                             f"give --unit")
    table = unit.valve.flow_table.opening
    src = columns["opening_mm"]
    i = _first_outside(data["opening"], table[0] - 1e-6, table[-1] + 1e-6)
    if i is not None:
        raise _range_error(path, place_of(frame, i), src, data["opening"][i],
                           f"is outside the valve's openings {table[0] * 1e3:g} to {table[-1] * 1e3:g} mm (the unit's valve table)")
    src = columns["dp_MPa"]
    i = _first_outside(data["dp"], -100e6, 100e6)
    if i is not None:
        raise _range_error(path, place_of(frame, i), src, data["dp"][i], "is beyond +-100 MPa (pascals in an MPa column? declare the unit: dp_MPa=NAME@Pa)")
    src = columns["flow_l_min"]
    i = _first_outside(data["flow"], -0.1, 0.1)
    if i is not None:
        raise _range_error(path, place_of(frame, i), src, data["flow"][i], "is beyond +-6000 l/min (another unit? declare it: flow_l_min=NAME@l/s)")
    if not np.any(data["flow"] != 0):
        raise InputError(f"{path}: column {src.header}: the flow is zero in every row; a valve run measures the flow "
                         f"through the valve at each opening and pressure difference")


# --- conditions ---------------------------------------------------------------------------
# what a stated condition may be: (positive only, upper bound, unit), beyond any bench's range
STATED_LIMITS = {
    "frequency_Hz": (True, 1e3, "Hz"), "amplitude_mm": (True, 1e3, "mm"), "current_A": (False, 1e2, "A"),
    "temperature_C": (False, 250.0, "C"), "precharge_main_MPa": (True, 200.0, "MPa"),
    "precharge_sub_MPa": (True, 200.0, "MPa"),
}


def _stated(path: Path, name: str, flag_value, meta: dict, tolerance: float):
    """The flag's or the sidecar's value of a condition (and which), checked, refusing a conflict."""
    positive, top, unit_text = STATED_LIMITS[name]
    side = meta.get(name)
    if side is not None:
        if isinstance(side, bool) or not isinstance(side, (int, float)):
            raise ConditionError(f"{_sidecar(path)}: [{name}] is {side!r}; expected a number in {unit_text}")
        if not np.isfinite(side) or (positive and side <= 0) or abs(side) > top or (name == "temperature_C" and side < -40):
            valid = f"0 to {top:g}" if positive else (f"-40 to {top:g}" if name == "temperature_C" else f"0 to {top:g}")
            raise ConditionError(f"{_sidecar(path)}: [{name}] is {side!r}; valid: a finite number {valid} {unit_text}"
                                 f"{' (above 0)' if positive else ''}")
    if flag_value is not None and side is not None and abs(float(side) - flag_value) > tolerance * max(1.0, abs(side)):
        raise ConditionError(
            f"{path}: conflicting conditions: {FLAGS[name]} gives {flag_value:g} {unit_text} but the sidecar says "
            f"{name} = {float(side):g}"
        )
    if flag_value is not None:
        return float(flag_value) + 0.0, "flag"  # + 0.0: -0.0 is 0
    if side is not None:
        return float(side) + 0.0, "sidecar"
    return None, None


def _sidecar(path: Path) -> Path:
    return Path(path).with_suffix(".json")


def _setting(path, data_setting, meta: dict, flags: ConditionFlags):
    """The test setting (clicks, shim stack, valve position) from the flag, the sidecar or a setting column."""
    side = meta.get("setting")
    if side is not None and (not isinstance(side, str) or not side.strip()):
        raise ConditionError(f"{_sidecar(path)}: [setting] is {side!r}; expected a label such as \"3 clicks\"")
    found = [(v, src) for v, src in ((flags.setting, "flag"), (side, "sidecar"), (data_setting, "column")) if v is not None]
    if len({v.strip() for v, _ in found}) > 1:
        shown = ", ".join(f"the {src} {v!r}" for v, src in found)
        raise ConditionError(f"{path}: conflicting settings: {shown}")
    return (found[0][0].strip(), found[0][1]) if found else (None, None)


def _conditions(path, data, columns, meta, flags: ConditionFlags, unit: Unit | None, data_setting, entry):
    """The conditions a run of ``entry``'s program states (its ``conditions``, and a motion's), and where each came from."""
    cond, how, notes = {}, {}, []
    if "current_A" in entry.conditions:
        cond["current_A"], how["current_A"] = _current(path, data, columns, meta, flags, unit, entry.name)
    if "temperature_C" in entry.conditions:
        # a stated set point and/or the measured column (neither: one bin, unknown, where the program allows it)
        temperature, src = _stated(path, "temperature_C", flags.temperature_C, meta, 1e-6)
        if temperature is None and "temperature" not in data and "temperature_C" in entry.required_conditions:
            raise ConditionError(f"{path}: no oil temperature: give --temperature-c C, a temperature_C column or a sidecar")
        cond["temperature_C"] = temperature
        how["temperature_C"] = src or ("column" if "temperature" in data else None)
    if "setting" in entry.conditions:
        cond["setting"], how["setting"] = _setting(path, data_setting, meta, flags)
    if entry.motion:
        required = "precharge_main_MPa" in entry.required_conditions
        motion, motion_how, notes = _motion_conditions(path, meta, flags, unit, precharge_required=required)
        cond, how = cond | motion, how | motion_how
    return cond, how, notes


def _current(path, data, columns, meta, flags: ConditionFlags, unit: Unit | None, program: str):
    """The control current (the ISU's valve): stated, or a steady current column; None when neither says."""
    current, src = _stated(path, "current_A", flags.current_A, meta, 1e-6)
    if "current" in data:
        col = data["current"]
        lo, hi = np.percentile(col, [5, 95])
        header = columns["current_A"].header
        if hi - lo > STEADY_CURRENT:
            raise ConditionError(
                f"{path}: column {header}: the current changes during the run ({lo:.3g} to {hi:.3g} A); "
                f"a {program} run is fitted at one control current"
            )
        mean = float(np.mean(col))
        if current is not None and abs(mean - current) > CURRENT_TOLERANCE:
            raise ConditionError(
                f"{path}: conflicting conditions: the {src} gives current {current:g} A but column {header} reads {mean:.3f} A"
            )
        if current is None:
            current, src = round(mean, 3) + 0.0, "column"
    if current is not None and unit is not None:
        top = unit.valve.max_current
        if not -CURRENT_TOLERANCE <= current <= top + CURRENT_TOLERANCE:
            raise ConditionError(f"{path}: control current {current:g} A (from the {src}) is outside the valve's 0 to "
                                 f"{top:g} A")
        current = float(min(max(current, 0.0), top)) + 0.0
    return current, src


def _motion_conditions(path, meta, flags: ConditionFlags, unit: Unit | None, *, precharge_required: bool):
    """Stated frequency and amplitude, and the pre-charges of a damping or stiffness run.

    What is not stated is estimated by the conditioning, which checks the stated against the
    stroke. A stiffness run's main pre-charge is its test condition: without a flag or a sidecar
    saying it the run is refused (``precharge_required``); a damping run of an ISU takes the
    unit's; without a unit there is no gas spring to need one.
    """
    cond, how, notes = {}, {}, []
    for key, flag_value in (("frequency_Hz", flags.frequency_Hz), ("amplitude_mm", flags.amplitude_mm)):
        cond[key], how[key] = _stated(path, key, flag_value, meta, 1e-9)
    if unit is None:
        if precharge_required:
            raise ConditionError(f"{path}: a stiffness run is fitted with a unit's gas spring geometry: give --unit")
        return cond | {"precharge_main_MPa": None, "precharge_sub_MPa": None}, how, notes
    g = unit.gas_spring
    for key, flag_value, default, flag in (
        ("precharge_main_MPa", flags.precharge_main_MPa, g.precharge_main / 1e6, "--precharge-main-mpa"),
        ("precharge_sub_MPa", flags.precharge_sub_MPa, g.precharge_sub / 1e6, "--precharge-sub-mpa"),
    ):
        value, src = _stated(path, key, flag_value, meta, 1e-9)
        if value is None and precharge_required and key == "precharge_main_MPa":
            raise ConditionError(
                f"{path}: no main chamber pre-charge for this stiffness run: give {flag} MPA or a sidecar with {key} "
                f"(the pre-charge is the stiffness test's condition; the unit's {default:g} MPa is not assumed)"
            )
        if value is None:
            value, src = default, "unit"
            notes.append(f"{key} not given: the unit's {default:g} MPa")
        cond[key], how[key] = value, src
    if cond["precharge_main_MPa"] >= cond["precharge_sub_MPa"]:
        raise ConditionError(
            f"{path}: main pre-charge {cond['precharge_main_MPa']:g} MPa (from the {how['precharge_main_MPa']}) must be below "
            f"the sub chamber's {cond['precharge_sub_MPa']:g} MPa (from the {how['precharge_sub_MPa']}): the sub chamber is "
            f"charged higher (Eq. (10))"
        )
    return cond, how, notes


def check_unit_match(records, unit: Unit | None) -> list[str]:
    """Warnings for runs recorded or simulated with another unit file than the fit's."""
    if unit is None:
        return []
    other = sorted({r.path.name for r in records if r.unit_sha256 and r.unit_sha256 != unit.sha256})
    if not other:
        return []
    return [f"{len(other)} run(s) name another unit file in their sidecar than {unit.path.name} ({', '.join(other[:3])}"
            f"{', ...' if len(other) > 3 else ''}); the fit uses {unit.path.name}"]

