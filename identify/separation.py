"""Separating the damping force from what else the bench's load cell measures.

The bench measures the force at the wheel (compression positive)::

    F = F_spring(f) + F_damper(f, df/dt) + F_friction(df/dt) + F_stops(f, df/dt)

and the damper fit needs ``F_damper``. How we take the others out, as a bench engineer
would with the unit's data sheet and the run's settings:

- **Spring.** The gas spring's wheel force is computed from the unit's model
  (:meth:`rig.model.Isu.spring`) at the run's pre-charges (sidecar, flags, or the unit's
  default) and the polytropic index of the run's excitation frequency
  (:meth:`rig.model.Isu.polytropic_index`), and subtracted. Assumptions: the unit's spring
  geometry is right, the stroke is measured from the static position, and the excitation
  is centred there. The spring force depends on the stroke alone, so it is the same in
  compression and rebound; the fit checks this afterwards (the *card symmetry check* in
  fit.json: the part of the residual that is even in velocity at the same stroke is what a
  wrong spring model leaves behind, the odd part is the damper's). A spring identified from
  stiffness runs (issue 6) plugs in here: any object with ``wheel_force(record)`` and
  ``describe()`` can replace :class:`UnitSpring`.
- **Stops.** The unit's bump and rebound stop model (:meth:`rig.model.Isu.stops`) is
  subtracted; it is zero inside the travel, where the paper's damping test (+-80 mm of
  +-100 mm) stays. Samples that touch a stop are counted in the fit's notes.
- **Seal friction.** Not subtracted: it is fitted with the damper, as a Coulomb force
  ``F_c tanh(v / v_s)`` at the wheel (:func:`rig.physics.friction.seal_friction`) with the
  unit's smoothing speed v_s, one F_c for all runs. It is odd in velocity like the damping
  force, and told apart from it by its shape: it is already full at a few mm/s where the
  damper's force is still small. ``friction="unit"`` takes the unit's F_c instead and
  ``"none"`` leaves it out (then it is counted into the damper, as Table 9's read-off does).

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
standard errors allow for (a Newey-West covariance, :mod:`identify.stats`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.signal import savgol_coeffs, savgol_filter

from identify.data import Record
from rig.model import Isu
from rig.physics.friction import seal_friction

SMOOTHING_WINDOW = 0.05  # of the excitation period: the Savitzky-Golay window for the wheel speed
NOISE_FLOOR = 1e-3  # of the friction's smoothing speed: velocity noise below it is left alone


class UnitSpring:
    """The gas spring of the unit file, at each run's pre-charges and excitation frequency."""

    def __init__(self, isu: Isu):
        self.isu = isu

    def wheel_force(self, record: Record) -> np.ndarray:
        c = record.conditions
        m = self.isu.polytropic_index(c["frequency_Hz"])
        state = self.isu.spring(
            record.data["stroke"], precharge_main=c["precharge_main_MPa"] * 1e6, precharge_sub=c["precharge_sub_MPa"] * 1e6,
            m=m, centre=0.0,
        )
        return np.asarray(state.wheel_force, dtype=float)

    def describe(self) -> dict:
        return {
            "spring": "unit",
            "text": (
                "gas spring of the unit file (rig.model.Isu.spring) at each run's pre-charges and the polytropic index of "
                "its excitation frequency, subtracted from the measured force; stroke from the static position, "
                "excitation centred there"
            ),
            "unit_file": str(self.isu.unit.path),
        }


@dataclass(frozen=True, eq=False)
class Separated:
    """A damping record reduced to the damper model's inputs (arrays per sample, SI).

    Attributes
    ----------
    record : Record
    wheel_speed : numpy.ndarray
        df/dt [m/s].
    lever : numpy.ndarray
        Damper arm-end speed per wheel speed, also wheel force per damper force [-].
    spring, stops : numpy.ndarray
        The forces taken out [N].
    target : numpy.ndarray
        Measured force minus spring and stops: the damper's and the friction's force [N].
    friction_basis : numpy.ndarray
        Friction per newton of Coulomb force, tanh(v / v_s) [-].
    velocity_source : str
    velocity_noise : float
        Estimated noise left on the wheel speed [m/s].
    filter_window : int
        Samples of the Savitzky-Golay filter on the speed (0: none), the length over which
        its remaining noise is correlated.
    stop_samples : int
        Samples where a stop acts.
    """

    record: Record
    wheel_speed: np.ndarray
    lever: np.ndarray
    spring: np.ndarray
    stops: np.ndarray
    target: np.ndarray
    friction_basis: np.ndarray
    velocity_source: str
    velocity_noise: float
    filter_window: int
    stop_samples: int

    @property
    def arm_speed(self) -> np.ndarray:
        return self.lever * self.wheel_speed


def wheel_speed(record: Record, *, smoothing_speed: float) -> tuple[np.ndarray, str, float, int]:
    """The wheel speed [m/s], how it was obtained, its remaining noise [m/s], the filter's window [samples]."""
    t = record.data["time"]
    dt = np.diff(t)
    step = float(np.median(dt))
    period = 1.0 / record.conditions["frequency_Hz"]
    window = max(5, int(round(SMOOTHING_WINDOW * period / step)) | 1)
    window = min(window, len(t) if len(t) % 2 else len(t) - 1)
    uniform = np.max(np.abs(dt / step - 1.0)) < 0.01
    if record.has("velocity"):
        v = record.data["velocity"]
        header = record.columns["velocity_mm_s"].header
        sigma = noise_level(v)
        if sigma <= NOISE_FLOOR * smoothing_speed or window >= len(v) or not uniform:
            return v, f"column {header}", sigma, 0
        smooth = savgol_filter(v, window, 3)
        gain = float(np.linalg.norm(savgol_coeffs(window, 3)))
        return smooth, f"column {header}, smoothed (Savitzky-Golay, cubic, {window} samples)", sigma * gain, window
    x = record.data["stroke"]
    if uniform:
        v = savgol_filter(x, window, 3, deriv=1, delta=step)
    else:
        v = np.gradient(savgol_filter(x, window, 3), t)
    gain = float(np.linalg.norm(savgol_coeffs(window, 3, deriv=1, delta=step)))
    return v, f"stroke differentiated (Savitzky-Golay, cubic, {window} samples)", noise_level(x) * gain, window


def noise_level(x) -> float:
    """Standard deviation of white noise on a smooth signal, from its third differences (robust, MAD).

    A signal sampled densely changes its third difference by far less than the noise does
    (Var(d3 e) = 20 sigma^2), so the median absolute third difference measures the noise.
    """
    d3 = np.diff(np.asarray(x, dtype=float), 3)
    if d3.size == 0:
        return 0.0
    return float(1.4826 * np.median(np.abs(d3 - np.median(d3))) / np.sqrt(20.0))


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


def separate(record: Record, isu: Isu, spring) -> Separated:
    """Take the spring and stop forces out of a damping record (see the module notes)."""
    f = record.data["stroke"]
    fr = isu.unit.friction
    v, how, sigma, window = wheel_speed(record, smoothing_speed=fr.smoothing_speed)
    spring_force = spring.wheel_force(record)
    stop_force = np.asarray(isu.stops(f, v), dtype=float)
    return Separated(
        record=record,
        wheel_speed=v,
        lever=np.asarray(isu.damper_lever(f), dtype=float),
        spring=spring_force,
        stops=stop_force,
        target=record.data["force"] - spring_force - stop_force,
        friction_basis=friction_basis(v, smoothing_speed=fr.smoothing_speed, velocity_noise=sigma),
        velocity_source=how,
        velocity_noise=sigma,
        filter_window=window,
        stop_samples=int(np.count_nonzero(stop_force)),
    )
