"""Signal quality: what is checked in a bench's motion and force before any number is published.

A twin's run is a sinusoid sampled hundreds of times a cycle with Gaussian noise. A bench's
file may be none of that, and a number read from it as if it were is wrong without a word.
These are the measurements the reading (:mod:`isu_bench.identify.io.records`) and the
conditioning (:mod:`isu_bench.identify.io.conditioning`) judge a file by; each is a pure,
vectorised function of the samples:

- **Noise** (:func:`noise_level`): the standard deviation of white noise on a smooth signal,
  from its third differences, which a densely sampled signal changes far less than noise does.
- **Spikes** (:func:`despike`): a Hampel-type test. A sample further from the running median
  of :data:`SPIKE_WINDOW` samples than :data:`SPIKE_SIGMAS` times the largest of the channel's
  noise, its resolution and what the signal itself bends there (the running median's second
  difference, the largest within the window) is a spike, and is replaced by that median. A
  running median keeps a monotone stretch as it is (a steep slope, a step at the stroke's
  turn), and the bend keeps a coarsely sampled peak, so only samples that leave their
  neighbours count.
- **Sampling** (:func:`samples_per_transition`): the samples the stroke takes to cross from 10
  to 90 % of its range, per transition; a sinusoid's transition is 29.5 % of its period.
- **Shape** (:func:`sinusoid_residual`): the stroke against the sinusoid a damping test drives,
  the least-squares sinusoid at the stroke's frequency (with an offset and a drift): the RMS
  of what it leaves, per unit of its amplitude. A clipped or flat-topped stroke, a crank's
  second harmonic, a triangle leave several percent; sensor noise a few hundredths.
- **The loop's stiffness** (:func:`centre_stiffness`): the force's slope against the stroke at
  equal speeds on the two sides of the centre, where the stroke passes fastest (a viscous
  force and a hysteretic one saturated there are the same on both sides; a spring is not).
- **A clock in days** (:func:`serial_days`): Excel's serial date numbers (days since
  1899-12-30, the day's fraction the time), which read as seconds make a 300 Hz logger
  26 MHz.
- **A tone** (:func:`dominant_tone`): the frequency holding most of a signal's power, for a
  stroke too fast for its sample rate, which sample-to-sample looks like noise.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import maximum_filter1d, median_filter

# what the conditioning accepts (isu_bench.identify.io.conditioning applies them)
MIN_SAMPLES_PER_CYCLE = 25  # a fifth of the period, where a peak is read, holds 5 samples; fewer: under-sampled
MIN_TRANSITION_SAMPLES = 12  # a stroke that is not a sinusoid: its speed is read within 2 % from 12 samples a transition
SINE_TOLERANCE = 0.02  # of the amplitude, RMS: a stroke further off its sinusoid has its peaks read at its top speed
SINE_WARNING = 0.05  # and this far off it is not the sinusoid a damping test drives (clipped, saturated): a warning
SPIKE_WARNING = 5e-3  # of a channel's samples: more spikes than this are a warning (replaced all the same)
SPIKE_REFUSED = 0.05  # and more than this a channel that is not a signal (refused)

SPIKE_WINDOW = 7  # samples of the running median: a burst of up to 3 samples is still a spike
SPIKE_SIGMAS = 6.0  # robust standard deviations from the running median: no Gaussian noise sample gets there
MAD_SIGMA = 1.4826  # a median absolute deviation in standard deviations of Gaussian noise
TRANSITION_BAND = (0.1, 0.9)  # of the stroke's range: a transition is the crossing of this band
SINE_TRANSITION = 2 * np.arcsin(0.8) / (2 * np.pi)  # a sinusoid's transition, 0.295 of its period
EXCEL_DAYS = (20000.0, 80000.0)  # serial days 1954-10-03 to 2119-01-10: a date in a bench's lifetime
EXCEL_EPOCH = np.datetime64("1899-12-30")  # day 0 of Excel's 1900 date system (its leap-year bug included)
SECONDS_PER_DAY = 86400.0


@dataclass(frozen=True, eq=False)
class Spikes:
    """What :func:`despike` found: the cleaned values, which samples were spikes, and their size."""

    values: np.ndarray
    mask: np.ndarray
    largest: float  # the largest distance of a spike from its running median (the channel's unit)
    threshold: float  # the smallest distance that made a spike there, typically (the channel's unit)

    @property
    def count(self) -> int:
        return int(np.count_nonzero(self.mask))


def despike(values, *, window: int = SPIKE_WINDOW, sigmas: float = SPIKE_SIGMAS) -> Spikes:
    """Spikes found by a Hampel-type test and replaced by the running median (see the module notes)."""
    x = np.asarray(values, dtype=float)
    if x.size < 2 * window:
        return Spikes(x, np.zeros(x.size, dtype=bool), 0.0, np.inf)
    median = median_filter(x, size=window, mode="nearest")
    deviation = np.abs(x - median)
    # what the signal itself does there: the running median's curvature (its second difference), the largest nearby
    bend = np.abs(np.diff(median, 2, prepend=median[0], append=median[-1]))
    local = maximum_filter1d(bend, size=window, mode="nearest")
    steps = np.diff(np.unique(x[:: max(1, x.size // 20000)]))  # a sample of the values: the channel's resolution
    floor = max(noise_level(x), float(np.min(steps)) if steps.size else 0.0)
    limit = sigmas * np.maximum(local, floor)
    mask = (deviation > limit) & (limit > 0)
    if not mask.any():
        return Spikes(x, mask, 0.0, sigmas * floor)
    cleaned = x.copy()
    cleaned[mask] = median[mask]
    return Spikes(cleaned, mask, float(np.max(deviation[mask])), float(np.min(limit[mask])))


def noise_level(x) -> float:
    """Standard deviation of white noise on a smooth signal, from its third differences (robust, MAD).

    A signal sampled densely changes its third difference by far less than the noise does
    (Var(d3 e) = 20 sigma^2), so the median absolute third difference measures the noise.
    """
    d3 = np.diff(np.asarray(x, dtype=float), 3)
    if d3.size == 0:
        return 0.0
    return float(MAD_SIGMA * np.median(np.abs(d3 - np.median(d3))) / np.sqrt(20.0))


def cycle_extremes(x, bounds) -> tuple[np.ndarray, np.ndarray]:
    """Each cycle's bottom and top (``bounds``: the cycles' first samples and one past the last)."""
    starts = np.asarray(bounds[:-1], dtype=np.int64)
    return np.minimum.reduceat(x, starts), np.maximum.reduceat(x, starts)


def samples_per_transition(x, bounds) -> float:
    """The samples the stroke spends crossing from 10 to 90 % of its range, per transition (two a cycle)."""
    x = np.asarray(x, dtype=float)
    a, b = int(bounds[0]), int(bounds[-1])
    bottom, top = cycle_extremes(x[a:b], np.asarray(bounds) - a)
    lo, hi = float(np.median(bottom)), float(np.median(top))
    inside = (x[a:b] > lo + TRANSITION_BAND[0] * (hi - lo)) & (x[a:b] < lo + TRANSITION_BAND[1] * (hi - lo))
    return float(np.count_nonzero(inside)) / (2 * (len(bounds) - 1))


def sinusoid_residual(t, x, frequency: float) -> float:
    """RMS of the stroke about its least-squares sinusoid at ``frequency`` (with offset and drift), per amplitude."""
    t = np.asarray(t, dtype=float) - float(t[0])
    x = np.asarray(x, dtype=float)
    w = 2 * np.pi * frequency
    span = max(float(t[-1]), 1e-300)
    basis = np.vstack([np.ones_like(t), t / span, np.sin(w * t), np.cos(w * t)])  # rows: the normal equations are 4 x 4
    try:
        coef = np.linalg.solve(basis @ basis.T, basis @ x)
    except np.linalg.LinAlgError:
        return np.inf
    amplitude = float(np.hypot(coef[2], coef[3]))
    if not amplitude > 0:
        return np.inf
    residual = x - coef @ basis
    return float(np.sqrt(np.mean(residual * residual)) / amplitude)


def centre_stiffness(x, v, F, *, share: float = 0.5) -> float:
    """The force's slope against the stroke [N/m] where the stroke passes its centre fastest (see the module notes).

    Over the samples within ``share`` of the amplitude of the centre, per direction of motion the
    force is regressed on the stroke with an intercept and a slope in the speed: a sinusoid
    passes each speed once on either side of the centre, so the stroke's slope is the loop's
    stiffness, apart from what the damping does with the speed.
    """
    x, v, F = (np.asarray(a, dtype=float) for a in (x, v, F))
    amplitude = 0.5 * float(np.ptp(x))
    near = np.abs(x - np.median(x)) < share * amplitude
    up = v > 0
    columns = [near & up, near & ~up]
    if not all(np.count_nonzero(c) > 8 for c in columns):
        return 0.0
    speed = np.abs(v) - np.mean(np.abs(v[near]))
    basis = np.column_stack([c.astype(float) for c in columns] + [c * speed for c in columns] + [x * near])
    coef, *_ = np.linalg.lstsq(basis[near], F[near], rcond=None)
    return float(coef[-1])


def serial_days(values) -> bool:
    """Whether a numeric time column reads as Excel serial days: every stamp a date in a bench's lifetime."""
    t = np.asarray(values, dtype=float)
    return bool(t.size > 1 and EXCEL_DAYS[0] <= float(np.min(t)) and float(np.max(t)) <= EXCEL_DAYS[1])


def serial_date(day: float) -> str:
    """The calendar date of an Excel serial day number (``45426`` -> ``2024-05-14``)."""
    return str(EXCEL_EPOCH + np.timedelta64(int(np.floor(day)), "D"))


def dominant_tone(x, step: float) -> tuple[float, float]:
    """The frequency [Hz] of the strongest tone in ``x`` sampled every ``step`` s, and the share of power it holds."""
    x = np.asarray(x, dtype=float)
    x = x - np.mean(x)
    if x.size < 8 or not np.any(x):
        return 0.0, 0.0
    power = np.abs(np.fft.rfft(x * np.hanning(x.size))) ** 2
    power[0] = 0.0
    k = int(np.argmax(power))
    near = power[max(k - 2, 0) : k + 3].sum()  # the Hann window spreads a tone over its neighbours
    return float(k / (x.size * step)), float(near / power.sum())


__all__ = ["Spikes", "centre_stiffness", "cycle_extremes", "despike", "dominant_tone", "noise_level", "samples_per_transition",
           "serial_date", "serial_days", "sinusoid_residual"]
