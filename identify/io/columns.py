"""Column mapping, units and calibrations at the edge: a bench's own headers onto the run file's columns.

The run file format (:mod:`isu_bench.rig.runfiles`) names each column after its quantity and unit
(``force_kN``). A bench's own file may call it ``Force (N)``, ``Axial Force `` or ``CHANNEL0``;
``--column`` maps it::

    --column time_s=Timestamp --column "force_kN=Force (N)" --column "stroke_mm=Weg@in"

``TARGET=SOURCE`` maps the file's column SOURCE onto the canonical column TARGET (headers are
matched with their surrounding spaces stripped). The source's unit is read, in that order:

1. an explicit ``@UNIT`` after the source name (``Weg@in``), which is not part of the header;
2. a unit in brackets at the end of the header (``Force (lbf)``, ``Stroke [m]``); brackets
   that hold no unit of the column's kind are refused, naming valid ones, rather than read in
   the canonical unit;
3. the file's units row, the row under the header that holds one unit per column
   (:mod:`isu_bench.rig.runfiles.layout` finds it);
4. a unit after the last ``_`` or space, if it is a unit of the right kind (``stroke_in``,
   ``velocity_mm_s``: a ``_`` stands for the ``/`` of a unit, as in the run format's names);
5. otherwise, for a column mapped from another header, none: it is refused, naming the
   ``@UNIT`` to state, but for time, taken in seconds (a sample rate no bench logs at is refused
   as milliseconds read as seconds); a column under its canonical name is in its own unit.

Any unit of the column's dimension is taken (:mod:`isu_bench.rig.quantities`, through pint:
``in``, ``ft``, ``lbf``, ``kip``, ``kgf``, ``in/s``, ``degF``, ``psi``, ``min``, ...). A column
recorded as a raw signal (a DAQ's volts, millivolts or counts) takes its calibration::

    --column "force_kN=CHANNEL0@V" --gain "force_kN=980.665 N/V" --offset "force_kN=-12 N"

the gain's unit says what the signal becomes (N/V: newtons per volt), the offset is added after
the gain in the column's dimension (``-12 N``) or before it in the signal's (``0.02 V``). A
signal of another dimension without a gain is refused naming ``--gain``. Each column's unit,
gain and offset make one linear map to SI (:attr:`Source.conversion`), applied once.

Headerless files take their columns' names (``--names t,x,v,F``), then map as any other;
``--skip-rows N`` skips a preamble the reader does not find itself. A column's size against
what a bench can measure gives the hint of another unit: :func:`unit_hint` computes it from the
measured magnitude, never a fixed suggestion. Time may also be a column of datetime stamps (ISO
8601 and what pandas reads), turned into seconds from the first row. Columns the mapping does
not name and the fit does not use are ignored.
"""

from __future__ import annotations

import functools
import math
import re
from dataclasses import dataclass, field

from isu_bench.identify.errors import InputError
from isu_bench.rig.errors import UnitSpellingError
from isu_bench.rig.quantities import EXAMPLES, conversion, dimension_of, is_unit, parse_quantity, product_conversion, units_of, valid
from isu_bench.rig.runfiles.formats import WHITESPACE, ReadOptions

# canonical column -> (dimension, its unit's spelling, the quantity's name inside the code)
CANONICAL: dict[str, tuple[str, str, str]] = {
    "time_s": ("time", "s", "time"),
    "stroke_mm": ("length", "mm", "stroke"),
    "force_kN": ("force", "kN", "force"),
    "velocity_mm_s": ("speed", "mm/s", "velocity"),
    "temperature_C": ("temperature", "C", "temperature"),
    "current_A": ("current", "A", "current"),
    "p_main_MPa": ("pressure", "MPa", "p_main"),
    "p_sub_MPa": ("pressure", "MPa", "p_sub"),
    "opening_mm": ("length", "mm", "opening"),
    "dp_MPa": ("pressure", "MPa", "dp"),
    "flow_l_min": ("flow", "l/min", "flow"),
    "setting": (None, "", "setting"),  # a label (clicks, shim stack), not a quantity: no unit
}

_BRACKETED = re.compile(r"^(?P<name>.*?)\s*[\(\[]\s*(?P<unit>[^\)\]]+?)\s*[\)\]]\s*$")
MAX_NAMES = 1000  # columns a headerless file may be given names for


def is_label(column: str) -> bool:
    """A canonical column that holds labels (text), not a quantity."""
    return CANONICAL[column][0] is None


def canonical_unit(column: str) -> str:
    return CANONICAL[column][1]


def quantity(column: str) -> str:
    """The name the code uses for a canonical column's quantity (``force`` for force_kN)."""
    return CANONICAL[column][2]


@dataclass(frozen=True)
class Calibration:
    """A raw signal's gain (``980.665 N/V``) or offset (``-12 N``) for one canonical column."""

    target: str
    value: float
    unit: str

    @property
    def text(self) -> str:
        return f"{self.value:g} {self.unit}".strip()


@dataclass(frozen=True)
class Source:
    """Where a canonical column comes from in a file, in what unit, and through what calibration.

    ``unit_from`` is ``explicit`` (``@UNIT``), ``header``, ``units row``, ``canonical`` (the
    column's own unit, or seconds for time) or ``label``.
    """

    target: str
    header: str
    unit: str
    unit_from: str
    gain: Calibration | None = None
    offset: Calibration | None = None

    @functools.cached_property
    def conversion(self) -> tuple[float, float]:
        """``(factor, offset)``: the column's values times factor plus offset are in SI (temperatures in C)."""
        dimension = CANONICAL[self.target][0]
        if self.gain is None:
            c = conversion(self.unit, dimension)
            factor, zero = c.factor, c.offset
        else:
            factor = product_conversion(self.unit or "1", self.gain.unit or "1", dimension) * self.gain.value
            zero = 0.0
        if self.offset is not None:  # a difference (a temperature's offset too: -2 K, 5 degF)
            if is_unit(self.offset.unit, dimension):
                zero += self.offset.value * conversion(self.offset.unit, dimension).factor
            else:  # in the signal's unit, before the gain
                zero += self.offset.value * product_conversion(self.offset.unit, self.gain.unit or "1", dimension) \
                    * self.gain.value
        return float(factor), float(zero)

    def to_si(self, values):
        """Values in the source's unit converted to SI (temperatures in C, as everywhere inside)."""
        factor, zero = self.conversion
        return values * factor + zero if zero else values * factor

    def from_si(self, value):
        """An SI value in the source's unit (for messages that quote the file's numbers)."""
        factor, zero = self.conversion
        return (value - zero) / factor

    @property
    def calibrated(self) -> bool:
        return self.gain is not None or self.offset is not None

    @property
    def described(self) -> str:
        """How the column was read, for messages and provenance: ``'Force (N)' in N``, ``'CHANNEL0' in V x 980.665 N/V``."""
        text = f"{self.header!r} in {self.unit or '1'}"
        if self.gain is not None:
            text += f" x {self.gain.text}"
        if self.offset is not None:
            text += f" {'-' if self.offset.value < 0 else '+'} {abs(self.offset.value):g} {self.offset.unit}".rstrip()
        if self.unit_from == "units row":
            text += " (from the units row)"
        if self.unit_from == "canonical" and self.header != self.target:
            text += " (assumed: the header names no unit)"
        return text


def header_unit(header: str, dimension: str, gain: Calibration | None = None) -> str | None:
    """The unit spelled in a column header, if it is a unit of the dimension (or, with a gain, one the gain makes it).

    A header that ends in brackets names its unit there and nowhere else; the tail after the
    last ``_`` or space counts only when it is a unit, since it is most often a word of the
    name (``Oil temp``); ``mm_s`` is ``mm/s``.
    """
    bracketed = bracketed_unit(header)
    if bracketed is not None:
        return bracketed if _fits(bracketed, dimension, gain) else None
    for sep in ("_", " "):
        if sep in header:
            parts = header.rsplit(sep, 2)
            if len(parts) == 3 and "/" not in parts[-1] and _fits(f"{parts[-2]}/{parts[-1]}", dimension, gain):
                return f"{parts[-2]}/{parts[-1]}"
            if _fits(parts[-1], dimension, gain):
                return parts[-1]
    return None


def _fits(unit: str, dimension: str, gain: Calibration | None) -> bool:
    if not unit or len(unit) > 20:
        return False
    if gain is None:
        return is_unit(unit, dimension)
    try:
        product_conversion(unit, gain.unit or "1", dimension)
    except UnitSpellingError:
        return False
    return True


def bracketed_unit(header: str) -> str | None:
    """What stands in brackets at the end of a header (``N`` of ``Force (N)``), or None."""
    m = _BRACKETED.match(header)
    return m.group("unit") if m else None


@dataclass(frozen=True)
class ColumnMapping:
    """How a bench's file is read: ``TARGET=SOURCE[@UNIT]`` pairs (``--column``; unmapped canonical
    columns map to themselves), the calibrations of raw signals (``--gain``, ``--offset``), and the
    reading options: field separator and decimal mark (``--sep``, ``--decimal``), the names of a
    headerless file's columns (``--names``) and the lines to skip before the header (``--skip-rows``)."""

    pairs: tuple[tuple[str, str, str | None], ...] = field(default=())
    sep: str = ","
    decimal: str = "."
    names: tuple[str, ...] | None = None
    skip_rows: int | None = None
    gains: tuple[Calibration, ...] = ()
    offsets: tuple[Calibration, ...] = ()

    def __post_init__(self):
        for flag, value in (("--sep", self.sep), ("--decimal", self.decimal)):
            if value == WHITESPACE and flag == "--sep":
                continue
            if len(value) != 1 or value in "\r\n\"":
                raise InputError(f"{flag} {value!r}: one character, e.g. --sep ';' --decimal ',' (or --sep whitespace "
                                 f"for columns separated by runs of spaces)")
        if self.sep == self.decimal:
            raise InputError(f"--sep and --decimal are both {self.sep!r}: a field separator cannot be the decimal mark")
        if self.skip_rows is not None and (isinstance(self.skip_rows, bool) or not isinstance(self.skip_rows, int)
                                           or self.skip_rows < 0):
            raise InputError(f"--skip-rows {self.skip_rows!r}: a whole number of lines, 0 or more")

    @property
    def options(self) -> ReadOptions:
        """The reader's options (:class:`isu_bench.rig.runfiles.formats.ReadOptions`)."""
        return ReadOptions(sep=self.sep, decimal=self.decimal, names=self.names, skip_rows=self.skip_rows)

    @classmethod
    def parse(cls, items, *, sep: str = ",", decimal: str = ".", names: str | None = None, skip_rows: int | None = None,
              gains=(), offsets=()) -> "ColumnMapping":
        """The mapping the flags give: ``--column`` items, ``--names`` (one comma list), ``--gain``, ``--offset``."""
        pairs, seen = [], set()
        for item in items or ():
            if "=" not in item:
                raise InputError(f"--column {item!r}: expected TARGET=SOURCE, e.g. time_s=Timestamp or 'force_kN=Force (N)'")
            target, source = (s.strip() for s in item.split("=", 1))
            if target not in CANONICAL:
                raise InputError(f"--column {item!r}: {target!r} is not a column of the run format; valid: {', '.join(CANONICAL)}")
            if not source:
                raise InputError(f"--column {item!r}: the source column name is empty")
            if target in seen:
                raise InputError(f"--column: {target} is mapped twice")
            seen.add(target)
            unit = None
            if "@" in source and is_label(target):
                raise InputError(f"--column {item!r}: {target} holds labels, which have no unit")
            if "@" in source:
                source, unit = (s.strip() for s in source.rsplit("@", 1))
                _check_unit(f"--column {item!r}", unit, CANONICAL[target][0], gains)
            pairs.append((target, source, unit))
        return cls(tuple(pairs), sep=sep, decimal=decimal, names=parse_names(names), skip_rows=skip_rows,
                   gains=_calibrations("--gain", gains), offsets=_calibrations("--offset", offsets))

    def merged(self, other: "ColumnMapping", *, this: str, that: str) -> "ColumnMapping":
        """This mapping with ``other``'s added (a manifest's row over the command line's); a column or option that
        both give differently is refused, naming ``this`` and ``that`` (where each was given)."""
        pairs = {p[0]: p for p in self.pairs}
        for p in other.pairs:
            if p[0] in pairs and pairs[p[0]] != p:
                raise InputError(f"{that} maps {_pair_text(p)} but {this} maps {_pair_text(pairs[p[0]])}: give the column "
                                 f"in one place")
            pairs[p[0]] = p
        out = {}
        for name, default in (("sep", ","), ("decimal", "."), ("names", None), ("skip_rows", None)):
            mine, theirs = getattr(self, name), getattr(other, name)
            if mine != default and theirs != default and mine != theirs:
                flag = "--" + name.replace("_", "-")
                raise InputError(f"{that} gives {flag} {_option_text(theirs)} but {this} gives {_option_text(mine)}: "
                                 f"give it in one place")
            out[name] = theirs if theirs != default else mine
        cal = {}
        for kind in ("gains", "offsets"):
            given = {c.target: c for c in getattr(self, kind)}
            for c in getattr(other, kind):
                if c.target in given and given[c.target] != c:
                    flag = "--" + kind[:-1]
                    raise InputError(f"{that} gives {flag} {c.target}={c.text} but {this} gives {flag} "
                                     f"{c.target}={given[c.target].text}: give it in one place")
                given[c.target] = c
            cal[kind] = tuple(given.values())
        return ColumnMapping(tuple(pairs.values()), **out, **cal)

    def to_dict(self) -> dict:
        """fit.json's record of the mapping (``reading``), from which :meth:`from_dict` rebuilds it."""
        return {"columns": [list(p) for p in self.pairs], "sep": self.sep, "decimal": self.decimal,
                "names": None if self.names is None else list(self.names), "skip_rows": self.skip_rows,
                "gains": [[c.target, c.value, c.unit] for c in self.gains],
                "offsets": [[c.target, c.value, c.unit] for c in self.offsets]}

    @classmethod
    def from_dict(cls, d: dict) -> "ColumnMapping":
        names = d.get("names")
        return cls(tuple(tuple(p) for p in d.get("columns", [])), sep=d.get("sep", ","), decimal=d.get("decimal", "."),
                   names=None if names is None else tuple(names), skip_rows=d.get("skip_rows"),
                   gains=tuple(Calibration(*c) for c in d.get("gains", [])),
                   offsets=tuple(Calibration(*c) for c in d.get("offsets", [])))

    def sources(self, header: list[str], path, units: dict | None = None) -> dict[str, Source]:
        """The canonical columns this file provides, with their source column, unit and calibration.

        ``units`` is the file's units row (column -> unit), when it has one.
        """
        header = [str(h).strip() for h in header]
        units = units or {}
        out: dict[str, Source] = {}
        mapped_sources = {}
        for target, source, unit in self.pairs:
            if source not in header:
                spaced = [h for h in header if h.split() == source.split()]
                near = f" (its spaces differ from {spaced[0]!r})" if spaced else ""
                raise InputError(
                    f"{path}: missing column {source!r} (mapped to {target} by --column){near}; found {_found(header)}"
                    f"{_separator_hint(header)}"
                )
            if source in mapped_sources:
                raise InputError(f"--column: column {source!r} is mapped to both {mapped_sources[source]} and {target}")
            mapped_sources[source] = target
        gains, offsets = {c.target: c for c in self.gains}, {c.target: c for c in self.offsets}
        for target, source, unit in self.pairs:
            out[target] = _source(target, source, unit, path, gains.get(target), offsets.get(target), units.get(source))
        for target in CANONICAL:
            if target not in out and target in header and target not in mapped_sources:
                out[target] = _source(target, target, None, path, gains.get(target), offsets.get(target),
                                      units.get(target))
        for c in (*self.gains, *self.offsets):
            if c.target not in out:
                flag = "--gain" if c in self.gains else "--offset"
                raise InputError(f"{path}: {flag} {c.target}={c.text}: no column of the file is mapped to {c.target} "
                                 f"(map it: --column '{c.target}=NAME@UNIT')")
        return out


def _pair_text(p) -> str:
    return f"{p[0]}={p[1]}" + (f"@{p[2]}" if p[2] else "")


def _option_text(value) -> str:
    return ",".join(value) if isinstance(value, tuple) else repr(value)


def _found(header) -> str:
    shown = ", ".join(repr(h) if h != h.strip() or not h else h for h in header[:40])
    return shown + (f" and {len(header) - 40} more" if len(header) > 40 else "")


def _separator_hint(header) -> str:
    """A file read as one column whose name holds spaces: its fields are separated by whitespace."""
    if len(header) == 1 and len(header[0].split()) > 1:
        return (f" (one column: the fields are separated by spaces, not by the separator: give --sep whitespace; a file "
                f"without a header takes --names {','.join(header[0].split())})")
    return ""


def parse_names(text) -> tuple[str, ...] | None:
    """``--names 't,x,v,F'``: a headerless file's column names, in order (one comma list: the header it lacks)."""
    if text is None:
        return None
    if isinstance(text, (tuple, list)):
        names = [str(n).strip() for n in text]
    else:
        names = [n.strip() for n in str(text).split(",")]
    if not names or any(not n for n in names):
        raise InputError(f"--names {text!r}: the columns' names separated by commas, none empty, e.g. --names 't,x,v,F'")
    if len(names) > MAX_NAMES:
        raise InputError(f"--names: {len(names)} names; at most {MAX_NAMES}")
    twice = [n for i, n in enumerate(names) if n in names[:i]]
    if twice:
        raise InputError(f"--names {text!r}: {twice[0]!r} is named twice; each column needs its own name")
    return tuple(names)


def _calibrations(flag: str, items) -> tuple[Calibration, ...]:
    out, seen = [], set()
    for item in items or ():
        if isinstance(item, Calibration):
            out.append(item)
            continue
        if "=" not in str(item):
            raise InputError(f"{flag} {item!r}: expected TARGET=VALUE UNIT, e.g. {flag} 'force_kN=980.665 N/V'")
        target, text = (s.strip() for s in str(item).split("=", 1))
        if target not in CANONICAL or is_label(target):
            raise InputError(f"{flag} {item!r}: {target!r} is not a quantity column of the run format; valid: "
                             f"{', '.join(c for c in CANONICAL if not is_label(c))}")
        if target in seen:
            raise InputError(f"{flag}: {target} is given twice")
        seen.add(target)
        try:
            value, unit = parse_quantity(text)
        except ValueError:
            raise InputError(f"{flag} {item!r}: {text!r} is not a number and a unit, e.g. {flag} "
                             f"'{target}={'980.665 N/V' if flag == '--gain' else '-12 N'}'") from None
        if not math.isfinite(value) or (flag == "--gain" and value == 0):
            raise InputError(f"{flag} {item!r}: the value must be a finite number{' other than 0' if flag == '--gain' else ''}")
        if unit and units_of(unit) is None:
            raise InputError(f"{flag} {item!r}: {unit!r} is not a unit (a gain is the column's unit per signal unit, "
                             f"e.g. N/V, mm/V, kN/mV, mm/count)")
        if flag == "--offset" and not unit:
            raise InputError(f"{flag} {item!r}: give the offset's unit, in the column's dimension (added after the gain: "
                             f"'{target}=-12 N') or the signal's (added before it: '{target}=0.02 V')")
        out.append(Calibration(target, float(value), unit))
    return tuple(out)


def _check_unit(where: str, unit: str, dimension: str, gains) -> None:
    """An explicit ``@UNIT``: a unit of the column's dimension, or a raw signal's (volts, counts) when a gain follows."""
    if is_unit(unit, dimension):
        return
    if units_of(unit) is None:
        raise InputError(f"{where}: {unit!r} is not a unit; valid: {valid(dimension)}")
    # another dimension (volts, counts): a raw signal, which its gain makes the column's; checked with the gain


def _source(target: str, header: str, explicit: str | None, path, gain: Calibration | None,
            offset: Calibration | None, row_unit: str | None) -> Source:
    dimension, unit, _ = CANONICAL[target]
    if dimension is None:
        return Source(target, header, "", "label")
    if explicit is not None:
        return _calibrated(Source(target, header, explicit, "explicit", gain, offset), path)
    bracketed = bracketed_unit(header)
    if bracketed is not None and not _fits(bracketed, dimension, gain):
        raise InputError(
            f"{path}: column {header!r} (mapped to {target} by --column): {bracketed!r} is not a {dimension} unit"
            f"{_signal_text(bracketed, target)}; valid: {valid(dimension)} (if the brackets do not hold its unit, "
            f"state the unit after @: --column '{target}={header}@UNIT')"
        )
    if bracketed is not None:
        return _calibrated(Source(target, header, bracketed, "header", gain, offset), path)
    if row_unit and _fits(row_unit, dimension, gain):
        return _calibrated(Source(target, header, row_unit, "units row", gain, offset), path)
    if row_unit and units_of(row_unit) is not None:
        raise InputError(f"{path}: column {header!r} (mapped to {target}): its unit in the units row, {row_unit!r}, is not "
                         f"a {dimension} unit{_signal_text(row_unit, target)}; valid: {valid(dimension)}")
    # the run format's own name spells its unit (what header_unit finds in it, without asking pint of its words)
    found = unit if header == target and gain is None else header_unit(header, dimension, gain)
    if found is not None:
        return _calibrated(Source(target, header, found, "header", gain, offset), path)
    if gain is not None:
        if _fits("1", dimension, gain):
            return _calibrated(Source(target, header, "1", "canonical", gain, offset), path)
        raise InputError(f"{path}: column {header!r}: the gain {gain.text} makes a {dimension} of a signal in its "
                         f"denominator's unit, and the header names none: state it, e.g. --column '{target}={header}@V'")
    if dimension == "time" or header == target:
        return Source(target, header, unit, "canonical", None, offset)  # seconds: the sample-rate check catches ms
    tail = next((header.rsplit(sep, 1)[1] for sep in ("_", " ") if sep in header), None)
    odd = f"; its {tail!r} is not one" if tail and len(tail) <= 5 else ""
    raise InputError(
        f"{path}: column {header!r} (mapped to {target} by --column) names no {dimension} unit{odd}: say which, e.g. "
        f"--column '{target}={header}@{unit}' (valid: {valid(dimension)})"
    )


def _signal_text(unit: str, target: str) -> str:
    """For a signal's unit (volts, counts, a 4-20 mA loop's current), what to do: a raw signal takes its gain."""
    dimension = CANONICAL[target][0]
    if dimension_of(unit, among=("voltage", "dimensionless", "current")) in (None, dimension):
        return ""
    example = {"force": "980.665 N/V", "length": "10 mm/V", "speed": "100 mm/s/V", "temperature": "100 K/V",
               "pressure": "2 MPa/V", "current": "0.5 A/V", "time": "0.001 s/count"}.get(dimension, "1 UNIT/V")
    return (f" (a raw signal? give its calibration: --gain '{target}={example.replace('/V', '/' + unit)}', the "
            f"{dimension} per {unit})")


def _calibrated(source: Source, path) -> Source:
    """A source whose unit is not of its column's dimension needs a gain that makes it so: checked here, once."""
    dimension = CANONICAL[source.target][0]
    where = f"{path}: column {source.header!r} (mapped to {source.target})"
    if source.gain is None:
        if not is_unit(source.unit, dimension):
            raise InputError(f"{where} is read in {source.unit}, not a {dimension} unit{_signal_text(source.unit, source.target)}"
                             f"; or, if it is in a {dimension} unit, state that one ({valid(dimension)})")
    else:
        if dimension == "time":
            raise InputError(f"{where}: --gain {source.target}: time takes no gain; declare its unit: "
                             f"--column 'time_s={source.header}@ms'")
        try:
            product_conversion(source.unit or "1", source.gain.unit or "1", dimension)
        except UnitSpellingError as exc:
            raise InputError(f"{where}: --gain {source.target}={source.gain.text}: {exc}; the gain's unit is the "
                             f"{dimension} per signal unit (e.g. N/V with the column @V)") from None
    if source.offset is not None:
        o = source.offset
        in_column = is_unit(o.unit, dimension)
        in_signal = source.gain is not None and not in_column and units_of(o.unit) is not None and \
            units_of(o.unit).dimensionality == units_of(source.unit or "1").dimensionality
        if not (in_column or in_signal):
            raise InputError(f"{where}: --offset {source.target}={o.text}: {o.unit!r} is neither a {dimension} unit "
                             f"({valid(dimension)}) nor the signal's ({source.unit})")
    try:
        source.conversion
    except UnitSpellingError as exc:
        raise InputError(f"{where}: {exc}") from None
    return source


# --- what would make a value plausible ---------------------------------------------------------------
def unit_hint(source: Source, value_si: float, lo: float, hi: float, *, what: str, typical: float | None = None,
              linear: bool = False) -> str:
    """The unit that would make ``value_si`` (read through ``source``) lie in [lo, hi], computed from its size.

    Each of the dimension's usual units (:data:`isu_bench.rig.quantities.EXAMPLES`) reads the
    file's number ``source.from_si(value_si)`` again; those that bring it inside [lo, hi] are
    offered: those within a factor of 30 of ``typical`` first (or the nearest to it, linearly, for
    temperatures), then in the dimension's usual order (metric first). A calibrated
    column (a gain) or a value no unit makes plausible says so instead of naming a unit.
    """
    dimension = CANONICAL[source.target][0]
    raw = float(source.from_si(value_si))
    if source.calibrated:
        return (f"no unit to change: the column is calibrated ({source.described}): check the gain and offset, and "
                f"that {source.header!r} is the {what}")
    fits = []
    for order, unit in enumerate(EXAMPLES.get(dimension, ())):
        if unit == source.unit:
            continue
        try:
            candidate = conversion(unit, dimension).to_si(raw)
        except UnitSpellingError:
            continue
        if lo <= abs(candidate) <= hi if not linear else lo <= candidate <= hi:
            if linear:
                score = (abs(candidate - typical) if typical is not None else 0.0, order)
            else:  # a usual size (within a factor of 30 of the typical) first, then the dimension's usual order
                usual = typical is None or abs(math.log(max(abs(candidate), 1e-300) / typical)) <= math.log(30.0)
                score = (0 if usual else 1, order)
            fits.append((score, unit))
    flag = f"--column '{source.target}={source.header}@{{unit}}'"
    if not fits:
        return (f"no unit of {dimension} makes it plausible (read in {', '.join(EXAMPLES.get(dimension, ()))} it is still "
                f"outside): is {source.header!r} the {what}? a raw signal takes its calibration: @V with --gain")
    fits.sort()
    best = fits[0][1]
    others = [u for _, u in fits[1:3]]
    also = f" (or @{' or @'.join(others)}, also in range)" if others else ""
    return f"in {best}? declare it: {flag.format(unit=best)}{also}"


def rescaled_unit(source: Source, ratio: float, *, tolerance: float, what: str) -> str:
    """The unit in which a column that reads ``ratio`` times what it should would read right, computed; or why none does."""
    dimension = CANONICAL[source.target][0]
    if source.calibrated:
        return f"check its calibration ({source.described})"
    factor = source.conversion[0] / ratio
    for unit in EXAMPLES.get(dimension, ()):
        if unit != source.unit and abs(conversion(unit, dimension).factor / factor - 1) <= tolerance:
            return f"in {unit}? declare it: --column '{source.target}={source.header}@{unit}'"
    return (f"no unit of {dimension} makes it 1 ({', '.join(EXAMPLES.get(dimension, ()))} do not): is "
            f"{source.header!r} the {what}? or leave the column out")
