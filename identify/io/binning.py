"""Temperature bins: which samples share one set of per-temperature coefficients.

The damper's coefficients change with oil temperature (c_h by several % per kelvin at
30 C), so the fit estimates them per temperature *bin*:

- a run with a temperature column has its samples binned by the measured temperature, in
  bins of ``width`` kelvin centred on the run's stated set point (sidecar or
  ``--temperature``), or on multiples of ``width`` when none is stated. A run held at its
  set point (the bench's control keeps it within a fraction of a kelvin) is one piece; a
  run whose oil drifts through several bins is cut into pieces, one per bin;
- a run without a temperature column is one piece at its stated temperature, or at an unknown
  temperature (``None``) when nothing states one: the models whose coefficients are per
  temperature refuse it, the others fit it as one bin;
- pieces of fewer than ``min_samples`` samples are dropped (and said so).

A bin's coefficients are the ones at the mean measured temperature of its samples; that
is the temperature reported beside them (``temperature_measured_C``), the nominal value
(the set point or the bin's centre) names the bin.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from identify.io.records import Record
from identify.errors import ConditionError


@dataclass(frozen=True, eq=False)
class Piece:
    """Samples of one record in one temperature bin."""

    record: Record
    mask: np.ndarray
    nominal: float | None
    measured: float | None

    @property
    def samples(self) -> int:
        return int(np.count_nonzero(self.mask))

    @property
    def whole(self) -> bool:
        return bool(self.mask.all())


def temperature_pieces(record: Record, *, width: float, min_samples: int) -> tuple[list[Piece], list[str]]:
    """Cut a record into temperature pieces (see the module notes)."""
    stated = record.conditions.get("temperature_C")
    n = record.samples
    if "temperature" not in record.data:
        known = None if stated is None else float(stated)
        return [Piece(record, np.ones(n, dtype=bool), known, known)], []
    T = record.data["temperature"]
    if stated is not None and (T.min() > stated + width / 2 or T.max() < stated - width / 2):
        header = record.columns["temperature_C"].header
        raise ConditionError(
            f"{record.path}: conflicting conditions: the {record.sources['temperature_C']} gives {stated:g} C but column "
            f"{header} reads {T.min():.4g} to {T.max():.4g} C, never within {width / 2:g} K of it "
            f"(bin width --temperature-bin-k {width:g})"
        )
    anchor = 0.0 if stated is None else float(stated)
    centre = anchor + width * np.round((T - anchor) / width)
    pieces, notes = [], []
    for c in np.unique(centre):
        mask = centre == c
        count = int(mask.sum())
        if count < min_samples:
            notes.append(f"{record.path.name}: {count} sample(s) near {c:g} C dropped (fewer than {min_samples} in the bin)")
            continue
        pieces.append(Piece(record, mask, float(c), float(np.mean(T[mask]))))
    if not pieces:
        raise ConditionError(f"{record.path}: no temperature bin holds {min_samples} samples or more")
    if len(pieces) > 1:
        notes.append(
            f"{record.path.name}: the oil temperature drifts over {T.min():.4g} to {T.max():.4g} C; the run is cut into "
            f"{len(pieces)} temperature bins ({', '.join(f'{p.nominal:g} C' for p in pieces)})"
        )
    return pieces, notes


def pieces_of(records, *, width: float, min_samples: int) -> tuple[list[Piece], list[str]]:
    """Every record's temperature pieces, and the notes on what was cut or dropped."""
    pieces, notes = [], []
    for r in records:
        p, n = temperature_pieces(r, width=width, min_samples=min_samples)
        pieces += p
        notes += n
    return pieces, notes


def group(pieces) -> dict[float | None, list[Piece]]:
    """Pieces by nominal temperature, coldest first (an unknown temperature last)."""
    out: dict = {}
    for p in pieces:
        key = next((k for k in out if k is not None and p.nominal is not None and abs(k - p.nominal) < 1e-6), p.nominal)
        out.setdefault(key, []).append(p)
    return dict(sorted(out.items(), key=lambda kv: (kv[0] is None, kv[0] or 0.0)))


def measured_temperature(pieces) -> float | None:
    """Mean measured temperature over the pieces' samples (None where it is unknown)."""
    known = [p for p in pieces if p.measured is not None]
    total = sum(p.samples for p in known)
    return float(sum(p.measured * p.samples for p in known) / total) if total else None
