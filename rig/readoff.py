"""Reading a dynamometer card the way a bench engineer does (Table 9 of [1]).

Table 9's "damping force" is read at mid-stroke: half the difference between the force
in compression and in rebound as the wheel passes the static position, where the stroke
velocity peaks and the spring force is the same both ways. Section 4.2 takes "the expected
value over repeated cycles"; we average over the cycles after the first (the fade-in).

Each pass through the centre is fitted, over the samples within ``band`` of the amplitude
around it, with a quadratic in stroke; its value at the centre is the pass's force. This
averages the sensor noise over the pass and is exact for the smooth card of the twin to
well below the sensor's resolution. Only stroke, force and time are used, so any CSV with
those columns can be read.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd

from isu_bench.rig import paper
from isu_bench.rig.errors import DataError, RunFileError
from isu_bench.rig.campaign import run_paths
from isu_bench.rig.programs import registry as programs
from isu_bench.rig.runfiles.reader import read_run


@dataclass(frozen=True)
class CardReading:
    """Mid-stroke read-off of one run.

    Attributes
    ----------
    damping_force : float
        Half the compression-rebound difference at mid-stroke, averaged [same unit as force].
    compression, rebound : numpy.ndarray
        Force at each compression and rebound pass used.
    per_cycle : numpy.ndarray
        Half difference per cycle used.
    cycles_used : int
    """

    damping_force: float
    compression: np.ndarray
    rebound: np.ndarray
    per_cycle: np.ndarray
    cycles_used: int

    @property
    def spread(self) -> float:
        """Standard deviation of the per-cycle values (0 with one cycle)."""
        return float(np.std(self.per_cycle, ddof=1)) if self.per_cycle.size > 1 else 0.0


def mid_stroke_force(time, stroke, force, *, frequency, skip_cycles=1, centre=0.0, band=0.05) -> CardReading:
    """Table 9's damping force from one run's samples.

    Parameters
    ----------
    time : array_like
        Sample times [s].
    stroke : array_like
        Wheel travel, compression positive [any length unit].
    force : array_like
        Wheel force, compression positive [any force unit; the result has the same].
    frequency : float
        Excitation frequency [Hz]; cycle k spans [k/f, (k+1)/f).
    skip_cycles : int, keyword-only
        Cycles skipped at the start (1: the fade-in).
    centre : float, keyword-only
        Stroke at mid-stroke (0: the static position).
    band : float, keyword-only
        Half-width of the fitted window around the centre, as a fraction of the amplitude.

    Raises
    ------
    DataError
        When no full cycle after the skipped ones passes the centre in both directions.
    """
    t = np.asarray(time, dtype=float)
    x = np.asarray(stroke, dtype=float) - centre
    F = np.asarray(force, dtype=float)
    period = 1.0 / frequency
    after = t >= skip_cycles * period
    if not after.any():
        raise DataError(f"no samples after the first {skip_cycles} cycle(s) at {frequency:g} Hz")
    amplitude = 0.5 * (np.max(x[after]) - np.min(x[after]))
    if amplitude <= 0:
        raise DataError("the stroke does not move after the first cycle: no card to read")
    # contiguous runs of samples near the centre are the passes through it
    idx = np.flatnonzero(np.abs(x) <= band * amplitude)
    passes = []  # (direction, force at the centre)
    if idx.size:
        breaks = np.flatnonzero(np.diff(idx) > 1)
        for a, b in zip(np.r_[idx[0], idx[breaks + 1]], np.r_[idx[breaks], idx[-1]]):
            xs = x[a : b + 1]
            direction = np.sign(xs[-1] - xs[0])
            # a pass counts once it lies after the skipped cycles (a compression pass may
            # start a hair before the cycle boundary it straddles)
            if b - a < 3 or direction == 0 or t[(a + b) // 2] < (skip_cycles - 0.25) * period:
                continue
            passes.append((direction, np.polynomial.polynomial.polyfit(xs, F[a : b + 1], 2)[0]))
    # each rebound pass pairs with the compression pass just before it
    comp, reb, per_cycle = [], [], []
    for (d0, f0), (d1, f1) in zip(passes, passes[1:]):
        if d0 > 0 and d1 < 0:
            comp.append(f0)
            reb.append(f1)
            per_cycle.append(0.5 * (f0 - f1))
    if not per_cycle:
        raise DataError(
            f"no full cycle after the first {skip_cycles}: the run must pass mid-stroke in compression and then rebound"
        )
    per_cycle = np.asarray(per_cycle)
    return CardReading(
        damping_force=float(np.mean(per_cycle)),
        compression=np.asarray(comp),
        rebound=np.asarray(reb),
        per_cycle=per_cycle,
        cycles_used=int(per_cycle.size),
    )


def readoff_table(paths):
    """Mid-stroke damping force of every run in ``paths`` whose program is read off so, with Table 9 beside it.

    ``isu rig readoff``. Returns a DataFrame with one row per run of such a program (its entry's
    ``readoff``: the damping test): temperature, current, the read-off force and its spread over
    the cycles, the printed force and the deviation from it.
    """
    rows = []
    for path in run_paths(paths):
        run = read_run(path)
        if not programs.get(run.program).readoff:
            continue
        freq, T, i = (_sidecar_number(run, key) for key in ("frequency_Hz", "temperature_C", "current_A"))
        d = run.data
        try:
            reading = mid_stroke_force(d["time_s"], d["stroke_mm"], d["force_kN"], frequency=freq)
        except DataError as exc:
            raise DataError(f"{path}: {exc}") from None
        printed = paper.table9_force(T, i)
        rows.append({
            "temperature_C": T, "current_A": i, "force_kN": round(reading.damping_force, 4),
            "cycle_sd_kN": round(reading.spread, 4), "cycles": reading.cycles_used, "paper_force_kN": printed,
            "deviation_pct": round((reading.damping_force / printed - 1) * 100, 3) if np.isfinite(printed) else float("nan"),
            "complete": run.complete, "run": path.name,
        })
    if not rows:
        raise DataError("no damping runs among the files given")
    return pd.DataFrame(rows).sort_values(["temperature_C", "current_A"]).reset_index(drop=True)


def _sidecar_number(run, key) -> float:
    """A positive (frequency) or finite number from a run's sidecar, or a one-line error naming it."""
    value = run.meta.get(key)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or (
        key == "frequency_Hz" and value <= 0
    ):
        raise RunFileError(
            f"{run.path.with_suffix('.json')}: [{key}] is {value!r}; the read-off needs it as a "
            f"{'positive' if key == 'frequency_Hz' else 'finite'} number (the run's sidecar)"
        )
    return float(value)
