"""End-to-end protection of the sample frames: a counter and a CRC, AUTOSAR E2E profile 1 style.

Layout (every E2E-protected message of ``isu_bench.dbc``):

- byte 0, ``<Message>_E2E_Crc``: CRC-8 SAE J1850 (polynomial 0x1D, initial value 0xFF, final
  XOR 0xFF, not reflected; check value 0x4B for ``b"123456789"``) over the message's 16-bit
  ``E2EDataId`` (low byte, then high byte; not transmitted) followed by bytes 1..DLC-1.
  This is profile 1's CRC and its "both bytes of the data ID" variant.
- byte 1, ``<Message>_E2E_Counter``: the sample index modulo 256.

Where we depart from profile 1, and why: profile 1 has a 4-bit counter (0..14) in a nibble.
Ours is 8 bits and counts samples, so that a receiver rebuilds each sample's time from the
frame itself (timing jitter never becomes data error).

The receiver (:func:`place` and :class:`SequenceReceiver`)
-----------------------------------------------------------
A counter alone cannot place a frame: any bus client can send a frame with a valid CRC
(one random frame in 256 has one), and its counter says nothing true. The receiver takes
the rig's RigStatus as the truth: its SampleIndex ``N`` says how many samples the rig has
sent, and the rig sends it at least every :data:`STATUS_EVERY` (128) samples, in order with
them, so every sample frame received between the status saying ``B`` and the one saying
``N`` has an index in ``[B, N)``. While ``N - B <= 256`` the counter names exactly one index
in that window; a frame whose counter names an index at or beyond ``N`` is not the rig's.

Within the window the rig's frames arrive in the order sent (CAN, TCP and python-can's
virtual bus keep it), so they form a strictly increasing run of indices. A frame is
accepted only when every longest increasing run of the window's frames passes through its
index, and every frame of that index on such a run has the same bytes. So a frame out of
place (a counter far ahead, or behind) is dropped and counted, never written, and never
moves the window; two different frames claiming one index in the same place drop that
index (counted). At the end of a cut run (no status closes the window) a frame is kept only
where the next lower index was kept too: a jump is accepted only when consecutive frames
confirm it.

What no receiver without a key can tell (AUTOSAR SecOC's job, not E2E's): a frame with a
valid CRC, sent in the very place of a rig frame that was lost, with that frame's counter.
"""

from __future__ import annotations

from bisect import bisect_left
from dataclasses import dataclass, field

import numpy as np

POLY = 0x1D
INIT = 0xFF
XOR_OUT = 0xFF
COUNTER_MODULUS = 256
STATUS_EVERY = 128  # the rig sends RigStatus at least every this many samples (RigNode.fast_block)


def _table() -> np.ndarray:
    table = np.zeros(256, dtype=np.uint8)
    for byte in range(256):
        crc = byte
        for _ in range(8):
            crc = ((crc << 1) ^ POLY) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
        table[byte] = crc
    return table


TABLE = _table()
_TABLE_LIST = TABLE.tolist()


def crc8(data: bytes, *, init: int = INIT) -> int:
    """CRC-8 SAE J1850 of ``data`` (init 0xFF, xor-out 0xFF)."""
    crc = init
    for byte in data:
        crc = _TABLE_LIST[crc ^ byte]
    return crc ^ XOR_OUT


def _id_bytes(data_id: int) -> tuple[int, int]:
    if not 0 <= data_id <= 0xFFFF:
        raise ValueError(f"E2E data ID {data_id} is outside 0 to 65535")
    return data_id & 0xFF, data_id >> 8


def frame_crc(payload: bytes, data_id: int) -> int:
    """The E2E CRC of one frame (byte 0 is ignored: it is where the CRC goes)."""
    lo, hi = _id_bytes(data_id)
    return crc8(bytes((lo, hi)) + bytes(payload[1:]))


def block_crc(frames: np.ndarray, data_id: int) -> np.ndarray:
    """E2E CRCs of a block of frames of one message.

    Parameters
    ----------
    frames : numpy.ndarray of uint8, shape (n, dlc)
        The frames' data bytes (byte 0, the CRC's place, is ignored).
    data_id : int
        The message's E2E data ID.

    Returns
    -------
    numpy.ndarray of uint8, shape (n,)
    """
    lo, hi = _id_bytes(data_id)
    crc = np.full(frames.shape[0], INIT, dtype=np.uint8)
    crc = TABLE[crc ^ np.uint8(lo)]
    crc = TABLE[crc ^ np.uint8(hi)]
    for column in range(1, frames.shape[1]):
        crc = TABLE[crc ^ frames[:, column]]
    return crc ^ np.uint8(XOR_OUT)


def protect(frames: np.ndarray, data_id: int) -> None:
    """Write the E2E CRC into byte 0 of each frame of a block, in place."""
    frames[:, 0] = block_crc(frames, data_id)


def check(frames: np.ndarray, data_id: int) -> np.ndarray:
    """True for each frame of a block whose byte 0 is its E2E CRC."""
    return frames[:, 0] == block_crc(frames, data_id)


def counters(frames: np.ndarray) -> np.ndarray:
    """The E2E counters of a block of frames (byte 1)."""
    return frames[:, 1]


# what became of a frame that :func:`place` did not accept
DUPLICATE = -1  # a copy of the frame accepted at its index
OUT_OF_SEQUENCE = -2  # not the rig's: beyond the window, or out of the order of the rig's frames
CONFLICT = -3  # one of two different frames claiming one index in one place: that index is dropped


def place(counter_values, payloads, base: int, bound: int, *, confirm: bool = False) -> list[int]:
    """The sample index of each frame of one message in the window ``[base, bound)``, or why not.

    Parameters
    ----------
    counter_values : sequence of int
        The frames' E2E counters, in arrival order (frames whose CRC passed).
    payloads : sequence of bytes
        The frames' data, same order (to tell a repeat from a different frame).
    base, bound : int
        Every rig frame of this window has an index in ``[base, bound)``; ``bound - base``
        at most :data:`COUNTER_MODULUS`.
    confirm : bool
        The window's end is not known (a cut run): keep a frame only at the window's first
        index or next to another kept one (a jump counts once consecutive frames confirm it).

    Returns
    -------
    list of int
        Per frame: its index (>= base), or :data:`DUPLICATE`, :data:`OUT_OF_SEQUENCE` or
        :data:`CONFLICT`. Each index is given to at most one frame.
    """
    if bound - base > COUNTER_MODULUS:
        raise ValueError(f"a window of {bound - base} samples is longer than the counter tells apart ({COUNTER_MODULUS})")
    n = len(counter_values)
    if n == 0:
        return []
    xs = base + (np.asarray(counter_values, dtype=np.int64) - base) % COUNTER_MODULUS
    within = xs < bound
    seq = xs[within]
    if seq.size < 2 or bool((seq[1:] > seq[:-1]).all()):  # the usual case: in order, maybe with gaps
        out = np.where(within, xs, OUT_OF_SEQUENCE).tolist()
    else:
        x = xs.tolist()
        out = [OUT_OF_SEQUENCE] * n
        _place_by_longest_runs(x, payloads, np.flatnonzero(within).tolist(), out)
    if confirm:
        _keep_confirmed(out, base)
    return out


def _place_by_longest_runs(x, payloads, inside, out) -> None:
    seq = [x[i] for i in inside]
    m = len(seq)
    forward = _longest_increasing_ending_at(seq)
    backward = _longest_increasing_ending_at([-v for v in reversed(seq)])[::-1]
    longest = max(forward)
    levels: dict[int, set] = {}
    on_run = [forward[k] + backward[k] - 1 == longest for k in range(m)]
    for k in range(m):
        if on_run[k]:
            levels.setdefault(forward[k], set()).add(seq[k])
    certain = {next(iter(v)) for v in levels.values() if len(v) == 1}
    claims: dict[int, set] = {}
    for k in range(m):
        if on_run[k]:
            claims.setdefault(seq[k], set()).add(bytes(payloads[inside[k]]))
    accepted: dict[int, bytes] = {}
    for k in range(m):
        i, index = inside[k], seq[k]
        payload = bytes(payloads[i])
        if index in accepted:
            out[i] = DUPLICATE if accepted[index] == payload else OUT_OF_SEQUENCE
        elif on_run[k] and index in certain and len(claims[index]) == 1:
            accepted[index] = payload
            out[i] = index
        elif on_run[k]:
            out[i] = CONFLICT
    for k in range(m):  # a copy of an accepted frame that arrived before it, off the runs
        i, index = inside[k], seq[k]
        if out[i] == OUT_OF_SEQUENCE and accepted.get(index) == bytes(payloads[i]):
            out[i] = DUPLICATE


def _longest_increasing_ending_at(seq) -> list[int]:
    """For each position, the length of the longest strictly increasing subsequence ending there."""
    tails: list = []
    lengths = []
    for v in seq:
        k = bisect_left(tails, v)
        if k == len(tails):
            tails.append(v)
        else:
            tails[k] = v
        lengths.append(k + 1)
    return lengths


def _keep_confirmed(out: list[int], base: int) -> None:
    """Keep a placed frame only at the window's first index or next to another placed one."""
    kept = {v for v in out if v >= 0}
    confirmed = {v for v in kept if v == base or v - 1 in kept or v + 1 in kept}
    for i, v in enumerate(out):
        if v >= 0 and v not in confirmed:
            out[i] = OUT_OF_SEQUENCE


@dataclass
class SequenceReceiver:
    """One sample message's frames of one run, placed window by window (see the module notes).

    :meth:`add` collects frames whose CRC passed, in arrival order; :meth:`close` places them
    once the rig says how many samples it has sent, :meth:`close_cut` when the run was cut
    and nothing will say it. Counts: ``lost`` (indices with no frame placed), ``duplicated``,
    ``out_of_sequence``, ``conflicting`` and ``unplaceable`` (frames of a window longer than
    the counter tells apart: two status frames in a row were lost).
    """

    base: int = 0  # every index below it is placed or lost for good
    lost: int = 0
    duplicated: int = 0
    out_of_sequence: int = 0
    conflicting: int = 0
    unplaceable: int = 0
    pending: list = field(default_factory=list)  # (counter, payload, token)

    def add(self, counter: int, payload: bytes, token=None) -> None:
        self.pending.append((int(counter), bytes(payload), token))

    def close(self, samples_sent: int, *, upto: int | None = None) -> list[tuple[object, int, bytes]]:
        """The frames placed in ``[base, samples_sent)``: (token, index, payload), in index order. ``upto``: only the
        first so many frames collected belong to this window (the rest to the next)."""
        if samples_sent < self.base:  # a status that contradicts an earlier one: not the rig's
            return []
        return self._close(samples_sent, confirm=False, upto=upto)

    def close_cut(self) -> list[tuple[object, int, bytes]]:
        """The run was cut: place what arrived since the last status, as far as consecutive frames confirm it."""
        return self._close(self.base + STATUS_EVERY, confirm=True, count_lost=False)

    def _close(self, bound: int, *, confirm: bool, count_lost: bool = True, upto: int | None = None) -> list:
        if upto is None:
            frames, self.pending = self.pending, []
        else:
            frames, self.pending = self.pending[:upto], self.pending[upto:]
        if bound - self.base > COUNTER_MODULUS:
            self.unplaceable += len(frames)
            placed = []
        else:
            where = place([f[0] for f in frames], [f[1] for f in frames], self.base, bound, confirm=confirm)
            placed = [(f[2], w, f[1]) for f, w in zip(frames, where) if w >= 0]
            if any(a[1] > b[1] for a, b in zip(placed, placed[1:])):
                placed.sort(key=lambda p: p[1])
            self.duplicated += where.count(DUPLICATE)
            self.out_of_sequence += where.count(OUT_OF_SEQUENCE)
            self.conflicting += where.count(CONFLICT)
        end = bound if count_lost else (placed[-1][1] + 1 if placed else self.base)
        self.lost += (end - self.base) - len(placed)
        self.base = end
        return placed
