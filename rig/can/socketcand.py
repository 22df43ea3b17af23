"""The socketcand text protocol, raw mode, as python-can's ``socketcand`` interface speaks it.

Server to client: ``< hi >`` on connect; ``< ok >`` to ``< open CHANNEL >`` and to
``< rawmode >``; then ``< frame ID SECONDS.MICROSECONDS DATA >`` per frame (ID in hex, 3
digits standard or 8 extended; DATA contiguous hex bytes). Client to server:
``< send ID DLC B0 B1 ... >`` (DLC and bytes in hex) and ``< echo >`` (answered with
``< echo >`` in every mode). Classic CAN only: socketcand carries neither CAN FD nor RTR.
The facts this relies on, checked against python-can's client, are in ``docs/can-notes.md``.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import can

from isu_bench.rig.can.errors import TransportError

# defined once in isu_bench.rig.layout (the CLI reads them at start-up, without importing python-can)
from isu_bench.rig.layout import SOCKETCAND_CHANNEL as DEFAULT_CHANNEL, SOCKETCAND_HOST as DEFAULT_HOST  # noqa: F401
from isu_bench.rig.layout import SOCKETCAND_MAX_LINE_BYTES as MAX_LINE_BYTES, SOCKETCAND_PORT as DEFAULT_PORT  # noqa: F401

CHANNEL_NAME = re.compile(r"[!-;=?-~]+")  # printable ASCII without space, '<' or '>': one token of '< open NAME >'

HI = b"< hi >"
OK = b"< ok >"
ECHO = b"< echo >"


def check_channel(name: str) -> None:
    """Refuse a channel name no client can open: ``< open NAME >`` carries one word of printable ASCII."""
    if not isinstance(name, str) or not CHANNEL_NAME.fullmatch(name):
        raise TransportError(f"channel {name!r}: no socketcand client can open it; a channel is one word of "
                             f"printable ASCII without spaces, '<' or '>' (e.g. {DEFAULT_CHANNEL})")


def error(text: str) -> bytes:
    """A socketcand error line; only ever sent before raw mode (python-can's parser fails on one after)."""
    return b"< error " + text.replace(">", ")").encode("ascii", "replace") + b" >"


def frame_line(arbitration_id: int, data: bytes, timestamp: float, *, extended: bool = False) -> bytes:
    """The ``< frame ... >`` line of one CAN frame."""
    ident = f"{arbitration_id:08X}" if extended else f"{arbitration_id:03X}"
    return f"< frame {ident} {timestamp:.6f} {bytes(data).hex().upper()} >".encode("ascii")


def frame_lines(messages, timestamp: float) -> bytes:
    """The lines of many frames, stamped with one time (one batch, one write)."""
    stamp = f"{timestamp:.6f}"
    return "".join(
        f"< frame {m.arbitration_id:08X} {stamp} {bytes(m.data).hex().upper()} >" if m.is_extended_id
        else f"< frame {m.arbitration_id:03X} {stamp} {bytes(m.data).hex().upper()} >"
        for m in messages
    ).encode("ascii")


@dataclass(frozen=True)
class Command:
    """One ``< ... >`` element from a client: its verb and arguments."""

    verb: str
    args: tuple


def parse_command(token: bytes) -> Command | None:
    """Split a ``< verb arg ... >`` token; None when it is not printable ASCII or empty."""
    try:
        text = token[1:-1].decode("ascii")
    except UnicodeDecodeError:
        return None
    if not text.isprintable():
        return None
    parts = text.split()
    if not parts:
        return None
    return Command(parts[0], tuple(parts[1:]))


def parse_send(args: tuple) -> can.Message | None:
    """The frame of ``< send ID DLC B0 ... >``, or None when it is malformed.

    ID: 1-3 hex digits (standard, up to 7FF) or 8 (extended, up to 1FFFFFFF); DLC: one hex
    digit 0-8; then exactly DLC bytes of one or two hex digits.
    """
    if len(args) < 2:
        return None
    ident, dlc_text, data_text = args[0], args[1], args[2:]
    try:
        arbitration_id = int(ident, 16)
        dlc = int(dlc_text, 16)
        data = bytes(int(b, 16) for b in data_text)
    except ValueError:
        return None
    if len(ident) <= 3:
        extended = False
        if arbitration_id > 0x7FF:
            return None
    elif len(ident) == 8:
        extended = True
        if arbitration_id > 0x1FFFFFFF:
            return None
    else:
        return None
    if len(dlc_text) != 1 or not 0 <= dlc <= 8 or len(data) != dlc or any(len(b) > 2 for b in data_text):
        return None
    return can.Message(arbitration_id=arbitration_id, data=data, is_extended_id=extended, is_rx=True)


class TokenBuffer:
    """Split a client's byte stream into ``< ... >`` tokens.

    Input outside a token (other than white space), a token longer than ``max_bytes`` and a
    ``<`` left open for more than ``max_bytes`` are dropped; :attr:`dropped` counts them.
    """

    def __init__(self, max_bytes: int = MAX_LINE_BYTES):
        self.max_bytes = max_bytes
        self.dropped = 0
        self._buf = bytearray()

    def feed(self, data: bytes) -> list[bytes]:
        buf = self._buf
        buf += data
        tokens, pos, n = [], 0, len(buf)
        while pos < n:
            start = buf.find(b"<", pos)
            if start < 0:
                if buf[pos:].strip():
                    self.dropped += 1
                pos = n
                break
            if buf[pos:start].strip():
                self.dropped += 1
            end = buf.find(b">", start)
            if end < 0:
                if n - start > self.max_bytes:  # too long to be an element: drop it, but keep a '<' opened since
                    self.dropped += 1
                    last = buf.rfind(b"<", start + 1)
                    pos = last if last >= 0 and n - last <= self.max_bytes else n
                else:
                    pos = start
                break
            reopened = buf.rfind(b"<", start + 1, end)
            if reopened >= 0:  # "< sen< send ... >": the first part never closed
                self.dropped += 1
                start = reopened
            if end + 1 - start > self.max_bytes:
                self.dropped += 1
            else:
                tokens.append(bytes(buf[start:end + 1]))
            pos = end + 1
        del buf[:pos]
        return tokens
