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
