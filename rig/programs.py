"""The bench's test programs: damping, stiffness and valve flow tests (Section 4.1 of [1]).

A program is a list of :class:`RunSpec` (one run's conditions, in the units the bench and
the run files state them). :func:`simulate` runs one on the twin and returns what the
bench's sensors record. Every run is computed in one vectorised pass: a whole damping
campaign takes a fraction of a second.

Damping and stiffness runs
--------------------------
The wheel follows ``f(t) = A w(t) sin(2 pi f0 t)`` about the static position, where the
envelope w rises smoothly from 0 to 1 over the first cycle (a fade-in, as a bench does, so
that the run starts at rest) and stays 1; the run ends after ``cycles`` cycles at the static
position. Table 9's read-off skips that first cycle.

- damping runs: spring + damper + friction + stops at the wheel; the oil heats with the
  dissipated power, held by the bench's temperature control (``thermal="controlled"``) or
  held exactly at the set point (``thermal="ideal"``);
- stiffness runs: the vane damper is decoupled from the elbow, as for the paper's stiffness
  test ("the dynamic characteristic without damping"), so the force is spring + friction +
  stops; the gas's polytropic index follows the excitation frequency.

Valve runs
----------
The valve on a flow bench at each opening of the table, each pressure difference held for
``hold_s`` seconds; flow from Eq. (38) (no temperature derating, as the paper says).
"""

from __future__ import annotations

import zlib
from dataclasses import asdict, dataclass, field
from functools import lru_cache

import numpy as np

from rig.errors import ProgramError
from rig.layout import PROGRAMS
from rig.model import Isu
from rig.paper import test_conditions
from rig.physics import thermal
from rig.sensors import measure
from rig.unit import valve_coefficient

DAMPING_PRECHARGE_MAIN_MPA = 7.1  # the paper does not state it for the damping test
STIFFNESS_TEMPERATURE_C = 20.0  # ambient; the paper does not state it
STIFFNESS_AMPLITUDE_MM = 90.0  # the paper does not state it; 90 of the 100 mm each side
VALVE_DP_MPA = (1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 10.0)


@dataclass(frozen=True)
class RunSpec:
    """One run's conditions, in the units of the run files' sidecar.

    Attributes
    ----------
    program : str
        ``"damping"``, ``"stiffness"`` or ``"valve"``.
    temperature_C : float
        Oil temperature set point [C].
    current_A : float
        Valve control current [A] (0 for stiffness and valve runs).
    amplitude_mm, frequency_Hz : float
        Sinusoidal wheel travel about the static position (0 for valve runs).
    precharge_main_MPa, precharge_sub_MPa : float
        Gas pre-charges.
    cycles : int
        Number of cycles including the fade-in cycle (damping and stiffness).
    openings_mm, dp_MPa : tuple of float
        Valve openings and pressure differences (valve runs).
    hold_s : float
        Time each valve pressure difference is held [s].
    """

    program: str
    temperature_C: float
    current_A: float = 0.0
    amplitude_mm: float = 0.0
    frequency_Hz: float = 0.0
    precharge_main_MPa: float = DAMPING_PRECHARGE_MAIN_MPA
    precharge_sub_MPa: float = 11.0
    cycles: int = 0
    openings_mm: tuple = field(default=())
    dp_MPa: tuple = field(default=())
    hold_s: float = 0.0

    @property
    def stem(self) -> str:
        """File stem naming the run's conditions, e.g. ``damping_T030C_I1.20A_F0.955Hz``."""
        if self.program == "damping":
            return f"damping_T{self.temperature_C:05.1f}C_I{self.current_A:.2f}A_F{self.frequency_Hz:.3f}Hz".replace(".0C", "C")
        if self.program == "stiffness":
            return f"stiffness_P{self.precharge_main_MPa:04.1f}MPa_F{self.frequency_Hz:.3f}Hz"
        return f"valve_T{self.temperature_C:05.1f}C".replace(".0C", "C")

    def conditions(self) -> dict:
        """The sidecar's condition keys."""
        d = asdict(self)
        d["openings_mm"] = list(self.openings_mm)
        d["dp_MPa"] = list(self.dp_MPa)
        return d

    @classmethod
    def from_conditions(cls, d: dict) -> "RunSpec":
        keys = {k: d[k] for k in cls.__dataclass_fields__ if k in d}
        keys["openings_mm"] = tuple(keys.get("openings_mm", ()))
        keys["dp_MPa"] = tuple(keys.get("dp_MPa", ()))
        return cls(**keys)

    def duration_s(self, rate_hz: float) -> float:
        """Length of the run's record [s]."""
        return len(sample_times(self, rate_hz)) / rate_hz


def damping_plan(*, temperatures=None, currents=None, amplitude_mm=None, frequencies=None, cycles=10,
                 precharge_main_MPa=DAMPING_PRECHARGE_MAIN_MPA, precharge_sub_MPa=None):
    """The damping test of Section 4.1: every temperature x current x frequency (defaults: the paper's 4 x 6 x 1)."""
    tc = test_conditions()
    d = tc["damping"]
    temps = d["temperatures_C"] if temperatures is None else temperatures
    curr = d["currents_A"] if currents is None else currents
    freqs = [d["frequency_Hz"]] if frequencies is None else frequencies
    return [
        RunSpec(
            "damping",
            temperature_C=float(t),
            current_A=float(i),
            amplitude_mm=float(d["amplitude_mm"] if amplitude_mm is None else amplitude_mm),
            frequency_Hz=float(fr),
            precharge_main_MPa=float(precharge_main_MPa),
            precharge_sub_MPa=float(tc["stiffness"]["precharge_sub_MPa"] if precharge_sub_MPa is None else precharge_sub_MPa),
            cycles=int(cycles),
        )
        for t in temps
        for i in curr
        for fr in freqs
    ]


def stiffness_plan(*, precharges=None, frequencies=None, amplitude_mm=STIFFNESS_AMPLITUDE_MM, cycles=3,
                   precharge_sub_MPa=None, temperature_C=STIFFNESS_TEMPERATURE_C):
    """The stiffness test of Section 4.1: every main pre-charge x frequency (defaults: the paper's 4 x 4)."""
    s = test_conditions()["stiffness"]
    pre = s["precharges_main_MPa"] if precharges is None else precharges
    freqs = s["frequencies_Hz"] if frequencies is None else frequencies
    return [
        RunSpec(
            "stiffness",
            temperature_C=float(temperature_C),
            amplitude_mm=float(amplitude_mm),
            frequency_Hz=float(fr),
            precharge_main_MPa=float(p),
            precharge_sub_MPa=float(s["precharge_sub_MPa"] if precharge_sub_MPa is None else precharge_sub_MPa),
            cycles=int(cycles),
        )
        for p in pre
        for fr in freqs
    ]


def valve_plan(*, temperatures=None, openings=None, dp_MPa=VALVE_DP_MPA, hold_s=0.25):
    """Valve flow tests at Table 3's openings, one run per temperature (default: the damping test's)."""
    tc = test_conditions()
    temps = tc["damping"]["temperatures_C"] if temperatures is None else temperatures
    opens = tc["valve"]["openings_mm"] if openings is None else openings
    return [
        RunSpec(
            "valve",
            temperature_C=float(t),
            openings_mm=tuple(float(o) for o in opens),
            dp_MPa=tuple(float(p) for p in dp_MPa),
            hold_s=float(hold_s),
        )
        for t in temps
    ]


def check_spec(isu: Isu, spec: RunSpec) -> None:
    """Refuse conditions the bench or the unit cannot run, naming the condition and the valid range."""
    u = isu.unit
    if spec.program not in PROGRAMS:
        raise ProgramError(f"program {spec.program!r} is not one of {', '.join(PROGRAMS)}", condition="program")
    t_lo, t_hi = u.temperature_range
    if not t_lo <= spec.temperature_C <= t_hi:
        raise ProgramError(f"temperature {spec.temperature_C:g} C is outside the unit's range {t_lo:g} to {t_hi:g} C",
                           condition="temperature_C")
    if spec.program == "valve":
        table = u.valve.flow_table.opening
        for o in spec.openings_mm:
            if not table[0] * 1e3 <= o <= table[-1] * 1e3:
                raise ProgramError(f"valve opening {o:g} mm is outside the valve table {table[0] * 1e3:g} to {table[-1] * 1e3:g} mm",
                                   condition="openings_mm")
        if not spec.openings_mm or not spec.dp_MPa:
            raise ProgramError("a valve run needs at least one opening and one pressure difference", condition="levels")
        if any(not 0 < p <= u.gas_spring.max_pressure / 1e6 for p in spec.dp_MPa):
            raise ProgramError(f"valve pressure differences must lie in (0, {u.gas_spring.max_pressure / 1e6:g}] MPa",
                               condition="dp_MPa")
        if spec.hold_s <= 0:
            raise ProgramError("hold_s must be positive", condition="hold_s")
        return
    lo, hi = u.travel_range
    if not 0 < spec.amplitude_mm <= min(-lo, hi) * 1e3:
        raise ProgramError(f"amplitude {spec.amplitude_mm:g} mm is outside 0 to {min(-lo, hi) * 1e3:g} mm (the unit's travel)",
                           condition="amplitude_mm")
    if not 0 < spec.frequency_Hz <= 10.0:
        raise ProgramError(f"frequency {spec.frequency_Hz:g} Hz is outside the bench's range (0, 10] Hz",
                           condition="frequency_Hz")
    if spec.cycles < 2:
        raise ProgramError(f"cycles = {spec.cycles}: at least 2 (the first is the fade-in)", condition="cycles")
    if not 0 <= spec.current_A <= u.valve.max_current:
        raise ProgramError(f"current {spec.current_A:g} A is outside 0 to {u.valve.max_current:g} A", condition="current_A")
    g = u.gas_spring
    for name, value, lo_, hi_ in (
        ("precharge_main", spec.precharge_main_MPa, g.precharge_main_min, g.precharge_main_max),
        ("precharge_sub", spec.precharge_sub_MPa, g.precharge_sub_min, g.precharge_sub_max),
    ):
        if not lo_ / 1e6 <= value <= hi_ / 1e6:
            raise ProgramError(f"{name} {value:g} MPa is outside the unit's range {lo_ / 1e6:g} to {hi_ / 1e6:g} MPa",
                               condition=f"{name}_MPa")


def run_seed(seed: int, spec: RunSpec) -> np.random.SeedSequence:
    """The noise seed of one run: the campaign's seed and the run's stem, so any run can be redone alone."""
    return np.random.SeedSequence(entropy=int(seed), spawn_key=(zlib.crc32(spec.stem.encode()),))


def sample_times(spec: RunSpec, rate_hz: float) -> np.ndarray:
    """Sample times of a run [s]."""
    if spec.program == "valve":
        n = int(round(spec.hold_s * rate_hz)) * len(spec.openings_mm) * len(spec.dp_MPa)
    else:
        n = int(round(spec.cycles * rate_hz / spec.frequency_Hz)) + 1
    return np.arange(n) / rate_hz


def wheel_motion(spec: RunSpec, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Wheel travel [m] and velocity [m/s] of a sinusoidal run with its one-cycle fade-in."""
    A = spec.amplitude_mm * 1e-3
    f0 = spec.frequency_Hz
    w0 = 2 * np.pi * f0
    ramp = np.clip(t * f0, 0.0, 1.0)
    envelope = 0.5 * (1.0 - np.cos(np.pi * ramp))
    d_envelope = np.where(t * f0 < 1.0, 0.5 * np.pi * f0 * np.sin(np.pi * ramp), 0.0)
    travel = A * envelope * np.sin(w0 * t)
    speed = A * (d_envelope * np.sin(w0 * t) + envelope * w0 * np.cos(w0 * t))
    return travel, speed


@dataclass(frozen=True)
class RunData:
    """A simulated run: what the sensors recorded (column -> values in the column's unit)."""

    spec: RunSpec
    columns: dict
    rate_hz: float
    noise: float
    seed: int
    thermal: str


def simulate(isu: Isu, spec: RunSpec, *, rate_hz=1000.0, noise=1.0, seed=0, thermal_model="controlled") -> RunData:
    """Run one test on the twin.

    Parameters
    ----------
    isu : Isu
        The unit's physics.
    spec : RunSpec
        The run's conditions (checked with :func:`check_spec`).
    rate_hz : float, keyword-only
        Sample rate [Hz].
    noise : float, keyword-only
        Sensor noise scale (0 = ideal sensors).
    seed : int, keyword-only
        Campaign seed (see :func:`run_seed`).
    thermal_model : {"controlled", "ideal"}, keyword-only
        Oil heating held by the bench's control, or the oil held exactly at the set point.

    Returns
    -------
    RunData
    """
    check_spec(isu, spec)
    if not 1.0 <= rate_hz <= 100e3:
        raise ProgramError(f"rate {rate_hz:g} Hz is outside 1 Hz to 100 kHz")
    if noise < 0:
        raise ProgramError(f"noise {noise:g} must be 0 or more")
    if thermal_model not in ("controlled", "ideal"):
        raise ProgramError(f"thermal model {thermal_model!r} is not 'controlled' or 'ideal'")
    rng = np.random.default_rng(run_seed(seed, spec))
    t = sample_times(spec, rate_hz)
    if spec.program == "valve":
        si = _valve_signals(isu, spec, t, rate_hz)
    else:
        si = _motion_signals(isu, spec, t, rate_hz, thermal_model)
    return RunData(spec=spec, columns=measure(si, noise=noise, rng=rng), rate_hz=rate_hz, noise=noise,
                   seed=int(seed), thermal=thermal_model)


def damping_signals(isu: Isu, f, v, temperature, current, dt, *, thermal_model="controlled", lever=None):
    """Damper pressure, damper wheel force and oil temperature along a motion history.

    With ``thermal_model="controlled"`` the oil temperature follows the dissipated power
    (:func:`rig.physics.thermal.oil_temperature`); the coupling (the coefficients depend on
    the temperature the power sets) is solved by fixed-point passes, the first at the set
    point; two more are enough for the fraction of a kelvin the bench's control lets the
    oil drift. ``lever`` is :meth:`Isu.damper_lever` at f, when already known.
    """
    th = isu.unit.thermal
    lever = isu.damper_lever(f) if lever is None else lever
    arm_speed = lever * v
    T = float(temperature)
    passes = 3 if thermal_model == "controlled" else 1
    for k in range(passes):
        dp = isu.vane_pressure(arm_speed, T, current)
        force = isu.damper_wheel_force(f, dp, lever=lever)
        if k < passes - 1:
            power = (force + isu.friction(v)) * v
            T = thermal.oil_temperature(
                power, dt=dt, set_point=temperature, heat_capacity=th.heat_capacity, conductance=th.conductance
            )
    return dp, force, np.broadcast_to(T, np.shape(f)).astype(float)


@lru_cache(maxsize=16)
def _motion(isu: Isu, amplitude_mm, frequency_Hz, cycles, rate_hz, precharge_main_MPa, precharge_sub_MPa):
    """Everything of a sinusoidal run that does not depend on temperature or current (shared by a campaign's runs)."""
    spec = RunSpec("damping", 0.0, amplitude_mm=amplitude_mm, frequency_Hz=frequency_Hz, cycles=cycles)
    t = sample_times(spec, rate_hz)
    f, v = wheel_motion(spec, t)
    spring = isu.spring(f, precharge_main=precharge_main_MPa * 1e6, precharge_sub=precharge_sub_MPa * 1e6,
                        m=isu.polytropic_index(frequency_Hz), centre=0.0)
    passive = spring.wheel_force + isu.friction(v) + isu.stops(f, v)
    out = (t, f, v, passive, spring.p_main, spring.p_sub, isu.damper_lever(f))
    for a in out:
        a.setflags(write=False)
    return out


def _motion_signals(isu: Isu, spec: RunSpec, t, rate_hz, thermal_model):
    t, f, v, passive, p_main, p_sub, lever = _motion(
        isu, spec.amplitude_mm, spec.frequency_Hz, spec.cycles, rate_hz, spec.precharge_main_MPa, spec.precharge_sub_MPa
    )
    if spec.program == "damping":
        _, damper, T = damping_signals(
            isu, f, v, spec.temperature_C, spec.current_A, 1.0 / rate_hz, thermal_model=thermal_model, lever=lever
        )
        force = passive + damper
    else:
        force = passive
        T = np.full_like(t, spec.temperature_C)
    return {
        "time_s": t,
        "stroke_mm": f,
        "force_kN": force,
        "temperature_C": T,
        "current_A": np.full_like(t, spec.current_A),
        "velocity_mm_s": v,
        "p_main_MPa": p_main,
        "p_sub_MPa": p_sub,
    }


def _valve_signals(isu: Isu, spec: RunSpec, t, rate_hz):
    per_level = int(round(spec.hold_s * rate_hz))
    openings = np.repeat(np.asarray(spec.openings_mm) * 1e-3, per_level * len(spec.dp_MPa))
    dp = np.tile(np.repeat(np.asarray(spec.dp_MPa) * 1e6, per_level), len(spec.openings_mm))
    c_v = valve_coefficient(isu.unit, openings)
    flow = c_v * np.sqrt(dp)  # Eq. (38); no temperature derating
    return {
        "time_s": t,
        "opening_mm": openings,
        "dp_MPa": dp,
        "flow_l_min": flow,
        "temperature_C": np.full_like(t, spec.temperature_C),
    }
