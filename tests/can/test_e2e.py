"""E2E protection: CRC-8 SAE J1850, and the receiver that places frames by the rig's status."""

import random

import numpy as np
import pytest
from refusals import refuses
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from isu_bench.rig.can import e2e
from isu_bench.rig.can.recorder import RunRecorder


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


# --- placing frames -------------------------------------------------------------------------------
def frame(index: int, tag: int = 0) -> bytes:
    """A stand-in payload of sample ``index``: its counter in byte 1, the index itself in bytes 2-5."""
    return bytes([0, index % 256]) + index.to_bytes(4, "little") + bytes([tag, 0])


def placed(counters, payloads, base, bound, **kw):
    return e2e.place(counters, payloads, base, bound, **kw)


def test_a_stray_far_ahead_does_not_move_the_window():
    """The reported case: one frame with a valid CRC and a counter 200 ahead, in the middle of a window."""
    indices = list(range(0, 128))
    stream = [frame(k) for k in indices[:50]] + [frame(250, tag=9)] + [frame(k) for k in indices[50:]]
    where = placed([p[1] for p in stream], stream, 0, 128)
    assert where == indices[:50] + [e2e.OUT_OF_SEQUENCE] + indices[50:]
    # the same stray claiming an index inside the window, where the rig's own frame also arrives
    stray = frame(90, tag=9)
    stream = [frame(k) for k in indices[:50]] + [stray] + [frame(k) for k in indices[50:]]
    where = placed([p[1] for p in stream], stream, 0, 128)
    assert where == indices[:50] + [e2e.OUT_OF_SEQUENCE] + indices[50:]  # out of the rig's order: not the rig's


def test_a_frame_beyond_the_rigs_count_is_out_of_sequence_and_one_behind_it_too():
    stream = [frame(k) for k in range(128, 200)]
    stream.insert(10, frame(201))  # beyond SampleIndex 200
    stream.insert(20, frame(127))  # behind the window: the previous status said 128 sent
    where = placed([p[1] for p in stream], stream, 128, 200)
    assert where.count(e2e.OUT_OF_SEQUENCE) == 2 and [w for w in where if w >= 0] == list(range(128, 200))


def test_two_frames_in_one_place_drop_that_index_and_repeats_are_kept_once():
    stream = [frame(0), frame(1), frame(2, tag=9), frame(2), frame(3), frame(3), frame(4)]
    where = placed([p[1] for p in stream], stream, 0, 5)
    assert where == [0, 1, e2e.CONFLICT, e2e.CONFLICT, 3, e2e.DUPLICATE, 4]


def test_when_the_order_cannot_tell_which_frame_is_the_rigs_neither_is_written():
    # 10 and 20 arrive, 15 (a stray) before 10: [15, 20] and [10, 20] are equally long
    stream = [frame(15, tag=9), frame(10), frame(20)]
    assert placed([p[1] for p in stream], stream, 0, 128) == [e2e.CONFLICT, e2e.CONFLICT, 20]


def test_a_cut_windows_frames_count_only_where_consecutive_frames_confirm_them():
    stream = [frame(k) for k in range(384, 400)] + [frame(460, tag=9)]  # a stray after the last frame before the cut
    where = placed([p[1] for p in stream], stream, 384, 384 + e2e.STATUS_EVERY, confirm=True)
    assert where == list(range(384, 400)) + [e2e.OUT_OF_SEQUENCE]
    lone = [frame(384), frame(385), frame(390)]  # 386-389 lost, 390 alone: unconfirmed
    assert placed([p[1] for p in lone], lone, 384, 512, confirm=True) == [384, 385, e2e.OUT_OF_SEQUENCE]


def test_a_window_longer_than_the_counter_is_refused():
    with refuses(ValueError, "257 samples", "(256)"):
        e2e.place([0], [frame(0)], 0, 257)


def test_the_receiver_counts_gaps_longer_than_the_counter_by_the_status():
    """250 samples lost in a row, statuses every 128 samples: every loss counted, nothing misplaced."""
    receiver = e2e.SequenceReceiver()
    got = {}
    for start in range(0, 1024, 128):
        for k in range(start, start + 128):
            if not 300 <= k < 550:
                receiver.add(k % 256, frame(k), token=k)
        for token, index, payload in receiver.close(start + 128):
            got[index] = token
    assert got == {k: k for k in range(1024) if not 300 <= k < 550}
    assert receiver.lost == 250 and receiver.out_of_sequence == receiver.duplicated == 0


def test_two_status_frames_lost_make_a_window_the_counter_cannot_place():
    receiver = e2e.SequenceReceiver()
    for k in range(384):
        receiver.add(k % 256, frame(k))
    assert receiver.close(384) == []  # the statuses at 128 and 256 never arrived
    assert receiver.unplaceable == 384 and receiver.lost == 384
    receiver.add(384 % 256, frame(384))
    assert [p[1] for p in receiver.close(385)] == [384]


# --- the property: whatever arrives, every written sample is the rig's ---------------------------
N_SAMPLES = 700


@pytest.fixture(scope="module")
def rig_frames(isu, codec):
    """One damping run's sample frames, as the rig sends them: (frame ID, bytes) per message, per sample."""
    from isu_bench.rig.programs import simulate
    from isu_bench.rig.programs.damping import damping_plan

    spec = damping_plan(temperatures=[50], currents=[1.0], frequencies=[2.0], cycles=2)[0]
    columns = simulate(isu, spec, seed=1).columns
    blocks = codec.encode_samples("damping", {k: v[:N_SAMPLES] for k, v in columns.items()}, 0)
    return [(f.frame_id, [b.tobytes() for b in block]) for f, block in zip(codec.sample_frames["damping"], blocks)]


class MemoryWriter:
    """What RunRecorder needs of a RunWriter, in memory."""

    def __init__(self):
        self.rows: dict[float, dict] = {}

    def append(self, block):
        for k, t in enumerate(block["time_s"]):
            self.rows[round(float(t) * 1000)] = {c: float(v[k]) for c, v in block.items()}

    def flush(self):
        pass

    @property
    def samples(self):
        return len(self.rows)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture,
                                                                    HealthCheck.too_slow])
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, N_SAMPLES), drop=st.floats(0, 0.05),
       corrupt=st.floats(0, 0.05), repeat=st.floats(0, 0.05), stray=st.floats(0, 0.05),
       status_lost=st.sampled_from([0.0, 0.0, 0.2]), cut=st.booleans())
def test_any_interleaving_leaves_every_written_sample_the_rigs(rig_frames, codec, seed, n, drop, corrupt, repeat,
                                                                stray, status_lost, cut):
    """Stray frames with valid CRCs, repeats, drops and corruption, in any mix: a written sample is the one
    the rig sent for its index, and every sample not written is counted.

    A stray here never carries the counter of a rig frame that was lost: that frame, in that place, would be
    a perfect forgery, which no receiver without a key tells apart (AUTOSAR SecOC's job)."""
    rng = random.Random(seed)
    status_every = [rng.randint(1, e2e.STATUS_EVERY) for _ in range(n)]
    stream = []  # ("frame", fid, bytes) or ("status", N)
    k, next_status = 0, status_every[0]
    while k < n:
        for fid, frames in rig_frames:
            data = frames[k]
            if rng.random() < drop:
                continue
            if rng.random() < corrupt:
                damaged = bytearray(data)
                damaged[rng.randrange(len(damaged))] ^= 1 << rng.randrange(8)
                stream.append(("frame", fid, bytes(damaged)))
                continue
            stream.append(("frame", fid, data))
            if rng.random() < repeat:
                stream.append(("frame", fid, data))
        k += 1
        if k == next_status or k == n:
            if rng.random() >= status_lost:
                stream.append(("status", k))
            next_status = k + status_every[k - 1]
    if cut:  # the connection drops somewhere: no final status
        stream = [e for e in stream[:rng.randrange(len(stream) + 1)] if e != ("status", n)]
    intact = {fid: {frames.index(e[2]) for e in stream if e[0] == "frame" and e[1] == fid and e[2] in frames}
              for fid, frames in rig_frames}
    lost = {fid: set(range(n)) - intact[fid] for fid in intact}
    for fid, frames in rig_frames:  # strays from another client, anywhere in the stream
        data_id = codec.by_id[fid].data_id
        free = [c for c in range(256) if c not in {i % 256 for i in lost[fid]}]
        for _ in range(round(stray * len(stream)) if free else 0):
            payload = bytearray(rng.randbytes(len(frames[0])))
            payload[1] = rng.choice(free)
            payload[0] = e2e.frame_crc(bytes(payload), data_id)
            stream.insert(rng.randrange(len(stream) + 1), ("frame", fid, bytes(payload)))

    writer = MemoryWriter()
    recorder = RunRecorder(codec, "damping", n, 1000.0, writer)
    for event in stream:
        if event[0] == "status":
            recorder.resync(event[1])
        else:
            recorder.add(event[1], event[2])
    recorder.finish(None if cut else n)

    rig = {}
    for fid, frames in rig_frames:
        _, values = codec.decode_samples(codec.by_id[fid],
                                         np.frombuffer(b"".join(frames[:n]), dtype=np.uint8).reshape(n, -1))
        rig.update(values)
    for index, row in writer.rows.items():
        assert 0 <= index < n
        for column, value in row.items():
            if column != "time_s":
                assert value == rig[column][index], (index, column)
        assert all(index not in lost[fid] for fid in lost)
    s = recorder.summary()
    placed = sum(int(h.sum()) for h in recorder.have.values())
    if not cut:
        assert s["frames_lost"] == 2 * n - placed  # every position without the rig's frame is counted
        assert s["samples_written"] + s["samples_incomplete"] + _both_missing(recorder) == n
        if stray == 0:  # nothing but the rig on the bus: nothing the rig sent intact is lost
            assert placed == 2 * n - sum(len(v) for v in lost.values()) or status_lost
    assert s["samples_written"] == len(writer.rows)


def _both_missing(recorder) -> int:
    have = np.stack(list(recorder.have.values()))
    return int((~have.any(axis=0)).sum())


def test_a_stray_with_a_valid_crc_in_a_whole_session_changes_nothing(isu, tmp_path, faulty_bus, codec):
    """The reported case end to end: one stray MotionA (-105.30 kN, counter far ahead) in the middle of a run."""
    import can

    from isu_bench.rig.campaign import run_campaign
    from isu_bench.rig.can.client import RigClient
    from isu_bench.rig.can.node import RigNode
    from isu_bench.rig.can.session import run_session
    from isu_bench.rig.can.transport import in_process_rig
    from isu_bench.rig.programs.damping import damping_plan
    from isu_bench.rig.runfiles.reader import read_run

    spec = damping_plan(temperatures=[50], currents=[1.0], frequencies=[2.0], cycles=3)[0]
    motion_a = codec.sample_frames["damping"][0]
    columns = {"stroke_mm": np.array([10.0]), "force_kN": np.array([-105.30]), "velocity_mm_s": np.array([5.0]),
               "temperature_C": np.array([50.0]), "current_A": np.array([1.0]), "p_main_MPa": np.array([5.0]),
               "p_sub_MPa": np.array([5.0])}
    stray = codec.encode_samples("damping", columns, start=700 + 200)[0][0].tobytes()  # counter 200 ahead at sample 700
    inject = {1400: [can.Message(arbitration_id=motion_a.frame_id, data=stray, is_extended_id=False)]}
    with in_process_rig(RigNode(isu)) as bus:
        host = faulty_bus(bus, codec.by_id, inject=inject)
        run_session(RigClient(host), isu.unit, [spec], tmp_path / "can", fast=True, progress=False)
    run_campaign(isu, [spec], tmp_path / "offline")
    got, want = read_run(tmp_path / "can" / f"{spec.stem}.csv"), read_run(tmp_path / "offline" / f"{spec.stem}.csv")
    assert got.complete and list(got.data.columns) == list(want.data.columns) and len(got.data) == len(want.data)
    for column in want.data.columns:  # stroke, force and velocity on time, as the pressures
        assert np.array_equal(got.data[column].to_numpy(), want.data[column].to_numpy()), column
    assert -105.30 not in got.data["force_kN"].to_numpy()
    c = got.meta["can"]
    assert c["frames_out_of_sequence"] == 1 and c["frames_lost"] == 0 and c["frames_received"] == c["frames_expected"] + 1
