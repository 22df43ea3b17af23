"""End-to-end protection of the sample frames: a counter and a CRC, AUTOSAR E2E profile 1 style.

Layout (every E2E-protected message of ``isu_bench.dbc``):

- byte 0, ``E2E_Crc``: CRC-8 SAE J1850 (polynomial 0x1D, initial value 0xFF, final XOR 0xFF,
  not reflected; check value 0x4B for ``b"123456789"``) over the message's 16-bit
  ``E2EDataId`` (low byte, then high byte; not transmitted) followed by bytes 1..DLC-1.
  This is profile 1's CRC and its "both bytes of the data ID" variant.
- byte 1, ``E2E_Counter``: the sample index modulo 256.

Where we depart from profile 1, and why: profile 1 has a 4-bit counter (0..14) in a nibble.
Ours is 8 bits and counts samples, so that a receiver rebuilds each sample's time from the
frame itself (timing jitter never becomes data error).

What the counter alone can tell: a counter up to :data:`REPEAT_WINDOW` (8) steps behind the
expected one is a repeat, so it counts at most :data:`LONGEST_GAP` = 256 - 8 - 1 = 247 frames
lost between two frames received; a gap of 248 to 255 frames looks like a repeat, and one of
256 or more like its remainder modulo 256. The rig's status frame carries the full sample
index and is sent at least every 128 samples (``RigNode.fast_block``), in order with the
samples: it resynchronises the receiver (:meth:`SequenceTracker.resync`), so while status
frames arrive, no gap the counter must judge exceeds 128 frames of a message.

The CRC is computed here, vectorised over a block of frames with numpy, and written into
byte 0 after cantools has encoded the other signals (the same thing cantools'
``autosar.end_to_end.apply_profile2_crc`` does for profile 2).
"""

from __future__ import annotations

import numpy as np

POLY = 0x1D
INIT = 0xFF
XOR_OUT = 0xFF
COUNTER_MODULUS = 256
REPEAT_WINDOW = 8  # a counter up to this many steps behind the expected one is a repeat, not a wrap
LONGEST_GAP = COUNTER_MODULUS - REPEAT_WINDOW - 1  # lost frames the counter alone counts right (247)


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


class SequenceTracker:
    """The receiver's side of the counter: sample index, lost and repeated frames of one message.

    Frames arrive in the order they were sent (CAN, TCP and python-can's virtual bus keep
    it), so a counter ``delta`` steps ahead of the expected one means ``delta`` frames were
    lost (``delta`` up to :data:`LONGEST_GAP`), and one up to :data:`REPEAT_WINDOW` steps
    behind it is a repeat of a frame already received. Longer gaps need :meth:`resync`.
    """

    def __init__(self):
        self.next_index = 0
        self.lost = 0
        self.repeated = 0

    def accept(self, counter: int) -> int | None:
        """The sample index of a frame with this counter, or None for a repeat."""
        delta = (counter - self.next_index) % COUNTER_MODULUS
        if delta >= COUNTER_MODULUS - REPEAT_WINDOW:
            self.repeated += 1
            return None
        index = self.next_index + delta
        self.lost += delta
        self.next_index = index + 1
        return index

    def resync(self, samples_sent: int) -> None:
        """The rig says it has sent ``samples_sent`` samples: any not received by now are lost."""
        if samples_sent > self.next_index:
            self.lost += samples_sent - self.next_index
            self.next_index = samples_sent
