"""A run's conditions and the bench's test plans, without the twin (the CAN client needs them too).

:class:`RunSpec` holds one run's conditions in the units the bench and the run files state
them; the ``*_plan`` functions build the paper's test programs (Section 4.1 of [1]);
:func:`check_spec` refuses what the bench or the unit cannot run; :func:`check_plan` also
refuses two runs that would share a file stem.
"""

from __future__ import annotations

import math
import os
import zlib
from dataclasses import asdict, dataclass, field
from functools import lru_cache

import numpy as np

from isu_bench.rig.errors import ProgramError
from isu_bench.rig.layout import PLANS, PROGRAMS
from isu_bench.rig.paper import test_conditions

DAMPING_PRECHARGE_MAIN_MPA = 7.1  # the paper does not state it for the damping test
STIFFNESS_TEMPERATURE_C = 20.0  # ambient; the paper does not state it
STIFFNESS_AMPLITUDE_MM = 90.0  # the paper does not state it; 90 of the 100 mm each side
VALVE_DP_MPA = (1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 10.0)

# The bench's settings, checked here for the offline campaign and the CAN session alike.
RATE_RANGE_HZ = (1.0, 100e3)
NOISE_MAX = 65.535  # the sensor noise scale's largest value: what RigUnit.Noise (16 bit, 0.001) carries
# Memory a run takes per sample while it is simulated and written (the twin's arrays, the
# sensor noise, the writer's buffers; about 300 bytes measured, with margin), and the share
# of the machine's memory one run may take.
BYTES_PER_SAMPLE = 512
MEMORY_SHARE = 0.5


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

    ``program`` is one of :data:`isu_bench.rig.layout.PLANS`; ``"paper"`` is every test of Section 4.1 at the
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


def check_rate(rate_hz: float) -> None:
    """Refuse a sample rate outside :data:`RATE_RANGE_HZ`."""
    lo, hi = RATE_RANGE_HZ
    if not (isinstance(rate_hz, (int, float)) and math.isfinite(rate_hz) and lo <= rate_hz <= hi):
        raise ProgramError(f"rate {rate_hz:g} Hz is outside {lo:g} Hz to {hi / 1e3:g} kHz", condition="rate_hz")


def check_noise(noise: float) -> None:
    """Refuse a sensor noise scale outside 0 to :data:`NOISE_MAX` (one limit for the twin offline and over CAN)."""
    if not (isinstance(noise, (int, float)) and math.isfinite(noise) and 0 <= noise <= NOISE_MAX):
        raise ProgramError(f"noise {noise:g} is outside 0 to {NOISE_MAX:g} (the sensor noise scale; 1 = the bench's "
                           "sensors, 0 = ideal sensors)", condition="noise")


@lru_cache(maxsize=1)
def max_samples() -> int:
    """The most samples one run may hold on this machine: a share of its memory over the bytes a sample takes."""
    memory = _memory_bytes()
    return max(1, int(memory * MEMORY_SHARE // BYTES_PER_SAMPLE))


def _memory_bytes() -> int:
    """The machine's memory, or the control group's limit when that is lower [bytes]."""
    try:
        total = os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        total = 4 << 30
    for limit_file in ("/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory/memory.limit_in_bytes"):
        try:
            with open(limit_file, encoding="ascii") as fh:
                text = fh.read().strip()
        except OSError:
            continue
        if text.isdigit() and 0 < int(text) < total:
            total = int(text)
    return total


def _gib(n_bytes: float) -> str:
    return f"{n_bytes / 2**30:.3g} GiB"


def sample_count(spec: RunSpec, rate_hz: float) -> int:
    """The number of samples a run records at ``rate_hz``, refused beyond what the machine can hold (:func:`max_samples`).

    Raises
    ------
    ProgramError
        The count exceeds :func:`max_samples` (the message gives the limit, the memory it
        stands for, and the longest run that fits).
    """
    limit = max_samples()
    try:
        if spec.program == "valve":
            per_level = spec.hold_s * rate_hz
            exact = per_level * len(spec.openings_mm) * len(spec.dp_MPa)
        else:
            exact = spec.cycles * rate_hz / spec.frequency_Hz
    except (OverflowError, ZeroDivisionError):
        exact = math.inf
    if not math.isfinite(exact) or exact > limit:
        what = (f"hold_s = {spec.hold_s:g} s x {len(spec.openings_mm)} opening(s) x {len(spec.dp_MPa)} pressure difference(s)"
                if spec.program == "valve" else f"cycles = {spec.cycles} at {spec.frequency_Hz:g} Hz")
        longest = limit / rate_hz
        raise ProgramError(
            f"{what} and {rate_hz:g} Hz is {exact:.3g} samples; a run holds at most {limit:,} samples on this machine "
            f"({_gib(limit * BYTES_PER_SAMPLE)} of its {_gib(_memory_bytes())} at {BYTES_PER_SAMPLE} bytes a sample), "
            f"{longest:,.0f} s at {rate_hz:g} Hz: shorten the run or lower --rate-hz",
            condition="hold_s" if spec.program == "valve" else "cycles")
    if spec.program == "valve":
        return int(round(spec.hold_s * rate_hz)) * len(spec.openings_mm) * len(spec.dp_MPa)
    return int(round(spec.cycles * rate_hz / spec.frequency_Hz)) + 1


def check_spec(unit, spec: RunSpec, *, rate_hz: float | None = None) -> None:
    """Refuse conditions the bench or the unit cannot run, naming the condition and the valid range.

    Parameters
    ----------
    unit : isu_bench.rig.unit.Unit
        The unit the runs are for.
    spec : RunSpec
    rate_hz : float, optional
        The sample rate: when given, the run's sample count is bounded too (:func:`sample_count`).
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
        if not spec.hold_s > 0:
            raise ProgramError("hold_s must be positive", condition="hold_s")
        if rate_hz is not None:
            sample_count(spec, rate_hz)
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
    if rate_hz is not None:
        sample_count(spec, rate_hz)


def check_plan(unit, plan, *, rate_hz: float | None = None) -> None:
    """:func:`check_spec` for every run (at ``rate_hz`` when given), and no two runs sharing a file stem."""
    seen: dict[str, RunSpec] = {}
    for spec in plan:
        check_spec(unit, spec, rate_hz=rate_hz)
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
    """Sample times of a run [s] (their number bounded by :func:`sample_count`)."""
    return np.arange(sample_count(spec, rate_hz)) / rate_hz


def wheel_motion(spec: RunSpec, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Wheel travel [m] and velocity [m/s] of a sinusoidal run with its one-cycle fade-in.

    ``f = A w(t) sin(w0 t)`` with the envelope ``w = (1 - cos(pi f0 t)) / 2`` over the first
    cycle and 1 after it; the envelope's terms are computed over the first cycle only (after
    it they are exactly 1 and 0), and the sine and cosine once per sample.
    """
    A = spec.amplitude_mm * 1e-3
    f0 = spec.frequency_Hz
    w0 = 2 * np.pi * f0
    t = np.asarray(t, dtype=float)
    flat = t.reshape(-1)
    x = w0 * flat
    sin, cos = np.sin(x), np.cos(x)
    travel = A * sin
    speed = A * (w0 * cos)
    fade = np.flatnonzero(flat * f0 < 1.0)
    if fade.size:
        ramp = np.clip(flat[fade] * f0, 0.0, 1.0)
        envelope = 0.5 * (1.0 - np.cos(np.pi * ramp))
        d_envelope = 0.5 * np.pi * f0 * np.sin(np.pi * ramp)
        travel[fade] = A * envelope * sin[fade]
        speed[fade] = A * (d_envelope * sin[fade] + envelope * w0 * cos[fade])
    return travel.reshape(t.shape), speed.reshape(t.shape)
