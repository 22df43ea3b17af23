"""Fixtures for the CAN tests: the twin, servers in subprocesses, a bus that injects faults.

Every server runs as its own process on a free loopback port (``--port 0``; it prints the
port it bound) and is always stopped, killed if it must be, when the test ends.
"""

from __future__ import annotations

import selectors
import signal
import subprocess
import sys
import time
from collections import deque

import can
import pytest

from rig.can.codec import Codec
from rig.model import Isu
from rig.unit import load_unit

ISU = [sys.executable, "-m", "isu"]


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

    def __init__(self, *args: str):
        self.proc = subprocess.Popen([*ISU, "rig", "serve", "--port", "0", *args], stdout=subprocess.PIPE,
                                     stderr=subprocess.PIPE, text=True)
        line = read_line(self.proc, 30)
        assert "socketcand on 127.0.0.1:" in line, line + self.proc.stderr.read()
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

    def start(*args: str) -> ServerProcess:
        server = ServerProcess(*args)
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


@pytest.fixture
def faulty_bus():
    return FaultyBus
