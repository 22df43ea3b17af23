"""Column mapping and units at the edge: third-party CSV headers onto the run file's columns.

The run file format (:mod:`isu_bench.rig.runfiles`) names each column after its quantity and unit
(``force_kN``). A bench's own CSV may call it ``Force (N)``; ``--column`` maps it::

    --column time_s=Timestamp --column "force_kN=Force (N)" --column "stroke_mm=Weg@m"

``TARGET=SOURCE`` maps the file's column SOURCE onto the canonical column TARGET. The
source's unit is read from the header, in that order:

1. an explicit ``@UNIT`` after the source name (``Weg@m``), which is not part of the header;
2. a unit in brackets at the end of the header (``Force (N)``, ``Stroke [m]``); brackets
   that hold no spelling of the column's kind (``Travel (in)``) are refused, naming the
   valid spellings, rather than read in the canonical unit;
3. a unit after the last ``_`` or space, if it is a unit of the right kind (``stroke_m``);
4. otherwise, for a column mapped from another header, none: it is refused, naming the
   ``@UNIT`` to state (a ``Load`` or ``Force_lbf`` column read silently in kN would be a
   confident wrong answer), but for time, taken in seconds (a sample rate no bench logs at
   is refused as milliseconds read as seconds); a column under its canonical name is in its
   own unit (``stroke_mm`` is millimetres).

The spellings and their conversion to SI are :data:`isu_bench.rig.quantities.UNITS`, the project's
one table (a ``_`` stands for the ``/`` of a unit in a run-format name: ``velocity_mm_s``).
Values are converted once, here, to SI. Time may also be a column of
datetime stamps (ISO 8601 and what pandas reads), turned into seconds from the first row.
Columns the mapping does not name and the fit does not use are ignored.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

from isu_bench.identify.errors import InputError
from isu_bench.rig.quantities import UNITS, from_si, to_si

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


def is_label(column: str) -> bool:
    """A canonical column that holds labels (text), not a quantity."""
    return CANONICAL[column][0] is None


def canonical_unit(column: str) -> str:
    return CANONICAL[column][1]


def quantity(column: str) -> str:
    """The name the code uses for a canonical column's quantity (``force`` for force_kN)."""
    return CANONICAL[column][2]


@dataclass(frozen=True)
class Source:
    """Where a canonical column comes from in a file, and in what unit."""

    target: str
    header: str
    unit: str
    unit_from: str  # "explicit", "header", "canonical"

    def to_si(self, values):
        """Values in the source's unit converted to SI (temperatures in C, as everywhere inside)."""
        return to_si(values, self.unit, CANONICAL[self.target][0])

    def from_si(self, value):
        """An SI value in the source's unit (for messages that quote the file's numbers)."""
        return from_si(value, self.unit, CANONICAL[self.target][0])

    @property
    def described(self) -> str:
        """How the column was read, for messages and provenance: ``'Force (N)' in N``."""
        return f"{self.header!r} in {self.unit}" + (" (assumed: the header names no unit)" if self.unit_from == "canonical" and self.header != self.target else "")


def header_unit(header: str, dimension: str) -> str | None:
    """The unit spelled in a column header, if it is one of the dimension's spellings.

    A header that ends in brackets names its unit there and nowhere else; the tail after the
    last ``_`` or space counts only when it is a spelling, since it is most often a word of
    the name (``Oil temp``).
    """
    table = UNITS[dimension]
    bracketed = bracketed_unit(header)
    if bracketed is not None:
        return bracketed if bracketed in table else None
    for sep in ("_", " "):
        if sep in header:
            tail = header.rsplit(sep, 1)[1]
            if tail in table:
                return tail
    # a unit with a slash, its slash written "_" as the run format does (velocity_mm_s, flow_l_min)
    for spelling in table:
        if "/" in spelling and header.endswith("_" + spelling.replace("/", "_")):
            return spelling
    return None


def bracketed_unit(header: str) -> str | None:
    """What stands in brackets at the end of a header (``N`` of ``Force (N)``), or None."""
    m = _BRACKETED.match(header)
    return m.group("unit") if m else None


@dataclass(frozen=True)
class ColumnMapping:
    """How a bench's CSV is read: ``TARGET=SOURCE[@UNIT]`` pairs (``--column``; unmapped canonical
    columns map to themselves), and the field separator and decimal mark (``--sep``, ``--decimal``:
    ``;`` and ``,`` for a spreadsheet's export in a locale with a decimal comma)."""

    pairs: tuple[tuple[str, str, str | None], ...] = field(default=())
    sep: str = ","
    decimal: str = "."

    def __post_init__(self):
        for flag, value in (("--sep", self.sep), ("--decimal", self.decimal)):
            if len(value) != 1 or value in "\r\n\"":
                raise InputError(f"{flag} {value!r}: one character, e.g. --sep ';' --decimal ','")
        if self.sep == self.decimal:
            raise InputError(f"--sep and --decimal are both {self.sep!r}: a field separator cannot be the decimal mark")

    @classmethod
    def parse(cls, items, *, sep: str = ",", decimal: str = ".") -> "ColumnMapping":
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
                dimension = CANONICAL[target][0]
                if unit not in UNITS[dimension]:
                    raise InputError(
                        f"--column {item!r}: {unit!r} is not a {dimension} unit; valid: {', '.join(UNITS[dimension])}"
                    )
            pairs.append((target, source, unit))
        return cls(tuple(pairs), sep=sep, decimal=decimal)

    def sources(self, header: list[str], path) -> dict[str, Source]:
        """The canonical columns this file provides, with their source column and unit."""
        header = [str(h) for h in header]
        out: dict[str, Source] = {}
        mapped_sources = {}
        for target, source, unit in self.pairs:
            if source not in header:
                raise InputError(
                    f"{path}: missing column {source!r} (mapped to {target} by --column); found {', '.join(header)}"
                )
            if source in mapped_sources:
                raise InputError(f"--column: column {source!r} is mapped to both {mapped_sources[source]} and {target}")
            mapped_sources[source] = target
        for target, source, unit in self.pairs:
            out[target] = _source(target, source, unit, path)
        for target in CANONICAL:
            if target not in out and target in header and target not in mapped_sources:
                out[target] = Source(target, target, canonical_unit(target), "canonical")
        return out


def _source(target: str, header: str, explicit: str | None, path) -> Source:
    dimension, unit, _ = CANONICAL[target]
    if dimension is None:
        return Source(target, header, "", "label")
    if explicit is not None:
        return Source(target, header, explicit, "explicit")
    bracketed = bracketed_unit(header)
    if bracketed is not None and bracketed not in UNITS[dimension]:
        raise InputError(
            f"{path}: column {header!r} (mapped to {target} by --column): {bracketed!r} is not a {dimension} unit; "
            f"valid: {', '.join(UNITS[dimension])} (convert the column, or, if the brackets do not hold its unit, "
            f"state the unit after @: --column '{target}={header}@UNIT')"
        )
    found = header_unit(header, dimension)
    if found is not None:
        return Source(target, header, found, "header")
    if dimension == "time" or header == target:
        return Source(target, header, unit, "canonical")  # seconds: the sample-rate check catches milliseconds
    tail = next((header.rsplit(sep, 1)[1] for sep in ("_", " ") if sep in header), None)
    odd = f"; its {tail!r} is not one" if tail and len(tail) <= 5 else ""
    raise InputError(
        f"{path}: column {header!r} (mapped to {target} by --column) names no {dimension} unit{odd}: say which, e.g. "
        f"--column '{target}={header}@{unit}' (valid: {', '.join(UNITS[dimension])})"
    )
