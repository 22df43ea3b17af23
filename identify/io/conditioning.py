"""Conditioning: the one stage between reading a run and any model or table, recorded in fit.json.

A bench's own file is not a twin's: it may be recorded extension positive, from an absolute
potentiometer, with a motor ramp-up and coast-down around the steady cycles, jittered or
millisecond date-time stamps, a noisy infrared thermometer. :func:`condition` turns a checked
:class:`~identify.io.records.Record` of a damping or stiffness run into the record every model
and table reads, and says what it did, with the numbers (:attr:`Conditioned.report`, fit.json's
``conditioning``):

1. **Time.** Stamps must increase (checked on reading). Stamps that lie on a uniform grid to
   within their resolution (a 300 Hz logger's millisecond stamps step 3 and 4 ms) are that grid;
   a gap longer than :data:`GAP_PERIODS` sample periods, or stamps off any uniform grid by more
   than half a period, are an error naming the line, unless ``allow_gaps`` splits the file there
   into parts that are conditioned apart.
2. **Signs.** The tool's convention is compression positive for stroke and force. A flip
   (``--flip stroke``, ``--flip force``, for every file or ``=PATH`` for the files under a path)
   reverses a quantity recorded the other way. Then the check: a damper dissipates, so the loop
   area of force against stroke over the steady cycles, the energy dissipated per cycle, must be
   positive. When it is negative the run is refused, naming the flag that makes it dissipate
   (the force's, when the force at rest is negative: a gas force pushes the rod out, so it is
   compression positive).
3. **Steady window.** Cycles run from one upward crossing of the stroke's centre to the next
   (with a hysteresis of :data:`HYSTERESIS` of the half range, so that noise adds none). Each
   cycle's amplitude and period are compared with the run's median; the ramp-up and coast-down
   cycles, off by more than :data:`AMPLITUDE_TOLERANCE` or :data:`PERIOD_TOLERANCE`, are
   dropped, and the longest stretch of steady cycles is kept, whole cycles only. ``window``
   (``--window-s START:END``, seconds from the file's first sample) overrides the detection;
   the whole cycles inside it are kept. Fewer than two steady cycles is an error naming the file.
4. **Stroke zero.** ``mean`` (default): the mean of the steady window, i.e. the excitation's
   centre, so an absolute potentiometer needs no centring; ``first``: the first sample's stroke;
   ``none``: as recorded.
5. **Frequency and amplitude** per file, from the steady cycles (the mean period, the mean half
   range). A sidecar or flag that states them and disagrees by more than 2 % is refused, naming
   both values.
6. **Velocity**: the velocity column when there is one (smoothed when noisy), else the stroke
   differentiated by a Savitzky-Golay filter (:mod:`identify.io.signals`), on the whole file so
   that the window's edges have the filter's full support.
7. **Temperature**: one representative temperature per steady cycle, the median of its samples
   (an infrared sensor's spikes do not move a median), so a file held at 27 C is one bin and a
   heated file is cut into bins by cycles, not by noisy samples.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from identify.choices import STROKE_ZERO
from identify.errors import ConditionError, InputError
from identify.io.records import Record
from identify.io.signals import SpeedEstimate, estimate_speed

GAP_PERIODS = 3.0  # a step between stamps longer than this many sample periods is a gap
GRID_TOLERANCE = 0.5  # of a sample period: stamps off a uniform grid by more are not uniformly sampled
HYSTERESIS = 0.3  # of the stroke's half range, around its centre, for counting crossings
AMPLITUDE_TOLERANCE = 0.015  # a steady cycle's amplitude within 1.5 % of the run's median
PERIOD_TOLERANCE = 0.01  # and its period within 1 %
STATED_TOLERANCE = 0.02  # a stated frequency or amplitude within 2 % of the estimate
MIN_CYCLES = 2
FLIPPABLE = ("stroke", "force")


@dataclass(frozen=True)
class Flip:
    """Reverse the sign of ``quantity`` in the files at or under ``scope`` (every file when None)."""

    quantity: str
    scope: Path | None = None

    @classmethod
    def parse(cls, text: str) -> "Flip":
        """``stroke``, ``force``, ``stroke=PATH`` or ``force=PATH`` (a file or folder among the inputs)."""
        quantity, sep, scope = str(text).partition("=")
        quantity = quantity.strip()
        if quantity not in FLIPPABLE:
            raise InputError(f"--flip {text!r}: flip one of {', '.join(FLIPPABLE)} (optionally =PATH for the files "
                             f"at or under PATH), e.g. --flip force or --flip stroke=bench_b/")
        if sep and not scope.strip():
            raise InputError(f"--flip {text!r}: nothing after '=' (give the file or folder whose {quantity} to flip)")
        return cls(quantity, Path(scope.strip()) if sep else None)

    def applies(self, path: Path) -> bool:
        if self.scope is None:
            return True
        path, scope = Path(path).resolve(), self.scope.resolve()
        return path == scope or scope in path.parents

    @property
    def text(self) -> str:
        return self.quantity if self.scope is None else f"{self.quantity}={self.scope}"


@dataclass(frozen=True)
class ConditioningSettings:
    """How runs are conditioned (see the module notes); the defaults are what a bench's file needs."""

    flips: tuple = ()
    stroke_zero: str = "mean"
    window: tuple | None = None  # (start_s, end_s) from each file's first sample
    allow_gaps: bool = False

    def __post_init__(self):
        if self.stroke_zero not in STROKE_ZERO:
            raise ValueError(f"stroke_zero must be one of {', '.join(STROKE_ZERO)}")
        if self.window is not None and not (0 <= self.window[0] < self.window[1]):
            raise InputError(f"--window-s {self.window[0]:g}:{self.window[1]:g}: START must be at least 0 and below END")

    def to_dict(self) -> dict:
        return {"flips": [f.text for f in self.flips], "stroke_zero": self.stroke_zero,
                "window_s": None if self.window is None else list(self.window), "allow_gaps": self.allow_gaps}


def parse_window(text: str) -> tuple[float, float]:
    """``START:END`` in seconds from a file's first sample."""
    start, sep, end = str(text).partition(":")
    try:
        if not sep:
            raise ValueError
        window = (float(start), float(end))
    except ValueError:
        raise InputError(f"--window-s {text!r}: expected START:END in seconds from the file's first sample, "
                         f"e.g. 5:65") from None
    if not all(np.isfinite(window)) or not 0 <= window[0] < window[1]:
        raise InputError(f"--window-s {text!r}: START must be at least 0 and below END")
    return window


@dataclass(frozen=True, eq=False)
class Conditioned:
    """A run after conditioning.

    Attributes
    ----------
    record : Record
        The steady window only, in the tool's convention: stroke from the chosen zero, signs as
        flipped, the temperature one value per cycle (the samples' own in ``temperature_raw``),
        the velocity estimate attached, frequency and amplitude in its conditions.
    raw : Record
        As read.
    window : slice
        The samples of ``raw`` that ``record`` holds.
    cycle_starts : numpy.ndarray
        Sample index (in ``record``) where each steady cycle starts, and the end of the last.
    report : dict
        fit.json's ``conditioning`` entry for the run.
    """

    record: Record
    raw: Record
    window: slice
    cycle_starts: np.ndarray
    report: dict = field(repr=False)

    @property
    def cycles(self) -> int:
        return int(self.cycle_starts.size - 1)

    def cycle_slices(self):
        return [slice(int(a), int(b)) for a, b in zip(self.cycle_starts[:-1], self.cycle_starts[1:])]


# --- time ------------------------------------------------------------------------------------
def _uniform_time(record: Record):
    """(times on a uniform grid, sample period, what was done) or the gaps/jitter found."""
    t = record.data["time"]
    n = t.size
    if n < 3:
        raise InputError(f"{record.path}: {n} sample(s): a run needs cycles of samples")
    dt = np.diff(t)
    step = float(np.median(dt))
    gaps = np.flatnonzero(dt > GAP_PERIODS * step)
    if gaps.size:
        return None, step, None, gaps
    i = np.arange(n)
    slope, intercept = np.polyfit(i, t, 1)
    off = np.abs(t - (intercept + slope * i))
    if np.max(off) <= GRID_TOLERANCE * slope:
        resolution = _stamp_resolution(t)
        note = (f"stamps at {resolution * 1e3:.3g} ms resolution lie on a uniform {1 / slope:.6g} Hz grid; "
                f"the grid's times are used") if np.max(off) > 1e-9 * max(1.0, abs(t[-1])) else "uniform"
        return intercept + slope * i, float(slope), note, gaps
    return None, step, None, gaps


def _stamp_resolution(t) -> float:
    """The coarsest decimal step (10 ms to 1 us) every stamp is a multiple of, or the smallest step between them."""
    t = np.asarray(t, dtype=float)
    for r in (1e-2, 1e-3, 1e-4, 1e-5, 1e-6):
        if np.allclose(np.round(t / r) * r, t, atol=r * 1e-3, rtol=0):
            return r
    d = np.diff(t)
    return float(np.min(d[d > 0])) if np.any(d > 0) else 0.0


def _time_error(record: Record, t, step, gaps) -> InputError:
    header = record.columns["time_s"].header
    if gaps.size:
        k = int(gaps[0])
        return InputError(
            f"{record.path}: {record.place(k + 1)}, column {header}: a gap of {t[k + 1] - t[k]:.4g} s "
            f"({(t[k + 1] - t[k]) / step:.0f} sample periods of {step * 1e3:.4g} ms) in the time stamps; cut the file "
            f"there, or give --allow-gaps to fit the parts on either side apart"
        )
    i = np.arange(t.size)
    slope, intercept = np.polyfit(i, t, 1)
    k = int(np.argmax(np.abs(t - (intercept + slope * i))))
    return InputError(
        f"{record.path}: {record.place(k)}, column {header}: the time stamps are not uniform (this one is "
        f"{abs(t[k] - intercept - slope * k) * 1e3:.3g} ms off a uniform {1 / slope:.6g} Hz grid, more than half a "
        f"sample period); the fit needs uniformly sampled runs (give --allow-gaps to split the file at its gaps)"
    )


def split_at_gaps(record: Record) -> list[Record]:
    """The parts of a record between its gaps (``--allow-gaps``), each named ``file.csv[part k]``."""
    t = record.data["time"]
    dt = np.diff(t)
    step = float(np.median(dt))
    cuts = [0, *(np.flatnonzero(dt > GAP_PERIODS * step) + 1).tolist(), t.size]
    parts = []
    for k, (a, b) in enumerate(zip(cuts[:-1], cuts[1:]), start=1):
        data = {name: values[a:b] for name, values in record.data.items()}
        lines = None if record.lines is None else record.lines[a:b]
        parts.append(dataclasses.replace(record, data=data, lines=lines,
                                         path=record.path.with_name(f"{record.path.name}[part {k}]")))
    return parts


# --- cycles ----------------------------------------------------------------------------------
def crossings(t, x, *, hysteresis: float = HYSTERESIS) -> np.ndarray:
    """Times at which ``x`` crosses its centre upwards (interpolated), with a hysteresis band."""
    centre = float(np.median(x))
    lo, hi = np.percentile(x, [1, 99])
    h = hysteresis * 0.5 * (hi - lo)
    y = x - centre
    if h <= 0:
        return np.array([])
    state = np.where(y > h, 1, np.where(y < -h, -1, 0))
    idx = np.flatnonzero(state)
    if idx.size < 2:
        return np.array([])
    s = state[idx]
    ups = np.flatnonzero((s[:-1] < 0) & (s[1:] > 0))
    out = []
    for k in ups:
        a, b = idx[k], idx[k + 1]
        seg = y[a : b + 1]
        j = int(np.flatnonzero((seg[:-1] <= 0) & (seg[1:] > 0))[-1]) + a
        out.append(t[j] - y[j] * (t[j + 1] - t[j]) / (y[j + 1] - y[j]))
    return np.asarray(out)


def cycle_table(t, x) -> dict:
    """Every cycle between upward crossings: start and end time, period, amplitude (half range)."""
    cross = crossings(t, x)
    if cross.size >= 2:
        periods = np.diff(cross)
        median = float(np.median(periods))
        # a run that ends on a crossing (the twin's do) holds one more whole cycle
        if t[-1] - cross[-1] >= (1 - PERIOD_TOLERANCE / 2) * median and t[-1] - cross[-1] <= (1 + PERIOD_TOLERANCE) * median:
            cross = np.append(cross, t[-1])
    starts, ends = cross[:-1], cross[1:]
    amplitude = np.array([0.5 * np.ptp(x[(t >= a) & (t < b)]) if np.any((t >= a) & (t < b)) else 0.0
                          for a, b in zip(starts, ends)])
    return {"start": starts, "end": ends, "period": ends - starts, "amplitude": amplitude}


def steady_cycles(table: dict) -> tuple[int, int]:
    """First and one-past-last index of the longest stretch of steady cycles (see the module notes)."""
    n = table["period"].size
    if n == 0:
        return 0, 0
    P, A = np.median(table["period"]), np.median(table["amplitude"])
    ok = (np.abs(table["period"] / P - 1) <= PERIOD_TOLERANCE) & (np.abs(table["amplitude"] / A - 1) <= AMPLITUDE_TOLERANCE)
    best, start = (0, 0), None
    for k in range(n + 1):
        if k < n and ok[k]:
            start = k if start is None else start
        elif start is not None:
            if k - start > best[1] - best[0]:
                best = (start, k)
            start = None
    return best


# --- the stage -------------------------------------------------------------------------------
def condition(record: Record, settings: ConditioningSettings | None = None, *, smoothing_speed: float) -> list[Conditioned]:
    """Condition one run (see the module notes); a run split at its gaps gives one entry per part.

    Parameters
    ----------
    record : Record
        A damping or stiffness run, checked by :mod:`identify.io.records`.
    settings : ConditioningSettings
    smoothing_speed : float
        The friction's smoothing speed [m/s]: velocity noise far below it is left unfiltered.
    """
    settings = settings or ConditioningSettings()
    t_uniform, step, note, gaps = _uniform_time(record)
    if t_uniform is None:
        if not settings.allow_gaps or gaps.size == 0:
            raise _time_error(record, record.data["time"], step, gaps)
        return [c for part in split_at_gaps(record) for c in condition(part, dataclasses.replace(settings, allow_gaps=False),
                                                                        smoothing_speed=smoothing_speed)]
    data = dict(record.data)
    data["time"] = t_uniform
    flips = [f for f in settings.flips if f.applies(record.path)]
    flipped = sorted({f.quantity for f in flips})
    for q in flipped:
        data[q] = -data[q]
        if q == "stroke" and "velocity" in data:
            data["velocity"] = -data["velocity"]
    signed = dataclasses.replace(record, data=data)
    t, x = t_uniform, data["stroke"]
    # the steady window
    first = 0
    if settings.window is not None:
        t0 = t[0]
        inside = np.flatnonzero((t - t0 >= settings.window[0]) & (t - t0 <= settings.window[1]))
        if inside.size < 3:
            raise ConditionError(f"{record.path}: --window-s {settings.window[0]:g}:{settings.window[1]:g} holds no "
                                 f"samples (the file spans 0 to {t[-1] - t0:.4g} s)")
        first, last = int(inside[0]), int(inside[-1]) + 1
        table = cycle_table(t[first:last], x[first:last])
        k0, k1 = 0, table["period"].size
        how = "given (--window-s)"
    else:
        last = t.size
        table = cycle_table(t, x)
        k0, k1 = steady_cycles(table)
        how = "detected"
    if k1 - k0 < MIN_CYCLES:
        found = table["period"].size
        raise ConditionError(
            f"{record.path}: {k1 - k0} steady cycle(s) ({found} cycle(s) found in the stroke, column "
            f"{record.columns['stroke_mm'].header}); a fit needs at least {MIN_CYCLES} whole cycles of steady "
            f"motion (amplitude within {AMPLITUDE_TOLERANCE:.0%} and period within {PERIOD_TOLERANCE:.0%} of the "
            f"run's median); give --window-s START:END if the detection is wrong"
        )
    t_start, t_end = float(table["start"][k0]), float(table["end"][k1 - 1])
    i0 = int(np.searchsorted(t, t_start - 1e-9 * step, side="left"))
    i1 = int(np.searchsorted(t, t_end - 0.5 * step, side="right"))
    i1 = max(i1, i0 + 3)
    window = slice(i0, i1)
    bounds = np.searchsorted(t[window], np.r_[table["start"][k0:k1], t_end] - 0.5 * step, side="left")
    bounds[-1] = i1 - i0
    periods, amplitudes = table["period"][k0:k1], table["amplitude"][k0:k1]
    frequency = float(1.0 / np.mean(periods))
    amplitude_mm = float(np.mean(amplitudes) * 1e3)
    conditions, sources = dict(record.conditions), dict(record.sources)
    _check_stated(record, "frequency_Hz", frequency, "Hz", conditions, sources)
    _check_stated(record, "amplitude_mm", amplitude_mm, "mm", conditions, sources)
    # zero, speed and temperature on the signed record, then the window
    zero = {"mean": float(np.mean(x[window])), "first": float(x[0]), "none": 0.0}[settings.stroke_zero]
    data["stroke"] = x - zero
    speed = estimate_speed(dataclasses.replace(signed, data=data, conditions=conditions), smoothing_speed=smoothing_speed)
    cut = {name: np.asarray(values)[window] for name, values in data.items()}
    report_T = None
    if "temperature" in cut:
        raw_T = cut["temperature"]
        per_cycle = np.array([np.median(raw_T[a:b]) for a, b in zip(bounds[:-1], bounds[1:])])
        cut["temperature_raw"] = raw_T
        cut["temperature"] = np.repeat(per_cycle, np.diff(bounds))
        spread = raw_T - cut["temperature"]
        noise = float(1.4826 * np.median(np.abs(spread - np.median(spread))))
        report_T = {"per_cycle_C": [round(float(v), 3) for v in per_cycle], "noise_K": round(noise, 4),
                    "spikes": int(np.sum(np.abs(spread) > max(5 * noise, 1.0))),
                    "range_C": [round(float(per_cycle.min()), 3), round(float(per_cycle.max()), 3)]}
    cut_speed = speed.window(window)
    lines = None if record.lines is None else record.lines[window]
    conditioned = dataclasses.replace(signed, data=cut, conditions=conditions, sources=sources, speed=cut_speed,
                                      lines=lines, cycles=np.asarray(bounds, dtype=np.int64))
    energy = cycle_energy(cut["stroke"], cut["force"], bounds)
    static = static_force(cut["stroke"], cut_speed.values, cut["force"], bounds)
    report = {
        "file": record.path.name,
        "path": str(record.path),
        "program": record.program,
        "time": {"rate_hz": round(1.0 / step, 6), "note": note, "samples": int(record.samples)},
        "flips": flipped,
        "stroke_zero": {"mode": settings.stroke_zero, "offset_mm": round(zero * 1e3, 6)},
        "window": {"how": how, "start_s": round(t_start - t[0], 6), "end_s": round(t_end - t[0], 6),
                   "cycles": int(k1 - k0), "cycles_found": int(table["period"].size),
                   "dropped_before_s": round(t_start - t[0], 6), "dropped_after_s": round(float(t[-1] - t_end), 6),
                   "samples": int(i1 - i0)},
        "frequency_Hz": {"value": round(frequency, 8), "source": sources.get("frequency_Hz")},
        "amplitude_mm": {"value": round(amplitude_mm, 6), "source": sources.get("amplitude_mm")},
        "velocity": {"source": cut_speed.source, "noise_mm_s": round(cut_speed.noise * 1e3, 6),
                     "filter_samples": cut_speed.window_samples},
        "temperature": report_T,
        "energy_J_per_cycle": round(float(np.mean(energy)), 6),
        "static_force_N": None if static is None else round(static, 4),
    }
    _check_dissipation(record, energy, static, flips, report)
    return [Conditioned(record=conditioned, raw=record, window=window, cycle_starts=bounds, report=report)]


def _check_stated(record: Record, key: str, estimate: float, unit: str, conditions: dict, sources: dict) -> None:
    stated = conditions.get(key)
    if stated is not None:
        if not np.isfinite(stated) or stated <= 0:
            raise ConditionError(f"{record.path}: {key} = {stated!r} (from the {sources.get(key)}) must be a positive "
                                 f"number; it is {estimate:.4g} {unit} in the stroke")
        if abs(estimate / stated - 1) > STATED_TOLERANCE:
            what = "oscillates at" if key == "frequency_Hz" else "sweeps an amplitude of"
            raise ConditionError(
                f"{record.path}: conflicting conditions: the {sources.get(key)} gives {key.rsplit('_', 1)[0]} "
                f"{stated:g} {unit} but the stroke (column {record.columns['stroke_mm'].header}) {what} {estimate:.4g} "
                f"{unit} over its steady cycles (more than {STATED_TOLERANCE:.0%} apart)"
            )
        return
    conditions[key], sources[key] = estimate, "estimated"


def cycle_energy(x, F, bounds) -> np.ndarray:
    """Energy dissipated in each cycle, the loop area of force against stroke [J] (trapezoids)."""
    out = []
    for a, b in zip(bounds[:-1], bounds[1:]):
        b = min(int(b) + 1, x.size)  # close the loop on the next cycle's first sample
        out.append(float(np.sum(0.5 * (F[a + 1 : b] + F[a : b - 1]) * np.diff(x[a:b]))))
    return np.asarray(out)


def static_force(x, v, F, bounds) -> float | None:
    """The force at rest: the mean force where the stroke turns (speed through zero), both ends [N].

    At the turning points the damping force and the friction vanish; averaging the top and the
    bottom cancels a linear stiffness about the centre. What is left is the gas force and the load
    cell's zero.
    """
    turns = np.flatnonzero(np.sign(v[:-1]) != np.sign(v[1:]))
    if turns.size < 2:
        return None
    top = turns[x[turns] > 0]
    bottom = turns[x[turns] < 0]
    if not top.size or not bottom.size:
        return None
    return float(0.5 * (np.mean(F[top]) + np.mean(F[bottom])))


def _check_dissipation(record: Record, energy, static, flips, report) -> None:
    mean = float(np.mean(energy))
    if mean > 0:
        return
    scale = float(np.mean(np.abs(energy))) or 1.0
    if mean >= -1e-9 * scale:
        return
    given = ", ".join(f"--flip {f.text}" for f in flips)
    if given:
        other = next(q for q in FLIPPABLE if q not in {f.quantity for f in flips}) if len(flips) == 1 else None
        hint = (f"with {given} it still returns energy: remove that flip for this file, or flip its "
                f"{other} too (--flip {other}={record.path}, or =FOLDER for every file of its folder)"
                if other else f"with {given} it still returns energy: remove one of the flips for this file")
    else:
        likely_force = static is not None and static < 0
        first, second = ("force", "stroke") if likely_force else ("stroke", "force")
        why = (f" (the force at rest is {static:+.4g} N: a gas force pushes the rod out, so it reads positive when "
               f"compression is positive)") if likely_force else ""
        hint = (f"a damper dissipates, so the force or the stroke is recorded with the other sign: give --flip {first}"
                f"{why}, or --flip {second}; --flip QUANTITY=PATH flips only the files at or under PATH")
    raise ConditionError(
        f"{record.path}: the loop of force against stroke over the {report['window']['cycles']} steady cycles returns "
        f"{-mean:.4g} J per cycle instead of dissipating it; {hint}"
    )


def mean_cycle(record: Record, series: dict, *, points: int = 200) -> dict:
    """Each series averaged over the record's steady cycles by phase, with its spread over them.

    ``series`` maps a name to per-sample values; each cycle is resampled onto ``points``
    phases from 0 to 1 (linear interpolation), then the mean and the standard deviation over the
    cycles are taken at each phase. Returns ``{name: (mean, std)}`` and ``"cycles"``.
    """
    bounds = record.cycles
    if bounds is None or bounds.size < 2:
        raise ValueError(f"{record.path}: not conditioned: no steady cycles")
    phase = np.linspace(0.0, 1.0, points, endpoint=False)
    out = {"cycles": int(bounds.size - 1)}
    for name, values in series.items():
        values = np.asarray(values, dtype=float)
        rows = []
        for a, b in zip(bounds[:-1], bounds[1:]):
            local = (np.arange(a, b) - a) / max(b - a, 1)
            rows.append(np.interp(phase, local, values[a:b]))
        rows = np.asarray(rows)
        out[name] = (rows.mean(axis=0), rows.std(axis=0, ddof=1) if len(rows) > 1 else np.zeros(points))
    return out


def estimate_frequency(time, stroke) -> float | None:
    """The excitation frequency of a stroke signal's steady cycles [Hz], or None (fewer than two)."""
    table = cycle_table(np.asarray(time, dtype=float), np.asarray(stroke, dtype=float))
    k0, k1 = steady_cycles(table)
    if k1 - k0 < MIN_CYCLES:
        return None
    return float(1.0 / np.mean(table["period"][k0:k1]))


def condition_records(records, settings: ConditioningSettings | None = None, *, smoothing_speed: float):
    """Every damping and stiffness record conditioned (valve runs pass as they are): (conditioned, reports)."""
    settings = settings or ConditioningSettings()
    out, reports = [], []
    for r in records:
        if r.program == "valve":
            out.append(r)
            continue
        for c in condition(r, settings, smoothing_speed=smoothing_speed):
            out.append(c.record)
            reports.append(c.report)
    return out, reports


__all__ = ["Conditioned", "ConditioningSettings", "Flip", "SpeedEstimate", "condition", "condition_records",
           "crossings", "cycle_energy", "cycle_table", "estimate_frequency", "mean_cycle", "parse_window",
           "static_force", "steady_cycles"]
