"""Open the host's bus: an in-process rig on python-can's virtual bus, or an external rig's bus.

``virtual``: the rig node runs in a thread of this process on a private virtual channel
(python-can's virtual channels live inside one process). ``socketcand``: a TCP connection
to ``isu rig serve`` (probed first, so that a missing server is one clear error instead of
python-can's ten seconds of retries). Any other name is passed to ``can.Bus`` as the
interface (``socketcan`` with ``vcan0`` on a Linux host, vendor interfaces, ...).
"""

from __future__ import annotations

import contextlib
import logging
import socket
import uuid
from typing import TYPE_CHECKING

import can

from isu_bench.rig.can import socketcand as wire
from isu_bench.rig.can.errors import TransportError

if TYPE_CHECKING:  # the host's side of an external rig needs no twin: the node is imported where it runs
    from isu_bench.rig.can.node import RigNode


def quiet_python_can() -> None:
    """Silence python-can's socketcand client below CRITICAL.

    It logs a warning on every partial read, and an error, with the whole traceback, for every
    failed receive or send, which it then raises as well: the host says that error in one line
    (:func:`isu_bench.rig.can.client.bus_failure`), so the log line would only print the traceback first.
    """
    logging.getLogger("can.interfaces.socketcand").setLevel(logging.CRITICAL)
    logging.getLogger("can.interfaces.socketcand.socketcand").setLevel(logging.CRITICAL)


def probe_socketcand(host: str, port: int, *, timeout_s: float = 2.0) -> None:
    """Check that a socketcand server answers ``< hi >`` at host:port; TransportError if not."""
    hint = f"start one with `isu rig serve --port {port}`"
    try:
        with socket.create_connection((host, port), timeout=timeout_s) as sock:
            greeting = sock.recv(256)
    except socket.timeout:
        raise TransportError(f"{host}:{port} accepted a connection but said nothing in {timeout_s:g} s; "
                             f"is it a socketcand server? ({hint})") from None
    except OSError as exc:
        raise TransportError(f"cannot connect to a socketcand server at {host}:{port} "
                             f"({exc.strerror or exc}); {hint}") from None
    if greeting.startswith(b"< error "):
        said = greeting[len(b"< error "):].split(b" >")[0].decode("ascii", "replace")
        raise TransportError(f"the socketcand server at {host}:{port} refused the connection: {said}")
    if not greeting.startswith(wire.HI):
        raise TransportError(f"{host}:{port} answered {greeting[:40]!r}, not a socketcand '< hi >'")


def open_bus(interface: str, *, channel: str, host: str = wire.DEFAULT_HOST, port: int = wire.DEFAULT_PORT,
             bus_kwargs: dict | None = None) -> can.BusABC:
    """A python-can bus to an external rig (see the module notes)."""
    kwargs = dict(bus_kwargs or {})
    if interface == "socketcand":
        if port == 0:
            raise TransportError("port 0: a client connects to the port its server listens on; only `isu rig serve "
                                 "--port 0` picks a free one (and prints it)")
        quiet_python_can()
        probe_socketcand(host, port)
        kwargs.update(host=host, port=port)
    try:
        return can.Bus(interface=interface, channel=channel, **kwargs)
    except (can.CanError, OSError, ValueError, ImportError, TypeError, NotImplementedError) as exc:
        where = f"{host}:{port} channel {channel}" if interface == "socketcand" else f"channel {channel}"
        raise TransportError(f"cannot open the {interface} bus ({where}): {exc}") from None


def _least_behind(bus: can.BusABC) -> int:
    """Frames waiting in the emptiest receive queue of the other buses on a virtual channel.

    The least-behind reader sets the pace, so a bus that nobody reads cannot stall the rig.
    (``channel`` is python-can's list of the channel's queues, VirtualBus in python-can 4.)
    """
    return min((q.qsize() for q in bus.channel if q is not bus.queue), default=0)


@contextlib.contextmanager
def in_process_rig(node: RigNode):
    """Run ``node`` in a thread on a private virtual channel; yield the host's bus on that channel."""
    from isu_bench.rig.can.runner import NodeRunner

    # no trailing digits: python-can's BLF writer reads a channel number from them (and a long one overflows)
    channel = f"isu-rig-{uuid.uuid4().hex[:12]}-virtual"
    rig_bus = can.Bus(interface="virtual", channel=channel)
    host_bus = can.Bus(interface="virtual", channel=channel)
    runner = NodeRunner(node, rig_bus, backlog=lambda: _least_behind(rig_bus))
    try:
        runner.start()
        yield host_bus
    finally:
        runner.stop()
        host_bus.shutdown()
        rig_bus.shutdown()
        if runner.error is not None:  # the rig thread failed: that, not the host's "rig lost", is the news
            raise runner.error
