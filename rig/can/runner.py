"""Run a rig node on a python-can bus: virtual (in-process), socketcand, socketcan or any other.

The driver owns the I/O and the clock; the node (:class:`isu_bench.rig.can.node.RigNode`) only says
what to send when. One loop reads every pending frame, then sends what the node has due
and sleeps in ``bus.recv`` until the node's next deadline, so a command wakes it at once.
"""

from __future__ import annotations

import threading
import time

import can

from isu_bench.rig.can.errors import TransportError
from isu_bench.rig.can.node import RigNode

MAX_SLEEP_S = 0.05


class NodeRunner:
    """Drive ``node`` on ``bus`` until :meth:`stop` (in a thread with :meth:`start`, or :meth:`run`).

    Parameters
    ----------
    node : RigNode
    bus : can.BusABC
        Any python-can bus; the runner does not shut it down.
    clock : callable
        Monotonic time [s].
    backlog : callable, optional
        Frames sent but not yet read by the receiver. Above ``max_backlog`` the node holds its
        stream (its status and watchdog go on) until the receiver catches up: python-can's
        virtual bus has no flow control of its own, and an in-process rig racing ahead of its
        host in FAST mode piles up frames, and the garbage collector's pauses over them can
        outlast the 500 ms watchdog.
    """

    def __init__(self, node: RigNode, bus: can.BusABC, *, clock=time.monotonic, backlog=None,
                 max_backlog: int = 4096):
        self.node, self.bus, self.clock = node, bus, clock
        self.backlog, self.max_backlog = backlog, max_backlog
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.error: BaseException | None = None

    def run(self) -> None:
        """Run in the calling thread until :meth:`stop`; a bus that fails raises TransportError."""
        node, bus, clock = self.node, self.bus, self.clock
        try:
            while not self._stop.is_set():
                msg = bus.recv(timeout=0)
                while msg is not None:
                    node.handle(msg, clock())
                    msg = bus.recv(timeout=0)
                hold = self.backlog is not None and self.backlog() > self.max_backlog
                for out in node.poll(clock(), hold=hold):
                    bus.send(out)
                wait = 0.001 if hold else node.next_deadline(clock())  # held: look again soon
                if wait > 0:
                    msg = bus.recv(timeout=min(wait, MAX_SLEEP_S))
                    if msg is not None:
                        node.handle(msg, clock())
        except (can.CanError, OSError) as exc:
            raise TransportError(f"the rig node lost its bus ({bus.channel_info}): {exc}") from None

    def _run_captured(self) -> None:
        try:
            self.run()
        except BaseException as exc:  # kept for the owner: a thread has nobody else to tell
            self.error = exc

    def start(self) -> "NodeRunner":
        self._thread = threading.Thread(target=self._run_captured, name="isu-rig-node", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        """Stop the loop and wait for the thread (idempotent)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join()
            self._thread = None

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.stop()
        return False
