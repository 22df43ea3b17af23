"""Temperature bins: which samples share one set of per-temperature coefficients.

The damper's coefficients change with oil temperature (c_h by several % per kelvin at
30 C), so the fit estimates them per temperature *bin*:

- a run with a temperature column has its samples binned by the measured temperature (after
  conditioning, one value per cycle), in bins of ``width`` kelvin centred on the run's stated
  set point (sidecar or ``--temperature-c``). A run held at its set point (the bench's control
  keeps it within a fraction of a kelvin) is one piece; a run whose oil drifts through several
  bins is cut into pieces, one per bin;
- the runs whose temperature no one states join the bin of another run's set point when their
  temperature is within ``width / 2`` of it; the rest share bins drawn from their data: from
  the coldest measured temperature up, each bin takes every temperature within ``width`` of
  its coldest, so a file held at 27.5 C is one bin wherever 27.5 falls on a grid of multiples
  of 5, and the bin is named by its mean temperature (to 0.1 C);
- a run without a temperature column is one piece at its stated temperature, or at an unknown
  temperature (``None``) when nothing states one: the models whose coefficients are per
  temperature refuse it, the others fit it as one bin;
- pieces of fewer than ``min_samples`` samples, or of fewer than :data:`MIN_CYCLES` whole
  cycles of a conditioned run, are dropped (and said so).

A bin's coefficients are the ones at the mean measured temperature of its samples; that
is the temperature reported beside them (``temperature_measured_C``), the nominal value
(the set point or the bin's centre) names the bin.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from isu_bench.identify.io.records import Record
from isu_bench.identify.errors import ConditionError

MIN_CYCLES = 2  # whole cycles of a conditioned run in one temperature bin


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


def temperature_pieces(record: Record, *, width: float, min_samples: int,
                       unstated_bins: "UnstatedBins | None" = None) -> tuple[list[Piece], list[str]]:
    """Cut a record into temperature pieces (see the module notes).

    ``unstated_bins`` are the bins shared by the runs that state no temperature
    (:func:`pieces_of` draws them from every such run); without them a run stating none is
    binned on its own data.
    """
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
    if stated is not None:
        centre = float(stated) + width * np.round((T - float(stated)) / width)
    else:
        centre = (unstated_bins or UnstatedBins.of([T], width)).nominal(T)
    cycle_starts = None if record.cycles is None else np.asarray(record.cycles[:-1])
    pieces, notes = [], []
    for c in np.unique(centre):
        mask = centre == c
        count = int(mask.sum())
        cycles = None if cycle_starts is None else int(np.count_nonzero(mask[cycle_starts]))
        if count < min_samples or (cycles is not None and cycles < MIN_CYCLES):
            why = (f"fewer than {min_samples} samples" if count < min_samples else
                   f"{cycles} whole cycle(s), fewer than {MIN_CYCLES}")
            notes.append(f"{record.path.name}: {count} sample(s) near {c:g} C dropped ({why} in the bin)")
            continue
        pieces.append(Piece(record, mask, float(c), float(np.mean(T[mask]))))
    if not pieces:
        raise ConditionError(f"{record.path}: no temperature bin holds {min_samples} samples and {MIN_CYCLES} whole "
                             f"cycles or more (bins of --temperature-bin-k {width:g})")
    if len(pieces) > 1:
        notes.append(
            f"{record.path.name}: the oil temperature drifts over {T.min():.4g} to {T.max():.4g} C; the run is cut into "
            f"{len(pieces)} temperature bins ({', '.join(f'{p.nominal:g} C' for p in pieces)})"
        )
    return pieces, notes


@dataclass(frozen=True)
class UnstatedBins:
    """The bins of the runs that state no temperature: the other runs' set points, and bins drawn from their data."""

    set_points: np.ndarray  # the stated temperatures of the other runs
    width: float
    starts: np.ndarray  # each data bin's coldest temperature, ascending
    names: np.ndarray  # each data bin's mean temperature, to 0.1 C

    @classmethod
    def of(cls, temperatures, width: float, set_points=()) -> "UnstatedBins":
        set_points = np.unique(np.asarray(list(set_points), dtype=float))
        values = np.sort(np.concatenate([np.asarray(t, dtype=float) for t in temperatures])) if temperatures else np.array([])
        values = values[_nearest(values, set_points, width) < 0]
        starts, names, k = [], [], 0
        while k < values.size:
            j = int(np.searchsorted(values, values[k] + width, side="right"))
            starts.append(values[k])
            names.append(round(float(np.mean(values[k:j])), 1))
            k = j
        return cls(set_points, width, np.asarray(starts), np.asarray(names))

    def nominal(self, T) -> np.ndarray:
        """Each temperature's bin name."""
        T = np.asarray(T, dtype=float)
        near = _nearest(T, self.set_points, self.width)
        out = np.where(near >= 0, self.set_points[np.maximum(near, 0)] if self.set_points.size else 0.0, np.nan)
        if self.starts.size:
            k = np.clip(np.searchsorted(self.starts, T, side="right") - 1, 0, self.starts.size - 1)
            out = np.where(near >= 0, out, self.names[k])
        return out


def _nearest(T, set_points, width) -> np.ndarray:
    """Index of the set point within ``width / 2`` of each temperature, or -1."""
    if not set_points.size:
        return np.full(np.shape(T), -1)
    k = np.argmin(np.abs(np.asarray(T)[:, None] - set_points[None, :]), axis=1)
    return np.where(np.abs(T - set_points[k]) <= width / 2, k, -1)


def pieces_of(records, *, width: float, min_samples: int) -> tuple[list[Piece], list[str]]:
    """Every record's temperature pieces, and the notes on what was cut or dropped."""
    records = list(records)
    unstated = [r.data["temperature"] for r in records
                if r.conditions.get("temperature_C") is None and "temperature" in r.data]
    set_points = [r.conditions["temperature_C"] for r in records if r.conditions.get("temperature_C") is not None]
    bins = UnstatedBins.of(unstated, width, set_points) if unstated else None
    pieces, notes = [], []
    for r in records:
        p, n = temperature_pieces(r, width=width, min_samples=min_samples, unstated_bins=bins)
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
