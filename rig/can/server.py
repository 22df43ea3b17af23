"""``isu rig serve``: an asyncio socketcand server whose bus is shared by its clients and a rig node.

Every frame a client sends reaches every other client in raw mode and the rig node; every
frame the node sends reaches every client. So python-can's ``socketcand`` interface,
``can_logger``, ``can_viewer`` and ``cantools monitor`` are real, independent clients of the
twin. The server binds loopback unless told otherwise and sends no UDP discovery beacon.

Robustness: malformed input is dropped and counted, never answered with a text error once a
client is in raw mode (python-can's parser would fail); lines are capped; a client that
stops reading is disconnected after ``drain_timeout_s`` rather than stall the bus; a client
that disconnects mid-run leaves the rig to its heartbeat watchdog, which stops excitation.
A connection that has not reached raw mode within ``idle_timeout_s`` is closed; at
``max_connections`` (lowered to what the process's file limit allows) a new connection is
told so in one ``< error ... >`` line and closed, so the server never runs out of file
descriptors; a message that repeats (a flood of refusals, an error of the event loop, asyncio's own
warnings) is logged once, and then once per :data:`REPEAT_SUMMARY_S` with the count of its repeats.

Back-pressure: while a client's send buffer is full, the rig holds its sample stream (its
status and its watchdog go on), so with FAST pacing it streams as fast as the slowest client
reads, and loses nothing; a client relaying frames waits at most ``RELAY_WAIT_S`` for a full
client, so that a stuck monitor never delays another host's heartbeat into the watchdog.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import asyncio
import errno
import ipaddress
import logging
import os
import resource
import socket
import sys
import time

import can

from isu_bench.rig.can import socketcand as wire
from isu_bench.rig.can.errors import TransportError

if TYPE_CHECKING:  # the server runs a node it is given; a bus-only server loads no twin
    from isu_bench.rig.can.node import RigNode

WRITE_BUFFER_HIGH = 256 * 1024
RAW_PAUSE_S = 0.1  # python-can reads the rawmode < ok > with one recv: no frame may share its segment
RELAY_WAIT_S = 0.05
HOUSEKEEPING_S = 0.1
LOGGED_MALFORMED = 5
REPEAT_SUMMARY_S = 5.0  # a repeated log line: once, then its count at most this often
FD_MARGIN = 8  # file descriptors kept free beyond those open at start: the listening socket, a refusal, a log
ACCEPT_RETRY_S = 0.1


def is_loopback(host: str) -> bool:
    """True for a loopback address or ``localhost``."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def _file_limit() -> int | None:
    """The process's soft limit on open files (None: unlimited)."""
    soft, _ = resource.getrlimit(resource.RLIMIT_NOFILE)
    return None if soft == resource.RLIM_INFINITY else int(soft)


def _open_files() -> int:
    """Files this process has open now (Linux and macOS list them; elsewhere a generous guess)."""
    for folder in ("/proc/self/fd", "/dev/fd"):
        try:
            return len(os.listdir(folder))
        except OSError:
            continue
    return 32


class _LoopLog(logging.Handler):
    """asyncio's own log lines (writes to a lost connection, ...) through the server's :meth:`~SocketcandServer.say`:
    one line each, without a traceback, repeats counted."""

    def __init__(self, server: "SocketcandServer"):
        super().__init__(logging.WARNING)
        self.server = server

    def emit(self, record: logging.LogRecord) -> None:
        exc = record.exc_info[1] if record.exc_info else None
        detail = f": {type(exc).__name__}: {exc}" if exc is not None else ""
        self.server.say(f"asyncio {record.msg}", f"event loop: {record.getMessage()}{detail}")


class _Client:
    def __init__(self, writer: asyncio.StreamWriter, connected_at: float):
        self.writer = writer
        self.connected_at = connected_at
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

    def send(self, data: bytes) -> None:
        """Write to the client unless its connection is closing: asyncio logs a warning for every write to a
        lost connection (5,000 echoes to a client that had gone were 9,988 lines)."""
        if not self.writer.transport.is_closing():
            self.writer.write(data)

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
        The CAN channel name clients open: one word of printable ASCII (no spaces, ``<`` or ``>``).
    node : RigNode, optional
        The rig on this bus; None serves a bus without one (a rig can join as a client).
    log : callable
        Takes one line of text (default: stderr).
    max_line_bytes : int
        Longest input element accepted.
    drain_timeout_s : float
        A raw-mode client whose send buffer stays full this long is disconnected [s].
    idle_timeout_s : float
        A connection not in raw mode after this long is closed [s].
    max_connections : int
        Connections served at once; more are refused in one line (lowered to the file limit).
    """

    def __init__(self, *, channel: str = wire.DEFAULT_CHANNEL, node: RigNode | None = None, log=None,
                 max_line_bytes: int = wire.MAX_LINE_BYTES, drain_timeout_s: float = 5.0, idle_timeout_s: float = 10.0,
                 max_connections: int = 64, clock=time.monotonic):
        wire.check_channel(channel)
        if int(max_connections) != max_connections or max_connections < 1:
            raise TransportError(f"max_connections {max_connections}: at least 1")
        if not idle_timeout_s > 0:
            raise TransportError(f"idle_timeout_s {idle_timeout_s}: more than 0 s")
        self.channel, self.node, self.clock = channel, node, clock
        self.log = log or (lambda line: print(f"isu rig serve: {line}", file=sys.stderr, flush=True))
        self.max_line_bytes, self.drain_timeout_s, self.idle_timeout_s = max_line_bytes, drain_timeout_s, idle_timeout_s
        self.max_connections = int(max_connections)
        self.clients: set[_Client] = set()
        self.stats = {"clients": 0, "frames_from_clients": 0, "frames_from_rig": 0, "malformed_dropped": 0,
                      "slow_clients_dropped": 0, "idle_closed": 0, "refused": 0}
        self._repeats: dict[str, list] = {}  # key -> [line, repeats not yet logged, when last logged]
        self._wake = asyncio.Event()
        self._listener: socket.socket | None = None
        self._tasks: list[asyncio.Task] = []
        self._handlers: set[asyncio.Task] = set()
        self._asyncio_log: logging.Handler | None = None

    def say(self, key: str, line: str) -> None:
        """Log ``line``; a line of the same ``key`` again within :data:`REPEAT_SUMMARY_S` is only counted."""
        now = self.clock()
        entry = self._repeats.get(key)
        if entry is None or now - entry[2] >= REPEAT_SUMMARY_S and entry[1] == 0:
            self._repeats[key] = [line, 0, now]
            self.log(line)
        else:
            entry[0] = line
            entry[1] += 1

    def _summarise_repeats(self, *, final: bool = False) -> None:
        now = self.clock()
        for key, entry in self._repeats.items():
            line, repeats, last = entry
            if repeats and (final or now - last >= REPEAT_SUMMARY_S):
                self.log(f"{line} (and {repeats} more like it in {now - last:.0f} s)")
                entry[1], entry[2] = 0, now

    async def start(self, host: str = wire.DEFAULT_HOST, port: int = wire.DEFAULT_PORT) -> tuple[str, int]:
        """Listen on TCP ``host:port`` (0 picks a free port); returns the address bound."""
        loop = asyncio.get_running_loop()
        loop.set_exception_handler(self._loop_error)
        self._asyncio_log = _LoopLog(self)
        logging.getLogger("asyncio").addHandler(self._asyncio_log)
        logging.getLogger("asyncio").propagate = False  # not also to the last-resort handler on stderr
        limit = _file_limit()
        spare = None if limit is None else limit - _open_files() - FD_MARGIN
        if spare is not None and self.max_connections > spare:
            lowered = max(1, spare)
            self.log(f"serving at most {lowered} connections, not {self.max_connections}: this process may open "
                     f"{limit} files (ulimit -n)")
            self.max_connections = lowered
        family = socket.AF_INET6 if ":" in host else socket.AF_INET
        try:
            self._listener = socket.create_server((host, port), family=family, backlog=128)
        except (OSError, OverflowError) as exc:
            raise TransportError(f"cannot listen on {host}:{port}: {getattr(exc, 'strerror', None) or exc}; "
                                 f"pick another --port (0 picks a free one)") from None
        self._listener.setblocking(False)
        bound = self._listener.getsockname()
        self._tasks = [asyncio.create_task(self._accept_loop()), asyncio.create_task(self._housekeeping())]
        if self.node is not None:
            self._tasks.append(asyncio.create_task(self._rig_loop()))
        return bound[0], bound[1]

    async def close(self) -> None:
        for task in self._tasks:
            task.cancel()
            try:
                await task
            except asyncio.CancelledError:
                pass
        if self._listener is not None:
            self._listener.close()
        for client in list(self.clients):
            client.stop_draining()
            client.writer.close()
        for task in list(self._handlers):
            task.cancel()
        if self._handlers:
            await asyncio.gather(*self._handlers, return_exceptions=True)
        self._summarise_repeats(final=True)
        if self._asyncio_log is not None:
            asyncio_logger = logging.getLogger("asyncio")
            asyncio_logger.removeHandler(self._asyncio_log)
            asyncio_logger.propagate = not asyncio_logger.handlers
            self._asyncio_log = None

    def _loop_error(self, loop, context: dict) -> None:
        """The event loop's own errors, one line each (no traceback), repeats counted."""
        exc = context.get("exception")
        text = context.get("message", "error")
        detail = f": {type(exc).__name__}: {exc}" if exc is not None else ""
        self.say(f"loop {text} {type(exc).__name__ if exc else ''}", f"event loop: {text}{detail}")

    # --- clients ------------------------------------------------------------------------------
    async def _accept_loop(self) -> None:
        """Accept one connection at a time: serve it, or refuse it in one line when the server is full."""
        loop = asyncio.get_running_loop()
        while True:
            try:
                sock, peer = await loop.sock_accept(self._listener)
            except OSError as exc:  # out of file descriptors after all (other users of the process's limit)
                if exc.errno in (errno.EMFILE, errno.ENFILE, errno.ENOBUFS, errno.ENOMEM):
                    self.say("accept", f"cannot accept a connection: {exc.strerror}; retrying every {ACCEPT_RETRY_S:g} s")
                    await asyncio.sleep(ACCEPT_RETRY_S)
                    continue
                raise
            if len(self._handlers) >= self.max_connections:  # handlers: clients, and those not yet started
                self.stats["refused"] += 1
                self.say("refused", f"refused a connection from {peer[0]}:{peer[1]}: already serving "
                                    f"{self.max_connections} connections (--max-connections)")
                try:
                    sock.setblocking(False)
                    sock.send(wire.error(f"too many connections: this server serves {self.max_connections} at once; "
                                         f"try again when one has closed"))
                except OSError:
                    pass
                sock.close()
                continue
            task = asyncio.create_task(self._serve(sock))
            self._handlers.add(task)
            task.add_done_callback(self._handlers.discard)

    async def _serve(self, sock: socket.socket) -> None:
        try:
            reader, writer = await asyncio.open_connection(sock=sock, limit=65536)
        except OSError:
            sock.close()
            return
        await self._on_client(reader, writer)

    async def _on_client(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        sock = writer.get_extra_info("socket")
        if sock is not None:
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        writer.transport.set_write_buffer_limits(high=WRITE_BUFFER_HIGH)
        client = _Client(writer, self.clock())
        client.tokens.max_bytes = self.max_line_bytes
        self.clients.add(client)
        self.stats["clients"] += 1
        self.say("connect", f"client {client.peer} connected")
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
            self.say("disconnect", f"client {client.peer} disconnected ({client.frames_in} frames in, "
                                   f"{client.frames_out} out, {client.malformed} malformed input(s) dropped)")

    def _on_token(self, client: _Client, token: bytes) -> can.Message | None:
        command = wire.parse_command(token)
        verb = command.verb if command else None
        if verb == "echo" and not command.args:
            client.send(wire.ECHO)
        elif client.mode == "new" and verb == "open":
            if command.args == (self.channel,):
                client.mode = "bcm"
                client.send(wire.OK)
            else:
                client.send(wire.error(f"unknown channel {' '.join(command.args)}; this server serves {self.channel}"))
        elif client.mode == "bcm" and verb == "rawmode" and not command.args:
            client.mode = "raw"
            client.send(wire.OK)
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
            client.send(wire.error(what))
        return None

    def _malformed(self, client: _Client, token: bytes, valid: str) -> None:
        client.other_dropped += 1
        if client.malformed <= LOGGED_MALFORMED:
            self.say("malformed", f"dropped malformed input from {client.peer}: {token[:80]!r} ({valid})")

    def _release(self, client: _Client) -> None:
        client.ready = True
        if client.held:
            client.send(b"".join(client.held))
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
                client.send(payload)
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
        """Disconnect clients whose send buffer has stayed full for ``drain_timeout_s``, close connections
        still not in raw mode after ``idle_timeout_s``, and log the counts of repeated lines."""
        while True:
            now = self.clock()
            congested = self._congested()
            for client in list(self.clients):
                if client.mode != "raw" and now - client.connected_at > self.idle_timeout_s:
                    self.stats["idle_closed"] += 1
                    self.say("idle", f"client {client.peer} closed: no channel opened in raw mode within "
                                     f"{self.idle_timeout_s:g} s (--idle-timeout-s)")
                    client.send(wire.error(f"idle for {self.idle_timeout_s:g} s without opening a channel"))
                    client.writer.close()
                    self.clients.discard(client)
                elif client not in congested:
                    client.congested_since = None
                elif client.congested_since is None:
                    client.congested_since = now
                elif now - client.congested_since > self.drain_timeout_s:
                    self.stats["slow_clients_dropped"] += 1
                    self.say("slow", f"client {client.peer} stopped reading for {self.drain_timeout_s:g} s: disconnected")
                    client.writer.transport.abort()
            self._summarise_repeats()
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
