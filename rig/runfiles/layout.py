"""The shape of a bench's table before its numbers: a preamble, the header row, a units row, the separator.

A logger's export often starts with lines of its own (the logger's name, the date, the channels'
settings) before the header; a spreadsheet puts the units in the row under the names; a
processed run may have no header at all, or columns separated by runs of spaces. The first
lines of the file (:data:`SAMPLE_LINES`) tell which:

- the **data rows** are the rows whose cells are mostly numbers (:func:`numeric`, with either
  decimal mark), all with the same number of fields; the first of two such rows in a row starts
  the data;
- the row above the data, with as many fields and not numeric, is the **header**; when the row
  above that one is too, and the lower one's cells are units (``s``, ``mm``, ``N``, ``(N)``,
  ``[mm]``), the lower is the **units row** and the upper the header;
- lines above the header are a **preamble**, skipped with a note (``--skip-rows N`` skips N
  lines instead, and the header is the next one);
- no header above the data: the file is **headerless**, and its columns take the names given
  (``--names t,x,v,F``), else it is refused naming ``--names`` and the count of fields.

For a text file the separator is tried first (:func:`split_rows`): the one given, or, when the
default ``,`` splits no row, a tab or runs of whitespace (:data:`WHITESPACE`) when they split
the data rows into a constant number of fields, said in a note.
"""

from __future__ import annotations

import csv
import io
import re
from dataclasses import dataclass

from isu_bench.rig.errors import RunFileError
from isu_bench.rig.quantities import units_of
from isu_bench.rig.runfiles.formats import WHITESPACE

SAMPLE_LINES = 400  # the lines looked at; a preamble is shorter
_NUMBER = re.compile(r"^[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?$")
_UNIT_CELL = re.compile(r"^[\(\[]?\s*[^\s\d][^\s]{0,14}\s*[\)\]]?$")


@dataclass(frozen=True)
class Layout:
    """Where a table's parts are, by row index (from 0) of the rows looked at."""

    header: int | None  # None: headerless
    units: int | None  # the units row, None when there is none
    data: int  # the first data row
    fields: int  # fields per data row
    notes: tuple[str, ...] = ()


def numeric(cell: str, decimal: str = ".") -> bool:
    """A cell that is a number (with ``decimal`` as its decimal mark)."""
    text = cell.strip()
    if decimal != ".":
        text = text.replace(decimal, ".", 1) if text.count(decimal) == 1 and "." not in text else text
    return bool(_NUMBER.match(text))


def _is_data(row: list[str], decimal: str) -> bool:
    cells = [c for c in row if c.strip()]
    return len(cells) >= 1 and sum(numeric(c, decimal) for c in cells) * 2 > len(cells)


def _is_units(row: list[str]) -> bool:
    cells = [c.strip() for c in row if c.strip()]
    if not cells:
        return False
    units = sum(1 for c in cells if _UNIT_CELL.match(c) and (c.strip("()[] ") in ("-", "1")
                                                            or units_of(c.strip("()[] ")) is not None))
    return units * 2 > len(cells) and not any(numeric(c) for c in cells)


def split_rows(lines: list[str], sep: str) -> list[list[str]]:
    """The lines split into fields by ``sep`` (quotes honoured) or by runs of whitespace."""
    if sep == WHITESPACE:
        return [line.split() for line in lines]
    try:
        return list(csv.reader(io.StringIO("\n".join(lines)), delimiter=sep, skipinitialspace=True))
    except csv.Error:
        return [line.split(sep) for line in lines]


def _data_width(rows: list[list[str]], decimal: str) -> int | None:
    """The number of fields of the data rows (the commonest among the numeric rows), None without data rows."""
    counts: dict[int, int] = {}
    for row in rows:
        if row and _is_data(row, decimal):
            counts[len(row)] = counts.get(len(row), 0) + 1
    return max(counts, key=lambda k: (counts[k], k)) if counts else None


def choose_separator(path, lines: list[str], sep: str, decimal: str) -> tuple[str, list[str]]:
    """The separator to read with, and the notes: ``sep``, or a tab or whitespace the data rows show (see the module notes)."""
    if sep != ",":
        return sep, []
    rows = split_rows(lines, ",")
    width = _data_width(rows, decimal)
    if width is not None and width >= 2:
        return ",", []
    text = [line for line in lines if line.strip()]
    head = text[0] if text else ""
    if ";" in head and "," not in head:
        raise RunFileError(f"{path}: line 1 is separated by ';', not ',' (a spreadsheet's export in a locale with a "
                           f"decimal comma): give --sep ';' (and --decimal ',' where the numbers use a decimal comma)")
    for candidate, name, flag in (("\t", "tabs", "$'\\t'"), (WHITESPACE, "runs of spaces", WHITESPACE)):
        width = _data_width(split_rows(lines, candidate), decimal)
        if width is not None and width >= 2:
            return candidate, [f"fields separated by {name}, not ',': read so (--sep {flag} says it)"]
    return sep, []


def find_layout(path, rows: list[list[str]], *, decimal: str, names, skip_rows: int | None, place: str = "line",
                first: int = 1) -> Layout:
    """Where the header, units row and data are among ``rows`` (see the module notes).

    ``first`` is the file's number (line or row) of ``rows[0]``, for messages.
    """
    start = skip_rows or 0
    if start >= len(rows):
        raise RunFileError(f"{path}: --skip-rows {skip_rows} skips every one of the {len(rows)} {place}s looked at")
    width = _data_width(rows[start:], decimal)
    if width is None:  # no numeric rows to go by: the first row (after those skipped) is the header
        return Layout(header=None if names else start, units=None, data=start if names else start + 1,
                      fields=len(names) if names else len(rows[start]), notes=())
    data = next((i for i in range(start, len(rows)) if len(rows[i]) == width and _is_data(rows[i], decimal)
                 and (i + 1 >= len(rows) or (len(rows[i + 1]) == width and _is_data(rows[i + 1], decimal))
                      or not any(c.strip() for c in rows[i + 1]))), None)
    if data is None:
        data = next(i for i in range(start, len(rows)) if len(rows[i]) == width and _is_data(rows[i], decimal))
    above = [i for i in range(start, data) if any(c.strip() for c in rows[i])]
    header = units = None
    if skip_rows is not None and not names:
        header = start
        if above and above[-1] != start and _is_units(rows[above[-1]]):
            units = above[-1]
        if data <= header:
            raise RunFileError(f"{path}: {place} {first + header} after --skip-rows {skip_rows} holds numbers, not the "
                               f"columns' names: skip {max(skip_rows - 1, 0)} or name the columns with --names")
    elif above and not _is_data(rows[above[-1]], decimal) and (len(rows[above[-1]]) == width or len(above) == 1):
        # a lone line above the data is its header, however many fields (the reader names a ragged row)
        header = above[-1]
        if len(above) >= 2 and len(rows[above[-2]]) == width and not _is_data(rows[above[-2]], decimal) \
                and _is_units(rows[header]):
            header, units = above[-2], above[-1]
    notes = []
    if names:
        if len(names) != width:
            raise RunFileError(f"{path}: --names gives {len(names)} name(s) ({', '.join(names)}), but the data rows from "
                               f"{place} {first + data} have {width} field(s): name each column once")
        if header is not None:
            notes.append(f"its header ({place} {first + header}: {', '.join(c.strip() for c in rows[header])}) replaced "
                         f"by --names")
        header = None
    elif header is None:
        shown = ",".join(f"c{k + 1}" for k in range(width))
        raise RunFileError(f"{path}: {place} {first + data} holds numbers, not the columns' names: a file without a "
                           f"header? name its {width} columns in order, e.g. --names '{shown}', then map them "
                           f"(--column 'stroke_mm=c2@mm')")
    top = header if header is not None else data
    skipped = [i for i in range(0, top) if any(c.strip() for c in rows[i])]
    if skipped and skip_rows is None:
        notes.append(f"{place}s {first}-{first + top - 1} skipped: a preamble before the "
                     f"{'header' if header is not None else 'data'} ({place} {first + top}); --skip-rows {top} says so")
    if units is not None:
        notes.append(f"{place} {first + units} read as the units row ({', '.join(c.strip() for c in rows[units] if c.strip())})")
    return Layout(header=header, units=units, data=data, fields=width, notes=tuple(notes))
