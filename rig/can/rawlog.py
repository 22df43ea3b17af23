"""A run's raw frame log (BLF, ASC or MF4 through python-can), stamped with the rig's sample time.

Every tool that plots a log takes its timestamps as the time axis, so the log carries the
rig's time, not the host's: sample frame k of a run at rate r is stamped ``t0 + k / r``,
whatever the pacing (with FAST pacing a run's samples arrive in a fraction of their time).
``t0`` is the wall-clock arrival of the rig's first RUNNING status of the run, less its
SampleIndex over the rate (the status that starts the stream says 0). Every other frame
(status, heartbeats, commands, and frames that were not placed) is stamped with the time
of the last sample frame before it, so the log's time never goes back. Frames logged before
the stream starts keep their wall-clock stamps (they are all earlier than ``t0``).

A frame's index is known once the recorder has placed its window (at the next RigStatus),
so frames wait here until then: the log lags the bus by at most one window (128 samples).
What the wall clock saw is kept as statistics (:meth:`SampleTimeLog.arrival`).
"""

from __future__ import annotations

import math

import can

from isu_bench.rig.errors import RunFileError
from isu_bench.rig.layout import LOG_FORMATS


def check_format(log_format: str) -> None:
    """Refuse a log format this installation cannot write, before anything is recorded."""
    if log_format not in LOG_FORMATS:
        raise RunFileError(f"log format {log_format!r} is not one of {', '.join(LOG_FORMATS)}")
    if log_format == "mf4":
        try:
            import asammdf  # noqa: F401  (python-can's MF4 writer needs it)
        except ImportError:
            raise RunFileError("--log-format mf4 needs asammdf, which is not installed: "
                               "pip install 'isu-bench[mdf]' (or choose blf or asc)") from None


def open_writer(path) -> can.Listener:
    """python-can's writer for ``path`` (by suffix); one line when it cannot be opened."""
    check_format(path.suffix.lstrip("."))
    try:
        return can.Logger(str(path))
    except OSError as exc:
        raise RunFileError(f"{path}: cannot write the raw frame log ({exc.strerror or exc})") from None


class SampleTimeLog:
    """The listener the client feeds every frame sent and received (see the module notes).

    Parameters
    ----------
    writer : can.Listener
        python-can's writer (``can.Logger(path)``).
    rate_hz : float
        The run's sample rate [Hz].
    """

    def __init__(self, writer: can.Listener, rate_hz: float):
        self.writer, self.rate_hz = writer, float(rate_hz)
        self.t0: float | None = None
        self.streaming = False
        self._pending: list[can.Message] = []
        self._index: dict[int, int] = {}  # id(message) -> sample index, for frames placed
        self._last = -math.inf
        self._placed_any = False
        self._late_min = math.inf
        self._late_max = -math.inf
        self._first_arrival = self._last_arrival = None
        self._channels: dict = {}

    def __call__(self, msg: can.Message) -> None:
        if self.streaming:
            self._pending.append(msg)
        else:
            self._write(msg, msg.timestamp)

    def start_stream(self) -> None:
        """From now on (the run was accepted), frames wait for their place."""
        self.streaming = True

    def set_clock(self, arrival: float, samples_sent: int) -> None:
        """The rig's first RUNNING status of the run arrived at ``arrival`` [s, wall clock] saying ``samples_sent``."""
        if self.t0 is None:
            self.t0 = arrival - samples_sent / self.rate_hz

    def place(self, indices: dict[int, int]) -> None:
        """Frames placed by the recorder: ``id(message) -> sample index``."""
        self._index.update(indices)

    def release(self) -> None:
        """Write every frame waiting, each placed one at its sample time, the others after the one before."""
        pending, self._pending = self._pending, []
        index, self._index = self._index, {}
        if self.t0 is None:  # no RUNNING status seen: the first frame placed sets the clock
            first = next((m for m in pending if id(m) in index), None)
            if first is None:
                self._pending = pending  # nothing to set the clock by yet
                self._index = index
                return
            self.t0 = first.timestamp - index[id(first)] / self.rate_hz
        t0, rate, last, placed_any = self.t0, self.rate_hz, self._last, self._placed_any
        late_min, late_max, first_arrival, last_arrival = self._late_min, self._late_max, None, None
        channels, write = self._channels, self.writer.on_message_received
        for msg in pending:  # one frame at a time, in arrival order: the loop every frame of a run goes through
            k = index.get(id(msg))
            arrival = msg.timestamp
            if k is None:  # after the last sample frame; before the first, its own time (all before t0)
                stamp = last if placed_any else min(arrival, t0)
            else:
                stamp = t0 + k / rate
                placed_any = True
                late = arrival - stamp
                if late < late_min:
                    late_min = late
                if late > late_max:
                    late_max = late
                if first_arrival is None:
                    first_arrival = arrival
                last_arrival = arrival
            if stamp < last:
                stamp = last
            last = msg.timestamp = stamp
            channel = msg.channel
            if channel.__class__ is str:  # every writer reads channel2int(msg.channel): once per name, not per frame
                number = channels.get(channel, channels)
                if number is channels:
                    number = channels[channel] = can.util.channel2int(channel)
                msg.channel = number
            write(msg)
        self._last, self._placed_any, self._late_min, self._late_max = last, placed_any, late_min, late_max
        if first_arrival is not None:
            self._first_arrival = first_arrival if self._first_arrival is None else self._first_arrival
            self._last_arrival = last_arrival

    def _write(self, msg: can.Message, stamp: float) -> None:
        """One frame before the stream starts, at its own time (never before the frame written last)."""
        self._last = msg.timestamp = max(stamp, self._last)
        self.writer.on_message_received(msg)

    def arrival(self) -> dict | None:
        """What the wall clock saw of the placed sample frames: span and lateness against their sample time [s]."""
        if self._first_arrival is None:
            return None
        return {"stream_wall_s": round(self._last_arrival - self._first_arrival, 6),
                "late_min_s": round(self._late_min, 6), "late_max_s": round(self._late_max, 6)}

    def stop(self) -> None:
        """Write what is left (each after the frame before it) and close the file."""
        if self.t0 is None:
            self.t0 = self._pending[0].timestamp if self._pending else 0.0
        self.release()
        self.writer.stop()
