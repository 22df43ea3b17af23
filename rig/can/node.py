"""The rig node: the bench's controller as a state machine, with no transport of its own.

``handle(message, now)`` takes each frame the rig receives; ``poll(now)`` returns the frames
it sends at wall-clock time ``now`` [s, monotonic]. A driver does the I/O: :mod:`isu_bench.rig.can.runner`
on any python-can bus, :mod:`isu_bench.rig.can.server` inside the socketcand server's event loop.

States (RigStatus.RigState): IDLE -> (START) -> CONDITIONING -> RUNNING -> DONE, and FAULT,
latched until RESET. Safety:

- a START whose conditions :func:`isu_bench.rig.runspec.check_spec` refuses (amplitude beyond the
  travel, current above the unit's maximum, temperature or pre-charge out of range, ...) is
  refused with a RigFault frame naming the cause; the state does not change;
- without a host heartbeat for ``heartbeat_timeout_s`` while conditioning or running,
  excitation stops and the rig latches HOST_HEARTBEAT_LOST;
- over-travel and over-pressure interlocks, and the sensors' range (what the DBC can
  carry), are checked on every sample before it is sent: the run stops at the first
  offending sample and the rig latches the fault.

The node never computes physics: on START it asks :func:`isu_bench.rig.programs.simulate` for the
whole run (a few milliseconds) and then streams its samples, in real time (sample k is
sent once ``k / rate_hz`` seconds have passed since RUNNING began) or, with FAST pacing,
in blocks as fast as the driver takes them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import can
import numpy as np

from isu_bench.rig.can import e2e
from isu_bench.rig.can.codec import CSV_COLUMNS, PROTOCOL_VERSION, Codec, setup_crc
from isu_bench.rig.can.errors import ProtocolError
from isu_bench.rig.errors import ProgramError
from isu_bench.rig.model import Isu
from isu_bench.rig.programs import registry as programs
from isu_bench.rig.programs.simulation import simulate
from isu_bench.rig.runspec import RunSpec, check_noise, check_spec

# refused condition (ProgramError.condition, a RunSpec field) -> fault code; the offending value is the field's
_REFUSALS = {
    "program": "PROGRAM_INVALID",
    "temperature_C": "TEMPERATURE_OUT_OF_RANGE",
    "openings_mm": "VALVE_OPENING_OUT_OF_RANGE",
    "levels": "VALVE_LEVELS_MISSING",
    "dp_MPa": "VALVE_DP_OUT_OF_RANGE",
    "hold_s": "HOLD_TIME_OUT_OF_RANGE",
    "amplitude_mm": "AMPLITUDE_OUT_OF_RANGE",
    "frequency_Hz": "FREQUENCY_OUT_OF_RANGE",
    "cycles": "CYCLES_OUT_OF_RANGE",
    "current_A": "CURRENT_OUT_OF_RANGE",
    "precharge_main_MPa": "PRECHARGE_MAIN_OUT_OF_RANGE",
    "precharge_sub_MPa": "PRECHARGE_SUB_OUT_OF_RANGE",
}
_SCALAR_CONDITIONS = {"temperature_C", "hold_s", "amplitude_mm", "frequency_Hz", "cycles", "current_A",
                      "precharge_main_MPa", "precharge_sub_MPa"}
_SENSOR_FAULTS = {
    "stroke_mm": "STROKE_SENSOR_RANGE", "force_kN": "FORCE_SENSOR_RANGE", "velocity_mm_s": "VELOCITY_SENSOR_RANGE",
    "temperature_C": "TEMPERATURE_SENSOR_RANGE", "current_A": "CURRENT_SENSOR_RANGE", "p_main_MPa": "P_MAIN_SENSOR_RANGE",
    "p_sub_MPa": "P_SUB_SENSOR_RANGE", "opening_mm": "OPENING_SENSOR_RANGE", "dp_MPa": "DP_SENSOR_RANGE",
    "flow_l_min": "FLOW_SENSOR_RANGE",
}
MAX_SAMPLES = 2**24 - 1  # RigStatus.SampleIndex


class _Refusal(Exception):
    def __init__(self, code: str, value: float = math.nan):
        self.code, self.value = code, value


def refusal_for(error: ProgramError, spec: RunSpec) -> tuple[str, float]:
    """The fault code and offending value of a condition :func:`check_spec` refused."""
    code = _REFUSALS.get(error.condition, "COMMAND_REFUSED")
    value = float(getattr(spec, error.condition)) if error.condition in _SCALAR_CONDITIONS else math.nan
    return code, value


@dataclass(frozen=True)
class Interlocks:
    """The bench's trip limits, checked on every measured sample.

    Attributes
    ----------
    travel_min_mm, travel_max_mm : float
        Over-travel: wheel travel outside [min, max] [mm].
    pressure_max_MPa : float
        Over-pressure: a chamber pressure (or a valve test's pressure difference) above it [MPa].
    """

    travel_min_mm: float
    travel_max_mm: float
    pressure_max_MPa: float

    @classmethod
    def from_unit(cls, unit, *, travel_margin_mm: float = 1.0) -> "Interlocks":
        """The unit's travel (plus a margin, where a bench's over-travel switches sit) and maximum pressure."""
        lo, hi = unit.travel_range
        return cls(lo * 1e3 - travel_margin_mm, hi * 1e3 + travel_margin_mm, unit.gas_spring.max_pressure / 1e6)


class RigNode:
    """The bench's controller (see the module notes).

    Parameters
    ----------
    isu : Isu
        The twin that produces the samples.
    rate_hz : int, keyword-only
        Sample rate [Hz] (a whole number: RigInfo carries it in Hz).
    noise, seed, thermal_model : keyword-only
        Passed to :func:`isu_bench.rig.programs.simulate` (seed below 2**32, noise to 0.001).
    interlocks : Interlocks, optional
        Default: :meth:`Interlocks.from_unit`.
    heartbeat_timeout_s : float
        Host heartbeat watchdog [s].
    status_period_s : float
        RigStatus period [s].
    conditioning_s : float
        Time spent conditioning before a real-time run starts [s] (none with FAST pacing).
    fast_block : int
        Samples per :meth:`poll` with FAST pacing; also the most samples between two status frames
        (at most :data:`isu_bench.rig.can.e2e.STATUS_EVERY`, which receivers rely on).
    """

    def __init__(self, isu: Isu, *, rate_hz: int = 1000, noise: float = 1.0, seed: int = 0,
                 thermal_model: str = "controlled", interlocks: Interlocks | None = None, codec: Codec | None = None,
                 heartbeat_timeout_s: float = 0.5, status_period_s: float = 0.1, conditioning_s: float = 0.5,
                 fast_block: int = e2e.STATUS_EVERY):
        self.isu = isu
        self.codec = codec or Codec()
        c = self.codec
        if int(rate_hz) != rate_hz or not 1 <= rate_hz <= 100_000:
            raise ProgramError(f"rate {rate_hz:g} Hz: the rig node samples at a whole number of Hz from 1 to 100000")
        check_noise(noise)  # the twin's one limit, offline and over CAN
        if round(noise, 3) != noise:
            raise ProgramError(f"noise {noise:g}: the rig node takes 0 to 65.535 in steps of 0.001 (RigUnit.Noise)",
                               condition="noise")
        if not 0 <= seed < 2**32 or int(seed) != seed:
            raise ProgramError(f"seed {seed}: the rig node takes a whole number from 0 to 4294967295 (RigInfo.Seed)")
        if int(fast_block) != fast_block or not 1 <= fast_block <= e2e.STATUS_EVERY:
            raise ProgramError(f"fast_block {fast_block}: 1 to {e2e.STATUS_EVERY} samples (a RigStatus at least every "
                               f"{e2e.STATUS_EVERY} samples places the frames)")
        if thermal_model not in c.thermal_models:
            raise ProgramError(f"thermal model {thermal_model!r} is not one of {', '.join(c.thermal_models)}")
        self.rate_hz, self.noise, self.seed, self.thermal_model = int(rate_hz), float(noise), int(seed), thermal_model
        self.interlocks = interlocks or Interlocks.from_unit(isu.unit)
        self.heartbeat_timeout_s, self.status_period_s = heartbeat_timeout_s, status_period_s
        self.conditioning_s, self.fast_block = conditioning_s, int(fast_block)
        self._info = [  # encoded once: a seed or noise the DBC cannot carry fails here, not mid-session
            self._message(c.info, c.encode(c.info, ProtocolVersion=PROTOCOL_VERSION, SampleRate=self.rate_hz, Seed=self.seed,
                                           ThermalModel=c.thermal_models[thermal_model])),
            self._message(c.unit_info, c.encode(c.unit_info, Noise=self.noise, UnitSha=int(isu.unit.sha256[:12], 16))),
        ]
        self.state = c.states["IDLE"]
        self.run_counter = self.alive = self.samples_sent = self.cycle = 0
        self.program = 0
        self.fast = False
        self.fault: tuple[str, float] | None = None
        self.stats = {"frames_in": 0, "ignored": 0, "malformed": 0, "refused": 0, "runs": 0, "frames_out": 0}
        self._out: list[can.Message] = []
        self._setup: dict = {"a": None, "b": None, "openings": {}, "dps": {}}
        self._run = None
        self._next_status = -math.inf
        self._last_heartbeat = -math.inf
        self._status_index = 0
        self._conditioned_at = 0.0
        self._arm_watchdog = False

    # --- input ------------------------------------------------------------------------------
    def handle(self, msg: can.Message, now: float) -> None:
        """Take one received frame."""
        c = self.codec
        self.stats["frames_in"] += 1
        fid = msg.arbitration_id
        if msg.is_error_frame or msg.is_remote_frame or msg.is_extended_id or fid not in c.host_ids:
            self.stats["ignored"] += 1  # other traffic on a shared bus
            return
        data = bytes(msg.data)
        try:
            if fid == c.heartbeat.frame_id:
                c.decode(c.heartbeat, data)
                self._last_heartbeat = now
            elif fid == c.setup_a.frame_id:
                c.decode(c.setup_a, data)
                self._setup = {"a": data, "b": None, "openings": {}, "dps": {}}
            elif fid == c.setup_b.frame_id:
                c.decode(c.setup_b, data)
                self._setup["b"] = data
            elif fid == c.valve_opening.frame_id:
                self._setup["openings"][c.frame_index(c.valve_opening, data)] = data
            elif fid == c.valve_dp.frame_id:
                self._setup["dps"][c.frame_index(c.valve_dp, data)] = data
            else:
                self._command(c.decode(c.command, data), now)
        except ProtocolError:
            self.stats["malformed"] += 1
            self._refuse("MALFORMED_FRAME", float(fid))

    def _command(self, command: dict, now: float) -> None:
        c = self.codec
        action = command["Action"]
        if action == c.actions["START"]:
            if self.state in (c.states["CONDITIONING"], c.states["RUNNING"], c.states["FAULT"]):
                self._refuse("COMMAND_NOT_ALLOWED", float(self.state))
                return
            try:
                spec = self._pending_spec(command["SetupCrc"])
                self._start(spec, fast=command["Pacing"] == c.pacings["FAST"], now=now)
            except _Refusal as refusal:
                self._refuse(refusal.code, refusal.value)
        elif action == c.actions["STOP"]:
            if self.state in (c.states["CONDITIONING"], c.states["RUNNING"]):
                self._stop_excitation("IDLE")
        elif action == c.actions["RESET"]:
            self.fault = None
            self._stop_excitation("IDLE")
        elif action == c.actions["INFO"]:
            self._out.extend(self._info)
        else:
            self._refuse("MALFORMED_FRAME", float(c.command.frame_id))

    def _pending_spec(self, crc: int) -> RunSpec:
        c, s = self.codec, self._setup
        if s["a"] is None or s["b"] is None:
            raise _Refusal("SETUP_INCOMPLETE")
        n_open, n_dp = c.setup_counts(s["b"])
        openings = [s["openings"].get(i) for i in range(n_open)]
        dps = [s["dps"].get(i) for i in range(n_dp)]
        if None in openings or None in dps:
            raise _Refusal("SETUP_INCOMPLETE")
        if setup_crc([s["a"], s["b"], *openings, *dps]) != crc:
            raise _Refusal("SETUP_INCOMPLETE", float(crc))
        return c.decode_setup(s["a"], s["b"], openings, dps)

    def _start(self, spec: RunSpec, *, fast: bool, now: float) -> None:
        try:
            check_spec(self.isu.unit, spec)
            run = simulate(self.isu, spec, rate_hz=self.rate_hz, noise=self.noise, seed=self.seed,
                           thermal_model=self.thermal_model)
        except ProgramError as exc:
            raise _Refusal(*refusal_for(exc, spec)) from None
        total = len(run.columns["time_s"])
        if total > MAX_SAMPLES:
            raise _Refusal("COMMAND_REFUSED", float(total))
        self._run = _Stream(spec, run.columns, total, self._checks(spec.program), start=now)
        self.run_counter = (self.run_counter + 1) % 65536
        self.stats["runs"] += 1
        self.program = self.codec.programs[spec.program.upper()]
        self.fast, self.samples_sent, self.cycle, self._status_index = fast, 0, 0, 0
        self._last_heartbeat = now  # the START proves the host alive ...
        self._arm_watchdog = True  # ... and the watchdog counts from the next poll, after simulate() has run
        self._conditioned_at = now + (0.0 if fast else self.conditioning_s)
        self._set_state("CONDITIONING")

    def _checks(self, program: str) -> list:
        """(column, low, high, fault, sample is sent) for every sample check, interlocks first."""
        lock = self.interlocks
        limits = {"travel": (lock.travel_min_mm, lock.travel_max_mm, "OVER_TRAVEL"),
                  "pressure": (-math.inf, lock.pressure_max_MPa, "OVER_PRESSURE")}
        checks = [(column, *limits[limit], True) for column, limit in programs.get(program).interlocks]
        checks += [(name, lo, hi, _SENSOR_FAULTS[name], False) for name, (lo, hi) in self.codec.signal_ranges(program).items()]
        return checks

    # --- output -----------------------------------------------------------------------------
    def poll(self, now: float, *, hold: bool = False) -> list[can.Message]:
        """The frames to send at time ``now``.

        ``hold``: the transport cannot take more samples now (flow control); status, faults
        and the watchdog go on, the stream waits.
        """
        c = self.codec
        running = self.state in (c.states["CONDITIONING"], c.states["RUNNING"])
        if self._arm_watchdog:
            self._last_heartbeat, self._arm_watchdog = max(self._last_heartbeat, now), False
        if running and now - self._last_heartbeat > self.heartbeat_timeout_s:
            self._latch("HOST_HEARTBEAT_LOST", (now - self._last_heartbeat) * 1e3)
        if self.state == c.states["CONDITIONING"] and now >= self._conditioned_at:
            self._run.start = now
            self._set_state("RUNNING")
        if self.state == c.states["RUNNING"] and not hold:
            run = self._run
            due = self.samples_sent + self.fast_block if self.fast else int((now - run.start) * self.rate_hz) + 1
            stop = min(run.total, due, self._status_index + self.fast_block)
            if stop > self.samples_sent:
                self._stream(self.samples_sent, stop)
        if now >= self._next_status:
            self._status()
            self._next_status = now + self.status_period_s
        out, self._out = self._out, []
        self.stats["frames_out"] += len(out)
        return out

    def next_deadline(self, now: float) -> float:
        """Seconds until :meth:`poll` has something to send (0: now)."""
        c = self.codec
        if self._out or (self.state == c.states["RUNNING"] and self.fast):
            return 0.0
        deadline = self._next_status
        if self.state == c.states["RUNNING"]:
            deadline = min(deadline, self._run.start + self.samples_sent / self.rate_hz)
        if self.state == c.states["CONDITIONING"]:
            deadline = min(deadline, self._conditioned_at)
        if self.state in (c.states["CONDITIONING"], c.states["RUNNING"]):
            deadline = min(deadline, self._last_heartbeat + self.heartbeat_timeout_s + 1e-3)
        return max(0.0, deadline - now)

    def _stream(self, start: int, stop: int) -> None:
        run = self._run
        block = {name: run.columns[name][start:stop] for name in CSV_COLUMNS[run.spec.program] if name != "time_s"}
        first, fault = stop - start, None  # samples to send; (code, value, index) of the first fault
        for name, lo, hi, code, sent in run.checks:  # interlocks first: they win a tie
            x = block[name]
            bad = np.flatnonzero((x < lo) | (x > hi))
            if not bad.size:
                continue
            i = int(bad[0])
            if fault is None or i < fault[2]:
                fault = (code, float(x[i]), i)
            first = min(first, i + 1 if sent else i)  # a value the DBC cannot carry is never sent
        if first:
            frames = self.codec.encode_samples(run.spec.program, {k: v[:first] for k, v in block.items()}, start)
            ids = [f.frame_id for f in self.codec.sample_frames[run.spec.program]]
            data = [b.tobytes() for b in frames]
            sizes = [b.shape[1] for b in frames]
            for k in range(first):
                for fid, raw, size in zip(ids, data, sizes):
                    self._out.append(self._message(fid, raw[k * size:(k + 1) * size]))
            self.samples_sent = start + first
            self.cycle = min(255, run.cycle_of(self.samples_sent - 1, self.rate_hz))
        if fault is not None:
            self._latch(fault[0], fault[1])
        elif self.samples_sent == run.total:
            self._run = None
            self._set_state("DONE")
        elif self.samples_sent - self._status_index >= self.fast_block:
            self._status()

    def _status(self) -> None:
        c = self.codec
        self.alive = (self.alive + 1) % 256
        self._status_index = self.samples_sent
        self._out.append(self._message(c.status, c.encode(
            c.status, RigState=self.state, Program=self.program, Pacing=int(self.fast), AliveCounter=self.alive,
            RunCounter=self.run_counter, CycleCounter=self.cycle, SampleIndex=self.samples_sent)))
        if self.fault is not None:  # repeated while latched, so a host that attaches later learns why
            self._fault_frame(*self.fault, latched=True)

    def _fault_frame(self, code: str, value: float, *, latched: bool) -> None:
        c = self.codec
        self._out.append(self._message(c.fault, c.encode(c.fault, Code=c.faults[code], Latched=int(latched),
                                                          RigState=self.state, RunCounter=self.run_counter,
                                                          Value=value)))

    def _refuse(self, code: str, value: float = math.nan) -> None:
        self.stats["refused"] += 1
        self._fault_frame(code, value, latched=False)

    def _latch(self, code: str, value: float) -> None:
        self._run = None  # excitation stops
        self.fault = (code, value)
        self._set_state("FAULT")  # the status repeats the fault frame

    def _stop_excitation(self, state: str) -> None:
        self._run = None
        self._set_state(state)

    def _set_state(self, name: str) -> None:
        self.state = self.codec.states[name]
        self._status()

    def _message(self, message_or_id, data: bytes) -> can.Message:
        fid = message_or_id if isinstance(message_or_id, int) else message_or_id.frame_id
        return can.Message(arbitration_id=fid, data=data, is_extended_id=False)


@dataclass
class _Stream:
    """A run being streamed: its conditions, every sample, and the checks on each."""

    spec: RunSpec
    columns: dict
    total: int
    checks: list
    start: float

    def cycle_of(self, index: int, rate_hz: int) -> int:
        """The cycle (damping, stiffness) or level (valve) of a sample."""
        return programs.get(self.spec.program).cycle_of(self.spec, index / rate_hz)
