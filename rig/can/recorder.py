"""Assemble one run's samples from its frames: E2E checks, counts, and the run's CSV.

Frames are collected per message and handled in blocks: the CRC is checked vectorised
(:func:`rig.can.e2e.check`), cantools decodes the frames that pass, and each frame's counter
gives its sample index (:class:`rig.can.e2e.SequenceTracker`). A sample is written once
both of its frames have arrived; a sample missing one is counted, never written half
(the run files have no missing values). Each sample's time is its index over the rate,
so arrival jitter never becomes a time error.

Counts (the sidecar's ``can`` section):

- ``frames_received``: sample frames that arrived for this run;
- ``frames_crc_failed``: dropped for a wrong CRC; ``frames_malformed``: a wrong length;
- ``frames_duplicated``: repeats of a frame already received (dropped);
- ``frames_lost``: frame positions with no good frame, from the counters and the rig's
  sample count (a frame dropped for its CRC is also lost);
- ``samples_written``, ``samples_incomplete`` (one of the sample's frames is lost).
"""

from __future__ import annotations

import numpy as np

from rig.can import e2e
from rig.can.codec import CSV_COLUMNS, Codec
from rig.runfiles import RunWriter
from rig.sensors import CHANNELS

BLOCK_FRAMES = 1024


class RunRecorder:
    """Check, count and assemble one run's sample frames into ``writer``.

    Parameters
    ----------
    codec : Codec
    program : str
        The run's program (its sample messages).
    samples_expected : int
        Samples in the run (:func:`rig.runspec.sample_times`).
    rate_hz : float
        Sample rate [Hz]; sample k is at ``k / rate_hz`` s.
    writer : RunWriter
        Receives complete samples, in order, as soon as they are final.
    """

    def __init__(self, codec: Codec, program: str, samples_expected: int, rate_hz: float, writer: RunWriter):
        self.codec = codec
        self.frames = {f.frame_id: f for f in codec.sample_frames[program]}
        self.columns = CSV_COLUMNS[program]
        self.samples_expected = int(samples_expected)
        self.rate_hz = float(rate_hz)
        self.writer = writer
        self.trackers = {fid: e2e.SequenceTracker() for fid in self.frames}
        self.pending: dict[int, list] = {fid: [] for fid in self.frames}
        self.values = {c: np.zeros(self.samples_expected) for c in self.columns if c != "time_s"}
        self.have = {fid: np.zeros(self.samples_expected, dtype=bool) for fid in self.frames}
        self.received = self.crc_failed = self.malformed = self.beyond = 0
        self.samples_incomplete = 0
        self.samples_sent: int | None = None
        self._written_upto = 0
        self._queued = 0

    def add(self, fid: int, data: bytes) -> None:
        """Take one sample frame of this run's messages (``fid`` must be one of them)."""
        self.received += 1
        if len(data) != self.frames[fid].length:
            self.malformed += 1
            return
        self.pending[fid].append(data)
        self._queued += 1
        if self._queued >= BLOCK_FRAMES:
            self.process()

    def process(self) -> None:
        """Check and decode every frame collected so far."""
        for fid, datas in self.pending.items():
            if not datas:
                continue
            frame = self.frames[fid]
            block = np.frombuffer(b"".join(datas), dtype=np.uint8).reshape(len(datas), frame.length)
            self.pending[fid] = []
            good = e2e.check(block, frame.data_id)
            self.crc_failed += int((~good).sum())
            if not good.any():
                continue
            counters, values = self.codec.decode_samples(frame, block[good])
            tracker = self.trackers[fid]
            indices = [tracker.accept(c) for c in counters]
            keep = np.array([i is not None and i < self.samples_expected for i in indices], dtype=bool)
            self.beyond += sum(1 for i in indices if i is not None and i >= self.samples_expected)
            where = np.array([i for i in indices if i is not None and i < self.samples_expected], dtype=np.int64)
            for name, v in values.items():
                self.values[name][where] = v[keep]
            self.have[fid][where] = True
        self._queued = 0

    def resync(self, samples_sent: int) -> None:
        """The rig says it has sent ``samples_sent`` samples of this run (RigStatus.SampleIndex)."""
        self.process()
        self.samples_sent = samples_sent
        for tracker in self.trackers.values():
            tracker.resync(samples_sent)
        self.flush()

    def flush(self, upto: int | None = None) -> None:
        """Write every final sample: those before ``upto`` (default: before every message's next expected frame)."""
        if upto is None:
            upto = min(t.next_index for t in self.trackers.values())
        upto = min(upto, self.samples_expected)
        lo = self._written_upto
        if upto <= lo:
            return
        present = np.stack([h[lo:upto] for h in self.have.values()])
        complete = present.all(axis=0)
        self.samples_incomplete += int((present.any(axis=0) & ~complete).sum())
        rows = np.flatnonzero(complete) + lo
        if rows.size:
            block = {c: self.values[c][rows] for c in self.columns if c != "time_s"}
            block["time_s"] = np.round(rows / self.rate_hz, CHANNELS["time_s"].decimals)
            self.writer.append(block)
            self.writer.flush()
        self._written_upto = upto

    def finish(self, samples_sent: int | None = None) -> None:
        """End of the run (``samples_sent`` from the rig's DONE), or a cut (None): write every sample received."""
        if samples_sent is not None:
            self.resync(samples_sent)
        self.process()
        self.flush(max(t.next_index for t in self.trackers.values()))

    def summary(self) -> dict:
        """The counts (see the module notes), plain types."""
        sent = self.samples_sent
        return {
            "samples_expected": self.samples_expected,
            "samples_sent": sent,
            "samples_written": self.writer.samples,
            "samples_incomplete": self.samples_incomplete,
            "frames_expected": None if sent is None else sent * len(self.frames),
            "frames_received": self.received,
            "frames_lost": sum(t.lost for t in self.trackers.values()),
            "frames_duplicated": sum(t.repeated for t in self.trackers.values()),
            "frames_crc_failed": self.crc_failed,
            "frames_malformed": self.malformed,
            "frames_beyond_run": self.beyond,
        }
