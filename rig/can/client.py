"""The acquisition host on a python-can bus: asks the rig who it is, commands runs, records them.

:class:`RigClient` keeps the host's side of the protocol: a heartbeat every 100 ms from a
thread of its own (:mod:`isu_bench.rig.can.heartbeat`: no writer, log or load in the receive
loop can hold it back; it falls silent when the receive loop has stopped for good), a watch on the rig
(no frame from it for ``rig_timeout_s`` means it is gone: python-can's socketcand interface does not
report a closed connection, it just returns nothing), and the START handshake: setup
frames, START with their CRC, then a RigStatus with the next run counter, or a RigFault.
Every frame the host sends goes through one lock (the heartbeat's thread and the receive
loop share the bus) and reaches the run's raw log in the receive loop's thread.
"""

from __future__ import annotations

import errno
import math
import threading
import time
from collections import deque
from dataclasses import dataclass

import can

from isu_bench.rig.can.codec import Codec, setup_crc
from isu_bench.rig.can.errors import ProtocolError, RigFault, RigLost
from isu_bench.rig.can.heartbeat import Heartbeat
from isu_bench.rig.can.recorder import RunRecorder
from isu_bench.rig.runspec import RunSpec

FAULT_UNITS = {
    "TEMPERATURE_OUT_OF_RANGE": "C", "CURRENT_OUT_OF_RANGE": "A", "AMPLITUDE_OUT_OF_RANGE": "mm",
    "FREQUENCY_OUT_OF_RANGE": "Hz", "PRECHARGE_MAIN_OUT_OF_RANGE": "MPa", "PRECHARGE_SUB_OUT_OF_RANGE": "MPa",
    "HOLD_TIME_OUT_OF_RANGE": "s", "HOST_HEARTBEAT_LOST": "ms silence", "OVER_TRAVEL": "mm", "OVER_PRESSURE": "MPa",
}


@dataclass(frozen=True)
class RigInfo:
    """What the rig says about itself (RigInfo and RigUnit frames)."""

    protocol_version: int
    rate_hz: int
    seed: int
    noise: float
    thermal_model: str
    unit_sha_prefix: str  # first 12 hex digits of the unit file's SHA-256


@dataclass
class RunOutcome:
    """How a run ended: ``done`` (the rig finished it) or why not."""

    done: bool
    run_counter: int
    reason: str | None = None
    fault: dict | None = None  # the RigFault frame, decoded, with its "name"


def bus_failure(exc: BaseException) -> str:
    """What went wrong with a bus, in words, on one line.

    python-can's socketcand interface embeds a whole traceback in its error's text; the
    cause it wraps (an OSError) says it in one line.
    """
    cause = exc
    while not isinstance(cause, OSError) and cause.__cause__ is not None:
        cause = cause.__cause__
    if isinstance(cause, OSError):
        words = _ERRNO_WORDS.get(cause.errno) or cause.strerror or type(cause).__name__
        return f"{words} ({type(cause).__name__})" if cause.errno in _ERRNO_WORDS else words
    text = str(exc).split("Traceback (most recent call last)")[0]
    return " ".join(text.split()) or type(exc).__name__


_ERRNO_WORDS = {
    errno.ECONNRESET: "the connection was reset: the server stopped or was killed",
    errno.EPIPE: "the connection is closed: the server stopped or was killed",
    errno.ECONNABORTED: "the connection was aborted",
    errno.ENETDOWN: "the network interface is down",
    errno.ENODEV: "the CAN interface is gone",
}


class RigClient:
    """The host's end of the protocol on ``bus`` (see the module notes).

    Parameters
    ----------
    bus : can.BusABC
    rig_timeout_s : float
        No frame from the rig for this long: :class:`RigLost` [s].
    answer_timeout_s : float
        Longest wait for an answer to INFO, RESET or START [s].
    heartbeat_period_s : float
        Host heartbeat period [s] (the rig's watchdog trips after 0.5 s).
    heartbeat_lease_s : float
        The heartbeat falls silent when :meth:`recv` has not been called for this long [s].

    The heartbeat starts with the first :meth:`recv`; :meth:`close` (or leaving a ``with``
    block) stops it.
    """

    def __init__(self, bus: can.BusABC, *, codec: Codec | None = None, rig_timeout_s: float = 1.0,
                 answer_timeout_s: float = 2.0, heartbeat_period_s: float = 0.1, heartbeat_lease_s: float = 5.0,
                 clock=time.monotonic):
        self.bus, self.codec, self.clock = bus, codec or Codec(), clock
        self.rig_timeout_s, self.answer_timeout_s, self.heartbeat_period_s = rig_timeout_s, answer_timeout_s, heartbeat_period_s
        self._send_lock = threading.Lock()
        self._beats_sent: deque = deque()  # heartbeat frames for the raw log, handed over by the receive loop
        self.heartbeat = Heartbeat(self._beat, period_s=heartbeat_period_s, lease_s=heartbeat_lease_s, clock=clock)
        c = self.codec
        self._rig_ids = {c.fault.frame_id, c.status.frame_id, c.info.frame_id, c.unit_info.frame_id, *c.by_id}
        self._lengths = c.lengths  # every ID of the DBC (the rig's among them)
        self.listener = None  # a can.Listener (the run's raw log) that sees every frame sent and received
        self.status: dict | None = None
        self._last_rig_frame = clock()
        self._seen_rig = False
        self.frames_malformed = 0  # control frames of the protocol's IDs that the DBC cannot decode: dropped

    # --- frames -------------------------------------------------------------------------------
    def _send_message(self, msg: can.Message) -> None:
        with self._send_lock:
            self.bus.send(msg)
        msg.timestamp = time.time()

    def send(self, frame_id: int, data: bytes) -> None:
        msg = can.Message(arbitration_id=frame_id, data=data, is_extended_id=False, is_rx=False)
        try:
            self._send_message(msg)
        except (can.CanError, OSError) as exc:
            raise RigLost(f"cannot send on {self.bus.channel_info}: {bus_failure(exc)}") from None
        if self.listener is not None:
            self.listener(msg)

    def _beat(self, alive: int) -> None:
        """One heartbeat (in the heartbeat's thread)."""
        msg = can.Message(arbitration_id=self.codec.heartbeat.frame_id, data=bytes((alive,)), is_extended_id=False,
                          is_rx=False)
        self._send_message(msg)
        self._beats_sent.append(msg)

    def close(self) -> None:
        """Stop the heartbeat (idempotent); the bus is its owner's to shut down."""
        self.heartbeat.stop()

    def __enter__(self) -> "RigClient":
        return self

    def __exit__(self, *exc) -> bool:
        self.close()
        return False

    def recv(self, timeout: float) -> can.Message | None:
        """Next frame (None on timeout or for a frame of the protocol's IDs with the wrong length, which is
        logged, counted and dropped); renews the heartbeat's lease; RigLost when the rig has gone quiet."""
        beat = self.heartbeat
        if beat.error is not None:
            raise RigLost(f"cannot send the heartbeat on {self.bus.channel_info}: {bus_failure(beat.error)}")
        if not beat.started:
            beat.start()
        beats = self._beats_sent
        while beats:
            msg = beats.popleft()
            if self.listener is not None:
                self.listener(msg)
        try:
            msg = self.bus.recv(timeout)
        except (can.CanError, OSError) as exc:
            raise RigLost(f"lost the bus {self.bus.channel_info}: {bus_failure(exc)}") from None
        now = self.clock()
        beat.renew(now)
        if msg is None:
            if now - self._last_rig_frame > self.rig_timeout_s:
                if not self._seen_rig:
                    raise RigLost(f"no rig answers on {self.bus.channel_info} (not one frame in {self.rig_timeout_s:g} s): "
                                  f"serve one with `isu rig serve` (without --no-rig) or join one with `isu rig node`")
                raise RigLost(f"no frame from the rig for {now - self._last_rig_frame:.1f} s on {self.bus.channel_info}")
            return None
        if self.listener is not None:
            self.listener(msg)
        if not msg.is_extended_id:
            length = self._lengths.get(msg.arbitration_id)
            if length is not None:
                if len(msg.data) != length:
                    self.frames_malformed += 1  # any client can send any length: counted and dropped, never fatal
                    return None
                if msg.arbitration_id in self._rig_ids:
                    self._last_rig_frame = now
                    self._seen_rig = True
        return msg

    def _wait_for(self, what: str, accept) -> dict:
        """Receive until ``accept(msg, status)`` returns a value (``status``: msg decoded as a RigStatus, or None);
        RigLost after answer_timeout_s."""
        deadline = self.clock() + self.answer_timeout_s
        while self.clock() < deadline:
            msg = self.recv(0.05)
            if msg is None:
                continue
            status = self._track_status(msg)
            value = accept(msg, status)
            if value is not None:
                return value
        raise RigLost(f"the rig did not answer {what} within {self.answer_timeout_s:g} s on {self.bus.channel_info}")

    def _decode(self, message, msg: can.Message) -> dict | None:
        """``msg`` decoded as ``message``, or None when it is another frame or one the DBC cannot decode.

        Any bus client can send a frame of any ID and length; one that is malformed is
        counted (:attr:`frames_malformed`) and dropped, never fatal.
        """
        if msg.arbitration_id != message.frame_id or msg.is_extended_id or msg.is_remote_frame or msg.is_error_frame:
            return None
        try:
            return self.codec.decode(message, bytes(msg.data))
        except ProtocolError:
            self.frames_malformed += 1
            return None

    def _track_status(self, msg: can.Message) -> dict | None:
        status = self._decode(self.codec.status, msg)
        if status is not None:
            self.status = status
        return status

    def _fault(self, msg: can.Message) -> dict | None:
        c = self.codec
        fault = self._decode(c.fault, msg)
        if fault is None:
            return None
        names = {v: k for k, v in c.faults.items()}
        fault["name"] = names.get(fault["Code"], f"FAULT_{fault['Code']}")
        return fault

    def fault_error(self, fault: dict, what: str) -> RigFault:
        value = fault["Value"]
        unit = FAULT_UNITS.get(fault["name"], "")
        shown = "" if math.isnan(value) else f" ({value:.6g} {unit})".replace(" )", ")")
        tail = "; the rig stopped excitation and stays in FAULT until reset" if fault["Latched"] else ""
        return RigFault(f"{what}: rig fault {fault['name']}{shown}{tail}", code=fault["name"], value=value,
                        latched=bool(fault["Latched"]))

    # --- commands -------------------------------------------------------------------------------
    def command(self, action: str, *, fast: bool = False, crc: int = 0) -> None:
        c = self.codec
        self.send(c.command.frame_id, c.encode(c.command, Action=action, Pacing="FAST" if fast else "REALTIME", SetupCrc=crc))

    def connect(self) -> RigInfo:
        """Ask the rig who it is; reset it to IDLE if a latched fault or a run is left over."""
        c = self.codec
        self.command("INFO")
        found: dict = {}

        def info(msg, status):
            for key, message in (("info", c.info), ("unit", c.unit_info)):
                decoded = self._decode(message, msg)
                if decoded is not None:
                    found[key] = decoded
            return found if len(found) == 2 and self.status is not None else None

        self._wait_for("INFO", info)
        state = self.status["RigState"]
        if state in (c.states["CONDITIONING"], c.states["RUNNING"]) and self._another_host_beats():
            raise ProtocolError(f"the rig is running run {self.status['RunCounter']} for another host (its heartbeat "
                                f"is on {self.bus.channel_info}); wait until it is done, or stop that session")
        if state not in (c.states["IDLE"], c.states["DONE"]):
            self.reset()  # a run or a latched fault left by a host that is gone
        models = {v: k for k, v in c.thermal_models.items()}
        return RigInfo(protocol_version=int(found["info"]["ProtocolVersion"]), rate_hz=int(found["info"]["SampleRate"]),
                       seed=int(found["info"]["Seed"]), noise=float(found["unit"]["Noise"]),
                       thermal_model=models.get(found["info"]["ThermalModel"], "unknown"),
                       unit_sha_prefix=f"{int(found['unit']['UnitSha']):012x}")

    def _another_host_beats(self, window_s: float = 0.35) -> bool:
        """True when another host's heartbeat is on the bus (a bus never returns our own frames)."""
        deadline = self.clock() + window_s
        while self.clock() < deadline:
            msg = self.recv(0.05)
            if msg is not None and msg.arbitration_id == self.codec.heartbeat.frame_id and not msg.is_extended_id:
                return True
        return False

    def reset(self) -> None:
        """RESET, and wait until the rig reports IDLE."""
        c = self.codec
        self.command("RESET")
        self._wait_for("RESET", lambda m, status: status if status and status["RigState"] == c.states["IDLE"] else None)

    def start(self, spec: RunSpec, *, fast: bool) -> int:
        """Send the setup and START; the rig's run counter once it accepts, RigFault if it refuses."""
        c = self.codec
        frames = c.encode_setup(spec)
        if self.status is None:
            self._wait_for("a status request", lambda m, status: status)
        expected = (self.status["RunCounter"] + 1) % 65536
        for frame_id, data in frames:
            self.send(frame_id, data)
        self.command("START", fast=fast, crc=setup_crc(d for _, d in frames))

        def answer(msg, status):
            fault = self._fault(msg)
            if fault is not None and not fault["Latched"]:
                raise self.fault_error(fault, f"{spec.stem}: START refused")
            if status and status["RunCounter"] == expected and status["RigState"] != c.states["IDLE"]:
                return status
            return None

        return self._wait_for(f"START of {spec.stem}", answer)["RunCounter"]

    def acquire(self, spec: RunSpec, run_counter: int, recorder: RunRecorder, progress=None) -> RunOutcome:
        """Receive the run's frames into ``recorder`` until the rig reports DONE, a fault or a stop."""
        c = self.codec
        sample_ids = recorder.frames
        status_id, fault_id = c.status.frame_id, c.fault.frame_id
        names = {v: k for k, v in c.states.items()}
        tripped = None  # the sample count of a FAULT status of this run that the stream confirmed
        while True:
            msg = self.recv(0.05)
            if msg is None:
                recorder.process()
                recorder.flush()
                continue
            fid = msg.arbitration_id
            if fid in sample_ids and not msg.is_extended_id:
                recorder.add(fid, msg.data, token=msg)
            elif fid == status_id:
                s = self._track_status(msg)
                if s is None or s["RunCounter"] != run_counter:
                    continue
                state = names.get(s["RigState"], "")
                index = s["SampleIndex"]
                if not recorder.status(state, index, msg.timestamp):
                    continue  # not (yet) confirmed by the sample stream: another client's, or judged later
                if state == "RUNNING" and progress:
                    progress(index)
                elif state == "DONE":
                    recorder.finish(index, done=True)
                    if progress:
                        progress(index)
                    return RunOutcome(done=True, run_counter=run_counter)
                elif state == "IDLE":
                    recorder.finish(index)
                    return RunOutcome(done=False, run_counter=run_counter,
                                      reason="the rig returned to IDLE before the end (stopped by another host?)")
                elif state == "FAULT":
                    tripped = index  # the rig's own FAULT: its RigFault frame follows
            elif fid == fault_id:
                fault = self._fault(msg)
                if fault is not None and fault["Latched"] and fault["RunCounter"] == run_counter and tripped is not None:
                    recorder.finish(tripped)
                    return RunOutcome(done=False, run_counter=run_counter, reason=fault["name"], fault=fault)
