"""Column mapping and units at the edge: third-party CSV headers onto the run file's columns.

The run file format (:mod:`rig.runfiles`) names each column after its quantity and unit
(``force_kN``). A bench's own CSV may call it ``Force (N)``; ``--columns`` maps it::

    --columns time_s=Timestamp --columns "force_kN=Force (N)" --columns "stroke_mm=Weg@m"

``TARGET=SOURCE`` maps the file's column SOURCE onto the canonical column TARGET. The
source's unit is read from the header, in that order:

1. an explicit ``@UNIT`` after the source name (``Weg@m``), which is not part of the header;
2. a unit in brackets at the end of the header (``Force (N)``, ``Stroke [m]``);
3. a unit after the last ``_`` or space, if it is a unit of the right kind (``stroke_m``);
4. otherwise the canonical column's own unit (``stroke_mm`` is millimetres).

Values are converted once, here, to the canonical unit. Time may also be a column of
datetime stamps (ISO 8601 and what pandas reads), turned into seconds from the first row.
Columns the mapping does not name and the fit does not use are ignored.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

from identify.errors import InputError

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
}

# dimension -> spelling -> (factor, offset) to SI: si = value * factor + offset
SPELLINGS: dict[str, dict[str, tuple[float, float]]] = {
    "time": {"s": (1.0, 0.0), "sec": (1.0, 0.0), "ms": (1e-3, 0.0), "us": (1e-6, 0.0), "min": (60.0, 0.0)},
    "length": {"m": (1.0, 0.0), "cm": (1e-2, 0.0), "mm": (1e-3, 0.0), "um": (1e-6, 0.0), "µm": (1e-6, 0.0)},
    "force": {"N": (1.0, 0.0), "daN": (10.0, 0.0), "kN": (1e3, 0.0)},
    "speed": {"m/s": (1.0, 0.0), "m_s": (1.0, 0.0), "mm/s": (1e-3, 0.0), "mm_s": (1e-3, 0.0), "cm/s": (1e-2, 0.0)},
    "temperature": {"C": (1.0, 0.0), "°C": (1.0, 0.0), "degC": (1.0, 0.0), "K": (1.0, -273.15)},
    "current": {"A": (1.0, 0.0), "mA": (1e-3, 0.0)},
    "pressure": {"Pa": (1.0, 0.0), "kPa": (1e3, 0.0), "bar": (1e5, 0.0), "MPa": (1e6, 0.0)},
    "flow": {"m^3/s": (1.0, 0.0), "m3/s": (1.0, 0.0), "l/s": (1e-3, 0.0), "l/min": (1e-3 / 60, 0.0),
             "l_min": (1e-3 / 60, 0.0), "L/min": (1e-3 / 60, 0.0), "lpm": (1e-3 / 60, 0.0)},
}

_BRACKETED = re.compile(r"^(?P<name>.*?)\s*[\(\[]\s*(?P<unit>[^\)\]]+?)\s*[\)\]]\s*$")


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
        dimension = CANONICAL[self.target][0]
        factor, offset = SPELLINGS[dimension][self.unit]
        return values * factor + offset

    def from_si(self, value):
        """An SI value in the source's unit (for messages that quote the file's numbers)."""
        dimension = CANONICAL[self.target][0]
        factor, offset = SPELLINGS[dimension][self.unit]
        return (value - offset) / factor

    @property
    def described(self) -> str:
        """How the column was read, for messages and provenance: ``'Force (N)' in N``."""
        return f"{self.header!r} in {self.unit}" + (" (assumed: the header names no unit)" if self.unit_from == "canonical" and self.header != self.target else "")


def header_unit(header: str, dimension: str) -> str | None:
    """The unit spelled in a column header, if it is one of the dimension's spellings."""
    table = SPELLINGS[dimension]
    m = _BRACKETED.match(header)
    if m and m.group("unit") in table:
        return m.group("unit")
    for sep in ("_", " "):
        if sep in header:
            tail = header.rsplit(sep, 1)[1]
            if tail in table:
                return tail
    # multi-part spellings joined by "_" in headers (velocity_mm_s, flow_l_min)
    for spelling in table:
        if "_" in spelling and header.endswith("_" + spelling):
            return spelling
    return None


@dataclass(frozen=True)
class ColumnMapping:
    """``TARGET=SOURCE[@UNIT]`` pairs from ``--columns``; unmapped canonical columns map to themselves."""

    pairs: tuple[tuple[str, str, str | None], ...] = field(default=())

    @classmethod
    def parse(cls, items) -> "ColumnMapping":
        pairs, seen = [], set()
        for item in items or ():
            if "=" not in item:
                raise InputError(f"--columns {item!r}: expected TARGET=SOURCE, e.g. time_s=Timestamp or 'force_kN=Force (N)'")
            target, source = (s.strip() for s in item.split("=", 1))
            if target not in CANONICAL:
                raise InputError(f"--columns {item!r}: {target!r} is not a column of the run format; valid: {', '.join(CANONICAL)}")
            if not source:
                raise InputError(f"--columns {item!r}: the source column name is empty")
            if target in seen:
                raise InputError(f"--columns: {target} is mapped twice")
            seen.add(target)
            unit = None
            if "@" in source:
                source, unit = (s.strip() for s in source.rsplit("@", 1))
                dimension = CANONICAL[target][0]
                if unit not in SPELLINGS[dimension]:
                    raise InputError(
                        f"--columns {item!r}: {unit!r} is not a {dimension} unit; valid: {', '.join(SPELLINGS[dimension])}"
                    )
            pairs.append((target, source, unit))
        return cls(tuple(pairs))

    def sources(self, header: list[str], path) -> dict[str, Source]:
        """The canonical columns this file provides, with their source column and unit."""
        header = [str(h) for h in header]
        out: dict[str, Source] = {}
        mapped_sources = {}
        for target, source, unit in self.pairs:
            if source not in header:
                raise InputError(
                    f"{path}: missing column {source!r} (mapped to {target} by --columns); found {', '.join(header)}"
                )
            if source in mapped_sources:
                raise InputError(f"--columns: column {source!r} is mapped to both {mapped_sources[source]} and {target}")
            mapped_sources[source] = target
            out[target] = _source(target, source, unit)
        for target in CANONICAL:
            if target not in out and target in header and target not in mapped_sources:
                out[target] = Source(target, target, canonical_unit(target), "canonical")
        return out


def _source(target: str, header: str, explicit: str | None) -> Source:
    dimension, unit, _ = CANONICAL[target]
    if explicit is not None:
        return Source(target, header, explicit, "explicit")
    found = header_unit(header, dimension)
    if found is not None:
        return Source(target, header, found, "header")
    return Source(target, header, unit, "canonical")
