"""``isu rig serve`` in its own process, reached by python-can's socketcand interface and raw sockets."""

import os
import re
import socket
import time
from pathlib import Path

import can

from rig.can.transport import quiet_python_can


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
        m = re.match(r"socket:\[(\d+)\]", os.readlink(fd))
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

    from rig.can import server as server_module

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
