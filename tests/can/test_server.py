"""``isu rig serve`` in its own process, reached by python-can's socketcand interface and raw sockets."""

import os
import re
import socket
import time
from pathlib import Path

import can
import numpy as np
import pytest
from refusals import cli_refusal, refuses
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from isu_bench.rig.can.transport import quiet_python_can


def connect(port: int, channel: str = "isu0") -> can.BusABC:
    quiet_python_can()
    return can.Bus(interface="socketcand", channel=channel, host="127.0.0.1", port=port)


def frames_by_id(bus, fid, n, timeout=3.0):
    out, deadline = [], time.monotonic() + timeout
    while len(out) < n and time.monotonic() < deadline:
        msg = bus.recv(0.1)
        if msg is not None and msg.arbitration_id == fid:
            out.append(msg)
    return out


class Raw:
    """A socketcand client by hand, one recv per reply, as python-can reads the handshake."""

    def __init__(self, port):
        self.sock = socket.create_connection(("127.0.0.1", port), timeout=2)

    def expect(self, text: bytes):
        assert self.sock.recv(256) == text

    def send(self, text: bytes):
        self.sock.sendall(text)

    def raw_mode(self):
        self.expect(b"< hi >")
        self.send(b"< open isu0 >")
        self.expect(b"< ok >")
        self.send(b"< rawmode >")
        self.expect(b"< ok >")

    def read_for(self, seconds) -> bytes:
        data, deadline = b"", time.monotonic() + seconds
        while time.monotonic() < deadline:
            try:
                self.sock.settimeout(max(0.01, deadline - time.monotonic()))
                chunk = self.sock.recv(65536)
            except socket.timeout:
                break
            if not chunk:
                break
            data += chunk
        return data


def udp_inodes() -> set[str]:
    inodes = set()
    for table in ("/proc/net/udp", "/proc/net/udp6"):
        if Path(table).exists():
            for line in Path(table).read_text().splitlines()[1:]:
                inodes.add(line.split()[9])
    return inodes


def socket_inodes(pid: int) -> set[str]:
    out = set()
    for fd in Path(f"/proc/{pid}/fd").iterdir():
        try:
            target = os.readlink(fd)
        except FileNotFoundError:  # closed between the listing and the read
            continue
        m = re.match(r"socket:\[(\d+)\]", target)
        if m:
            out.add(m.group(1))
    return out


def test_python_can_client_in_another_process_sees_the_rig(serve, codec):
    server = serve()
    with connect(server.port) as bus:
        status = frames_by_id(bus, codec.status.frame_id, 2)
        assert len(status) == 2
        assert codec.decode(codec.status, status[0].data)["RigState"] == codec.states["IDLE"]
        bus.send(can.Message(arbitration_id=codec.command.frame_id, is_extended_id=False,
                             data=codec.encode(codec.command, Action="INFO", Pacing=0, SetupCrc=0)))
        info = frames_by_id(bus, codec.info.frame_id, 1)
        assert codec.decode(codec.info, info[0].data)["SampleRate"] == 1000
    assert not socket_inodes(server.proc.pid) & udp_inodes()  # no discovery beacon, no UDP socket at all
    out, err = server.stop()
    assert "stopped; 1 client(s)" in out and "0 malformed" in out


def test_handshake_echo_and_errors_before_raw_mode(serve):
    server = serve()
    raw = Raw(server.port)
    raw.expect(b"< hi >")
    raw.send(b"< echo >")
    raw.expect(b"< echo >")
    raw.send(b"< open can9 >")
    assert raw.sock.recv(256) == b"< error unknown channel can9; this server serves isu0 >"
    raw.send(b"< rawmode >")
    assert raw.sock.recv(256).startswith(b"< error open a channel first")
    raw.send(b"< open isu0 >")
    raw.expect(b"< ok >")
    raw.send(b"< rawmode >")
    raw.expect(b"< ok >")  # alone in its segment: frames start after a pause
    raw.send(b"< echo >")
    assert b"< echo >" in raw.read_for(0.3)


def test_clients_share_the_bus_and_malformed_input_is_dropped_silently(serve):
    server = serve()
    sender, listener = Raw(server.port), Raw(server.port)
    sender.sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    sender.raw_mode()
    listener.raw_mode()
    time.sleep(0.15)
    garbage = [b"< send 7F0 2 1 >", b"< send 800 0 >", b"< send 7F0 9 0 0 0 0 0 0 0 0 0 >", b"< bcmmode >",
               b"< send zz 1 1 >", b"< \xff >", b"junk", b"<" + b"x" * 400, b" >"]
    for g in garbage:  # one element per segment, so that each is dropped on its own
        sender.send(g)
        time.sleep(0.02)
    sender.send(b"< send 7F0 3 a b c >< echo >")
    heard = listener.read_for(0.5)
    assert b"< frame 7F0 " in heard and b" 0A0B0C >" in heard and b"error" not in heard
    back = sender.read_for(0.3)
    assert b"< echo >" in back and b"7F0" not in back and b"error" not in back  # no echo of its own frame
    with connect(server.port) as bus:  # python-can still parses everything the server sends
        assert frames_by_id(bus, 0x120, 1)
    sender.sock.close()
    listener.sock.close()
    out, err = server.stop()
    assert "0 malformed" not in out
    dropped = int(re.search(r"(\d+) malformed input\(s\) dropped, ", out).group(1))
    assert dropped == 9
    assert "dropped malformed input from 127.0.0.1" in err


def test_a_client_that_stops_reading_costs_one_drain_task_and_no_unretrieved_error(monkeypatch):
    """Every relay waits for a full client; the waits share one drain task, cancelled when it disconnects."""
    import asyncio
    import gc
    import struct
    import threading

    from isu_bench.rig.can import server as server_module

    monkeypatch.setattr(server_module, "WRITE_BUFFER_HIGH", 4096)  # full after a few hundred frames

    class SmallBuffers(server_module.SocketcandServer):
        async def _on_client(self, reader, writer):
            writer.get_extra_info("socket").setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, 4096)
            await super()._on_client(reader, writer)

    loop = asyncio.new_event_loop()
    errors = []
    loop.set_exception_handler(lambda _, context: errors.append(context["message"]))
    thread = threading.Thread(target=loop.run_forever)
    thread.start()

    def in_loop(fn):
        async def call():
            return fn()
        return asyncio.run_coroutine_threadsafe(call(), loop).result(5)

    def drain_tasks():
        return len([t for t in asyncio.all_tasks() if t.get_coro().__qualname__.endswith("drain")])

    server = SmallBuffers(node=None, log=lambda line: None, drain_timeout_s=60)
    try:
        _, port = asyncio.run_coroutine_threadsafe(server.start("127.0.0.1", 0), loop).result(5)
        stuck = socket.socket()
        stuck.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
        stuck.connect(("127.0.0.1", port))
        stuck.settimeout(2)
        for line in (None, b"< open isu0 >", b"< rawmode >"):
            if line:
                stuck.sendall(line)
            stuck.recv(64)  # < hi >, < ok >, < ok >; and never reads again
        sender = Raw(port)
        sender.raw_mode()
        time.sleep(0.15)
        sender.send(b"< send 123 8 0 1 2 3 4 5 6 7 >" * 3000)  # ~140 kB to the stuck client: its buffer is full
        for _ in range(10):  # ten more relays, each waiting for the full client
            time.sleep(0.06)
            sender.send(b"< send 123 1 0 >")
        time.sleep(0.1)
        assert in_loop(lambda: server._congested() and drain_tasks()) == 1
        stuck.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0))
        stuck.close()  # a reset: the server's pending drains fail with ConnectionResetError
        deadline = time.monotonic() + 3
        while in_loop(lambda: len(server.clients)) > 1 and time.monotonic() < deadline:
            time.sleep(0.02)
        time.sleep(0.05)
        assert in_loop(lambda: (gc.collect(), drain_tasks())[1]) == 0
        assert errors == []  # no "Task exception was never retrieved"
        sender.sock.close()
    finally:
        asyncio.run_coroutine_threadsafe(server.close(), loop).result(5)
        loop.call_soon_threadsafe(loop.stop)
        thread.join(5)
        loop.close()


def test_idle_connections_are_closed_and_connections_are_capped_with_a_clear_refusal(serve):
    from isu_bench.rig.can.errors import TransportError
    from isu_bench.rig.can.transport import open_bus

    server = serve("--no-rig", "--idle-timeout-s", "0.5", "--max-connections", "3")
    idle = [socket.create_connection(("127.0.0.1", server.port), timeout=3) for _ in range(3)]
    assert all(s.recv(64) == b"< hi >" for s in idle)
    refused = Raw(server.port)  # the fourth
    assert refused.sock.recv(256).startswith(b"< error too many connections: this server serves 3 at once")
    assert refused.sock.recv(256) == b""  # and closed
    for s in idle:  # never opened a channel: told so, and closed
        s.settimeout(3)
        said = b""
        while chunk := s.recv(256):
            said += chunk
        assert said == b"< error idle for 0.5 s without opening a channel >"
        s.close()
    with connect(server.port) as bus:  # the server is free again; a raw-mode client is never idle-closed
        time.sleep(0.8)
        bus.send(can.Message(arbitration_id=0x7F0, data=b"\x01", is_extended_id=False))
        others = [connect(server.port), connect(server.port)]
        with refuses(TransportError, f"127.0.0.1:{server.port}", "too many connections", "serves 3"):
            open_bus("socketcand", channel="isu0", port=server.port)
        for other in others:
            other.shutdown()
    out, err = server.stop()
    assert "3 connection(s) closed idle, 2 refused" in out
    refusals = [line for line in err.splitlines() if "refused a connection from" in line]
    assert len(refusals) == 2 and "(and 1 more like it in " in refusals[1], err  # logged once, then counted


def test_a_flood_of_connections_never_runs_the_server_out_of_files_and_is_logged_in_a_few_lines(serve):
    """200 connections at a process allowed 64 open files: no 'Too many open files' flood, still serving after."""
    import resource

    def small_file_limit():
        resource.setrlimit(resource.RLIMIT_NOFILE, (64, 64))

    server = serve("--no-rig", "--idle-timeout-s", "5", preexec_fn=small_file_limit)
    flood = []
    for _ in range(200):
        s = socket.socket()
        s.settimeout(3)
        s.connect(("127.0.0.1", server.port))
        flood.append(s)
    answers = [s.recv(256) for s in flood]
    served = sum(a == b"< hi >" for a in answers)
    assert 20 < served < 64 and all(a.startswith(b"< error too many connections") for a in answers if a != b"< hi >")
    for s in flood:
        s.close()
    time.sleep(0.3)
    with connect(server.port) as bus:
        bus.send(can.Message(arbitration_id=0x7F0, data=b"\x01", is_extended_id=False))
    out, err = server.stop()
    assert "Too many open files" not in err and "Traceback" not in err
    assert f"serving at most {served} connections, not 64: this process may open 64 files" in err
    assert len(err.splitlines()) < 20, err  # one line per kind of event, with its count
    assert re.search(r"refused a connection from .*\(and \d+ more like it", err), err


def test_answers_to_a_client_that_has_gone_are_not_a_flood_of_log_lines(serve, tmp_path):
    """5,000 echoes from a client that closes at once: asyncio logged 'socket.send() raised exception.' per answer."""
    log = (tmp_path / "serve.err").open("w")  # a file, not a pipe: a flood would fill a pipe and stall the server
    server = serve("--no-rig", stderr=log)
    for _ in range(2):
        s = socket.create_connection(("127.0.0.1", server.port), timeout=2)
        s.sendall(b"< echo >" * 5000)
        s.close()
    time.sleep(0.5)
    with connect(server.port) as bus:  # still serving
        bus.send(can.Message(arbitration_id=0x7F0, data=b"\x01", is_extended_id=False))
    out, _ = server.stop()
    log.close()
    err = (tmp_path / "serve.err").read_text()
    assert "3 client(s)" in out and "Traceback" not in err
    assert len(err.splitlines()) < 12, err[:2000]


@pytest.mark.parametrize("channel", ["a b", "", "<x>", "isu0\t"])
def test_the_server_refuses_a_channel_no_client_can_open(channel):
    from isu_bench.rig.can.errors import TransportError
    from isu_bench.rig.can.server import SocketcandServer

    with refuses(TransportError, f"channel {channel!r}", "socketcand"):
        SocketcandServer(channel=channel)


def test_serve_refuses_a_channel_with_a_space_in_one_line(isu_cmd):
    import subprocess

    done = subprocess.run([*isu_cmd, "rig", "serve", "--no-rig", "--port", "0", "--channel", "a b"],
                          capture_output=True, text=True, timeout=30)  # before: it served a channel nobody can open
    assert done.returncode == 2 and done.stdout == ""
    cli_refusal(done.returncode, done.stderr, "channel 'a b'", "socketcand")


def test_port_0_is_refused_for_clients_and_serve_prints_the_port_it_bound(capsys, serve, tmp_path):
    from isu_bench.cli import main

    for args in (["rig", "session", "--program", "damping", "--interface", "socketcand", "--out", str(tmp_path / "x")],
                 ["rig", "node", "--interface", "socketcand"]):
        cli_refusal(main([*args, "--port", "0"]), capsys.readouterr().err, "port 0", "server")
    assert not (tmp_path / "x").exists()
    server = serve("--no-rig")  # `--port 0`: the line it prints names the port it got
    assert server.port not in (0, 29536)
    with connect(server.port) as bus:
        bus.send(can.Message(arbitration_id=0x7F0, data=b"\x01", is_extended_id=False))


class GapClock(can.BusABC):
    """Pass a bus through, noting the longest wait between two frames from the rig once it streams."""

    def __init__(self, inner):
        self.inner, self.longest, self._last = inner, 0.0, None
        super().__init__(channel="gaps")
        self.channel_info = inner.channel_info

    def _recv_internal(self, timeout):
        msg = self.inner.recv(timeout)
        now = time.monotonic()
        if msg is not None and msg.arbitration_id in (0x200, 0x201):
            if self._last is not None:
                self.longest = max(self.longest, now - self._last)
            self._last = now
        return msg, True

    def send(self, msg, timeout=None):
        self.inner.send(msg, timeout)

    def shutdown(self):
        super().shutdown()
        self.inner.shutdown()


FUZZ_IDS = st.one_of(st.integers(0x300, 0x7FF).map(lambda i: f"{i:03X}"), st.integers(0, 0x1FFFFFFF).map(lambda i: f"{i:08X}"),
                     st.sampled_from(["zz", "800", "1", "123456789", ""]))
FUZZ_ELEMENTS = st.one_of(
    st.binary(max_size=200),
    st.sampled_from([b"< open isu0 >", b"< rawmode >", b"< echo >", b"< open can9 >", b"< bcmmode >", b"<", b">",
                     b"< send 7F0 9 0 0 0 0 0 0 0 0 0 >", b"<" + b"x" * 300]),
    st.builds(lambda ident, dlc, data: f"< send {ident} {dlc} {' '.join(f'{b:x}' for b in data)} >".encode(),
              FUZZ_IDS, st.sampled_from(["0", "1", "8", "9", "F", "10"]), st.binary(max_size=9)))


def test_generated_byte_streams_never_crash_the_server_stall_or_change_a_concurrent_session(serve, isu, tmp_path):
    """While a session records in real time, clients send generated streams (junk, half elements, frames of
    other IDs, handshakes out of order): the server keeps serving, the session's frames keep coming (no gap
    near the slow-client timeout) and every sample it records is the twin's.

    The generated frames carry IDs outside the protocol's: what a stray frame of the protocol's own IDs
    does to a session is the E2E receiver's property (test_e2e.py)."""
    import threading

    from isu_bench.rig.can.client import RigClient
    from isu_bench.rig.can.session import run_session
    from isu_bench.rig.can.transport import open_bus
    from isu_bench.rig.programs import simulate
    from isu_bench.rig.programs.damping import damping_plan
    from isu_bench.rig.runfiles.reader import read_run

    server = serve("--slow-client-timeout-s", "2")
    spec = damping_plan(temperatures=[50], currents=[1.0], frequencies=[2.0], cycles=3)[0]  # 1.5 s in real time
    done: dict = {}

    def record():
        try:
            with GapClock(open_bus("socketcand", channel="isu0", port=server.port)) as bus:
                done["result"] = run_session(RigClient(bus), isu.unit, [spec], tmp_path, progress=False)
                done["gap"] = bus.longest
        except BaseException as exc:  # reported below
            done["error"] = exc

    session = threading.Thread(target=record)
    session.start()

    @settings(max_examples=60, deadline=None, suppress_health_check=list(HealthCheck), database=None)
    @given(stream=st.lists(FUZZ_ELEMENTS, max_size=30), chunk=st.integers(1, 512), read=st.booleans())
    def fuzz(stream, chunk, read):
        data = b"".join(stream)
        with socket.create_connection(("127.0.0.1", server.port), timeout=2) as sock:
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            for k in range(0, len(data), chunk):
                sock.sendall(data[k:k + chunk])
            if read:
                sock.settimeout(0.05)
                try:
                    sock.recv(65536)
                except OSError:
                    pass
        time.sleep(0.02)  # spread the examples over the session

    while session.is_alive():
        fuzz()
    session.join()
    assert "error" not in done, done.get("error")
    run = done["result"].runs[0]
    assert run["complete"] and run["frames_lost"] == 0 and run["frames_out_of_sequence"] == 0
    data, expected = read_run(tmp_path / f"{spec.stem}.csv").data, simulate(isu, spec).columns
    for name, values in expected.items():
        assert np.array_equal(data[name].to_numpy(), values), name
    assert done["gap"] < 2.0  # never stalled by as much as the slow-client timeout
    with connect(server.port) as bus:  # still serving
        assert frames_by_id(bus, 0x120, 1)
    out, err = server.stop()
    assert server.proc.returncode == 0 and "Traceback" not in err and "event loop:" not in err
