"""A run's conditions and the bench's test plans, without the twin (the CAN client needs them too).

:class:`RunSpec` holds one run's conditions in the units the bench and the run files state
them; the ``*_plan`` functions build the paper's test programs (Section 4.1 of [1]);
:func:`check_spec` refuses what the bench or the unit cannot run; :func:`check_plan` also
refuses two runs that would share a file stem.
"""

from __future__ import annotations

import zlib
from dataclasses import asdict, dataclass, field

import numpy as np

from rig.errors import ProgramError
from rig.layout import PLANS, PROGRAMS
from rig.paper import test_conditions

DAMPING_PRECHARGE_MAIN_MPA = 7.1  # the paper does not state it for the damping test
STIFFNESS_TEMPERATURE_C = 20.0  # ambient; the paper does not state it
STIFFNESS_AMPLITUDE_MM = 90.0  # the paper does not state it; 90 of the 100 mm each side
VALVE_DP_MPA = (1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 10.0)


def _sub_default() -> float:
    return float(test_conditions()["stiffness"]["precharge_sub_MPa"])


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
        """File stem naming the run's conditions, e.g. ``damping_T030C_I1.20A_F0.955Hz``.

        Conditions left at the program's default (the paper's amplitude and pre-charges) are
        not spelled; any other value is (``_A40mm``, ``_P8.8-11MPa``), so that two runs of
        different conditions never share files. :func:`check_plan` refuses a plan whose
        conditions differ by less than the stem's resolution (0.1 C, 0.01 A, 0.001 Hz, 0.1 MPa).
        """
        if self.program == "damping":
            base = f"damping_T{self.temperature_C:05.1f}C_I{self.current_A:.2f}A_F{self.frequency_Hz:.3f}Hz"
            extra = "" if self.amplitude_mm == test_conditions()["damping"]["amplitude_mm"] else f"_A{self.amplitude_mm:g}mm"
            if (self.precharge_main_MPa, self.precharge_sub_MPa) != (DAMPING_PRECHARGE_MAIN_MPA, _sub_default()):
                extra += f"_P{self.precharge_main_MPa:g}-{self.precharge_sub_MPa:g}MPa"
            return (base + extra).replace(".0C", "C")
        if self.program == "stiffness":
            extra = "" if self.amplitude_mm == STIFFNESS_AMPLITUDE_MM else f"_A{self.amplitude_mm:g}mm"
            extra += "" if self.precharge_sub_MPa == _sub_default() else f"_S{self.precharge_sub_MPa:g}MPa"
            extra += "" if self.temperature_C == STIFFNESS_TEMPERATURE_C else f"_T{self.temperature_C:g}C"
            return f"stiffness_P{self.precharge_main_MPa:04.1f}MPa_F{self.frequency_Hz:.3f}Hz{extra}"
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


def plan_for(program: str, *, temperatures=None, currents=None, precharges=None, frequencies=None, amplitude_mm=None,
             cycles=None) -> list[RunSpec]:
    """The runs a program takes with the conditions given (None: the paper's, Section 4.1).

    ``program`` is one of :data:`rig.layout.PLANS`; ``"paper"`` is every test of Section 4.1 at the
    paper's conditions and takes none. A condition a program has no use for is refused,
    naming it, so that a plan is never silently other than asked.
    """
    given = {"temperatures": temperatures, "currents": currents, "precharges": precharges,
             "frequencies": frequencies, "amplitude_mm": amplitude_mm, "cycles": cycles}
    given = {k: v for k, v in given.items() if v is not None}
    takes = {"damping": {"temperatures", "currents", "frequencies", "amplitude_mm", "cycles"},
             "stiffness": {"temperatures", "precharges", "frequencies", "amplitude_mm", "cycles"},
             "valve": {"temperatures"}, "paper": set()}
    if program not in takes:
        raise ProgramError(f"program {program!r}: valid programs are {', '.join(PLANS)}", condition="program")
    extra = sorted(set(given) - takes[program])
    if extra:
        words = {"temperatures": "oil temperatures", "currents": "control currents", "precharges": "main pre-charges",
                 "frequencies": "frequencies", "amplitude_mm": "an amplitude", "cycles": "a cycle count"}
        what = ("is every test of Section 4.1 at the paper's conditions; it takes no" if program == "paper"
                else "takes no")
        raise ProgramError(f"the {program} program {what} {', '.join(words[e] for e in extra)}", condition=extra[0])
    if program == "paper":
        return [*damping_plan(), *stiffness_plan(), *valve_plan()]
    if program == "damping":
        return damping_plan(temperatures=temperatures, currents=currents, frequencies=frequencies,
                            amplitude_mm=amplitude_mm, cycles=10 if cycles is None else cycles)
    if program == "stiffness":
        extra_kw = {} if amplitude_mm is None else {"amplitude_mm": amplitude_mm}
        if temperatures is not None:
            if len(temperatures) != 1:
                raise ProgramError("a stiffness campaign is run at one oil temperature", condition="temperature_C")
            extra_kw["temperature_C"] = temperatures[0]
        return stiffness_plan(precharges=precharges, frequencies=frequencies, cycles=3 if cycles is None else cycles,
                              **extra_kw)
    return valve_plan(temperatures=temperatures)


def check_spec(unit, spec: RunSpec) -> None:
    """Refuse conditions the bench or the unit cannot run, naming the condition and the valid range.

    Parameters
    ----------
    unit : rig.unit.Unit
        The unit the runs are for.
    spec : RunSpec
    """
    u = unit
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


def check_plan(unit, plan) -> None:
    """:func:`check_spec` for every run, and no two runs sharing a file stem."""
    seen: dict[str, RunSpec] = {}
    for spec in plan:
        check_spec(unit, spec)
        if spec.stem in seen:
            raise ProgramError(
                f"two runs of the plan would share the files {spec.stem}.*: conditions must differ by at least the "
                "stem's resolution (0.1 C, 0.01 A, 0.001 Hz, 0.1 MPa); give each condition once",
                condition="plan",
            )
        seen[spec.stem] = spec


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
