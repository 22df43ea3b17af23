"""E2E protection: CRC-8 SAE J1850 and the counter's receiver logic."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rig.can import e2e


def test_crc8_sae_j1850_check_value():
    # the catalogue's check value of CRC-8/SAE-J1850 (poly 0x1D, init 0xFF, xor-out 0xFF)
    assert e2e.crc8(b"123456789") == 0x4B
    assert e2e.crc8(b"") == 0x00  # init 0xFF xor-out 0xFF


def test_crc8_equals_an_independent_implementation():
    crccheck = pytest.importorskip("crccheck")
    rng = np.random.default_rng(1)
    for n in range(0, 12):
        data = rng.integers(0, 256, n, dtype=np.uint8).tobytes()
        assert e2e.crc8(data) == crccheck.crc.Crc8SaeJ1850().calc(data)


def test_block_crc_equals_frame_crc_and_covers_the_data_id():
    rng = np.random.default_rng(2)
    frames = rng.integers(0, 256, (50, 8), dtype=np.uint8)
    crc = e2e.block_crc(frames, 0x1200)
    for row, c in zip(frames, crc):
        expected = e2e.crc8(bytes([0x00, 0x12]) + row[1:].tobytes())
        assert c == expected == e2e.frame_crc(row.tobytes(), 0x1200)
    assert not np.array_equal(crc, e2e.block_crc(frames, 0x1201))


def test_every_single_bit_error_is_detected():
    rng = np.random.default_rng(3)
    frames = rng.integers(0, 256, (4, 8), dtype=np.uint8)
    e2e.protect(frames, 0x1201)
    assert e2e.check(frames, 0x1201).all()
    for bit in range(64):
        damaged = frames.copy()
        damaged[:, bit // 8] ^= np.uint8(1 << (bit % 8))
        assert not e2e.check(damaged, 0x1201).any(), bit


@settings(max_examples=200, deadline=None)
@given(n=st.integers(1, 3000), data=st.data())
def test_tracker_counts_lost_and_repeated_frames(n, data):
    """A stream of n frames with some dropped (runs shorter than the 248-frame window) and some repeated."""
    dropped = set(data.draw(st.lists(st.integers(0, n - 1), max_size=40)))
    repeated = set(data.draw(st.lists(st.integers(0, n - 1), max_size=40))) - dropped
    tracker = e2e.SequenceTracker()
    indices = []
    for k in range(n):
        if k in dropped:
            continue
        for _ in range(2 if k in repeated else 1):
            index = tracker.accept(k % 256)
            if index is not None:
                indices.append(index)
    tracker.resync(n)  # the rig's DONE: n samples were sent
    assert indices == [k for k in range(n) if k not in dropped]
    assert tracker.lost == len(dropped)
    assert tracker.repeated == len(repeated)


def test_resync_recovers_a_gap_longer_than_the_counter():
    tracker = e2e.SequenceTracker()
    for k in range(10):
        tracker.accept(k)
    tracker.resync(600)  # a status: 600 samples sent; 590 never arrived
    assert tracker.accept(600 % 256) == 600
    assert tracker.lost == 590


def test_the_counter_alone_counts_gaps_up_to_the_longest_gap():
    """The documented limit: 247 lost frames are counted; 248 look like a repeat (RigStatus resyncs those)."""
    assert e2e.LONGEST_GAP == 256 - e2e.REPEAT_WINDOW - 1 == 247
    for gap, index in ((e2e.LONGEST_GAP, 10 + e2e.LONGEST_GAP), (e2e.LONGEST_GAP + 1, None)):
        tracker = e2e.SequenceTracker()
        for k in range(10):
            tracker.accept(k)
        assert tracker.accept((10 + gap) % 256) == index
        assert (tracker.lost, tracker.repeated) == ((gap, 0) if index is not None else (0, 1))
