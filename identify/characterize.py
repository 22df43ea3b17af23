"""The dyno sheet without a model: peak forces, the binned force-velocity curve, the energy per cycle.

Computed from conditioned damping runs (:mod:`isu_bench.identify.io.conditioning`: the steady cycles, in
the tool's convention, compression positive) with no model at all, the characterisation every
damper engineer expects (``isu identify characterize``, and in fit.json and the report):

- **peak_force**: per file and direction, the peak velocity of the steady cycles and the force
  at it (:func:`cycle_peaks`): where the stroke passes its centre upwards (downwards), a
  parabola through the speed over :data:`PEAK_SPAN` of the period around the crossing puts the
  peak at its vertex (noise averaged over the span does
  not lift it, as it lifts the largest sample), and a parabola through the same samples' force
  gives the force at that instant; averaged over the half-cycles, with their spread. At peak
  velocity the stroke passes its centre, so a linear stiffness adds nothing there; the gas force
  is in it, as a dyno's load cell reads it;
- **force_velocity**: per setting, temperature bin (:mod:`isu_bench.identify.io.binning`, 5 K, the fit's
  bins; a heated file's cycles go to their own bins) and direction, the force at set speeds,
  interpolated on every pass through them and the two halves of the stroke averaged alike
  (:func:`force_velocity`; several speeds make one curve; a warm file and a cold one make two,
  not one blend);
- **peak_force_temperature**: for a file whose temperature sweeps, every half-cycle's peak force
  against its cycle's temperature and the slope through them (:func:`peak_force_temperature`);
- the **temperature** of a file is its cycles' median measured temperature, or the stated one
  (sidecar or ``--temperature-c``) when it has no temperature column;
- **loop_energy**: per cycle and file, the energy dissipated, the loop area of force against
  stroke, and the mean power; the cycle's start and end in the file's time.

:func:`characterize_runs` is the whole of ``isu identify characterize``: the files read and
conditioned as the fit reads them, the three tables made (it writes nothing).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from isu_bench.identify.choices import TEMPERATURE_BIN_K
from isu_bench.identify.errors import IdentifiabilityError
from isu_bench.identify.io import quality
from isu_bench.identify.io.binning import pieces_of
from isu_bench.identify.io.conditioning import (ConditioningSettings, base_path, condition_records, crossings,
                                                cycle_energy)
from isu_bench.identify.io.records import load_records, setting_label
from isu_bench.identify.models.generic import SMOOTHING_SPEED
from isu_bench.identify.tables.dyno import dyno_tables
from isu_bench.identify.tables.writer import Tables
from isu_bench.rig.programs import registry as programs

PEAK_SPAN = 0.2  # of the period: the samples around a half-cycle's middle its peak is read from
TOP_BAND = 0.05  # of the top speed: a stroke that is not a sinusoid has its peak read from the samples this near it
VELOCITY_BINS = 24  # per direction, setting and temperature bin
DIRECTIONS = ("compression", "rebound")
SWEEP_K = 2.0  # a file whose cycles' temperatures span this much or more sweeps: its peak forces per temperature
LAG_SHARE = 0.2  # of a row's speed: a loop lag shifting the damper's speed further leaves the row out
FORCE_VELOCITY_COLUMNS = ["setting", "temperature_C", "direction", "velocity_m_s", "force_n", "force_std_n",
                          "force_stderr_n", "loop_n", "samples", "cycles"]
PEAK_TEMPERATURE_COLUMNS = ["file", "setting", "direction", "cycle", "temperature_C", "peak_velocity_m_s", "peak_force_n",
                            "slope_n_per_k", "slope_stderr_n_per_k"]


def _setting(record) -> str:
    return setting_label(record) or ""


def _temperature(record) -> float:
    T = record.data.get("temperature")
    if T is not None:
        return float(np.median(T))
    stated = record.conditions.get("temperature_C")
    return float(stated) if stated is not None else np.nan


def cycle_peaks(t, x, v, F, cycles) -> dict:
    """Per direction, each steady half-cycle's peak speed and the force at it: ``{direction: (speeds, forces, times)}``.

    ``F`` is one force series, or several stacked (series x samples), read at the same
    instants: then each entry of ``forces`` holds one value per series, and only the crossings
    where every series is known count, so that the series compare over the same half-cycles.
    ``times`` are the instants of the peaks.

    A sinusoid's speed peaks where the stroke passes its centre, upwards in compression,
    downwards in rebound: those crossings are found on the stroke
    (:func:`isu_bench.identify.io.conditioning.crossings`, with its hysteresis), which noise moves far
    less than it moves the speed's zero crossings. Around each crossing inside the steady window,
    a parabola in time through the speed over :data:`PEAK_SPAN` of the period puts the peak at its
    vertex (noise averaged over the span, not picked by a band of the largest samples), and a
    parabola through the force over the same samples gives the force at that instant. A stroke
    that is not a sinusoid (further from it than :data:`~isu_bench.identify.io.quality.SINE_TOLERANCE`:
    flat tops, a square-ish stroke) has its peak speed elsewhere and narrower: there the
    parabolas go through the samples within :data:`TOP_BAND` of the half-cycle's top speed. A
    crossing too near the window's edge for the span, or whose force is not known (NaN) there, is
    left out.
    """
    per = {d: ([], [], []) for d in DIRECTIONS}
    a, b = int(cycles[0]), int(cycles[-1])
    t, x = np.asarray(t, float)[a:b], np.asarray(x, float)[a:b]
    several = np.ndim(F) == 2
    v, F = np.asarray(v, float)[a:b], np.atleast_2d(np.asarray(F, float))[:, a:b]
    if t.size < 8 or len(cycles) < 2:
        return per
    period = (t[-1] - t[0]) / (len(cycles) - 1)
    sinusoid = quality.sinusoid_residual(t, x, 1.0 / period) <= quality.SINE_TOLERANCE
    half = 0.5 * PEAK_SPAN * period if sinusoid else 0.25 * period
    for direction, sign in (("compression", 1.0), ("rebound", -1.0)):
        tcs = np.asarray(crossings(t, sign * x), dtype=float)
        tcs = tcs[(tcs - half >= t[0]) & (tcs + half <= t[-1])]
        if sinusoid:  # every sample within half of the crossing: index ranges
            lo, hi = np.searchsorted(t, tcs - half, side="left"), np.searchsorted(t, tcs + half, side="right")
            starts = np.cumsum(hi - lo) - (hi - lo)
            index = np.repeat(lo - starts, hi - lo) + np.arange(int(np.sum(hi - lo)))
            which = np.repeat(np.arange(tcs.size), hi - lo)
        else:
            chosen = [_top_of(near, sign * v[near]) for near in (np.flatnonzero(np.abs(t - tc) <= half) for tc in tcs)]
            index = np.concatenate(chosen + [np.zeros(0, dtype=np.int64)]).astype(np.int64)
            which = np.repeat(np.arange(tcs.size), [c.size for c in chosen])
        count = np.bincount(which, minlength=tcs.size)
        known = np.bincount(which, weights=np.all(np.isfinite(F[:, index]), axis=0), minlength=tcs.size)
        use = (count >= (5 if sinusoid else 3)) & (known == count)
        keep = use[which]
        index, which = index[keep], np.flatnonzero(use).searchsorted(which[keep])
        tcs = tcs[use]
        if not tcs.size:
            continue
        tt = t[index] - tcs[which]
        speeds, vertex = _parabola_tops(tt, which, sign * v[index], tcs.size, half)
        forces = np.column_stack([_parabola_at(tt, which, f[index], tcs.size, half, vertex) for f in F])
        per[direction][0].extend(speeds.tolist())
        per[direction][1].extend(tuple(map(float, row)) if several else float(row[0]) for row in forces)
        per[direction][2].extend((tcs + vertex).tolist())
    return per


def _parabola_fits(tt, which, y, n: int, scale: float) -> np.ndarray:
    """Per group ``which`` the least-squares parabola of y in ``tt / scale``: coefficients (n x 3), highest first."""
    u = tt / scale  # on [-1, 1]: the normal equations well conditioned
    power = [np.bincount(which, weights=u ** k, minlength=n) for k in range(5)]
    A = np.stack([np.stack([power[4], power[3], power[2]], -1), np.stack([power[3], power[2], power[1]], -1),
                  np.stack([power[2], power[1], power[0]], -1)], -2)
    rhs = np.stack([np.bincount(which, weights=u ** k * y, minlength=n) for k in (2, 1, 0)], -1)
    return np.linalg.solve(A, rhs[..., None])[..., 0]


def _parabola_tops(tt, which, y, n: int, scale: float):
    """Each group's parabola's vertex (its value and where, in ``tt``), within the group's span; where the parabola
    opens upwards, its largest sample."""
    c = _parabola_fits(tt, which, y, n, scale)
    u = tt / scale
    first = np.minimum.reduceat(u, np.r_[0, np.flatnonzero(np.diff(which)) + 1])
    last = np.maximum.reduceat(u, np.r_[0, np.flatnonzero(np.diff(which)) + 1])
    with np.errstate(divide="ignore", invalid="ignore"):
        top = np.clip(-c[:, 1] / (2 * c[:, 0]), first, last)
    for k in np.flatnonzero(~(c[:, 0] < 0)):  # not a peak: the largest sample
        members = np.flatnonzero(which == k)
        top[k] = u[members[np.argmax(y[members])]]
    return c[:, 0] * top ** 2 + c[:, 1] * top + c[:, 2], top * scale


def _parabola_at(tt, which, y, n: int, scale: float, at) -> np.ndarray:
    """Each group's least-squares parabola of y evaluated at ``at`` (in ``tt``'s unit)."""
    c = _parabola_fits(tt, which, y, n, scale)
    u = at / scale
    return c[:, 0] * u ** 2 + c[:, 1] * u + c[:, 2]


def _top_of(near, speed):
    """The samples around the largest speed that lie within :data:`TOP_BAND` of it, contiguous."""
    k = int(np.argmax(speed))
    above = speed >= (1.0 - TOP_BAND) * speed[k]
    lo = k - int(np.argmin(above[k::-1])) + 1 if not above[: k + 1].all() else 0
    hi = k + int(np.argmin(above[k:])) if not above[k:].all() else speed.size
    return near[lo:hi]


def peak_forces(records) -> pd.DataFrame:
    """One row per file and direction (see the module notes)."""
    rows = []
    for rec in records:
        per = cycle_peaks(rec.data["time"], rec.data["stroke"], rec.speed.values, rec.data["force"], rec.cycles)
        for direction in DIRECTIONS:
            speeds, forces, _ = per[direction]
            if not speeds:
                continue
            rows.append({
                "file": rec.path.name, "setting": _setting(rec),
                "temperature_C": _temperature(rec),
                "frequency_hz": float(rec.conditions["frequency_Hz"]), "direction": direction,
                "peak_velocity_m_s": float(np.mean(speeds)) * (1 if direction == "compression" else -1),
                "peak_force_n": float(np.mean(forces)),
                "peak_force_std_n": float(np.std(forces, ddof=1)) if len(forces) > 1 else 0.0,
                "cycles": len(forces),
            })
    return pd.DataFrame(rows, columns=["file", "setting", "temperature_C", "frequency_hz", "direction",
                                       "peak_velocity_m_s", "peak_force_n", "peak_force_std_n", "cycles"])


def peak_force_temperature(records) -> pd.DataFrame:
    """Per file whose temperature sweeps (its cycles span :data:`SWEEP_K` or more) and direction, each half-cycle's peak
    force against its cycle's temperature, and the straight line's slope through them [N/K] with its standard error.

    A temperature-sensitivity test heats the oil while it runs: the force at peak velocity per
    cycle against the cycle's temperature is what it measures. The slope and its standard error
    are ordinary least squares over the half-cycles of one file and direction (the same on every
    row of them).
    """
    rows = []
    for rec in records:
        T = rec.data.get("temperature")
        if T is None or len(rec.cycles) < 4:
            continue
        starts = np.asarray(rec.cycles[:-1])
        if float(np.ptp(T[starts])) < SWEEP_K:
            continue
        t = rec.data["time"]
        per = cycle_peaks(t, rec.data["stroke"], rec.speed.values, rec.data["force"], rec.cycles)
        for direction in DIRECTIONS:
            speeds, forces, times = (np.asarray(a, dtype=float) for a in per[direction])
            if speeds.size < 3:
                continue
            at = np.clip(np.searchsorted(t, times), 0, t.size - 1)
            temperature = T[at]
            slope, stderr = _line_slope(temperature, forces)
            sign = 1.0 if direction == "compression" else -1.0
            cycle = np.searchsorted(rec.cycles, at, side="right")
            for k in range(speeds.size):
                rows.append({"file": rec.path.name, "setting": _setting(rec), "direction": direction,
                             "cycle": int(cycle[k]), "temperature_C": float(temperature[k]),
                             "peak_velocity_m_s": sign * float(speeds[k]), "peak_force_n": float(forces[k]),
                             "slope_n_per_k": slope, "slope_stderr_n_per_k": stderr})
    return pd.DataFrame(rows, columns=PEAK_TEMPERATURE_COLUMNS)


def _line_slope(x, y) -> tuple[float, float]:
    """The least-squares slope of y against x and its standard error (NaN where x does not vary)."""
    dx = x - np.mean(x)
    sxx = float(np.sum(dx * dx))
    if sxx <= 0 or x.size < 3:
        return np.nan, np.nan
    slope = float(np.sum(dx * (y - np.mean(y))) / sxx)
    residual = y - np.mean(y) - slope * dx
    return slope, float(np.sqrt(np.sum(residual * residual) / (x.size - 2) / sxx))


def cycle_numbers(record) -> np.ndarray:
    """Each sample's steady cycle, counted from 0 (the record's ``cycles`` hold where each starts)."""
    bounds = np.asarray(record.cycles)
    return np.repeat(np.arange(bounds.size - 1), np.diff(bounds))


def force_velocity(records, *, bins: int = VELOCITY_BINS, temperature_bin: float = TEMPERATURE_BIN_K) -> pd.DataFrame:
    """The force at set velocities per setting, temperature bin and direction, both halves of the stroke alike.

    Each direction's speeds, up to the fastest its files reach, are cut into ``bins`` bins; the
    row's velocity is a bin's centre. A half-cycle reaches that speed twice: approaching the
    stroke's centre and leaving it. On each such pass (a quarter of a cycle, where the speed
    rises or falls through it) the force is interpolated at that speed, so that a bin's samples,
    whatever speeds they hold, do not move its force. The loop's stiffness (the force's part in
    phase with the stroke) and its lag (a compliance, a hysteresis: the part in phase with the
    acceleration) push the force one way approaching the centre and the other way leaving it, so
    the row's force is the mean of the two halves' means, and ``loop_n`` is half their
    difference (what the row leaves out). A speed one half does not reach, or that no steady
    cycle passes on both halves, is left out; so is a speed the lag reaches (:func:`_lag_shift`):
    there the damper itself still moves the other way, or much slower, than the stroke says, and
    no mean of the halves is its force. ``cycles`` counts the cycles that pass a speed on both
    halves; ``force_std_n`` is the spread of the passes' forces (both halves: the loop's width at
    that speed), ``force_stderr_n`` the standard error of the row's force, ``samples`` the
    samples within the bin. A heated file's temperature bins hold its cycles by their temperature
    (:mod:`isu_bench.identify.io.binning`), whole cycles each.
    """
    pieces, _ = pieces_of(records, width=temperature_bin, min_samples=1)
    groups, offset, accelerations = {}, 0, {}
    for p in pieces:
        rec = p.record
        if id(rec) not in accelerations:
            accelerations[id(rec)] = np.gradient(rec.speed.values, rec.data["time"])
        index = np.flatnonzero(p.mask)
        part = (rec.speed.values[index], rec.data["stroke"][index], rec.data["force"][index],
                accelerations[id(rec)][index], cycle_numbers(rec)[index] + offset, index)
        groups.setdefault((_setting(rec), p.nominal), []).append(part)
        offset += len(rec.cycles)
    rows = []
    for (setting, nominal), parts in sorted(groups.items(), key=lambda kv: (kv[0][0], kv[0][1] is None, kv[0][1] or 0.0)):
        v = np.concatenate([part[0] for part in parts])
        for direction, sign in (("compression", 1.0), ("rebound", -1.0)):
            top = float(np.max(sign * v)) if v.size else 0.0
            if top <= 0:
                continue
            width = top / bins
            events = pd.concat([_passes(*part, sign=sign, width=width, bins=bins, first=k * len(v))
                                for k, part in enumerate(parts)], ignore_index=True)
            if events.empty:
                continue
            # a pass whose noisy speed crosses a bin's speed more than once: the mean of its crossings
            passes = events.groupby(["segment", "bin"], sort=False).agg(
                leaving=("leaving", "first"), cycle=("cycle", "first"), force=("force", "mean"), x=("x", "mean"),
                a=("a", "mean")).reset_index()
            table = _rows(passes, sign, width, counts=np.bincount(
                np.clip((sign * v[sign * v > 0] / width).astype(int), 0, bins - 1), minlength=bins))
            shift = _lag_shift(passes, table)
            table = table[shift <= LAG_SHARE * np.abs(table["velocity_m_s"].to_numpy())]
            rows.append(table.assign(setting=setting, temperature_C=np.nan if nominal is None else float(nominal),
                                     direction=direction))
    if not rows:
        return pd.DataFrame(columns=FORCE_VELOCITY_COLUMNS)
    return pd.concat(rows, ignore_index=True)[FORCE_VELOCITY_COLUMNS]


def _rows(passes: pd.DataFrame, sign: float, width: float, *, counts) -> pd.DataFrame:
    """One row per bin both halves reach with a whole cycle: the halves' means averaged, their difference, the spread."""
    bins = counts.size
    b, half = passes["bin"].to_numpy(), passes["leaving"].to_numpy().astype(np.int64)
    F = passes["force"].to_numpy()
    key = 2 * b + half
    n = np.bincount(key, minlength=2 * bins).reshape(bins, 2)
    total = np.bincount(key, weights=F, minlength=2 * bins).reshape(bins, 2)
    squares = np.bincount(key, weights=F * F, minlength=2 * bins).reshape(bins, 2)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = total / n
        var = np.maximum(squares / n - mean * mean, 0.0)  # of the passes, not of a sample drawn from them
        spread = np.sqrt(np.maximum(squares.sum(1) / n.sum(1) - (total.sum(1) / n.sum(1)) ** 2, 0.0))
        stderr = 0.5 * np.sqrt(var[:, 0] / n[:, 0] + var[:, 1] / n[:, 1])
    # the cycles that pass a bin on both halves
    cycle = passes["cycle"].to_numpy().astype(np.int64)
    cells = np.unique((b * (int(cycle.max()) + 1) + cycle) * 2 + half)  # each (bin, cycle, half) once
    pairs, per_pair = np.unique(cells // 2, return_counts=True)
    both = np.bincount(pairs[per_pair == 2] // (int(cycle.max()) + 1), minlength=bins)
    shown = np.flatnonzero((n[:, 0] > 0) & (n[:, 1] > 0) & (both >= 1))
    return pd.DataFrame({
        "bin": shown, "velocity_m_s": sign * (shown + 0.5) * width,
        "force_n": 0.5 * (mean[shown, 1] + mean[shown, 0]), "force_std_n": spread[shown],
        "force_stderr_n": stderr[shown], "loop_n": 0.5 * sign * (mean[shown, 1] - mean[shown, 0]),
        "samples": counts[shown], "cycles": both[shown],
    })


def _lag_shift(passes: pd.DataFrame, rows: pd.DataFrame) -> np.ndarray:
    """How far the loop's lag shifts the damper's own speed from the stroke's at each row [m/s].

    A compliance in series (oil, gas, the load path) makes the damper see ``v - (dF/dv) a / k_s``
    at the stroke's speed v and acceleration a: the force lags by ``tau = (dF/dv) / k_s``. The
    passes' forces about their row's mean are regressed on the stroke and its cube (the loop's
    spring, progressive as a gas spring is) and on ``-(dF/dv)^2 a`` (the lag's ``1 / k_s``),
    dF/dv the rows' own slope, which is what tells them apart at one frequency (a = -w^2 x
    there). The shift is ``tau |a|``; where it is near the row's speed, the mean of the two
    halves is no longer the damper's force at it.
    """
    if len(rows) < 3:
        return np.zeros(len(rows))
    v, F = rows["velocity_m_s"].to_numpy(), rows["force_n"].to_numpy()
    slope = np.abs(np.gradient(F, v))
    where = np.full(int(passes["bin"].max()) + 1, -1)
    where[rows["bin"].to_numpy()] = np.arange(len(rows))
    row = where[passes["bin"].to_numpy()]
    used = row >= 0
    row = row[used]
    n = np.maximum(np.bincount(row, minlength=len(rows)), 1)

    def demeaned(q):
        return q - (np.bincount(row, weights=q, minlength=len(rows)) / n)[row]

    force, x, a = (passes[c].to_numpy()[used] for c in ("force", "x", "a"))
    scale = float(np.max(np.abs(x))) or 1.0
    basis = np.column_stack([demeaned(x), demeaned((x / scale) ** 3), -(slope[row] ** 2) * demeaned(a)])
    if np.linalg.matrix_rank(basis) < 3:
        return np.zeros(len(rows))
    (*_, inverse_ks), *_ = np.linalg.lstsq(basis, demeaned(force), rcond=None)
    mean_a = np.bincount(row, weights=np.abs(a), minlength=len(rows)) / n
    return max(float(inverse_ks), 0.0) * slope * mean_a


def _passes(v, x, F, a, cycle, index, *, sign: float, width: float, bins: int, first: int) -> pd.DataFrame:
    """Where a direction's quarter-cycles cross the bins' speeds ``(k + 1/2) width``: the force, stroke and
    acceleration there (linear between the two samples around each crossing).

    A quarter-cycle (``segment``, numbered from ``first``) is a run of samples moving in the
    direction with the stroke on one side of its centre (``leaving`` it or approaching it); where
    the samples skip (a piece's cycles that are not neighbours) a run ends too.
    """
    u = sign * v
    leaving = x * v > 0
    key = np.where(u > 0, 1 + leaving, 0)
    segment = first + np.cumsum(np.r_[0, (np.diff(key) != 0) | (np.diff(index) != 1)])
    level = np.floor(u / width - 0.5)  # the bin speed at or below each sample's, by number
    i = np.flatnonzero((segment[1:] == segment[:-1]) & (key[:-1] > 0) & (level[1:] != level[:-1]))
    lo = np.minimum(level[i], level[i + 1]) + 1
    count = (np.abs(level[i + 1] - level[i])).astype(np.int64)
    pair = np.repeat(i, count)
    k = (np.repeat(lo, count) + np.arange(int(count.sum())) - np.repeat(np.cumsum(count) - count, count)).astype(np.int64)
    keep = (k >= 0) & (k < bins)
    pair, k = pair[keep], k[keep]
    w = ((k + 0.5) * width - u[pair]) / (u[pair + 1] - u[pair])

    def at(q):
        return q[pair] + w * (q[pair + 1] - q[pair])

    return pd.DataFrame({"segment": segment[pair], "bin": k, "leaving": leaving[pair], "cycle": cycle[pair],
                         "force": at(F), "x": at(x), "a": at(a)})


def loop_energy(records) -> pd.DataFrame:
    """The energy dissipated per cycle and file [J], and the cycle's mean power [W]."""
    rows = []
    for rec in records:
        t = rec.data["time"]
        energy = cycle_energy(rec.data["stroke"], rec.data["force"], rec.cycles)
        T = rec.data.get("temperature")
        for k, (a, b) in enumerate(zip(rec.cycles[:-1], rec.cycles[1:]), start=1):
            end = t[b] if b < t.size else t[-1] + (t[-1] - t[-2])
            duration = float(end - t[a])
            rows.append({"file": rec.path.name, "setting": _setting(rec), "cycle": k,
                         "start_s": float(t[a]), "end_s": float(end),
                         "temperature_C": float(T[a]) if T is not None else np.nan,
                         "energy_j": float(energy[k - 1]), "power_w": float(energy[k - 1] / duration)})
    frame = pd.DataFrame(rows, columns=["file", "setting", "cycle", "start_s", "end_s", "temperature_C", "energy_j",
                                        "power_w"])
    return frame


def damper_records(records) -> list:
    """The records whose program measures the damper (a damping test's runs): what a dyno sheet is made of."""
    return [r for r in records if programs.get(r.program).measures == "damper"]


def characterisation(records, *, temperature_bin: float = TEMPERATURE_BIN_K) -> dict:
    """The three tables of the conditioned damper runs among ``records`` as DataFrames."""
    damping = [r for r in damper_records(records) if r.cycles is not None]
    out = {"peak_force": peak_forces(damping), "force_velocity": force_velocity(damping, temperature_bin=temperature_bin),
           "loop_energy": loop_energy(damping)}
    swept = peak_force_temperature(damping)
    if len(swept):
        out["peak_force_temperature"] = swept
    return out


def to_json(tables: dict) -> dict:
    """The tables as fit.json stores them: column lists of plain numbers (None for NaN)."""
    out = {}
    for name, frame in tables.items():
        cols = {}
        for c in frame.columns:
            values = frame[c].tolist()
            cols[c] = [None if isinstance(x, float) and not np.isfinite(x) else x for x in values]
        out[name] = cols
    return out


@dataclass(frozen=True)
class Characterised:
    """What :func:`characterize_runs` made: the dyno sheet's tables and what conditioning did to each file."""

    tables: Tables  # peak_force, force_velocity, loop_energy (frames and Markdown)
    conditioning: dict  # {settings, runs}: conditioning.json's content
    runs: int  # conditioned runs (parts of files count apart)

    @property
    def warnings(self) -> list[str]:
        return [w for r in self.conditioning["runs"] for w in r["warnings"]]


def characterize_runs(paths=None, *, unit=None, mapping=None, flags=None, conditioning=None,
                      temperature_bin: float = TEMPERATURE_BIN_K, plan=None) -> Characterised:
    """The dyno sheet of the damper runs in ``paths`` (``isu identify characterize``), read and conditioned as the fit does.

    Parameters are :func:`isu_bench.identify.fit.fit_runs`'s: the unit (None for a damper that is not
    an ISU), the column mapping, the conditions the files do not state, the conditioning settings,
    or the reading ``plan`` (a manifest's or the files' names': :mod:`isu_bench.identify.io.manifest`),
    whose flips join the conditioning's. Nothing is written: the caller writes :attr:`Characterised.tables` and ``conditioning``.
    """
    conditioning = conditioning or ConditioningSettings()
    if plan is not None and plan.flips:
        conditioning = dataclasses.replace(conditioning, flips=(*conditioning.flips, *plan.flips))
    records = damper_records(load_records(paths, unit=unit, mapping=mapping, flags=flags, plan=plan))
    if not records:
        raise IdentifiabilityError("nothing to characterise: no damping runs among the inputs")
    smoothing = unit.friction.smoothing_speed if unit is not None else SMOOTHING_SPEED
    conditioned, reports = condition_records(records, conditioning, smoothing_speed=smoothing,
                                             travel=None if unit is None else unit.travel_range)
    read = {str(r.path): r.notes for r in records}  # what reading did (a clock in days converted), with each part
    for report in reports:
        report["notes"][:0] = read.get(str(base_path(Path(report["path"]))), ())
    tables = Tables()
    dyno_tables({"characterisation": to_json(characterisation(conditioned, temperature_bin=temperature_bin))}, tables)
    reading = {} if plan is None else {"reading": plan.to_dict()}
    return Characterised(tables=tables, conditioning={"settings": conditioning.to_dict(), **reading, "runs": reports},
                         runs=len(conditioned))
