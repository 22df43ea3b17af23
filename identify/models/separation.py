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
  stiffness runs plugs in here (:class:`IdentifiedSpring`): any object with
  ``wheel_force(record)`` and ``describe()`` can replace :class:`UnitSpring`.
- **Stops.** The unit's bump and rebound stop model (:meth:`rig.model.Isu.stops`) is
  subtracted; it is zero inside the travel, where the paper's damping test (+-80 mm of
  +-100 mm) stays. Samples that touch a stop are counted in the fit's notes.
- **Seal friction.** Not subtracted: it is fitted with the damper, as a Coulomb force
  ``F_c tanh(v / v_s)`` at the wheel (:func:`rig.physics.friction.seal_friction`) with the
  unit's smoothing speed v_s, one F_c for all runs. It is odd in velocity like the damping
  force, and told apart from it by its shape: it is already full at a few mm/s where the
  damper's force is still small. ``friction="unit"`` takes the unit's F_c instead and
  ``"none"`` leaves it out (then it is counted into the damper, as Table 9's read-off does).

The wheel speed and the friction's basis come from :mod:`identify.io.signals`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from identify.io.records import Record
from identify.io.signals import friction_basis, wheel_speed
from rig.model import Isu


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
            "unit": self.isu.unit.shipped or self.isu.unit.path.name,
        }


class NoSpring:
    """No spring taken out (``--spring none``): the bench's force is the damper's and what the model holds."""

    def wheel_force(self, record) -> np.ndarray:
        return np.zeros(record.samples)

    def describe(self) -> dict:
        return {"spring": "none", "text": "no spring taken out of the measured force (--spring none)"}


def identified_spring(fit, law: dict):
    """The identified spring for the damper fit (gas volumes, and m(f) from the law), or the reason there is none."""
    if not law.get("estimates") or any(e.stderr is None for e in law["estimates"]):
        reason = law.get("reason") or "the law m(f) is not identified from the stiffness runs' frequencies"
        return None, reason
    gamma, tau = (e.value for e in law["estimates"])
    return IdentifiedSpring(fit, gamma=gamma, thermal_time_constant=tau), None


class IdentifiedSpring(UnitSpring):
    """The gas spring identified from stiffness runs, at each damping run's pre-charges and frequency."""

    def __init__(self, fit, *, gamma: float, thermal_time_constant: float):
        super().__init__(Isu(fit.identified_unit(gamma=gamma, thermal_time_constant=thermal_time_constant)))
        self.volumes = fit.gas_volumes
        self.gamma, self.tau = gamma, thermal_time_constant
        self.files = [r.record.path.name for r in fit.setup.runs]

    def describe(self) -> dict:
        return {
            "spring": "stiffness runs",
            "text": (
                f"gas spring identified from {len(self.files)} stiffness run(s): gas volumes {self.volumes[0] * 1e3:.5g} l "
                f"(main) and {self.volumes[1] * 1e3:.5g} l (sub), m at each run's frequency from the law fitted to them "
                f"(gamma {self.gamma:.4g}, tau {self.tau:.4g} s), at the run's pre-charges; subtracted from the measured "
                f"force as exact (its uncertainty is not passed on to the damper's)"
            ),
            "runs": self.files,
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
