"""Separating the damping force from what else the bench's load cell measures.

The bench measures the force at the wheel (compression positive)::

    F = F_spring(f) + F_loss(f, df/dt) + F_damper(f, df/dt) + F_friction(df/dt, f, p) + F_stops(f, df/dt)

and the damper fit needs ``F_damper``. How we take the others out, as a bench engineer
would with the unit's data sheet and the run's settings:

- **Spring.** The gas spring's wheel force is computed from the unit's model
  (:meth:`isu_bench.rig.model.Isu.spring`) at the run's pre-charges (sidecar, flags, or the unit's
  default) and the polytropic index of the run's excitation frequency
  (:meth:`isu_bench.rig.model.Isu.polytropic_index`, the storage part of the gas's complex index),
  and subtracted, with its **loss** part (:meth:`isu_bench.rig.model.Isu.spring_loss`: the pressure's
  lag behind the elastic polytrope, ``eta dp_e/dt``, from the same thermal law, odd in the
  wheel speed). Assumptions: the unit's spring geometry is right, the stroke is measured from
  the static position, and the excitation is centred there. The elastic spring force depends
  on the stroke alone, so it is the same in compression and rebound; the fit checks this
  afterwards (the *card symmetry check* in fit.json: the part of the residual that is even in
  velocity at the same stroke is what a wrong spring model leaves behind, the odd part is the
  damper's). A spring identified from stiffness runs plugs in here (:class:`IdentifiedSpring`):
  any object with ``forces(record, wheel_speed)`` (its wheel force and the gas pressure, or
  None without a spring model), ``centre_loss(conditions)`` and ``describe()`` can replace
  :class:`UnitSpring`.
- **Stops.** The unit's bump and rebound stop model (:meth:`isu_bench.rig.model.Isu.stops`) is
  subtracted; it is zero inside the travel, where the paper's damping test (+-80 mm of
  +-100 mm) stays. Samples that touch a stop are counted in the fit's notes.
- **Seal friction.** Not subtracted: it is fitted with the damper, with the twin's load law
  (:meth:`isu_bench.rig.model.Isu.friction_parts`): ``[F_c + dL/df (mu_p p A_seal + mu_g |F_lat|)]
  tanh(v / v_s)``, a preload F_c and a part pressed on by the main chamber's gas pressure p
  and the piston's side load. The two load coefficients act almost alike (both follow the
  pressure), so one is fitted, ``mu_p``, with ``mu_g`` held at the unit's ratio to it
  (:func:`load_ratio`). The pressure is the run's ``p_main`` column where it has one, else
  the spring model's (elastic plus loss); a ``p_main`` column more than :data:`PRESSURE_GAP`
  from the spring model's pressure is a warning (:func:`pressure_warnings`): the pre-charge or
  the stroke's zero is then not the bench's. Friction is odd in velocity like the damping force,
  and told apart from it by its shape: it is already full at a few mm/s where the damper's
  force is still small. ``friction="unit"`` takes the unit's coefficients instead and
  ``"none"`` leaves friction out (then it is counted into the damper, as Table 9's read-off
  does).

The wheel speed and the friction's basis come from :mod:`isu_bench.identify.io.signals`.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from isu_bench.identify.io.records import Record
from isu_bench.identify.io.signals import friction_basis, wheel_speed
from isu_bench.rig.model import Isu


class UnitSpring:
    """The gas spring of the unit file, at each run's pre-charges and excitation frequency."""

    def __init__(self, isu: Isu):
        self.isu = isu

    def forces(self, record: Record, wheel_speed, f=None) -> tuple[np.ndarray, np.ndarray]:
        """The spring's force at the wheel [N] and the main chamber's gas pressure [Pa], elastic and loss part.

        ``f``: the record's stroke, when the caller holds it read-only (the linkage is then kept).
        """
        c = record.conditions
        charges = {"precharge_main": c["precharge_main_MPa"] * 1e6, "precharge_sub": c["precharge_sub_MPa"] * 1e6}
        f, frequency = record.data["stroke"] if f is None else f, c["frequency_Hz"]
        state = self.isu.spring(f, m=self.isu.polytropic_index(frequency), centre=0.0, **charges)
        loss = self.isu.spring_loss(f, wheel_speed, frequency=frequency, centre=0.0, state=state, **charges)
        return (np.asarray(state.wheel_force + loss.wheel_force, dtype=float),
                np.asarray(state.p_main + loss.pressure, dtype=float))

    def centre_loss(self, conditions: dict) -> float:
        """The loss part's wheel force at mid-stroke per unit of wheel speed, at a run's conditions [N/(m/s)].

        It is odd in the speed and there where a card is read (Table 9), so a card the model
        predicts holds it.
        """
        loss = self.isu.spring_loss(np.zeros(1), np.ones(1), precharge_main=conditions["precharge_main_MPa"] * 1e6,
                                    precharge_sub=conditions["precharge_sub_MPa"] * 1e6,
                                    frequency=conditions["frequency_Hz"], centre=0.0)
        return float(loss.wheel_force[0])

    def describe(self) -> dict:
        return {
            "spring": "unit",
            "text": (
                "the gas spring of the unit file, with its loss part, at each run's pre-charges and at the polytropic "
                "index of its excitation frequency, subtracted from the measured force; the stroke is taken from the "
                "static position and the excitation as centred there"
            ),
            "unit": self.isu.unit.shipped or self.isu.unit.path.name,
        }


class NoSpring:
    """No spring taken out (``--spring none``): the bench's force is the damper's and what the model holds."""

    def forces(self, record, wheel_speed, f=None) -> tuple[np.ndarray, None]:
        return np.zeros(record.samples), None  # no spring model: the friction's load takes the unit's

    def centre_loss(self, conditions: dict) -> float:
        return 0.0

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
                f"(main) and {self.volumes[1] * 1e3:.5g} l (sub), m and the loss at each run's frequency from the law "
                f"fitted to them (gamma {self.gamma:.4g}, tau {self.tau:.4g} s), at the run's pre-charges; subtracted from "
                f"the measured force as exact (its uncertainty is not passed on to the damper's)"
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
    pressure : numpy.ndarray
        The main chamber's gas pressure the friction's load reads [Pa].
    pressure_gap : float or None
        The run's ``p_main`` column against the spring model's pressure, the median of their
        ratio less 1 (None without the column or without a spring model).
    load : numpy.ndarray
        The friction's load per unit of the pressure coefficient ``mu_p`` (with ``mu_g`` at
        :func:`load_ratio` times it), without the speed's shape [N]; :attr:`load_basis` with it.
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
    pressure: np.ndarray
    pressure_gap: float | None
    load: np.ndarray
    velocity_source: str
    velocity_noise: float
    filter_window: int
    stop_samples: int

    @property
    def arm_speed(self) -> np.ndarray:
        return self.lever * self.wheel_speed

    @cached_property
    def load_basis(self) -> np.ndarray:
        """Friction per unit of mu_p [N]: the load times the friction's shape."""
        return self.load * self.friction_basis


PRESSURE_GAP = 0.02  # a p_main column this far from the spring model's pressure: the spring taken out is not the bench's


def pressure_warnings(separated) -> list[str]:
    """Runs whose ``p_main`` column disagrees with the spring taken out: the pre-charge or the stroke's zero is off."""
    far = [s for s in separated if s.pressure_gap is not None and abs(s.pressure_gap) > PRESSURE_GAP]
    if not far:
        return []
    worst = max(far, key=lambda s: abs(s.pressure_gap))
    return [f"{len(far)} run(s) whose p_main column is more than {PRESSURE_GAP * 100:g} % from the spring model's pressure "
            f"(worst {worst.record.path.name}: {worst.pressure_gap:+.1%}): the pre-charge (--precharge-main-mpa, the "
            f"sidecar's) or the stroke's zero is not the bench's, and the spring taken out of the force is off by as "
            f"much"]


STOPS_TEXT = "the unit's bump and rebound stop model subtracted; it is zero inside the travel"
READER_TEXT = (
    "The load cell at the wheel measures the gas spring, the damper, the seal friction and, at the ends of the travel, "
    "the stops, all together. Before the damper is fitted, the gas spring's force is computed at each run's pre-charges "
    "and at the polytropic index of its excitation frequency, with the small part that lags the elastic force (the "
    "gas's loss), and subtracted; so is the stops' force, which is zero inside the travel. The spring's elastic force "
    "depends on the stroke alone and is the same in compression and in rebound, so a wrong spring leaves behind a part "
    "of the residual that is even in velocity at the same stroke: the fit reports it (the card symmetry check). The "
    "seal friction is not subtracted but fitted with the damper: it is already at full strength at a few millimetres "
    "per second, where the damper's force is still small, and that is how the two are told apart. Where a run has a "
    "main chamber pressure column, it is compared with the spring model's pressure; a gap of more than "
    f"{PRESSURE_GAP:.0%} is a warning, since the pre-charge or the stroke's zero is then not the bench's."
)
READER_TEXT_NO_UNIT = (
    "Without a unit description there is no gas spring or stop model to take out: the model is fitted to the force as "
    "the load cell measured it, and its constant force and linear stiffness take up a gas force and a stiffness in "
    "parallel. The friction is fitted with the model."
)


def load_ratio(unit) -> float:
    """mu_g / mu_p of the unit, held in the fit (0 when the unit's mu_p is 0: the pressure part alone)."""
    fr = unit.friction
    return float(fr.side_load_coefficient / fr.pressure_coefficient) if fr.pressure_coefficient > 0 else 0.0


def load_basis(isu: Isu, f, pressure, shape) -> np.ndarray:
    """Friction per unit of mu_p [N]: the twin's load law at ``pressure``, times the friction's shape ``shape``."""
    parts = isu.friction_parts(np.ones_like(np.asarray(f, dtype=float)), f=f, pressure=pressure)
    tanh_one = float(np.tanh(1.0 / isu.unit.friction.smoothing_speed))  # the parts' own shape at 1 m/s
    load = (parts["pressure_coefficient"] + load_ratio(isu.unit) * parts["side_load_coefficient"]) / tanh_one
    return np.asarray(load * shape, dtype=float)


def separate(record: Record, isu: Isu, spring) -> Separated:
    """Take the spring and stop forces out of a damping or stiffness record (see the module notes)."""
    f = record.data["stroke"].view()
    f.setflags(write=False)  # read-only: the unit's linkage at f is computed once for the spring, friction and lever
    fr = isu.unit.friction
    v, how, sigma, window = wheel_speed(record, smoothing_speed=fr.smoothing_speed)
    spring_force, model = spring.forces(record, v, f)
    stop_force = np.asarray(isu.stops(f, v), dtype=float)
    gap = None
    if "p_main" in record.data:
        pressure = np.asarray(record.data["p_main"], dtype=float)
        if model is not None:
            gap = float(np.median(pressure / np.maximum(model, 1.0)) - 1.0)
    else:
        pressure = UnitSpring(isu).forces(record, v, f)[1] if model is None else model
    return Separated(
        record=record,
        wheel_speed=v,
        lever=np.asarray(isu.damper_lever(f), dtype=float),
        spring=spring_force,
        stops=stop_force,
        target=record.data["force"] - spring_force - stop_force,
        friction_basis=friction_basis(v, smoothing_speed=fr.smoothing_speed, velocity_noise=sigma),
        pressure=pressure,
        pressure_gap=gap,
        load=load_basis(isu, f, pressure, 1.0),
        velocity_source=how,
        velocity_noise=sigma,
        filter_window=window,
        stop_samples=int(np.count_nonzero(stop_force)),
    )
