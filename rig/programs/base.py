"""What a bench program is: the object every part of the project asks about a run's program.

A program (damping, stiffness, valve, ...) is a :class:`Program`. Code that needs to know
something about a run's program asks its entry (``registry.get(spec.program)``) instead of
comparing the name: the run file's columns, the CAN sample messages that carry a sample, the
plan it runs at the paper's test conditions, the file stem of a run, what the bench refuses,
how many samples a run holds, how the twin simulates it, whether Table 9's read-off applies,
what its runs measure (and so which models of :mod:`isu_bench.identify.models.registry`
describe them), and how the identification reads a bench's own file of it.

:class:`MotionProgram` is the base of the programs that drive the wheel through cycles of a
sinusoid with a one-cycle fade-in (damping, stiffness); a program of another wheel path
overrides :meth:`MotionProgram.wheel`. docs/adding-a-program.md adds one step by step.
"""

from __future__ import annotations

import numpy as np

from isu_bench.rig.errors import ProgramError
from isu_bench.rig.programs.registry import MEASURES, PLAN_CONDITIONS
from isu_bench.rig.sensors import MOTION_COLUMNS, MOTION_OPTIONAL

LIMITS = ("travel", "pressure")  # the rig node's interlocks: the unit's travel, the gas pressure limit


class Program:
    """A bench test program (see the module notes): subclasses set the attributes and write the methods.

    Attributes
    ----------
    name : str
        What run files, sidecars, the DBC's ``Program`` signal and the command line call it.
    title : str
        One line for a reader (``--help``, the docs).
    measures : str
        What its runs measure, one of :data:`~isu_bench.rig.programs.registry.MEASURES`: the models of that kind describe them.
    motion : bool
        The wheel is driven through cycles and stroke and force are recorded; the identification
        conditions such runs (signs, zero, steady cycles) before any model sees them.
    columns : tuple of str
        The run file's columns, in the order the twin and a CAN session write them.
    required : tuple of str
        Those a run file of the program must hold.
    marks : tuple of str
        Columns only its runs have: a run without a sidecar that holds one of them is of this
        program (:func:`isu_bench.rig.programs.registry.infer`).
    sample_frames : tuple of str
        The DBC's messages that carry one sample, in DBC order.
    interlocks : tuple of (column, limit)
        What the rig node latches a fault on, ``limit`` one of :data:`LIMITS`.
    takes : frozenset of str
        The plan conditions (:data:`~isu_bench.rig.programs.registry.PLAN_CONDITIONS`) :meth:`plan` takes.
    readoff : bool
        Table 9's mid-stroke read-off (``isu rig readoff``) applies to its runs.
    bench_columns : tuple of str
        The run-format columns a bench's own file must map for the identification to read it.
    fit_columns : tuple of str
        Every run-format column the identification reads from a run of it, when present.
    min_rate_hz : float or None
        No bench logs a run of it more slowly (a slower file's stamps are in another unit).
    conditions : tuple of str
        The conditions the identification reads for a run besides the motion's (``current_A``,
        ``temperature_C``, ``setting``).
    required_conditions : tuple of str
        Those a run must state (a flag, the sidecar or a column).
    """

    name: str = ""
    title: str = ""
    measures: str = ""
    motion: bool = False
    columns: tuple = ()
    required: tuple = ()
    marks: tuple = ()
    sample_frames: tuple = ()
    interlocks: tuple = ()
    takes: frozenset = frozenset()
    readoff: bool = False
    bench_columns: tuple = ()
    fit_columns: tuple = ()
    min_rate_hz: float | None = None
    conditions: tuple = ()
    required_conditions: tuple = ()

    def __init__(self):
        if self.measures not in MEASURES:
            raise ValueError(f"program {self.name!r}: measures {self.measures!r} is not one of {', '.join(MEASURES)}")
        if not set(self.required) <= set(self.columns) or not set(self.takes) <= set(PLAN_CONDITIONS):
            raise ValueError(f"program {self.name!r}: its required columns or plan conditions are not its own")
        if any(limit not in LIMITS for _, limit in self.interlocks):
            raise ValueError(f"program {self.name!r}: an interlock's limit is not one of {', '.join(LIMITS)}")

    def __repr__(self) -> str:
        return f"<program {self.name}>"

    # --- plans --------------------------------------------------------------------------------
    def plan(self, **conditions) -> list:
        """The runs the program takes with the conditions given (those left out: the paper's, Section 4.1).

        The keywords are those of :attr:`takes` (:func:`isu_bench.rig.programs.registry.plan_for`
        refuses any other before calling this).
        """
        raise NotImplementedError

    def stem(self, spec) -> str:
        """The file stem naming a run's conditions; two runs of different conditions never share one."""
        raise NotImplementedError

    # --- what the bench runs ------------------------------------------------------------------
    def check(self, unit, spec) -> None:
        """Refuse conditions of this program the bench or the unit cannot run (:class:`ProgramError`)."""
        raise NotImplementedError

    def exact_samples(self, spec, rate_hz: float) -> float:
        """The samples a run records at ``rate_hz``, before rounding (may overflow to inf)."""
        raise NotImplementedError

    def samples(self, spec, rate_hz: float) -> int:
        """The samples a run records at ``rate_hz``."""
        raise NotImplementedError

    def length(self, spec) -> tuple[str, str]:
        """What sets a run's length, for a refusal (``"cycles = 10 at 0.955 Hz"``), and the condition to name."""
        raise NotImplementedError

    def cycle_of(self, spec, t: float) -> int:
        """The cycle (or level) a sample at time ``t`` [s] belongs to: the rig node's CycleCounter."""
        raise NotImplementedError

    def signals(self, isu, spec, t: np.ndarray, rate_hz: float, thermal_model: str) -> dict:
        """The true signals of a run on the twin, in SI, by run-file column (the sensors add noise to them)."""
        raise NotImplementedError


class MotionProgram(Program):
    """A program that drives the wheel through ``cycles`` cycles of a sinusoid, the first a fade-in."""

    motion = True
    columns = MOTION_COLUMNS + MOTION_OPTIONAL
    required = MOTION_COLUMNS
    sample_frames = ("MotionA", "MotionB")
    interlocks = (("stroke_mm", "travel"), ("p_main_MPa", "pressure"), ("p_sub_MPa", "pressure"))
    bench_columns = ("time_s", "stroke_mm", "force_kN")

    def wheel(self, spec, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The wheel's travel [m] and velocity [m/s] at times ``t`` (:func:`isu_bench.rig.runspec.wheel_motion`)."""
        from isu_bench.rig.runspec import wheel_motion

        return wheel_motion(spec, t)

    def centre_speed(self, amplitude_mm: float, frequency_Hz: float) -> float:
        """The wheel's speed as it passes mid-stroke after the fade-in [m/s]: ``2 pi f A`` for the sinusoid.

        Where Table 9's cards are read; a program of another wheel path (:meth:`wheel`) says its own.
        """
        return 2 * np.pi * frequency_Hz * amplitude_mm * 1e-3

    def exact_samples(self, spec, rate_hz: float) -> float:
        return spec.cycles * rate_hz / spec.frequency_Hz

    def samples(self, spec, rate_hz: float) -> int:
        return int(round(spec.cycles * rate_hz / spec.frequency_Hz)) + 1

    def length(self, spec) -> tuple[str, str]:
        return f"cycles = {spec.cycles} at {spec.frequency_Hz:g} Hz", "cycles"

    def cycle_of(self, spec, t: float) -> int:
        return int(t * spec.frequency_Hz)

    def check(self, unit, spec) -> None:
        u = unit
        lo, hi = u.travel_range
        if not 0 < spec.amplitude_mm <= min(-lo, hi) * 1e3:
            raise ProgramError(f"amplitude {spec.amplitude_mm:g} mm is outside 0 to {min(-lo, hi) * 1e3:g} mm (the "
                               "unit's travel)", condition="amplitude_mm")
        if not 0 < spec.frequency_Hz <= 10.0:
            raise ProgramError(f"frequency {spec.frequency_Hz:g} Hz is outside the bench's range (0, 10] Hz",
                               condition="frequency_Hz")
        if spec.cycles < 2:
            raise ProgramError(f"cycles = {spec.cycles}: at least 2 (the first is the fade-in)", condition="cycles")
        if not 0 <= spec.current_A <= u.valve.max_current:
            raise ProgramError(f"current {spec.current_A:g} A is outside 0 to {u.valve.max_current:g} A",
                               condition="current_A")
        g = u.gas_spring
        for name, value, lo_, hi_ in (
            ("precharge_main", spec.precharge_main_MPa, g.precharge_main_min, g.precharge_main_max),
            ("precharge_sub", spec.precharge_sub_MPa, g.precharge_sub_min, g.precharge_sub_max),
        ):
            if not lo_ / 1e6 <= value <= hi_ / 1e6:
                raise ProgramError(f"{name} {value:g} MPa is outside the unit's range {lo_ / 1e6:g} to {hi_ / 1e6:g} MPa",
                                   condition=f"{name}_MPa")
