"""A lab archive's per-file settings in one place: a manifest, or the files' names, turned into a reading plan.

A test lab keeps what each file is (its setting, the flips its sign convention needs, its
temperature, current, frequency, the channels of its logger) in a table, or encodes it in the
files' names. Both are read here into the same thing, a **reading plan**
(:func:`reading_plan`): one :class:`~isu_bench.identify.io.records.FileReading` per file, with
the file's column mapping, conditions, flips and parts, ready for
:func:`~isu_bench.identify.io.records.load_records` (``plan=``). Every identify command reads
its files through one, and so can any program (a batch that fans an archive out, a model that
reads each run's current)::

    from isu_bench.identify.io.manifest import read_manifest, reading_plan
    plan = reading_plan(manifests=[read_manifest("archive/manifest.csv")])
    for entry in plan:                      # FileReading: path, mapping, flags, parts, flips
        print(entry.path, entry.flags.setting, entry.flags.current_A)

**The manifest** (``--manifest FILE.csv``): a CSV file, comma-separated, one row per file, its
first row the columns' names:

- ``file``: the data file, relative to the manifest's folder (required);
- ``part``: a part of the file (from 1) when the file holds several (DAQ segments split by
  pauses, or cut with ``split-at-s``): the row's conditions are that part's; rows without a part
  are the file's;
- one column per flag the command line takes per file, named as the flag without its dashes:
  the conditions ``setting``, ``current-a``, ``temperature-c``, ``frequency-hz``,
  ``amplitude-mm``, ``precharge-main-mpa``, ``precharge-sub-mpa``; and, for the whole file,
  ``program``, ``flip``, ``column``, ``gain``, ``offset``, ``names``, ``skip-rows``, ``sep``,
  ``decimal`` and ``split-at-s`` (:data:`COLUMNS`); several values of one flag separated by
  ``;`` (``stroke;force``, ``force_kN=CHANNEL1@V;stroke_mm=CHANNEL0@V``); a number may carry
  its unit (``100 psi`` in ``precharge-main-mpa``, ``25 degC``), else it is in the flag's;
- ``setting-NAME`` columns (``setting-gas``): more of the test setting, joined to ``setting``
  (``3/3/24/24, 100 psi``); a ``note`` column is kept as it is and read by nobody; a ``validate``
  column (``yes``/``no``) holds a file out of a fit, to be predicted (:func:`held_out`);
- an empty cell gives nothing; a line starting with ``#`` is a comment.

**The files' names** (``--from-name REGEX``): a regular expression searched in each file's name
(without its suffix), whose named groups are called like the manifest's columns with ``_`` for
``-`` (``setting``, ``current_a``, ``temperature_c``, ``setting_gas``, ``flip``): for the names
``t1_3_3_24_24_s5_n10_100psi``, ``(?P<setting>\\d+_\\d+_\\d+_\\d+)_s\\d+_n\\d+_(?P<setting_gas>\\d+psi)``.
It must have a ``setting`` group; a file whose name it does not match is refused.

A value the manifest (or a name) gives and a flag gives differently is refused, naming both;
so is a value a file's row and its part's row give differently, a row naming a missing file,
the same file (or part) twice, an unknown column or group, and a part the file does not have.
The plan records itself in fit.json (``reading``), from which the report reads the files again.
"""

from __future__ import annotations

import csv
import dataclasses
import hashlib
import io
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

from isu_bench.identify.errors import ConditionError, InputError
from isu_bench.identify.io.columns import ColumnMapping
from isu_bench.identify.io.conditioning import FLIPPABLE, Flip
from isu_bench.identify.io.records import FLAGS, ConditionFlags, FileReading, flags_per_file, merge_flags
from isu_bench.rig.campaign import run_paths
from isu_bench.rig.errors import UnitSpellingError
from isu_bench.rig.fileio import read_bytes
from isu_bench.rig.programs import registry as programs
from isu_bench.rig.quantities import conversion, parse_quantity

# a condition's column -> (ConditionFlags field, dimension, the flag's unit, lowest value, lowest allowed itself)
CONDITIONS = {
    "current-a": ("current_A", "current", "A", 0.0, True),
    "temperature-c": ("temperature_C", "temperature", "C", -273.15, False),
    "frequency-hz": ("frequency_Hz", "frequency", "Hz", 0.0, False),
    "amplitude-mm": ("amplitude_mm", "length", "mm", 0.0, False),
    "precharge-main-mpa": ("precharge_main_MPa", "pressure", "MPa", 0.0, False),
    "precharge-sub-mpa": ("precharge_sub_MPa", "pressure", "MPa", 0.0, False),
}
FILE_COLUMNS = ("program", "flip", "column", "gain", "offset", "names", "skip-rows", "sep", "decimal", "split-at-s")
COLUMNS = ("setting", *CONDITIONS, *FILE_COLUMNS)  # the flags a manifest's column or a name's group may give
LABEL = "setting-"  # setting-NAME: more of the test setting
KEPT = ("note", "validate")  # note: read by nobody; validate: read by the fit's --validate (held_out)
MAX_ROWS = 100_000


@dataclass(frozen=True)
class Entry:
    """One manifest row (or one file's name): the file, its part (None: the whole file), the values as written."""

    file: Path
    part: int | None
    values: dict
    where: str  # "archive.csv line 4", "t1_3.csv's name (--from-name)"


@dataclass(frozen=True)
class Manifest:
    """Per-file values from a manifest (``kind`` ``manifest``) or from the files' names (``from-name``)."""

    kind: str
    source: str  # the manifest's path, or the pattern
    entries: tuple
    sha256: str | None = None

    @property
    def files(self) -> list[Path]:
        return list(dict.fromkeys(e.file for e in self.entries))

    def to_dict(self, relative_to: Path | None = None) -> dict:
        """fit.json's record (``reading.manifest``): where the values came from and every row as written."""
        def shown(path: Path) -> str:
            if relative_to is None:
                return str(path)
            try:
                return Path(path).resolve().relative_to(Path(relative_to).resolve()).as_posix()
            except ValueError:
                return str(path)
        return {"kind": self.kind, "source": shown(Path(self.source)) if self.kind == "manifest" else self.source,
                "sha256": self.sha256,
                "rows": [{"file": shown(e.file), "part": e.part, "from": e.where,
                          "values": {k: list(v) for k, v in e.values.items()}} for e in self.entries]}


# --- reading a manifest ----------------------------------------------------------------------------
def read_manifest(path) -> Manifest:
    """A manifest CSV (see the module notes), its files checked to exist; one-line errors naming the line and column."""
    path = Path(path)
    data = read_bytes(path)
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError:
        text = data.decode("cp1252", errors="replace")
    lines = [(n, line) for n, line in enumerate(text.splitlines(), 1) if line.strip() and not line.lstrip().startswith("#")]
    if not lines:
        raise InputError(f"{path}: the manifest is empty (expected a header line: file, setting, ... and one row per file)")
    number, header_line = lines[0]
    if ";" in header_line and "," not in header_line:
        raise InputError(f"{path}: line {number} is separated by ';': a manifest is comma-separated (';' separates several "
                         f"values of one flag in a cell)")
    rows = list(csv.reader(io.StringIO("\n".join(line for _, line in lines)), skipinitialspace=True))
    header = [h.strip() for h in rows[0]]
    for h in header:
        if not _known(h, part=True) and h not in ("file", "part"):
            raise InputError(f"{path}: line {number}: column {h!r} is not a manifest column; valid: file, part, "
                             f"{', '.join(COLUMNS)}, setting-NAME (more of the setting), note")
    if "file" not in header:
        raise InputError(f"{path}: line {number}: no column 'file' (the data file of each row, relative to the manifest)")
    twice = [h for i, h in enumerate(header) if h in header[:i]]
    if twice:
        raise InputError(f"{path}: line {number}: column {twice[0]!r} appears twice")
    if len(rows) - 1 > MAX_ROWS:
        raise InputError(f"{path}: {len(rows) - 1:,} rows; a manifest holds at most {MAX_ROWS:,}")
    folder, entries, seen = path.parent, [], {}
    for (number, _), row in zip(lines[1:], rows[1:]):
        where = f"{path} line {number}"
        if len(row) > len(header):
            raise InputError(f"{where}: {len(row)} fields, the header {len(header)} (a ';' for several values, not ',')")
        cells = {h: c.strip() for h, c in zip(header, row)}
        name = cells.get("file", "")
        if not name:
            raise InputError(f"{where}: column file is empty (every row names its data file)")
        file = folder / name
        if not file.is_file():
            raise InputError(f"{where}: file {name!r} not found (relative to the manifest's folder, {folder})")
        part = _part(cells.get("part", ""), where)
        key = (file.resolve(), part)
        if key in seen:
            raise InputError(f"{where}: {name}{'' if part is None else f' part {part}'} is named again (first on "
                             f"{seen[key]}): one row per file or part")
        seen[key] = f"line {number}"
        values = {h: tuple(v.strip() for v in c.split(";") if v.strip()) if h not in ("names",) else (c,)
                  for h, c in cells.items() if h not in ("file", "part") and c}
        if part is not None:
            wrong = [h for h in values if h in FILE_COLUMNS]
            if wrong:
                raise InputError(f"{where}: column {wrong[0]} is the whole file's, not a part's: give it on the file's row "
                                 f"(its part empty)")
        entries.append(Entry(file, part, values, where))
    return Manifest("manifest", str(path), tuple(entries), hashlib.sha256(data).hexdigest())


def _known(column: str, *, part: bool) -> bool:
    return column in COLUMNS or column in KEPT or (column.startswith(LABEL) and len(column) > len(LABEL))


def _part(text: str, where: str) -> int | None:
    if not text:
        return None
    try:
        part = int(text)
    except ValueError:
        part = 0
    if part < 1 or str(part) != text.lstrip("+"):
        raise InputError(f"{where}, column part: {text!r} is not a part's number (1 for the first part of the file)")
    return part


# --- the files' names ------------------------------------------------------------------------------
def names_manifest(pattern: str, paths) -> Manifest:
    """The values ``pattern``'s named groups find in the names of the run files in ``paths`` (see the module notes)."""
    try:
        regex = re.compile(pattern)
    except re.error as exc:
        raise InputError(f"--from-name {pattern!r}: not a regular expression ({exc})") from None
    groups = {name: name.replace("_", "-") for name in regex.groupindex}
    if "setting" not in groups:
        raise InputError(f"--from-name {pattern!r}: no group named setting; name the part of the file name that is the "
                         f"test setting, e.g. '(?P<setting>\\d+_\\d+_\\d+_\\d+)_s\\d+'")
    for name, column in groups.items():
        if column == "part" or not _known(column, part=False) or column in ("column", "gain", "offset", "names", "sep",
                                                                             "decimal", "skip-rows"):
            raise InputError(f"--from-name: group {name!r} is not a value a file's name can give; valid: setting, "
                             f"setting_NAME, {', '.join(c.replace('-', '_') for c in CONDITIONS)}, program, flip, split_at_s")
    entries = []
    for file in run_paths(paths):
        m = regex.search(Path(file).stem)
        if m is None:
            raise InputError(f"{file}: its name does not match --from-name {pattern!r}")
        values = {}
        for name, value in m.groupdict().items():
            if value is not None and value.strip():
                column = groups[name]
                split = re.split(r"[;+]", value) if column in ("flip", "split-at-s") else [value]
                values[column] = tuple(v.strip() for v in split if v.strip())
        entries.append(Entry(Path(file), None, values, f"{Path(file).name}'s name (--from-name)"))
    return Manifest("from-name", pattern, tuple(entries))


# --- values ---------------------------------------------------------------------------------------
def _conditions(entry: Entry) -> ConditionFlags:
    out = {}
    setting = entry.values.get("setting", ())
    labels = [v for k, vs in entry.values.items() if k.startswith(LABEL) for v in vs]
    if setting or labels:
        out["setting"] = ", ".join([*setting, *labels])
    for column, (name, dimension, unit, lowest, inclusive) in CONDITIONS.items():
        values = entry.values.get(column)
        if not values:
            continue
        if len(values) > 1:
            raise InputError(f"{entry.where}, column {column}: {len(values)} values; one per file (or part)")
        out[name] = _number(values[0], entry.where, column, dimension, unit, lowest, inclusive)
    if "program" in entry.values:
        (program,) = entry.values["program"][:1]
        if program not in programs.names():
            raise InputError(f"{entry.where}, column program: {program!r}; valid: {', '.join(programs.names())}")
        out["program"] = program
    return ConditionFlags(**out)


def _number(text: str, where: str, column: str, dimension: str, unit: str, lowest: float, inclusive: bool) -> float:
    try:
        value, spelled = parse_quantity(text)
        value = value if not spelled else conversion(unit, dimension).from_si(conversion(spelled, dimension).to_si(value))
    except (ValueError, UnitSpellingError) as exc:
        why = f" ({exc})" if isinstance(exc, UnitSpellingError) else ""
        raise InputError(f"{where}, column {column}: {text!r} is not a number in {unit} (or a number and its unit, e.g. "
                         f"'{'0.25 A' if unit == 'A' else '25 degC' if unit == 'C' else '1 ' + unit}'){why}") from None
    ok = math.isfinite(value) and (value >= lowest if inclusive else value > lowest)
    if not ok:
        bound = f"{'at least' if inclusive else 'above'} {lowest:g} {unit}"
        raise InputError(f"{where}, column {column}: {text!r} is out of range; valid: a finite number {bound}")
    return float(value) + 0.0


def _file_mapping(entry: Entry) -> ColumnMapping | None:
    v = entry.values
    if not any(k in v for k in ("column", "gain", "offset", "names", "skip-rows", "sep", "decimal")):
        return None
    skip = None
    if "skip-rows" in v:
        text = v["skip-rows"][0]
        if not text.isdigit():
            raise InputError(f"{entry.where}, column skip-rows: {text!r} is not a whole number of lines")
        skip = int(text)
    try:
        return ColumnMapping.parse(v.get("column", ()), sep=v.get("sep", (",",))[0], decimal=v.get("decimal", (".",))[0],
                                   names=v["names"][0] if "names" in v else None, skip_rows=skip,
                                   gains=v.get("gain", ()), offsets=v.get("offset", ()))
    except InputError as exc:
        raise InputError(f"{entry.where}: {exc}") from None


def _flips(entry: Entry) -> tuple:
    out = []
    for q in entry.values.get("flip", ()):
        if q not in FLIPPABLE:
            raise InputError(f"{entry.where}, column flip: {q!r}; flip one or more of {', '.join(FLIPPABLE)}, separated by "
                             f"';' (stroke;force)")
        out.append(q)
    return tuple(dict.fromkeys(out))


def _split_at(entry: Entry) -> tuple:
    out = []
    for text in entry.values.get("split-at-s", ()):
        try:
            value, spelled = parse_quantity(text)
            out.append(conversion(spelled or "s", "time").to_si(value))
        except (ValueError, UnitSpellingError):
            raise InputError(f"{entry.where}, column split-at-s: {text!r} is not a time (seconds from the file's first "
                             f"sample, e.g. 12.5)") from None
    return tuple(sorted(out))


# --- the plan -------------------------------------------------------------------------------------
@dataclass(frozen=True)
class ReadingPlan:
    """How every input file is read: :class:`~isu_bench.identify.io.records.FileReading` s in order, and where they came from.

    Iterate it (or pass it as ``plan=`` to :func:`~isu_bench.identify.io.records.load_records`,
    :func:`~isu_bench.identify.fit.fit_runs`, :func:`~isu_bench.identify.characterize.characterize_runs`).
    """

    files: tuple
    mapping: ColumnMapping = field(default_factory=ColumnMapping)
    manifests: tuple = ()

    def __iter__(self):
        return iter(self.files)

    def __len__(self) -> int:
        return len(self.files)

    def __getitem__(self, i):
        return self.files[i]

    @property
    def flips(self) -> tuple:
        """The manifests' flips, as :class:`~isu_bench.identify.io.conditioning.Flip` s scoped to their files."""
        return tuple(Flip(q, f.path) for f in self.files for q in f.flips)

    def notes(self) -> list[str]:
        """Which file (and part) took which value, and from where, for fit.json's notes."""
        out = []
        for f in self.files:
            given = _given(f.flags)
            if given or f.flips:
                flips = [f"flip {q}" for q in f.flips]
                out.append(f"{f.path.name}: given {', '.join([*given, *flips])}" + (f" ({f.origin})" if f.origin else ""))
            origins = dict(f.part_origins)
            for k, flags in f.parts:
                where = origins.get(k, f.origin)
                out.append(f"{f.path.name}[part {k}]: given {', '.join(_given(flags))}" + (f" ({where})" if where else ""))
        return out

    def to_dict(self, relative_to: Path | None = None) -> dict:
        """fit.json's ``reading``: the command line's mapping, each file's reading, the manifests as written."""
        files = []
        for f in self.files:
            entry = f.to_dict()
            if f.mapping != self.mapping:
                entry["mapping"] = f.mapping.to_dict()
            files.append(entry)
        return {**self.mapping.to_dict(), "flags": files,
                "manifests": [m.to_dict(relative_to) for m in self.manifests]}


def _given(flags: ConditionFlags) -> list[str]:
    items = sorted(((k, v) for k, v in dataclasses.asdict(flags).items() if v is not None), key=lambda kv: kv[0] != "setting")
    return [f"{FLAGS.get(k, '--' + k)} {v:g}" if isinstance(v, float) else f"{FLAGS.get(k, '--' + k)} {v}"
            for k, v in items]


def plan_from_record(reading: dict, locate) -> ReadingPlan:
    """The plan fit.json's ``reading`` records (:meth:`ReadingPlan.to_dict`), each file found by ``locate(path) -> Path|None``
    (files it cannot find are left out)."""
    mapping = ColumnMapping.from_dict(reading)
    files = []
    for entry in reading.get("flags", []):
        path = locate(entry["path"])
        if path is None:
            continue
        own = ColumnMapping.from_dict(entry["mapping"]) if "mapping" in entry else mapping
        files.append(FileReading.from_dict(entry, path=path, mapping=own))
    return ReadingPlan(tuple(files), mapping)


def reading_plan(paths=None, *, manifests=(), mapping: ColumnMapping | None = None, program: str | None = None,
                 given: dict | None = None, split_at=(), allow_gaps: bool = False) -> ReadingPlan:
    """The reading plan of the inputs: the command line's values, the manifests' and the names', reconciled.

    Parameters
    ----------
    paths : list of path, optional
        Run files, folders or campaign.json; with a manifest, optional (its files are read), and
        when given every file must be one of the manifest's.
    manifests : sequence of Manifest
        :func:`read_manifest`'s, :func:`names_manifest`'s (both may be given; they must agree).
    mapping : ColumnMapping
        The command line's column mapping and reading options, for every file.
    program : str, optional
        ``--program``, for every file.
    given : dict
        A :class:`~isu_bench.identify.io.records.ConditionFlags` field -> the values given on the
        command line: once for every file, once per file (in the order the files are listed),
        or, for a single file cut into parts (``split_at``, ``allow_gaps``), once per part.
    split_at : sequence of float
        ``--split-at-s``: seconds from each file's first sample to cut it at.
    allow_gaps : bool
        ``--allow-gaps``: a file with parts given is cut at its gaps (others are cut by the conditioning).
    """
    mapping = mapping or ColumnMapping()
    given = {k: list(v or ()) for k, v in (given or {}).items()}
    manifests = tuple(manifests)
    listed = [m for m in manifests if m.kind == "manifest"]
    if paths:
        files = run_paths(paths)
        if listed:
            known = {f.resolve() for m in listed for f in m.files}
            stray = [f for f in files if f.resolve() not in known]
            if stray:
                raise InputError(f"{stray[0]}: not a file of the manifest {listed[0].source}; add a row for it, or leave "
                                 f"the inputs out to read the manifest's files")
    elif manifests:
        files = list(dict.fromkeys(f for m in manifests for f in m.files))
    else:
        raise InputError("no inputs: give run files or folders, or --manifest FILE.csv")
    per_part = None
    lists = {k: v for k, v in given.items() if len(v) > 1}
    if len(files) == 1 and lists and (split_at or allow_gaps):
        per_part = lists  # a single file's parts, in order
        given = {k: (v if len(v) <= 1 else []) for k, v in given.items()}
    cli = flags_per_file(paths or files, program=program, **given) if paths else \
        flags_per_file(files, program=program, **given)
    cli = cli if isinstance(cli, list) else [cli] * len(files)
    by_file: dict = {}
    for m in manifests:
        for e in m.entries:
            by_file.setdefault(e.file.resolve(), []).append(e)
    out = []
    for path, flags in zip(files, cli):
        entries = by_file.get(Path(path).resolve(), [])
        out.append(_file_reading(Path(path), flags, entries, mapping, tuple(sorted(split_at)), allow_gaps, per_part))
    return ReadingPlan(tuple(out), mapping, manifests)


def _file_reading(path: Path, flags: ConditionFlags, entries, mapping: ColumnMapping, split_at: tuple, allow_gaps: bool,
                  per_part) -> FileReading:
    file_entries = [e for e in entries if e.part is None]
    part_entries = [e for e in entries if e.part is not None]
    origin = "; ".join(dict.fromkeys(e.where for e in (file_entries or entries))) or None
    part_origins = tuple((e.part, e.where) for e in part_entries)
    own_mapping, flips, splits = mapping, [], split_at
    for e in file_entries:
        try:
            flags = merge_flags(flags, _conditions(e), this="the command line", that=e.where)
        except ConditionError as exc:
            raise ConditionError(f"{path}: {exc}") from None
        extra = _file_mapping(e)
        if extra is not None:
            own_mapping = own_mapping.merged(extra, this="the command line" if own_mapping is mapping else "another row",
                                             that=e.where)
        flips.extend(_flips(e))
        mine = _split_at(e)
        if mine:
            if splits and splits != mine:
                raise InputError(f"{e.where} gives split-at-s {'; '.join(f'{s:g}' for s in mine)} but the command line gives "
                                 f"--split-at-s {' '.join(f'{s:g}' for s in splits)}: give it in one place")
            splits = mine
    parts: dict = {}
    for e in part_entries:
        parts[e.part] = _conditions(e) if e.part not in parts else merge_flags(parts[e.part], _conditions(e),
                                                                                 this="another row", that=e.where)
    if per_part:
        count = max(len(v) for v in per_part.values())
        for key, values in per_part.items():
            if len(values) != count:
                raise ConditionError(f"{FLAGS[key]} given {len(values)} times, another flag {count} times, for the parts of "
                                     f"{path.name}: once per part each, in order")
        for k in range(1, count + 1):
            own = ConditionFlags(**{key: values[k - 1] for key, values in per_part.items()})
            parts[k] = own if k not in parts else merge_flags(parts[k], own, this=parts_origin(entries, k),
                                                              that=f"the command line (part {k})")
    # parts given are cut at the gaps unless only split-at times are (with --allow-gaps, at both)
    split_gaps = allow_gaps or (bool(parts) and not splits)
    return FileReading(path, mapping=own_mapping, flags=flags, parts=tuple(sorted(parts.items())), split_at=splits,
                       split_gaps=split_gaps, flips=tuple(dict.fromkeys(flips)), origin=origin, part_origins=part_origins,
                       part_count=max(len(v) for v in per_part.values()) if per_part else None)


def parts_origin(entries, k: int) -> str:
    return next((e.where for e in entries if e.part == k), "the manifest")


def manifest_inputs(manifests) -> list[Path]:
    """The files a plan's manifests read (the manifest files themselves), for the command line's output checks."""
    return [Path(m.source) for m in manifests if m.kind == "manifest"]


__all__ = ["COLUMNS", "Entry", "Manifest", "ReadingPlan", "manifest_inputs", "names_manifest",
           "plan_from_record", "read_manifest", "reading_plan"]


VALIDATE_TRUE, VALIDATE_FALSE = ("yes", "y", "true", "1", "x"), ("no", "n", "false", "0", "")


def held_out(manifests) -> list[Path]:
    """The files a manifest's ``validate`` column marks (``yes``, ``true``, ``1``): held out of a fit, predicted.

    Raises ``InputError`` naming the row for a value that is neither yes nor no.
    """
    out = []
    for m in manifests:
        for e in m.entries:
            values = e.values.get("validate")
            if not values:
                continue
            word = " ".join(values).strip().lower()
            if word in VALIDATE_TRUE:
                out.append(e.file)
            elif word not in VALIDATE_FALSE:
                raise InputError(f"{e.where}: validate {word!r}: expected yes or no")
    return list(dict.fromkeys(out))
