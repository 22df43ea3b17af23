"""``isu rig serve``: an asyncio socketcand server whose bus is shared by its clients and a rig node.

Every frame a client sends reaches every other client in raw mode and the rig node; every
frame the node sends reaches every client. So python-can's ``socketcand`` interface,
``can_logger``, ``can_viewer`` and ``cantools monitor`` are real, independent clients of the
twin. The server binds loopback unless told otherwise and sends no UDP discovery beacon.

Robustness: malformed input is dropped and counted, never answered with a text error once a
client is in raw mode (python-can's parser would fail); lines are capped; a client that
stops reading is disconnected after ``drain_timeout_s`` rather than stall the bus; a client
that disconnects mid-run leaves the rig to its heartbeat watchdog, which stops excitation.

Back-pressure: while a client's send buffer is full, the rig holds its sample stream (its
status and its watchdog go on), so with FAST pacing it streams as fast as the slowest client
reads, and loses nothing; a client relaying frames waits at most ``RELAY_WAIT_S`` for a full
client, so that a stuck monitor never delays another host's heartbeat into the watchdog.
"""

from __future__ import annotations

import asyncio
import ipaddress
import socket
import sys
import time

import can

from rig.can import socketcand as wire
from rig.can.node import RigNode

WRITE_BUFFER_HIGH = 256 * 1024
RAW_PAUSE_S = 0.1  # python-can reads the rawmode < ok > with one recv: no frame may share its segment
RELAY_WAIT_S = 0.05
HOUSEKEEPING_S = 0.1
LOGGED_MALFORMED = 5


def is_loopback(host: str) -> bool:
    """True for a loopback address or ``localhost``."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


class _Client:
    def __init__(self, writer: asyncio.StreamWriter):
        self.writer = writer
        peer = writer.get_extra_info("peername") or ("?", 0)
        self.peer = f"{peer[0]}:{peer[1]}"
        self.mode = "new"  # -> "bcm" after open -> "raw" after rawmode
        self.ready = False  # raw mode and past the pause
        self.held: list[bytes] = []
        self.tokens = wire.TokenBuffer()
        self.frames_in = self.frames_out = self.other_dropped = 0
        self.congested_since: float | None = None
        self.drain: asyncio.Task | None = None  # at most one wait for its buffer to empty, however often asked

    def drained(self) -> asyncio.Task:
        """The task that ends when this client's send buffer is below its limit (or the client is gone)."""
        if self.drain is None or self.drain.done():
            self.drain = asyncio.get_running_loop().create_task(self._drain())
        return self.drain

    async def _drain(self) -> None:
        try:
            await self.writer.drain()
        except (ConnectionError, OSError):
            pass  # the client is gone: its reader's loop ends and disconnects it

    def stop_draining(self) -> None:
        if self.drain is not None:
            self.drain.cancel()

    @property
    def malformed(self) -> int:
        return self.tokens.dropped + self.other_dropped


class SocketcandServer:
    """A socketcand server (raw mode) for one channel, optionally hosting a rig node.

    Parameters
    ----------
    channel : str
        The CAN channel name clients open.
    node : RigNode, optional
        The rig on this bus; None serves a bus without one (a rig can join as a client).
    log : callable
        Takes one line of text (default: stderr).
    """

    def __init__(self, *, channel: str = wire.DEFAULT_CHANNEL, node: RigNode | None = None, log=None,
                 max_line_bytes: int = wire.MAX_LINE_BYTES, drain_timeout_s: float = 5.0, clock=time.monotonic):
        self.channel, self.node, self.clock = channel, node, clock
        self.log = log or (lambda line: print(f"isu rig serve: {line}", file=sys.stderr, flush=True))
        self.max_line_bytes, self.drain_timeout_s = max_line_bytes, drain_timeout_s
        self.clients: set[_Client] = set()
        self.stats = {"clients": 0, "frames_from_clients": 0, "frames_from_rig": 0, "malformed_dropped": 0,
                      "slow_clients_dropped": 0}
        self._wake = asyncio.Event()
        self._server: asyncio.base_events.Server | None = None

    async def start(self, host: str = wire.DEFAULT_HOST, port: int = wire.DEFAULT_PORT) -> tuple[str, int]:
        """Listen on TCP ``host:port`` (0 picks a free port); returns the address bound."""
        self._server = await asyncio.start_server(self._on_client, host, port, reuse_address=True)
        bound = self._server.sockets[0].getsockname()
        self._tasks = [asyncio.create_task(self._housekeeping())]
        if self.node is not None:
            self._tasks.append(asyncio.create_task(self._rig_loop()))
        return bound[0], bound[1]

    async def close(self) -> None:
        if self._server is not None:
            self._server.close()
        for client in list(self.clients):
            client.stop_draining()
            client.writer.close()
        for task in getattr(self, "_tasks", []):
            task.cancel()
            try:
                await task
            except asyncio.CancelledError:
                pass

    # --- clients ------------------------------------------------------------------------------
    async def _on_client(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        sock = writer.get_extra_info("socket")
        if sock is not None:
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        writer.transport.set_write_buffer_limits(high=WRITE_BUFFER_HIGH)
        client = _Client(writer)
        client.tokens.max_bytes = self.max_line_bytes
        self.clients.add(client)
        self.stats["clients"] += 1
        self.log(f"client {client.peer} connected")
        try:
            writer.write(wire.HI)
            await writer.drain()
            while True:
                data = await reader.read(65536)
                if not data:
                    break
                frames = []
                for token in client.tokens.feed(data):
                    frame = self._on_token(client, token)
                    if frame is not None:
                        frames.append(frame)
                if frames:
                    client.frames_in += len(frames)
                    self.stats["frames_from_clients"] += len(frames)
                    self._relay(frames, source=client)
                    await self._wait_for_congested(RELAY_WAIT_S)
        except (ConnectionError, OSError):
            pass
        finally:
            self.clients.discard(client)
            client.stop_draining()
            self.stats["malformed_dropped"] += client.malformed
            writer.close()
            self.log(f"client {client.peer} disconnected ({client.frames_in} frames in, {client.frames_out} out, "
                     f"{client.malformed} malformed input(s) dropped)")

    def _on_token(self, client: _Client, token: bytes) -> can.Message | None:
        command = wire.parse_command(token)
        verb = command.verb if command else None
        if verb == "echo" and not command.args:
            client.writer.write(wire.ECHO)
        elif client.mode == "new" and verb == "open":
            if command.args == (self.channel,):
                client.mode = "bcm"
                client.writer.write(wire.OK)
            else:
                client.writer.write(wire.error(f"unknown channel {' '.join(command.args)}; this server serves {self.channel}"))
        elif client.mode == "bcm" and verb == "rawmode" and not command.args:
            client.mode = "raw"
            client.writer.write(wire.OK)
            asyncio.get_running_loop().call_later(RAW_PAUSE_S, self._release, client)
        elif client.mode != "new" and verb == "send":
            frame = wire.parse_send(command.args)
            if frame is not None:
                return frame
            self._malformed(client, token, "expected < send ID DLC B0 .. B7 > with ID 3 or 8 hex digits and DLC 0-8")
        elif client.mode == "raw":
            self._malformed(client, token, "raw mode takes < send ... > and < echo >")
        else:
            what = "open a channel first: < open " + self.channel + " >" if client.mode == "new" else "this server supports rawmode, send and echo"
            client.writer.write(wire.error(what))
        return None

    def _malformed(self, client: _Client, token: bytes, valid: str) -> None:
        client.other_dropped += 1
        if client.malformed <= LOGGED_MALFORMED:
            self.log(f"dropped malformed input from {client.peer}: {token[:80]!r} ({valid})")

    def _release(self, client: _Client) -> None:
        client.ready = True
        if client.held and not client.writer.is_closing():
            client.writer.write(b"".join(client.held))
        client.held = []

    # --- the bus --------------------------------------------------------------------------------
    def _relay(self, frames: list[can.Message], source: _Client | None) -> None:
        """Send frames to every raw-mode client but their source, and to the rig when a client sent them."""
        payload = wire.frame_lines(frames, time.time())
        for client in self.clients:
            if client is source or client.mode != "raw":
                continue
            client.frames_out += len(frames)
            if client.ready:
                client.writer.write(payload)
            else:
                client.held.append(payload)
        if source is not None and self.node is not None:
            now = self.clock()
            for frame in frames:
                self.node.handle(frame, now)
            self._wake.set()

    def _congested(self) -> list[_Client]:
        return [c for c in self.clients
                if not c.writer.transport.is_closing() and c.writer.transport.get_write_buffer_size() > WRITE_BUFFER_HIGH]

    async def _wait_for_congested(self, bound_s: float) -> None:
        """Give full clients up to ``bound_s`` to take their frames (back-pressure on a relaying client).

        Each full client has one drain task, shared by every wait and cancelled when it
        disconnects: a client that stops reading costs one task, not one per wait.
        """
        congested = self._congested()
        if congested:
            await asyncio.wait([c.drained() for c in congested], timeout=bound_s)

    async def _housekeeping(self) -> None:
        """Disconnect clients whose send buffer has stayed full for ``drain_timeout_s``."""
        while True:
            now = self.clock()
            congested = self._congested()
            for client in self.clients:
                if client not in congested:
                    client.congested_since = None
                elif client.congested_since is None:
                    client.congested_since = now
                elif now - client.congested_since > self.drain_timeout_s:
                    self.stats["slow_clients_dropped"] += 1
                    self.log(f"client {client.peer} stopped reading for {self.drain_timeout_s:g} s: disconnected")
                    client.writer.transport.abort()
            await asyncio.sleep(HOUSEKEEPING_S)

    async def _rig_loop(self) -> None:
        node, clock = self.node, self.clock
        while True:
            hold = bool(self._congested())  # a full client: the stream waits, status and watchdog go on
            frames = node.poll(clock(), hold=hold)
            if frames:
                self.stats["frames_from_rig"] += len(frames)
                self._relay(frames, source=None)
            if hold:  # wake when a full client has taken its frames, or in 50 ms to tick status and watchdog
                await self._wait_for_congested(0.05)
                continue
            wait = node.next_deadline(clock())
            if wait <= 0:
                await asyncio.sleep(0)  # let the clients' readers run between blocks
                continue
            self._wake.clear()
            try:
                await asyncio.wait_for(self._wake.wait(), min(wait, 0.05))
            except asyncio.TimeoutError:
                pass
