"""The host's heartbeat, sent from a thread of its own so that nothing the host does can starve it.

The rig stops excitation after 500 ms without a HostHeartbeat. The host used to beat from
its receive loop, the thread that also checks, decodes and writes the samples and the raw
log, so a slow disk, a log writer's burst or a loaded machine could hold one beat past the
limit and cut the run. :class:`Heartbeat` beats every ``period_s`` on schedule (each beat is
due at ``start + k * period_s``, so a late one does not push the next back) whatever the
receive loop is doing.

It still stops for a host that has stopped: the receive loop renews a lease on every call
(:meth:`Heartbeat.renew`), and without a renewal for ``lease_s`` (several times the rig's
limit, far beyond any stall of a working host) the heartbeat falls silent and the rig's
watchdog stops excitation, as it would for a host that had died.

Why not python-can's ``bus.send_periodic``: on the virtual and socketcand interfaces it is
a thread as well, but one that sends without the lock the host's own sends take (socketcand
writes one TCP stream), logs a traceback when the bus fails and cannot fall silent for a hung
host; a kernel (SocketCAN BCM) task would beat on for a host that hangs.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable


class Heartbeat:
    """Call ``beat(alive_counter)`` every ``period_s`` from a daemon thread while the lease holds.

    Parameters
    ----------
    beat : callable
        Sends one heartbeat with the given AliveCounter (0..255); an exception stops the
        heartbeat and is kept in :attr:`error` for the owner to report.
    period_s : float
        Beat period [s].
    lease_s : float
        The heartbeat falls silent when :meth:`renew` has not been called for this long [s].
    """

    def __init__(self, beat: Callable[[int], None], *, period_s: float = 0.1, lease_s: float = 5.0,
                 clock=time.monotonic, name: str = "isu-host-heartbeat"):
        self.beat, self.period_s, self.lease_s, self.clock, self.name = beat, period_s, lease_s, clock, name
        self.alive = 0
        self.beats = 0
        self.error: BaseException | None = None
        self._renewed = clock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    @property
    def running(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    @property
    def started(self) -> bool:
        """Started and not stopped (cheap: the receive loop asks for every frame); :attr:`error` says if it failed."""
        return self._thread is not None

    def start(self) -> "Heartbeat":
        """Beat now, then every period (idempotent while it runs)."""
        if not self.running and self.error is None:
            self._stop.clear()
            self._renewed = self.clock()
            self._thread = threading.Thread(target=self._run, name=self.name, daemon=True)
            self._thread.start()
        return self

    def renew(self, now: float | None = None) -> None:
        """The owner is alive (at ``now``, by :attr:`clock`): extend the lease."""
        self._renewed = self.clock() if now is None else now

    def stop(self) -> None:
        """Stop beating and wait for the thread (idempotent)."""
        self._stop.set()
        thread, self._thread = self._thread, None
        if thread is not None and thread is not threading.current_thread():
            thread.join()

    def _run(self) -> None:
        due = self.clock()
        while not self._stop.is_set():
            if self.clock() - self._renewed <= self.lease_s:
                self.alive = (self.alive + 1) % 256
                try:
                    self.beat(self.alive)
                except BaseException as exc:  # the bus failed: the owner reports it, in its own thread
                    self.error = exc
                    return
                self.beats += 1
            due += self.period_s
            now = self.clock()
            if due <= now:  # this thread itself was held (a stopped process): one period after the late beat
                due = now + self.period_s
            self._stop.wait(due - now)
