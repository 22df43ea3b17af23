"""The bench's test programs on the twin: :func:`simulate` runs one run and returns what the bench's sensors record.

A program's run is a :class:`isu_bench.rig.runspec.RunSpec` (one run's conditions, in the units the
bench and the run files state them); its program (:mod:`isu_bench.rig.programs.registry`) builds
the paper's plans and says how the twin computes it (its ``signals``, which call the functions
here). Every run is computed in one vectorised pass: a whole damping campaign takes a fraction
of a second.

Runs that drive the wheel (damping, stiffness)
----------------------------------------------
The wheel follows the program's path (:meth:`isu_bench.rig.programs.base.MotionProgram.wheel`:
``f(t) = A w(t) sin(2 pi f0 t)`` about the static position, where the envelope w rises smoothly
from 0 to 1 over the first cycle, a fade-in, as a bench does, so that the run starts at rest,
and stays 1; the run ends after ``cycles`` cycles at the static position). Table 9's read-off
skips that first cycle. :func:`motion_signals` computes the force at the wheel:

- with the damper (a damping run): spring (elastic and loss part) + damper + friction + stops at
  the wheel; the damper's oil heats with the power the damper dissipates, held by the bench's
  temperature control (``thermal="controlled"``) or held exactly at the set point
  (``thermal="ideal"``). The seal friction's heat goes into the actuating cylinder, whose
  oil is the gas spring's, not the damper's: the two share no oil, so it is kept out of the
  damper's temperature;
- without it (a stiffness run): the vane damper is decoupled from the elbow, as for the paper's
  stiffness test ("the dynamic characteristic without damping"), so the force is spring
  (elastic and loss part) + friction + stops; the gas's complex polytropic index follows the
  excitation frequency.

The seal friction follows the main chamber's gas pressure (elastic plus loss part, the
``p_main_MPa`` column) and the piston's side load at that pressure.

Valve runs
----------
The valve on a flow bench at each opening of the table, each pressure difference held for
``hold_s`` seconds; flow from Eq. (38) (no temperature derating, as the paper says):
:func:`valve_signals`.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from isu_bench.rig.errors import ProgramError
from isu_bench.rig.layout import THERMAL_MODELS
from isu_bench.rig.model import Isu
from isu_bench.rig.physics import gas_spring, thermal
from isu_bench.rig.programs.registry import get as program_of
from isu_bench.rig.runspec import RunSpec, check_noise, check_rate, check_spec, run_seed, sample_times
from isu_bench.rig.sensors import measure
from isu_bench.rig.unit import valve_coefficient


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
        Sensor noise scale, 0 (ideal sensors) to :data:`isu_bench.rig.layout.NOISE_MAX`.
    seed : int, keyword-only
        Campaign seed (see :func:`run_seed`).
    thermal_model : {"controlled", "ideal"}, keyword-only
        Oil heating held by the bench's control, or the oil held exactly at the set point.

    Returns
    -------
    RunData
    """
    check_rate(rate_hz)
    check_noise(noise)
    check_spec(isu.unit, spec, rate_hz=rate_hz)  # the conditions, and the sample count the machine can hold
    if thermal_model not in THERMAL_MODELS:
        raise ProgramError(f"thermal model {thermal_model!r} is not one of {', '.join(THERMAL_MODELS)}")
    rng = np.random.default_rng(run_seed(seed, spec))
    t = sample_times(spec, rate_hz)
    si = program_of(spec.program).signals(isu, spec, t, rate_hz, thermal_model)
    return RunData(spec=spec, columns=measure(si, noise=noise, rng=rng), rate_hz=rate_hz, noise=noise,
                   seed=int(seed), thermal=thermal_model)


def damping_signals(isu: Isu, f, v, temperature, current, dt, *, thermal_model="controlled", lever=None):
    """Damper pressure, damper wheel force and oil temperature along a motion history.

    With ``thermal_model="controlled"`` the oil temperature follows the dissipated power
    (:func:`isu_bench.rig.physics.thermal.oil_temperature`); the coupling (the coefficients depend on
    the temperature the power sets) is solved by fixed-point passes, the first at the set
    point; two more are enough for the fraction of a kelvin the bench's control lets the
    oil drift. The power is the damper's alone, ``F_damper v`` (the seal friction heats the
    actuating cylinder, not the damper). ``lever`` is :meth:`Isu.damper_lever` at f, when
    already known.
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
            power = force * v
            T = thermal.oil_temperature(
                power, dt=dt, set_point=temperature, heat_capacity=th.heat_capacity, conductance=th.conductance
            )
    return dp, force, np.broadcast_to(T, np.shape(f)).astype(float)


@lru_cache(maxsize=16)
def _motion(isu: Isu, program, amplitude_mm, frequency_Hz, cycles, rate_hz, precharge_main_MPa, precharge_sub_MPa):
    """Everything of a run driving the wheel that does not depend on temperature or current (shared by a campaign's runs)."""
    spec = RunSpec(program.name, 0.0, amplitude_mm=amplitude_mm, frequency_Hz=frequency_Hz, cycles=cycles)
    t = sample_times(spec, rate_hz)
    f, v = program.wheel(spec, t)
    f.setflags(write=False)  # read-only: the unit's linkage at f is computed once for every force below
    charges = dict(precharge_main=precharge_main_MPa * 1e6, precharge_sub=precharge_sub_MPa * 1e6)
    spring = isu.spring(f, **charges, m=isu.polytropic_index(frequency_Hz), centre=0.0)
    loss = isu.spring_loss(f, v, **charges, frequency=frequency_Hz, centre=0.0, state=spring)
    p_main = spring.p_main + loss.pressure
    p_sub = gas_spring.sub_chamber_pressure(spring.s, p_main, p_f0=spring.reference.p_f0)
    passive = spring.wheel_force + loss.wheel_force + isu.friction(v, f=f, pressure=p_main) + isu.stops(f, v)
    out = (t, f, v, passive, p_main, p_sub, isu.damper_lever(f))
    for a in out:
        a.setflags(write=False)
    return out


def motion_signals(isu: Isu, program, spec: RunSpec, rate_hz, thermal_model, *, damper: bool) -> dict:
    """The true signals of a run that drives the wheel along ``program``'s path, with the damper or without it."""
    t, f, v, passive, p_main, p_sub, lever = _motion(
        isu, program, spec.amplitude_mm, spec.frequency_Hz, spec.cycles, rate_hz, spec.precharge_main_MPa,
        spec.precharge_sub_MPa
    )
    if damper:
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


def valve_signals(isu: Isu, spec: RunSpec, t, rate_hz) -> dict:
    """The true signals of a valve run: each opening with each pressure difference held, flow from Eq. (38)."""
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
