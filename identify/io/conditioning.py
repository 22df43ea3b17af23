"""Conditioning: the one stage between reading a run and any model or table, recorded in fit.json.

A bench's own file is not a twin's: it may be recorded extension positive, from an absolute
potentiometer, with a motor ramp-up and coast-down around the steady cycles, jittered or
millisecond date-time stamps, a noisy infrared thermometer. :func:`condition` turns a checked
:class:`~isu_bench.identify.io.records.Record` of a damping or stiffness run into the record every model
and table reads, and says what it did, with the numbers (:attr:`Conditioned.report`, fit.json's
``conditioning``):

1. **Time.** Stamps must increase (checked on reading; a stamp may repeat the one before when
   the stamps are rounded to half the sample period or more). Stamps that lie on a uniform grid
   to within half a period or their resolution, if coarser (a 300 Hz logger's millisecond stamps
   step 3 and 4 ms), are that grid; a gap longer than :data:`GAP_PERIODS` sample periods, or
   stamps off any uniform grid by more, are an error naming the line, unless ``allow_gaps``
   splits the file there into parts that are conditioned apart (a part without steady cycles is
   left out, with a note).
2. **Signs.** The tool's convention is compression positive for stroke and force, and the
   velocity is the stroke's rate. A flip (``--flip stroke``, ``--flip force``, ``--flip
   velocity``, for every file or ``=PATH`` for the files under a path) reverses a quantity
   recorded the other way; a velocity column turns with the stroke unless flipped on its own as
   well. Then the checks: a velocity column, integrated, must follow the stroke, positively (else
   ``--flip velocity``), closely (:data:`VELOCITY_CORRELATION`, else it is not this stroke's
   velocity) and with a gain within :data:`VELOCITY_GAIN` of 1 (else it is in another unit);
   and a damper dissipates, so the loop area of force against stroke over the steady
   cycles, the energy dissipated per cycle, must be positive. When it is negative the run is
   refused, naming the flag that makes it dissipate (the force's, when the force at rest is
   negative: a gas force pushes the rod out, so it is compression positive). When it is not
   measurable (below :data:`MEASURABLE` of the loop's bounding box, or within
   :data:`SIGNIFICANCE` standard errors of zero, the error the force's sample-to-sample noise
   alone gives it) the force does not follow the motion and the run is refused. Both signs
   reversed still dissipate: the force where the stroke turns, at the end of compression and of
   rebound with the loop's stiffness taken out (:func:`turn_forces`), both more negative than
   :data:`AT_REST_SHARE` of the peak, is flagged instead (a hysteretic damper's own force at the
   turns, positive after compression and negative after rebound, is not). A force that sits at exactly
   its largest or smallest value in flat runs (:data:`CLIP_RUN` samples or more, twice) is a
   saturated load cell: flagged, since the force beyond it was not measured.
3. **Steady stretches.** Cycles run from one upward crossing of the stroke's centre (the middle
   of its 1st and 99th percentiles) to the next, or from one downward crossing to the next when
   those make more steady cycles (a short run ends its cycles where it ends), with a hysteresis of :data:`HYSTERESIS` of the
   half range so that noise adds none. A stretch of steady cycles grows while each next cycle's
   period is within :data:`PERIOD_TOLERANCE` and its top and bottom within
   :data:`AMPLITUDE_TOLERANCE` of the amplitude of the stretch's medians; the ramp-up and
   coast-down cycles make none. Every stretch of at least :data:`MIN_CYCLES` cycles is kept,
   whole cycles only: one stretch is the file, several (a program that holds several speeds)
   are parts named ``file[steady k]``, each conditioned apart. ``window`` (``--window-s
   START:END``, seconds from the file's first sample) overrides the detection; the whole cycles
   inside it are kept. No stretch is an error naming the file.
4. **Stroke zero.** ``mean`` (default): the mean of the steady window, i.e. the excitation's
   centre, so an absolute potentiometer needs no centring; ``first``: the first sample's stroke;
   ``none``: as recorded. For a unit's runs (``travel``) the zeroed stroke must lie within the
   unit's travel and :data:`TRAVEL_MARGIN`; the reading checks only the span.
5. **Frequency and amplitude** per stretch, from its cycles (the mean period, the mean half
   range). A sidecar or flag that states them and disagrees by more than 2 % is refused, naming
   both values.
6. **Velocity**: the velocity column when there is one (smoothed when noisy), else the stroke
   differentiated by a Savitzky-Golay filter (:mod:`isu_bench.identify.io.signals`), on the whole file so
   that the window's edges have the filter's full support.
7. **Temperature**: one representative temperature per steady cycle, the median of its samples
   (an infrared sensor's spikes do not move a median), so a file held at 27 C is one bin and a
   heated file is cut into bins by cycles, not by noisy samples.
8. **Quality** (:mod:`isu_bench.identify.io.quality`, each run's ``quality``): spikes in the force,
   the stroke and a velocity column replaced by their running median and counted (a note; a
   warning above :data:`~isu_bench.identify.io.quality.SPIKE_WARNING` of the samples, refused above
   :data:`~isu_bench.identify.io.quality.SPIKE_REFUSED`), before anything else reads them; a
   stated frequency or a stretch too fast for the sample rate refused as under-sampled; the
   stroke against its sinusoid (off it, the peaks are read at its top speed, the speed filter
   kept within a third of a transition, and a transition needs
   :data:`~isu_bench.identify.io.quality.MIN_TRANSITION_SAMPLES` samples); a frequency above
   :data:`FREQUENCY_LIMIT` or a speed above the reading's velocity limit refused, naming the
   time and stroke columns' units.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from isu_bench.identify.choices import STROKE_ZERO
from isu_bench.identify.errors import ConditionError, InputError, NoSteadyMotion
from isu_bench.identify.io import quality
from isu_bench.identify.io.columns import rescaled_unit
from isu_bench.identify.io.parts import GAP_PERIODS
from isu_bench.identify.io.records import TRAVEL_MARGIN, VELOCITY_LIMIT, Record
from isu_bench.identify.io.signals import estimate_speed, noise_level
from isu_bench.rig.programs import registry as programs
from isu_bench.rig.runfiles.checks import stamp_resolution

GRID_TOLERANCE = 0.5  # of a sample period (or the stamps' resolution, if coarser): stamps off a uniform grid by more are not uniform
HYSTERESIS = 0.3  # of the stroke's half range, around its centre, for counting crossings
AMPLITUDE_TOLERANCE = 0.025  # a steady cycle's top and bottom within 2.5 % of the amplitude of its stretch's
PERIOD_TOLERANCE = 0.01  # and its period within 1 %
STATED_TOLERANCE = 0.02  # a stated frequency or amplitude within 2 % of the estimate
MIN_CYCLES = 2
MEASURABLE = 1e-3  # of the loop's bounding box (force range times stroke range): less dissipated per cycle is not measured
SIGNIFICANCE = 3.0  # standard errors the force's noise gives the energy: a mean energy nearer zero is not measured
CLIP_RUN = 3  # samples in a row at exactly the column's extreme value make a flat run
CLIP_SAMPLES = 10  # and this many at it, in two runs or more, a clipped force
AT_REST_SHARE = 0.03  # of the peak force: a force where the stroke turns more negative than this is a sign to check
VELOCITY_CORRELATION = 0.95  # a velocity column's integral against the stroke: at least this correlated
VELOCITY_GAIN = 0.05  # and its gain within 5 % of 1 (the column is the stroke's rate)
FREQUENCY_LIMIT = 1e3  # Hz: no damper test strokes faster
FLIPPABLE = ("stroke", "force", "velocity")
SPIKE_CHANNELS = (("force", "force_kN"), ("stroke", "stroke_mm"), ("velocity", "velocity_mm_s"))


@dataclass(frozen=True)
class Flip:
    """Reverse the sign of ``quantity`` in the files at or under ``scope`` (every file when None)."""

    quantity: str
    scope: Path | None = None

    @classmethod
    def parse(cls, text: str) -> "Flip":
        """``stroke``, ``force`` or ``velocity``, optionally ``=PATH`` (a file or folder among the inputs)."""
        quantity, sep, scope = str(text).partition("=")
        quantity = quantity.strip()
        if quantity not in FLIPPABLE:
            raise InputError(f"--flip {text!r}: flip one of {', '.join(FLIPPABLE)} (optionally =PATH for the files "
                             f"at or under PATH), e.g. --flip force or --flip stroke=bench_b/")
        if sep and not scope.strip():
            raise InputError(f"--flip {text!r}: nothing after '=' (give the file or folder whose {quantity} to flip)")
        return cls(quantity, Path(scope.strip()) if sep else None)

    def applies(self, path: Path) -> bool:
        """Whether the flip reaches the file at ``path`` (a part of a file, ``run.csv[part 2]``, is its file's)."""
        if self.scope is None:
            return True
        path, scope = base_path(path).resolve(), self.scope.resolve()
        return path == scope or scope in path.parents

    @property
    def text(self) -> str:
        return self.quantity if self.scope is None else f"{self.quantity}={self.scope}"


def base_path(path: Path) -> Path:
    """The file a part of a file (``run.csv[part 2]``, ``run.csv[steady 1]``) was cut from."""
    path = Path(path)
    name = path.name
    while name.endswith("]") and "[" in name:
        name = name[: name.rindex("[")]
    return path.with_name(name)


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
        if self.window is not None:
            start, end = self.window
            if not (np.isfinite(start) and np.isfinite(end)):
                raise InputError(f"--window-s {start:g}:{end:g}: START and END must be finite numbers of seconds")
            if not 0 <= start < end:
                raise InputError(f"--window-s {start:g}:{end:g}: START must be at least 0 and below END")

    def to_dict(self) -> dict:
        return {"flips": [f.text for f in self.flips], "stroke_zero": self.stroke_zero,
                "window_s": None if self.window is None else list(self.window), "allow_gaps": self.allow_gaps}


def parse_window(text: str) -> tuple[float, float]:
    """``START:END`` in seconds from a file's first sample (checked by :class:`ConditioningSettings`)."""
    start, sep, end = str(text).partition(":")
    try:
        if not sep:
            raise ValueError
        return float(start), float(end)
    except ValueError:
        raise InputError(f"--window-s {text!r}: expected START:END in seconds from the file's first sample, "
                         f"e.g. 5:65") from None


@dataclass(frozen=True, eq=False)
class Conditioned:
    """A run (or a part of a run) after conditioning.

    Attributes
    ----------
    record : Record
        The steady window only, in the tool's convention: stroke from the chosen zero, signs as
        flipped, the temperature one value per cycle (the samples' own in ``temperature_raw``),
        the velocity estimate attached, frequency and amplitude in its conditions, the cycles'
        first samples in ``cycles``.
    report : dict
        fit.json's ``conditioning`` entry for the run, with its ``warnings`` and ``notes``.
    """

    record: Record
    report: dict = field(repr=False)

    @property
    def cycles(self) -> int:
        return int(self.record.cycles.size - 1)


# --- time ------------------------------------------------------------------------------------
@dataclass(frozen=True)
class _Grid:
    time: np.ndarray | None  # the uniform grid's times, None when the stamps are not uniform
    step: float
    note: str | None
    gaps: np.ndarray


def _uniform_time(record: Record) -> _Grid:
    """The stamps on a uniform grid, with the sample period and what was done, or the gaps found."""
    t = record.data["time"]
    n = t.size
    if n < 3:
        raise InputError(f"{record.path}: {n} sample(s): a run needs cycles of samples")
    dt = np.diff(t)
    resolution = stamp_resolution(t)
    # stamps rounded coarser than the sample period (5 kHz in milliseconds) step by 0 or the resolution
    step = max(float(np.median(dt)), resolution)
    gaps = np.flatnonzero(dt > GAP_PERIODS * step)
    if gaps.size:
        return _Grid(None, step, None, gaps)
    i = np.arange(n)
    slope, intercept = np.polyfit(i, t, 1)
    off = np.abs(t - (intercept + slope * i))
    if np.max(off) <= max(GRID_TOLERANCE * slope, resolution):
        note = (f"stamps at {resolution * 1e3:.3g} ms resolution lie on a uniform {1 / slope:.6g} Hz grid; "
                f"the grid's times are used") if np.max(off) > 1e-6 * slope else "uniform"
        return _Grid(intercept + slope * i, float(slope), note, gaps)
    return _Grid(None, step, None, gaps)


def _time_error(record: Record, grid: _Grid) -> InputError:
    t, header = record.data["time"], record.columns["time_s"].header
    if grid.gaps.size:
        k = int(grid.gaps[0])
        return InputError(
            f"{record.path}: {record.place(k + 1)}, column {header}: a gap of {t[k + 1] - t[k]:.4g} s "
            f"({(t[k + 1] - t[k]) / grid.step:.0f} sample periods of {grid.step * 1e3:.4g} ms) in the time stamps; cut the "
            f"file there, or give --allow-gaps to fit the parts on either side apart"
        )
    i = np.arange(t.size)
    slope, intercept = np.polyfit(i, t, 1)
    k = int(np.argmax(np.abs(t - (intercept + slope * i))))
    return InputError(
        f"{record.path}: {record.place(k)}, column {header}: the time stamps are not uniform (this one is "
        f"{abs(t[k] - intercept - slope * k) * 1e3:.3g} ms off a uniform {1 / slope:.6g} Hz grid, more than half a "
        f"sample period and more than the stamps' resolution); the fit needs uniformly sampled runs"
    )


def split_at_gaps(record: Record, gaps) -> list[Record]:
    """The parts of a record between its gaps (``--allow-gaps``; ``gaps`` from :func:`_uniform_time`), named
    ``file.csv[part k]``."""
    cuts = [0, *(np.asarray(gaps) + 1).tolist(), record.data["time"].size]
    return [_cut(record, a, b, f"{record.path.name}[part {k}]") for k, (a, b) in enumerate(zip(cuts[:-1], cuts[1:]), 1)]


def _cut(record: Record, a: int, b: int, name: str) -> Record:
    data = {key: values[a:b] for key, values in record.data.items()}
    lines = None if record.lines is None else record.lines[a:b]
    return dataclasses.replace(record, data=data, lines=lines, path=record.path.with_name(name))


# --- cycles ----------------------------------------------------------------------------------
def crossings(t, x, *, hysteresis: float = HYSTERESIS) -> np.ndarray:
    """Times at which ``x`` crosses its centre upwards (interpolated), with a hysteresis band.

    The centre is the middle of the 1st and 99th percentiles, the middle of the excitation
    whatever the share of time spent at either end.
    """
    if np.size(x) < 3:
        return np.array([])
    lo, hi = np.percentile(x, [1, 99])
    centre = 0.5 * (lo + hi)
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
    """Every cycle between upward crossings: start and end time, period, top, bottom and amplitude (half range)."""
    cross = crossings(t, x)
    if cross.size >= 2:
        last = cross[-1] - cross[-2]
        # a run that ends on a crossing (the twin's do) holds one more whole cycle
        if (1 - PERIOD_TOLERANCE / 2) * last <= t[-1] - cross[-1] <= (1 + PERIOD_TOLERANCE) * last:
            cross = np.append(cross, t[-1])
    starts, ends = cross[:-1], cross[1:]
    first = np.searchsorted(t, starts, side="left")
    stop = np.maximum(np.searchsorted(t, ends, side="left"), first + 1)
    top = np.array([np.max(x[a:b]) for a, b in zip(first, stop)]) if starts.size else np.array([])
    bottom = np.array([np.min(x[a:b]) for a, b in zip(first, stop)]) if starts.size else np.array([])
    return {"start": starts, "end": ends, "period": ends - starts, "top": top, "bottom": bottom,
            "amplitude": 0.5 * (top - bottom)}


def steady_stretches(table: dict) -> list[tuple[int, int]]:
    """Every stretch of at least :data:`MIN_CYCLES` steady cycles: (first, one past the last) cycle index.

    A stretch grows while the next cycle's period, top and bottom agree with the medians of the
    stretch so far (:data:`PERIOD_TOLERANCE`, :data:`AMPLITUDE_TOLERANCE` of its amplitude); a
    ramp's cycles, each unlike the one before, make no stretch, and a program that holds
    several speeds in one file makes one stretch per speed.
    """
    period, top, bottom = table["period"], table["top"], table["bottom"]
    n, out, k = period.size, [], 0
    while k < n:
        j = k + 1
        while j < n:
            P, hi, lo = np.median(period[k:j]), np.median(top[k:j]), np.median(bottom[k:j])
            band = AMPLITUDE_TOLERANCE * 0.5 * (hi - lo)
            if not (abs(period[j] / P - 1) <= PERIOD_TOLERANCE and abs(top[j] - hi) <= band and abs(bottom[j] - lo) <= band):
                break
            j += 1
        if j - k >= MIN_CYCLES:
            out.append((k, j))
        k = j
    return out


# --- the stage -------------------------------------------------------------------------------
def condition(record: Record, settings: ConditioningSettings | None = None, *, smoothing_speed: float,
              travel: tuple | None = None) -> list[Conditioned]:
    """Condition one run (see the module notes): one entry per part (between gaps) and steady stretch.

    Parameters
    ----------
    record : Record
        A damping or stiffness run, checked by :mod:`isu_bench.identify.io.records`.
    settings : ConditioningSettings
    smoothing_speed : float
        The friction's smoothing speed [m/s]: velocity noise far below it is left unfiltered.
    travel : (float, float), optional
        A unit's wheel travel [m]: the stroke, once zeroed, must lie within it (and a margin).
    """
    settings = settings or ConditioningSettings()
    flips = [f for f in settings.flips if f.applies(record.path)]
    signed = _flipped(record, flips)
    _check_force_varies(signed)
    signed, spikes = _despiked(signed)
    grid = _uniform_time(signed)
    _check_stated_sampling(signed, grid.step)
    pieces = [(signed, grid)]
    if grid.time is None:
        if not settings.allow_gaps or grid.gaps.size == 0:
            raise _time_error(signed, grid)
        pieces = [(part, _uniform_time(part)) for part in split_at_gaps(signed, grid.gaps)]
    origin = float(record.data["time"][0])
    out, dropped = [], []
    for piece, piece_grid in pieces:
        if piece_grid.time is None:
            raise _time_error(piece, piece_grid)
        try:
            table, stretches, how = _stretches(piece, piece_grid, settings.window, origin)
        except ConditionError:
            if len(pieces) == 1:
                raise
            dropped.append(f"{piece.path.name} (outside --window-s)")
            continue
        if not stretches:
            if len(pieces) > 1:
                dropped.append(f"{piece.path.name} ({table['period'].size} cycle(s), fewer than {MIN_CYCLES} steady)")
                continue
            raise _too_few_cycles(piece, table, settings.window)
        for k, (k0, k1) in enumerate(stretches, 1):
            part = piece if len(stretches) == 1 else dataclasses.replace(
                piece, path=piece.path.with_name(f"{piece.path.name}[steady {k}]"))
            out.append(_condition_stretch(part, piece_grid, table, k0, k1, how, settings, flips, origin, smoothing_speed))
            if travel is not None:
                _check_travel(out[-1], travel, settings)
        if len(stretches) > 1:
            held = ", ".join(f"{c.report['frequency_Hz']['value']:.4g} Hz and {c.report['amplitude_mm']['value']:.4g} mm"
                             for c in out[-len(stretches):])
            out[-len(stretches)].report["notes"].append(
                f"{len(stretches)} steady stretches in one file ({held}), fitted as the parts {piece.path.name}[steady k]")
    if not out:
        raise ConditionError(f"{record.path}: none of its {len(pieces)} parts between gaps holds {MIN_CYCLES} whole cycles "
                             f"of steady motion")
    clipped = _clipping(signed)  # the file's force, once for all its parts
    for c in out:
        c.report["warnings"].extend(clipped)
        _report_spikes(c, signed, spikes)
    if dropped:
        out[0].report["notes"].append(f"parts without steady cycles left out: {', '.join(dropped)}")
    return out


def _flipped(record: Record, flips) -> Record:
    data = dict(record.data)
    quantities = {f.quantity for f in flips}
    for q in quantities & {"stroke", "force"}:
        data[q] = -data[q]
    # a velocity column is the stroke's rate: it turns with the stroke unless flipped on its own as well
    if "velocity" in data and (("stroke" in quantities) != ("velocity" in quantities)):
        data["velocity"] = -data["velocity"]
    return dataclasses.replace(record, data=data)


def _check_travel(conditioned: Conditioned, travel, settings: ConditioningSettings) -> None:
    """The zeroed stroke within the unit's travel and its margin (the raw one may be an absolute pot's)."""
    rec = conditioned.record
    x, src = rec.data["stroke"], rec.columns["stroke_mm"]
    lo, hi = travel
    if float(np.min(x)) >= lo - TRAVEL_MARGIN and float(np.max(x)) <= hi + TRAVEL_MARGIN:
        return
    zero = conditioned.report["stroke_zero"]
    fix = ("give --stroke-zero mean (the steady window's centre is the static position) or first"
           if settings.stroke_zero == "none" else "the excitation is not centred on the static position, or the column "
           "is in another unit")
    raise ConditionError(
        f"{rec.path}: column {src.header}: zeroed ({zero['mode']}, offset {zero['offset_mm']:g} mm) the stroke runs from "
        f"{np.min(x) * 1e3:.4g} to {np.max(x) * 1e3:.4g} mm, beyond the unit's travel {lo * 1e3:g} to {hi * 1e3:g} mm: {fix}"
    )


def _clipping(record: Record) -> list[str]:
    """A force column that sits at exactly its largest (or smallest) value in flat runs: a saturated load cell."""
    F, src = record.data["force"], record.columns["force_kN"]
    out = []
    for value, word in ((float(np.max(F)), "largest"), (float(np.min(F)), "smallest")):
        at = np.abs(F - value) <= 1e-9 * max(abs(value), 1.0)
        edges = np.diff(np.r_[0, at.astype(np.int8), 0])
        lengths = np.flatnonzero(edges == -1) - np.flatnonzero(edges == 1)
        flat = int(np.sum(lengths >= CLIP_RUN))
        if flat >= 2 and int(at.sum()) >= CLIP_SAMPLES:
            out.append(f"{record.path.name}: column {src.header}: {int(at.sum())} samples sit at exactly "
                       f"{src.from_si(value):.6g} {src.unit}, the column's {word} value, in {flat} flat runs: a saturated "
                       f"load cell or a clipped channel; the force beyond it was not measured, and the peak forces and "
                       f"the fit in that direction are not the damper's")
    return out


def _check_force_varies(record: Record) -> None:
    F = record.data["force"]
    if np.ptp(F) == 0:
        src = record.columns["force_kN"]
        raise ConditionError(f"{record.path}: column {src.header}: the force is {src.from_si(F[0]):g} {src.unit} in every "
                             f"sample; a damping or stiffness run needs the load cell's signal")


def _stretches(record: Record, grid: _Grid, window, origin: float):
    """The cycle table and the stretches to condition: the steady ones, or every whole cycle inside ``window``."""
    t, x = grid.time, record.data["stroke"]
    if window is None:
        # cycles from upward crossings; from downward ones when those hold more steady cycles (a short run
        # recorded the other way round starts and ends its cycles half a period off)
        best = None
        for sign in (1.0, -1.0):
            table = cycle_table(t, sign * x)
            if sign < 0:
                table = table | {"top": -table["bottom"], "bottom": -table["top"]}
            stretches = steady_stretches(table)
            count = sum(b - a for a, b in stretches)
            if best is None or count > best[0]:
                best = (count, table, stretches)
        return best[1], best[2], "detected"
    inside = np.flatnonzero((t - origin >= window[0]) & (t - origin <= window[1]))
    if inside.size < 3:
        raise NoSteadyMotion(f"{record.path}: --window-s {window[0]:g}:{window[1]:g} holds no samples of this file, which "
                             f"spans {max(t[0] - origin, 0.0):.4g} to {t[-1] - origin:.4g} s from its first sample")
    table = cycle_table(t[inside[0] : inside[-1] + 1], x[inside[0] : inside[-1] + 1])
    n = table["period"].size
    return table, ([(0, n)] if n >= MIN_CYCLES else []), "given (--window-s)"


def _too_few_cycles(record: Record, table: dict, window) -> NoSteadyMotion:
    found, header = table["period"].size, record.columns["stroke_mm"].header
    if window is not None:
        return NoSteadyMotion(f"{record.path}: --window-s {window[0]:g}:{window[1]:g} holds {found} whole cycle(s) of the "
                              f"stroke (column {header}); a fit needs at least {MIN_CYCLES}: widen the window")
    return NoSteadyMotion(
        f"{record.path}: no {MIN_CYCLES} steady cycles in a row ({found} cycle(s) found in the stroke, column {header}); a "
        f"fit needs at least {MIN_CYCLES} whole cycles of steady motion (each cycle's period within "
        f"{PERIOD_TOLERANCE:.1%} and its top and bottom within {AMPLITUDE_TOLERANCE:.1%} of the amplitude of the "
        f"cycles before it); give --window-s START:END if the detection is wrong"
    )


def _condition_stretch(record: Record, grid: _Grid, table: dict, k0: int, k1: int, how: str,
                       settings: ConditioningSettings, flips, origin: float, smoothing_speed: float) -> Conditioned:
    t, step = grid.time, grid.step
    data = dict(record.data)
    data["time"] = t
    x = data["stroke"]
    t_start, t_end = float(table["start"][k0]), float(table["end"][k1 - 1])
    i0 = int(np.searchsorted(t, t_start - 1e-9 * step, side="left"))
    i1 = max(int(np.searchsorted(t, t_end - 0.5 * step, side="right")), i0 + 3)
    window = slice(i0, i1)
    bounds = np.searchsorted(t[window], np.r_[table["start"][k0:k1], t_end] - 0.5 * step, side="left")
    bounds[-1] = i1 - i0
    periods, amplitudes = table["period"][k0:k1], table["amplitude"][k0:k1]
    frequency = float(1.0 / np.mean(periods))
    amplitude_mm = float(np.mean(amplitudes) * 1e3)
    conditions, sources = dict(record.conditions), dict(record.sources)
    sampling = _check_sampling(record, t[window], x[window], bounds, frequency, step)
    _check_stated(record, "frequency_Hz", frequency, "Hz", conditions, sources)
    _check_stated(record, "amplitude_mm", amplitude_mm, "mm", conditions, sources)
    if "velocity" in data:
        _check_velocity(record, t[window], x[window], data["velocity"][window], flips)
    # zero, speed and temperature on the whole piece (the filter's full support at the window's edges), then the window
    zero = {"mean": float(np.mean(x[window])), "first": float(x[0]), "none": 0.0}[settings.stroke_zero]
    data["stroke"] = x - zero
    speed = estimate_speed(dataclasses.replace(record, data=data, conditions=conditions), smoothing_speed=smoothing_speed,
                           longest=sampling.pop("longest_filter"))
    _check_speed(record, speed.values[window], frequency, amplitude_mm)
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
    conditioned = dataclasses.replace(record, data=cut, conditions=conditions, sources=sources, speed=cut_speed,
                                      lines=lines, cycles=np.asarray(bounds, dtype=np.int64))
    energy = cycle_energy(cut["stroke"], cut["force"], bounds)
    turns = turn_forces(cut["stroke"], cut_speed.values, cut["force"])
    at_rest = None if turns is None else turns["mean_N"]
    report = {
        "file": record.path.name,
        "path": str(record.path),
        "program": record.program,
        "time": {"rate_hz": round(1.0 / step, 6), "note": grid.note, "samples": int(record.samples)},
        "flips": sorted({f.quantity for f in flips}),
        "stroke_zero": {"mode": settings.stroke_zero, "offset_mm": round(zero * 1e3, 6)},
        "window": {"how": how, "start_s": round(t_start - origin, 6), "end_s": round(t_end - origin, 6),
                   "cycles": int(k1 - k0), "cycles_found": int(table["period"].size),
                   "dropped_before_s": round(t_start - t[0], 6), "dropped_after_s": round(float(t[-1] - t_end), 6),
                   "samples": int(i1 - i0)},
        "frequency_Hz": {"value": round(frequency, 8), "source": sources.get("frequency_Hz")},
        "amplitude_mm": {"value": round(amplitude_mm, 6), "source": sources.get("amplitude_mm")},
        "velocity": {"source": cut_speed.source, "noise_mm_s": round(cut_speed.noise * 1e3, 6),
                     "filter_samples": cut_speed.window_samples},
        "temperature": report_T,
        "energy_J_per_cycle": round(float(np.mean(energy)), 6),
        "turning_force_N": None if at_rest is None else round(at_rest, 4),
        "quality": {**sampling, "spikes": {}, "turns": None if turns is None else {
            k: round(float(turns[k]), 4) for k in ("top_N", "bottom_N", "stiffness_N_m")}},
        "warnings": [],
        "notes": [],
    }
    _sampling_notes(record, report)
    _check_dissipation(record, energy, cut["stroke"], cut["force"], turns, flips, report, rate=1.0 / step)
    return Conditioned(record=conditioned, report=report)


# --- quality: spikes, sampling, shape, speed ----------------------------------------------------
def _despiked(record: Record) -> tuple[Record, dict]:
    """Spikes in the force, the stroke and a velocity column replaced by their running median (Hampel-type test).

    A channel with more than :data:`~isu_bench.identify.io.quality.SPIKE_REFUSED` of its samples spikes is
    not a signal, and is refused naming its column.
    """
    data, found = dict(record.data), {}
    for name, column in SPIKE_CHANNELS:
        if name not in data:
            continue
        spikes = quality.despike(data[name])
        if not spikes.count:
            continue
        if spikes.count > quality.SPIKE_REFUSED * spikes.mask.size:
            src = record.columns[column]
            raise ConditionError(
                f"{record.path}: column {src.header}: {spikes.count} of its {spikes.mask.size} samples "
                f"({spikes.count / spikes.mask.size:.1%}) leave their neighbours by up to "
                f"{src.from_si(spikes.largest):.4g} {src.unit} (spikes, by a Hampel test over {quality.SPIKE_WINDOW} "
                f"samples): more than {quality.SPIKE_REFUSED:.0%} is no signal; check the channel (its cable, its "
                f"grounding, its sample rate) and record again"
            )
        data[name] = spikes.values
        found[name] = spikes
    return dataclasses.replace(record, data=data), found


def _report_spikes(conditioned: Conditioned, record: Record, found: dict) -> None:
    """The spikes replaced within a conditioned part's window: counted in its quality, named in its notes or warnings."""
    rep = conditioned.report
    t = record.data["time"]
    t0 = float(t[0])
    start, end = rep["window"]["start_s"] + t0, rep["window"]["end_s"] + t0
    for name, column in SPIKE_CHANNELS:
        spikes = found.get(name)
        if spikes is None:
            continue
        when = t[spikes.mask]
        count = int(np.count_nonzero((when >= start - 1e-9) & (when <= end + 1e-9)))
        rep["quality"]["spikes"][name] = count
        if not count:
            continue
        src = record.columns[column]
        share = count / max(rep["window"]["samples"], 1)
        text = (f"column {src.header}: {count} spike(s) in the steady window (1 in "
                f"{1 / share:.0f} samples, up to {src.from_si(spikes.largest):.4g} {src.unit} from the running median of "
                f"{quality.SPIKE_WINDOW} samples) replaced by that median (a Hampel test, {quality.SPIKE_SIGMAS:g} robust "
                f"standard deviations)")
        if share > quality.SPIKE_WARNING:
            rep["warnings"].append(f"{rep['file']}: {text}; so many point to the channel's cabling or grounding: check it")
        else:
            rep["notes"].append(text)


def _check_stated_sampling(record: Record, step: float) -> None:
    """A stated frequency (flag or sidecar) too fast for the sample rate: under-sampled, and named so."""
    stated = record.conditions.get("frequency_Hz")
    if stated is None or not np.isfinite(stated) or stated <= 0:
        return
    if 1.0 / (stated * step) < quality.MIN_SAMPLES_PER_CYCLE:
        raise ConditionError(_undersampled(record, stated, step, f"the {record.sources.get('frequency_Hz')} gives"))


def _undersampled(record: Record, frequency: float, step: float, said: str) -> str:
    rate = 1.0 / step
    per_cycle = rate / frequency
    apparent = abs(frequency - rate * np.round(frequency / rate))
    alias = (f"; above half the sample rate the stroke is aliased: it reads as a {apparent:.4g} Hz motion, run "
             f"backwards" if frequency > rate / 2 else "")
    return (f"{record.path}: under-sampled: {said} {frequency:.4g} Hz, sampled at {rate:.5g} Hz: {per_cycle:.3g} "
            f"samples per cycle{alias}; reading a speed and the force at it needs {quality.MIN_SAMPLES_PER_CYCLE} or "
            f"more: record at {quality.MIN_SAMPLES_PER_CYCLE * frequency:.4g} Hz or more")


def _check_sampling(record: Record, t, x, bounds, frequency: float, step: float) -> dict:
    """Samples per cycle and per transition, and the stroke against its sinusoid (see :mod:`isu_bench.identify.io.quality`).

    Returns the quality entry's numbers and ``longest_filter``, the longest speed filter a stroke
    that is not a sinusoid allows (None for a sinusoid).
    """
    header = record.columns["time_s"].header
    if frequency > FREQUENCY_LIMIT:
        raise ConditionError(
            f"{record.path}: the stroke oscillates at {frequency:.4g} Hz with the time of column {header} (read in "
            f"{record.columns['time_s'].unit}); no damper test strokes faster than {FREQUENCY_LIMIT:g} Hz: is the time "
            f"in another unit? declare it, e.g. --column 'time_s={header}@ms'"
        )
    per_cycle = 1.0 / (frequency * step)
    if per_cycle < quality.MIN_SAMPLES_PER_CYCLE:
        raise ConditionError(_undersampled(record, frequency, step, "the stroke oscillates at"))
    transition = quality.samples_per_transition(x, bounds)
    residual = quality.sinusoid_residual(t, x, frequency)
    longest = None
    if residual > quality.SINE_TOLERANCE:
        if transition < quality.MIN_TRANSITION_SAMPLES:
            rate = 1.0 / step
            raise ConditionError(
                f"{record.path}: under-sampled: the stroke (column {record.columns['stroke_mm'].header}) crosses from "
                f"10 to 90 % of its range in {transition:.3g} samples at {rate:.5g} Hz ({transition * step * 1e3:.3g} ms), "
                f"too few to read its speed (it is {residual:.1%} of its amplitude off a sinusoid, so its speed peaks "
                f"in the transitions); at least {quality.MIN_TRANSITION_SAMPLES} are needed: record at "
                f"{rate * quality.MIN_TRANSITION_SAMPLES / transition:.4g} Hz or more"
            )
        # a third of a transition: short enough to follow the speed's peak there (within 1 % for a tanh-square
        # stroke), long enough that the stroke's noise does not lift it
        longest = int(transition / 3)
    return {"samples_per_cycle": round(per_cycle, 3), "samples_per_transition": round(transition, 3),
            "sine_residual_pct": round(100 * residual, 4), "longest_filter": longest}


def _sampling_notes(record: Record, report: dict) -> None:
    """A stroke off its sinusoid: how its peaks are read (a note), and a warning when it is far off."""
    q = report["quality"]
    residual = q["sine_residual_pct"] / 100
    if residual <= quality.SINE_TOLERANCE:
        return
    text = (f"the stroke is {residual:.1%} of its amplitude (RMS) off the sinusoid at its "
            f"{report['frequency_Hz']['value']:.4g} Hz; its peak speed is not where it passes its centre: the peak "
            f"forces are read at the top of each half-cycle's speed, and the speed filter is kept within a third of a "
            f"transition ({q['samples_per_transition']:.3g} samples)")
    if residual > quality.SINE_WARNING:
        report["warnings"].append(f"{report['file']}: {text}; a damping test drives a sinusoid: flat tops or a square-ish "
                                  f"stroke are an actuator at its limit (displacement, flow, servo gain): check the dyno's "
                                  f"program")
    else:
        report["notes"].append(text)


def _check_speed(record: Record, v, frequency: float, amplitude_mm: float) -> None:
    """A speed no bench strokes a damper at: a clock or a stroke in another unit."""
    top = float(np.max(np.abs(v))) if v.size else 0.0
    if top <= VELOCITY_LIMIT:
        return
    time_src, stroke_src = record.columns["time_s"], record.columns["stroke_mm"]
    raise ConditionError(
        f"{record.path}: the stroke moves at up to {top:.4g} m/s ({amplitude_mm:.4g} mm at {frequency:.4g} Hz, with "
        f"column {time_src.header} read in {time_src.unit} and column {stroke_src.header} in {stroke_src.unit}); no "
        f"bench strokes a damper faster than {VELOCITY_LIMIT:g} m/s: is the time or the stroke in another unit? declare "
        f"it, e.g. --column 'time_s={time_src.header}@ms'"
    )


def _check_velocity(record: Record, t, x, v, flips) -> None:
    """A velocity column must be the stroke's rate: its integral follows the stroke, with a gain of 1.

    The column integrated over the window (trapezoids; the drift an offset of the column makes
    taken out, since over whole cycles the stroke ends where it started) against the
    stroke about its mean: their correlation must be positive (else the sign is the other,
    ``--flip velocity``) and at least :data:`VELOCITY_CORRELATION` (else it is not this
    stroke's velocity), the gain within :data:`VELOCITY_GAIN` of 1 (else another unit).
    Integration averages the column's noise away, where the stroke's derivative would amplify
    the stroke's.
    """
    y = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(t))])
    # over whole cycles the stroke ends where it started: what the integral gained is the column's offset
    y = y - (y[-1] - y[0]) * (t - t[0]) / max(float(t[-1] - t[0]), 1e-300)
    y = y - np.mean(y)
    X = x - np.mean(x)
    scale = float(np.sqrt(np.sum(X * X) * np.sum(y * y)))
    r = float(np.sum(X * y) / scale) if scale > 0 else 0.0
    gain = float(np.sum(X * y) / np.sum(X * X)) if np.any(X) else 0.0
    src = record.columns["velocity_mm_s"]
    header = src.header
    if r < 0:
        given = [f.text for f in flips if f.quantity in ("stroke", "velocity")]
        how = (f"with {', '.join('--flip ' + g for g in given)} they still disagree: flip the velocity alone "
               f"(--flip velocity={record.path})" if given else "give --flip velocity (or --flip velocity=PATH for the "
               "files at or under PATH)")
        raise ConditionError(f"{record.path}: column {header}: the velocity runs against the stroke's rate of change "
                             f"(correlation {r:.2f}); it is recorded with the other sign: {how}")
    if r < VELOCITY_CORRELATION:
        raise ConditionError(
            f"{record.path}: column {header}: does not follow the stroke's rate of change (correlation {r:.2f} of its "
            f"integral with the stroke, below {VELOCITY_CORRELATION:g}): not this stroke's velocity; map the velocity "
            f"column (--column velocity_mm_s=NAME@UNIT), or leave it out and the stroke is differentiated"
        )
    if abs(gain - 1.0) > VELOCITY_GAIN:
        hint = rescaled_unit(src, gain, tolerance=VELOCITY_GAIN, what="stroke velocity")
        raise ConditionError(
            f"{record.path}: column {header} (read in {src.unit}): the velocity is {gain:.4g} times the stroke's rate of "
            f"change, not 1: {hint} (or leave the column out and the stroke is differentiated)"
        )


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


def turn_forces(x, v, F) -> dict | None:
    """The force where the stroke turns (speed through zero), at the top and at the bottom [N], and the loop's stiffness.

    At a viscous damper's turning points the damping force and the friction vanish; what is
    left is the gas force and the load cell's zero (the force at rest) plus the loop's
    stiffness times the stroke, which the mean of the top and the bottom (``mean_N``, the force
    at rest) cancels. A hysteretic damper's force at a turn is the force of the stroke just
    ended (its friction, a Bouc-Wen element's yield force): positive at the end of compression,
    negative at the end of rebound, by amounts that need not be equal. ``top_N`` and
    ``bottom_N`` are the two with the loop's stiffness (:func:`isu_bench.identify.io.quality.centre_stiffness`)
    taken out: a force at rest, where there is no hysteresis.
    """
    turns = np.flatnonzero(np.sign(v[:-1]) != np.sign(v[1:]))
    if turns.size < 2:
        return None
    top = turns[x[turns] > 0]
    bottom = turns[x[turns] < 0]
    if not top.size or not bottom.size:
        return None
    F_top, F_bottom = float(np.mean(F[top])), float(np.mean(F[bottom]))
    k = quality.centre_stiffness(x, v, F)
    return {"mean_N": 0.5 * (F_top + F_bottom), "stiffness_N_m": k,
            "top_N": F_top - k * float(np.mean(x[top])), "bottom_N": F_bottom - k * float(np.mean(x[bottom]))}


def turning_force(x, v, F, bounds=None) -> float | None:
    """The force at rest: the mean of the force where the stroke turns at its top and at its bottom [N] (:func:`turn_forces`)."""
    turns = turn_forces(x, v, F)
    return None if turns is None else turns["mean_N"]


def _check_dissipation(record: Record, energy, x, F, turns, flips, report, *, rate: float) -> None:
    """A damper dissipates: the loop's energy must be positive and measurable; a force in tension at both turns is flagged."""
    mean = float(np.mean(energy))
    box = float(np.ptp(x) * np.ptp(F))
    error = _energy_noise(x, F, report["window"]["cycles"])
    cycles = report["window"]["cycles"]
    at_rest = None if turns is None else turns["mean_N"]
    if abs(mean) < MEASURABLE * box or abs(mean) < SIGNIFICANCE * error:
        raise ConditionError(
            f"{record.path}: no measurable dissipation: the loop of force against stroke over the {cycles} steady cycles "
            f"encloses {mean:+.3g} J per cycle, within what the force's noise alone gives (+-{error:.2g} J) or below "
            f"{MEASURABLE:.1%} of the loop's bounding box ({box:.3g} J); the force column "
            f"({record.columns['force_kN'].header}) does not follow the motion"
        )
    if mean < 0:
        raise ConditionError(
            f"{record.path}: the loop of force against stroke over the {cycles} steady cycles returns {-mean:.4g} J per "
            f"cycle instead of dissipating it; {_flip_hint(record, at_rest, flips, rate)}"
        )
    if turns is None:
        return
    peak = float(np.max(np.abs(F)))
    top, bottom, margin = turns["top_N"], turns["bottom_N"], AT_REST_SHARE * peak
    if max(top, bottom) < -margin:
        report["warnings"].append(
            f"{record.path.name}: the force is in tension at both turns of the stroke ({top:+.4g} N at the end of "
            f"compression, {bottom:+.4g} N at the end of rebound, the loop's stiffness taken out; "
            f"{max(top, bottom) / peak:+.1%} of the peak force): either a load cell's zero, or the stroke and the force "
            f"both recorded the other way (the loop dissipates either way, so the data cannot tell): a gas force pushes "
            f"the rod out and reads positive with compression positive, and so does a damper's own force at the end of "
            f"compression; if both are reversed, give --flip stroke --flip force (compression and rebound swap), else "
            f"nothing"
        )
    elif 0.5 * (top + bottom) < -margin:
        report["notes"].append(
            f"the force where the stroke turns, the loop's stiffness ({turns['stiffness_N_m'] / 1e3:.4g} N/mm) taken out, "
            f"is {top:+.4g} N at the end of compression and {bottom:+.4g} N at the end of rebound: the force of the stroke "
            f"just ended (a hysteretic damper's friction or yield force, a compliance's lag), not a force at rest, so "
            f"their mean ({0.5 * (top + bottom):+.4g} N) is no gas force; checked only that they are not both in "
            f"tension (stroke and force both reversed)"
        )


def _energy_noise(x, F, cycles: int) -> float:
    """The standard error the force's sample-to-sample noise alone gives the mean energy per cycle [J].

    The noise is the force's white noise (:func:`isu_bench.identify.io.signals.noise_level`, from its third
    differences, which a driven force changes far less than noise does); each cycle's energy is
    a sum of force times stroke step, so its noise is that noise times the root of the summed
    squared steps.
    """
    steps = float(np.sqrt(np.sum(np.diff(x) ** 2) / max(cycles, 1)))
    return noise_level(F) * steps / np.sqrt(max(cycles, 1))


def _flip_hint(record: Record, at_rest, flips, rate: float) -> str:
    alias = ("" if record.sources.get("frequency_Hz") not in (None, "estimated") else
             f" (unless the motion is faster than half the {rate:.4g} Hz sample rate: an aliased stroke runs backwards "
             f"too; state its --frequency-hz)")
    given = ", ".join(f"--flip {f.text}" for f in flips if f.quantity != "velocity")
    done = {f.quantity for f in flips} & {"stroke", "force"}
    if given:
        if len(done) == 1:
            other = "force" if "stroke" in done else "stroke"
            return (f"with {given} it still returns energy: remove that flip for this file, or flip its {other} too "
                    f"(--flip {other}={record.path}, or =FOLDER for every file of its folder){alias}")
        return f"with {given} it still returns energy: remove one of the flips for this file{alias}"
    likely_force = at_rest is not None and at_rest < 0
    first, second = ("force", "stroke") if likely_force else ("stroke", "force")
    why = (f" (the force at rest is {at_rest:+.4g} N: a gas force pushes the rod out, so it reads positive when "
           f"compression is positive)") if likely_force else ""
    return (f"a damper dissipates, so the force or the stroke is recorded with the other sign: give --flip {first}"
            f"{why}, or --flip {second}; --flip QUANTITY=PATH flips only the files at or under PATH{alias}")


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


def condition_records(records, settings: ConditioningSettings | None = None, *, smoothing_speed: float,
                      travel: tuple | None = None):
    """Every record of a program that drives the wheel conditioned (others, a valve run, pass as they are): (conditioned, reports).

    A part of a file (between gaps, or one of several steady stretches) is a record of its own.
    A ``--flip QUANTITY=PATH`` that reaches none of the records is refused: its PATH is mistyped.
    """
    settings = settings or ConditioningSettings()
    records = list(records)
    for f in settings.flips:
        if f.scope is not None and not any(f.applies(r.path) for r in records):
            raise InputError(f"--flip {f.text}: {f.scope} is none of the input files and holds none of them; give a "
                             f"file or folder among the inputs")
    out, reports, dropped = [], [], {}
    for r in records:
        if not programs.get(r.program).motion:
            out.append(r)
            continue
        try:
            conditioned = condition(r, settings, smoothing_speed=smoothing_speed, travel=travel)
        except NoSteadyMotion:
            if r.part is None:  # a part cut on reading (a file's DAQ segments) may be a fragment: left out, as below
                raise
            dropped.setdefault(base_path(r.path), []).append(r.path.name)
            continue
        for c in conditioned:
            out.append(c.record)
            reports.append(c.report)
    for path, names in dropped.items():
        first = next((rep for rep in reports if Path(rep["path"]).name.startswith(path.name + "[")), None)
        if first is None:
            raise ConditionError(f"{path}: none of its parts ({', '.join(names)}) holds {MIN_CYCLES} whole cycles of "
                                 f"steady motion")
        first["notes"].append(f"parts without steady cycles left out: {', '.join(names)}")
    return out, reports


__all__ = ["Conditioned", "ConditioningSettings", "Flip", "base_path", "condition", "condition_records", "crossings",
           "cycle_energy", "cycle_table", "mean_cycle", "parse_window", "steady_stretches", "turn_forces",
           "turning_force"]
