"""Fixtures for the CAN tests: the twin, servers in subprocesses, a bus that injects faults.

Every server runs as its own process on a free loopback port (``--port 0``; it prints the
port it bound) and is always stopped, killed if it must be, when the test ends.
"""

from __future__ import annotations

import selectors
import socket
import signal
import subprocess
import sys
import time
from collections import deque

import can
import pytest

from isu_bench.rig.can.codec import Codec
from isu_bench.rig.model import Isu
from isu_bench.rig.unit import load_unit

ISU = [sys.executable, "-m", "isu_bench"]


@pytest.fixture(scope="session")
def isu():
    return Isu(load_unit())


@pytest.fixture(scope="session")
def codec():
    return Codec()


def read_line(proc: subprocess.Popen, timeout: float) -> str:
    """One line of a subprocess's stdout, or fail after ``timeout`` seconds."""
    sel = selectors.DefaultSelector()
    sel.register(proc.stdout, selectors.EVENT_READ)
    try:
        if not sel.select(timeout):
            raise AssertionError(f"no output from {proc.args} within {timeout} s")
        return proc.stdout.readline()
    finally:
        sel.close()


class ServerProcess:
    """``isu rig serve --port 0 ARGS`` in a subprocess; :attr:`port` is the port it bound."""

    def __init__(self, *args: str, **popen):
        popen.setdefault("stderr", subprocess.PIPE)
        self.proc = subprocess.Popen([*ISU, "rig", "serve", "--port", "0", *args], stdout=subprocess.PIPE, text=True,
                                     **popen)
        line = read_line(self.proc, 30)
        assert "socketcand on 127.0.0.1:" in line, line + (self.proc.stderr.read() if self.proc.stderr else "")
        self.port = int(line.split("127.0.0.1:")[1].split(",")[0])

    def stop(self) -> tuple[str, str]:
        """SIGINT (a clean stop); its stdout and stderr."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
        try:
            out, err = self.proc.communicate(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            out, err = self.proc.communicate()
        return out, err

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
        self.proc.communicate()


@pytest.fixture
def serve():
    """Start servers with ``serve(*args)``; every one is stopped at the end of the test."""
    started: list[ServerProcess] = []

    def start(*args: str, **popen) -> ServerProcess:
        server = ServerProcess(*args, **popen)
        started.append(server)
        return server

    yield start
    for server in started:
        server.kill()


@pytest.fixture
def processes():
    """Popen helper whose processes are all killed at the end of the test."""
    procs: list[subprocess.Popen] = []

    def popen(args, **kwargs) -> subprocess.Popen:
        kwargs.setdefault("stdout", subprocess.PIPE)
        kwargs.setdefault("stderr", subprocess.PIPE)
        kwargs.setdefault("text", True)
        p = subprocess.Popen(args, **kwargs)
        procs.append(p)
        return p

    yield popen
    for p in procs:
        if p.poll() is None:
            p.kill()
        p.communicate()


@pytest.fixture
def isu_cmd():
    """The command line that runs ``isu`` in a subprocess."""
    return list(ISU)


def wait_for(predicate, timeout: float, what: str, interval: float = 0.02):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(interval)
    raise AssertionError(f"timed out after {timeout} s waiting for {what}")


@pytest.fixture
def wait():
    """``wait(predicate, timeout, what)``: poll until true, or fail naming what was awaited."""
    return wait_for


class FaultyBus(can.BusABC):
    """Wrap a host's bus and damage the rig's sample frames on their way in.

    The k-th sample frame received (0-based, over the bus's life) is dropped if k is in
    ``drop``, has a data bit flipped if in ``corrupt``, is delivered twice if in ``duplicate``,
    and is followed by the frames ``inject[k]`` (a list of ``can.Message``, as another client
    on the bus would send them); after ``cut_after`` sample frames the bus fails as a closed
    connection does.
    """

    def __init__(self, inner: can.BusABC, sample_ids, *, drop=(), corrupt=(), duplicate=(), inject=None,
                 cut_after=None):
        self.inner, self.sample_ids = inner, set(sample_ids)
        self.drop, self.corrupt, self.duplicate = set(drop), set(corrupt), set(duplicate)
        self.inject = dict(inject or {})
        self.cut_after = cut_after
        self.samples_seen = 0
        self._queue: deque = deque()
        super().__init__(channel="faulty")
        self.channel_info = f"faulty({inner.channel_info})"

    def _recv_internal(self, timeout):
        if self._queue:
            queued = self._queue.popleft()
            queued.timestamp = queued.timestamp or time.time()
            return queued, True
        msg = self.inner.recv(timeout)
        if msg is None or msg.arbitration_id not in self.sample_ids:
            return msg, True
        k = self.samples_seen
        self.samples_seen += 1
        if self.cut_after is not None and k >= self.cut_after:
            raise can.CanOperationError("connection reset by peer (injected)")
        if k in self.drop:
            if k in self.inject:
                self._queue.extend(self.inject[k])
            return None, True
        if k in self.corrupt:
            data = bytearray(msg.data)
            data[3] ^= 0x10
            msg = can.Message(arbitration_id=msg.arbitration_id, data=data, is_extended_id=False, timestamp=msg.timestamp)
        if k in self.duplicate:
            self._queue.append(can.Message(arbitration_id=msg.arbitration_id, data=msg.data, is_extended_id=False,
                                           timestamp=msg.timestamp))
        self._queue.extend(self.inject.get(k, ()))
        return msg, True

    def send(self, msg, timeout=None):
        self.inner.send(msg, timeout)

    def shutdown(self):
        super().shutdown()
        self.inner.shutdown()  # idempotent: a bus its owner also shuts down is fine


@pytest.fixture
def faulty_bus():
    return FaultyBus


class InProcessServer:
    """A :class:`isu_bench.rig.can.server.SocketcandServer` on 127.0.0.1 (a free port) in its own thread and event loop.

    Lines it logs are kept in :attr:`lines`; exceptions its loop would report in :attr:`loop_errors`.
    """

    def __init__(self, node=None, **kwargs):
        import asyncio
        import threading

        from isu_bench.rig.can.server import SocketcandServer

        self.loop = asyncio.new_event_loop()
        self.lines: list[str] = []
        self.loop_errors: list[str] = []
        self.loop.set_exception_handler(lambda _, context: self.loop_errors.append(context["message"]))
        self.thread = threading.Thread(target=self.loop.run_forever, name="socketcand-test-server", daemon=True)
        self.thread.start()
        self.server = self.call(lambda: SocketcandServer(node=node, log=self.lines.append, **kwargs))
        _, self.port = self.wait(self.server.start("127.0.0.1", 0))

    def wait(self, coroutine, timeout: float = 10):
        import asyncio

        return asyncio.run_coroutine_threadsafe(coroutine, self.loop).result(timeout)

    def call(self, fn, timeout: float = 10):
        async def run():
            return fn()

        return self.wait(run(), timeout)

    def reset_clients(self) -> None:
        """Reset every client's connection (RST), as a server that is killed with data in flight does."""
        import struct

        def reset():
            for client in list(self.server.clients):
                sock = client.writer.get_extra_info("socket")
                if sock is not None:
                    sock.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0))
                client.writer.transport.abort()

        if not self.loop.is_closed():
            self.loop.call_soon_threadsafe(reset)

    def close(self) -> None:
        """Stop serving (idempotent)."""
        if self.loop.is_closed():
            return
        try:
            self.wait(self.server.close())
        finally:
            self.loop.call_soon_threadsafe(self.loop.stop)
            self.thread.join(10)
            self.loop.close()


@pytest.fixture
def in_process_server():
    """Start servers with ``in_process_server(node, **kwargs)``; each is closed at the end of the test."""
    started: list[InProcessServer] = []

    def start(node=None, **kwargs) -> InProcessServer:
        server = InProcessServer(node, **kwargs)
        started.append(server)
        return server

    yield start
    for server in started:
        server.close()
