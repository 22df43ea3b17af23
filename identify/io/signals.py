"""The wheel speed from a bench's record, its noise, and the friction seen through it.

The wheel speed is the record's velocity column when it has one, else the stroke
differentiated with a Savitzky-Golay filter (a cubic over 5 % of the excitation period),
which averages the stroke sensor's noise without lagging the signal. A noisy regressor
biases a nonlinear fit in proportion to its noise's variance (errors in variables): the
bench's 0.5 mm/s on the velocity column moved c_h and F_c by about half a standard error
each, so a velocity column with noise is smoothed by the same filter, which cuts the
variance twentyfold. Its noise level is estimated from the data (third differences,
:func:`noise_level`); a column below a thousandth of the friction's smoothing speed (ideal
sensors) is used as it is. What noise is left is averaged out of the friction's tanh
(:func:`friction_basis`); the filter makes it correlated over its window, which the fit's
standard errors allow for (a Newey-West covariance, :mod:`isu_bench.identify.core.stats`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from isu_bench.identify.io.savgol import savgol_coeffs, savgol_filter

from isu_bench.identify.io.quality import noise_level  # noqa: F401 (where the fit's modules look for it)
from isu_bench.identify.io.records import Record
from isu_bench.rig.physics.friction import seal_friction

SMOOTHING_WINDOW = 0.05  # of the excitation period: the Savitzky-Golay window for the wheel speed
NOISE_FLOOR = 1e-3  # of the friction's smoothing speed: velocity noise below it is left alone


@dataclass(frozen=True, eq=False)
class SpeedEstimate:
    """The wheel speed of a run and how it was obtained.

    Attributes
    ----------
    values : numpy.ndarray
        df/dt per sample [m/s].
    source : str
        How: the velocity column, smoothed or not, or the stroke differentiated.
    noise : float
        Estimated noise left on it [m/s].
    window_samples : int
        The Savitzky-Golay filter's window (0: none), the length over which its remaining noise
        is correlated (the fit's Newey-West lags follow it).
    """

    values: np.ndarray
    source: str
    noise: float
    window_samples: int

    def window(self, part: slice) -> "SpeedEstimate":
        """The estimate over some of the samples."""
        return SpeedEstimate(self.values[part], self.source, self.noise, self.window_samples)

    def as_tuple(self) -> tuple[np.ndarray, str, float, int]:
        return self.values, self.source, self.noise, self.window_samples


def estimate_speed(record: Record, *, smoothing_speed: float, longest: int | None = None) -> SpeedEstimate:
    """The wheel speed of a record (see the module notes); ``conditions["frequency_Hz"]`` sets the filter.

    ``longest`` caps the filter's window [samples]: a stroke that is not a sinusoid (a square-ish
    one) moves in transitions shorter than its period says, and a window of 5 % of the period
    would smooth its speed's peaks away.
    """
    t = record.data["time"]
    dt = np.diff(t)
    step = float(np.median(dt))
    period = 1.0 / record.conditions["frequency_Hz"]
    window = max(5, int(round(SMOOTHING_WINDOW * period / step)) | 1)
    if longest is not None:
        window = max(5, min(window, int(longest) | 1))
    window = min(window, len(t) if len(t) % 2 else len(t) - 1)
    uniform = np.max(np.abs(dt / step - 1.0)) < 0.01
    if record.has("velocity"):
        v = record.data["velocity"]
        header = record.columns["velocity_mm_s"].header
        sigma = noise_level(v)
        if sigma <= NOISE_FLOOR * smoothing_speed or window >= len(v) or not uniform:
            return SpeedEstimate(v, f"column {header}", sigma, 0)
        smooth = savgol_filter(v, window, 3)
        gain = float(np.linalg.norm(savgol_coeffs(window, 3)))
        return SpeedEstimate(smooth, f"column {header}, smoothed (Savitzky-Golay, cubic, {window} samples)",
                             sigma * gain, window)
    x = record.data["stroke"]
    if uniform:
        v = savgol_filter(x, window, 3, deriv=1, delta=step)
    else:
        v = np.gradient(savgol_filter(x, window, 3), t)
    gain = float(np.linalg.norm(savgol_coeffs(window, 3, deriv=1, delta=step)))
    return SpeedEstimate(v, f"stroke differentiated (Savitzky-Golay, cubic, {window} samples)", noise_level(x) * gain,
                         window)


def wheel_speed(record: Record, *, smoothing_speed: float) -> tuple[np.ndarray, str, float, int]:
    """The wheel speed [m/s], how it was obtained, its remaining noise [m/s], the filter's window [samples].

    The estimate conditioning attached to the record when there is one, else estimated here.
    """
    speed = record.speed if record.speed is not None else estimate_speed(record, smoothing_speed=smoothing_speed)
    return speed.as_tuple()


_HERMITE = np.polynomial.hermite.hermgauss(24)


def friction_basis(v, *, smoothing_speed, velocity_noise):
    """Seal friction per newton of Coulomb force, seen through a noisy velocity [-].

    ``E[tanh((v_m - e) / v_s)]`` with e ~ N(0, sigma^2) (Gauss-Hermite): what the friction is
    on average at a *measured* speed v_m. Without it, sensor noise of a tenth of v_s blurs the
    friction's sign change and biases F_c by several of its standard errors (errors in
    variables); with sigma = 0 it is ``tanh(v / v_s)``.
    """
    v = np.asarray(v, dtype=float)
    phi = seal_friction(v, coulomb_force=1.0, smoothing_speed=smoothing_speed)
    if velocity_noise <= 0:
        return phi
    near = np.abs(v) < 8.0 * (smoothing_speed + velocity_noise)
    nodes, weights = _HERMITE
    shifted = v[near, None] + np.sqrt(2.0) * velocity_noise * nodes[None, :]
    phi[near] = seal_friction(shifted, coulomb_force=1.0, smoothing_speed=smoothing_speed) @ weights / np.sqrt(np.pi)
    return phi
