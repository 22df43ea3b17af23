"""A run's conditions and what the bench refuses, without the twin (the CAN client needs them too).

:class:`RunSpec` holds one run's conditions in the units the bench and the run files state
them; its program (:mod:`isu_bench.rig.programs.registry`) builds the paper's plans, names its
files and knows its own limits. :func:`check_spec` refuses what the bench or the unit cannot
run; :func:`check_plan` also refuses two runs that would share a file stem.
"""

from __future__ import annotations

import math
import os
import zlib
from dataclasses import asdict, dataclass, field
from functools import lru_cache

import numpy as np

from isu_bench.rig.errors import ProgramError
from isu_bench.rig.layout import NOISE_MAX
from isu_bench.rig.paper import test_conditions
from isu_bench.rig.programs.registry import get as program_of

DAMPING_PRECHARGE_MAIN_MPA = 7.1  # the paper does not state it for the damping test

# The bench's settings, checked here for the offline campaign and the CAN session alike.
RATE_RANGE_HZ = (1.0, 100e3)
# Memory a run takes per sample while it is simulated and written (the twin's arrays, the
# sensor noise, the writer's buffers; about 300 bytes measured, with margin), and the share
# of the machine's memory one run may take.
BYTES_PER_SAMPLE = 512
MEMORY_SHARE = 0.5


def sub_precharge_default() -> float:
    """The sub chamber's pre-charge of the paper's tests [MPa] (Section 4.1 (2), 11 MPa)."""
    return float(test_conditions()["stiffness"]["precharge_sub_MPa"])


@dataclass(frozen=True)
class RunSpec:
    """One run's conditions, in the units of the run files' sidecar.

    Attributes
    ----------
    program : str
        The program's name (:func:`isu_bench.rig.programs.registry.names`): what it asks the run is its.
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
        """File stem naming the run's conditions, e.g. ``damping_T030C_I1.20A_F0.955Hz`` (its program's).

        Conditions left at the program's default (the paper's amplitude and pre-charges) are
        not spelled; any other value is (``_A40mm``, ``_P8.8-11MPa``), so that two runs of
        different conditions never share files. :func:`check_plan` refuses a plan whose
        conditions differ by less than the stem's resolution (0.1 C, 0.01 A, 0.001 Hz, 0.1 MPa).
        """
        return program_of(self.program).stem(self)

    def conditions(self) -> dict:
        """The sidecar's condition keys."""
        d = asdict(self)
        d["openings_mm"] = list(self.openings_mm)
        d["dp_MPa"] = list(self.dp_MPa)
        return d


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
    program = program_of(spec.program)
    try:
        exact = program.exact_samples(spec, rate_hz)
    except (OverflowError, ZeroDivisionError):
        exact = math.inf
    if not math.isfinite(exact) or exact > limit:
        what, condition = program.length(spec)
        longest = limit / rate_hz
        raise ProgramError(
            f"{what} and {rate_hz:g} Hz is {exact:.3g} samples; a run holds at most {limit:,} samples on this machine "
            f"({_gib(limit * BYTES_PER_SAMPLE)} of its {_gib(_memory_bytes())} at {BYTES_PER_SAMPLE} bytes a sample), "
            f"{longest:,.0f} s at {rate_hz:g} Hz: shorten the run or lower --rate-hz",
            condition=condition)
    return program.samples(spec, rate_hz)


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
    program = program_of(spec.program)
    t_lo, t_hi = unit.temperature_range
    if not t_lo <= spec.temperature_C <= t_hi:
        raise ProgramError(f"temperature {spec.temperature_C:g} C is outside the unit's range {t_lo:g} to {t_hi:g} C",
                           condition="temperature_C")
    program.check(unit, spec)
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
