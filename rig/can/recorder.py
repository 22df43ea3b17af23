"""Assemble one run's samples from its frames: E2E checks, counts, and the run's CSV.

Frames are collected per message. When the rig's RigStatus says how many samples it has
sent, the frames since the previous status are checked and placed as one window: the CRC
vectorised (:func:`isu_bench.rig.can.e2e.check`), the sample index from the counter and the rig's
count (:class:`isu_bench.rig.can.e2e.SequenceReceiver`), then cantools decodes the frames placed. A
sample is written once both of its frames are placed; a sample missing one is counted,
never written half (the run files have no missing values). Each sample's time is its index
over the rate, so arrival jitter never becomes a time error.

Counts (the sidecar's ``can`` section):

- ``frames_received``: sample frames that arrived for this run (of the DBC's length);
- ``frames_crc_failed``: dropped for a wrong CRC; ``frames_malformed``: frames of any of the
  protocol's IDs with another length than the DBC's (the client drops them on arrival,
  :meth:`isu_bench.rig.can.client.RigClient.recv`; the session adds its count);
- ``frames_duplicated``: copies of a frame already placed (dropped);
- ``frames_out_of_sequence``: a valid CRC but not the rig's (beyond the samples the rig has
  sent, or out of the order of its frames): dropped, never written;
- ``frames_conflicting``: two different frames claiming one index in one place (dropped,
  the index is lost); ``frames_unplaceable``: in a window longer than the counter tells
  apart (two status frames in a row lost);
- ``frames_lost``: frame positions with no frame placed (a frame dropped for its CRC, out
  of sequence or conflicting leaves its position lost);
- ``samples_written``, ``samples_incomplete`` (one of the sample's frames is lost).
- ``statuses_ignored``: RigStatus frames of this run that the sample stream contradicts (a
  count that goes back, a DONE of another length, a count no frame confirms): not the rig's,
  they move nothing (:meth:`RunRecorder.status`);
- ``samples_sent`` (the rig's SampleIndex at DONE) and ``frames_expected`` (that times the
  frames per sample): null for a run cut before DONE (a stop, a trip, a lost bus, Ctrl-C),
  where the rig's last count says nothing of what the run should have held.
"""

from __future__ import annotations

import time

import numpy as np

from isu_bench.rig.can import e2e
from isu_bench.rig.can.codec import CSV_COLUMNS, Codec
from isu_bench.rig.runfiles.writer import RunWriter
from isu_bench.rig.sensors import CHANNELS


WRITE_BATCH = 1024  # samples: a session killed mid-run loses at most this many, or WRITE_AFTER_S of them
WRITE_AFTER_S = 0.05


class RunRecorder:
    """Check, count and assemble one run's sample frames into ``writer``.

    Parameters
    ----------
    codec : Codec
    program : str
        The run's program (its sample messages).
    samples_expected : int
        Samples in the run (:func:`isu_bench.rig.runspec.sample_times`).
    rate_hz : float
        Sample rate [Hz]; sample k is at ``k / rate_hz`` s.
    writer : RunWriter
        Receives complete samples, in order, as soon as they are final.
    log : isu_bench.rig.can.rawlog.SampleTimeLog, optional
        The run's raw frame log: told the index of every frame placed, so that it stamps
        each with its sample time.
    """

    def __init__(self, codec: Codec, program: str, samples_expected: int, rate_hz: float, writer: RunWriter,
                 log=None):
        self.codec = codec
        self.frames = {f.frame_id: f for f in codec.sample_frames[program]}
        self.columns = CSV_COLUMNS[program]
        self.samples_expected = int(samples_expected)
        self.rate_hz = float(rate_hz)
        self.writer = writer
        self.log = log
        self.receivers = {fid: e2e.SequenceReceiver() for fid in self.frames}
        self.pending: dict[int, list] = {fid: [] for fid in self.frames}  # (data, token), arrival order
        self.values = {c: np.zeros(self.samples_expected) for c in self.columns if c != "time_s"}
        self.have = {fid: np.zeros(self.samples_expected, dtype=bool) for fid in self.frames}
        self.received = self.crc_failed = self.malformed = self.beyond = 0
        self.samples_incomplete = 0
        self.samples_sent: int | None = None  # the rig's latest count (RigStatus.SampleIndex) of this run
        self.samples_done: int | None = None  # its count at DONE: None for a run cut before
        self._written_upto = 0
        self._written_at = time.monotonic()
        self.statuses_ignored = 0
        self._lengths = {fid: f.length for fid, f in self.frames.items()}
        self._last: tuple | None = None  # (fid, data) of the last sample frame taken
        self._status_at = 0  # self.received when the last status was acted on
        self._awaiting: tuple | None = None  # (state, index, arrival, positions): a RUNNING status the next frame judges
        self._tentative: list = []  # (index, positions) of statuses the stream did not confirm: splits, if needed
        self._held_end: tuple | None = None  # (state, index): an end the stream did not confirm; its repeat may
        self._held_at = 0  # self.received when it came

    def add(self, fid: int, data: bytes, token=None) -> None:
        """Take one sample frame of this run's messages (``fid`` must be one of them); ``token``: its log entry."""
        self.received += 1
        if len(data) != self._lengths[fid]:
            self.malformed += 1
            return
        data = bytes(data)
        if self._awaiting is not None:
            self._settle(fid, data)
        self._last = (fid, data)
        self.pending[fid].append((data, token))

    # --- the rig's status, judged against the sample stream ------------------------------------
    def status(self, state: str, index: int, arrival: float) -> bool:
        """A RigStatus of this run (``state`` by name, ``index`` its SampleIndex) arrived at ``arrival`` [s].

        Any bus client can send a RigStatus with this run's counter, so the stream judges it:
        the rig sends a status right after the frames it counts, so the last sample frame
        before it names the sample before ``index`` (or none came since the last status and
        ``index`` is that one's), or else the next frame names ``index`` itself. A RUNNING
        status that fits is acted on (its window placed); one that does not is kept as a
        possible boundary, used only where two windows in a row lack theirs. A DONE must
        also count the run's samples; an end (DONE, IDLE, FAULT) that does not fit is acted on
        when the rig repeats it with no sample frame between. True when acted on; a status
        the stream contradicts is counted (:attr:`statuses_ignored`) and changes nothing.
        """
        if self._awaiting is not None:
            self._settle(None, None)
        base = self.samples_sent or 0
        if index < base or (state == "DONE" and index != self.samples_expected):
            self.statuses_ignored += 1
            return False
        if state in ("RUNNING", "CONDITIONING"):
            if self._fits(index):
                self._accept(index, arrival if state == "RUNNING" else None)
                return True
            self._check_crcs()
            self._awaiting = (state, index, arrival, self._positions())
            return False
        held, self._held_end = self._held_end, None
        repeated = held == (state, index) and self.received == self._held_at  # the rig repeats its state every 100 ms
        if held is not None and not repeated:
            self.statuses_ignored += 1  # an end that sample frames after it contradicted, or another end since
        if repeated or self._fits(index):
            return True
        self._held_end, self._held_at = (state, index), self.received
        return False

    def _fits(self, index: int) -> bool:
        """The last sample frame taken names sample ``index - 1``, or none came since a status said ``index``."""
        if self.received == self._status_at:
            return index == (self.samples_sent or 0)
        fid, data = self._last
        return self._names(fid, data, index - 1)

    def _names(self, fid: int, data: bytes, index: int) -> bool:
        return data[1] == index % e2e.COUNTER_MODULUS and data[0] == e2e.frame_crc(data, self.frames[fid].data_id)

    def _positions(self) -> dict:
        return {fid: len(r.pending) for fid, r in self.receivers.items()}

    def _settle(self, fid, data) -> None:
        """The frame after an awaited status arrived (``fid``, ``data``; None: another status): it confirms the status
        when it names the status's index; if not, the status is kept as a possible boundary."""
        state, index, arrival, positions = self._awaiting
        self._awaiting = None
        if data is not None and self._names(fid, data, index):
            self._accept(index, arrival if state == "RUNNING" else None)
        else:
            self._tentative.append((index, positions))

    def _accept(self, index: int, arrival: float | None) -> None:
        if arrival is not None:
            self.clock(arrival, index)
        self.resync(index)

    def _splits(self, bound: int) -> list:
        """The possible boundaries to place a window ``[base, bound)`` longer than the counter tells apart by:
        the subset that places the most frames (none when the window is short enough)."""
        base = self.samples_sent or 0
        tentative, self._tentative = self._tentative, []
        if bound - base <= e2e.COUNTER_MODULUS:
            self.statuses_ignored += len(tentative)
            return []
        candidates = [t for t in tentative if base < t[0] < bound][:4]
        best, best_placed = [], -1
        for mask in range(1 << len(candidates)):
            chosen = [c for k, c in enumerate(candidates) if mask >> k & 1]
            edges = [base, *(c[0] for c in chosen), bound]
            if any(b <= a or b - a > e2e.COUNTER_MODULUS for a, b in zip(edges, edges[1:])):
                continue
            placed = 0
            for fid, receiver in self.receivers.items():
                cuts = [0, *(c[1][fid] for c in chosen), len(receiver.pending)]
                for (lo, hi), (a, b) in zip(zip(cuts, cuts[1:]), zip(edges, edges[1:])):
                    frames = receiver.pending[lo:hi]
                    where = e2e.place([f[0] for f in frames], [f[1] for f in frames], a, b)
                    placed += sum(w >= 0 for w in where)
            if placed > best_placed:
                best, best_placed = chosen, placed
        self.statuses_ignored += len(tentative) - len(best)
        return best

    def _check_crcs(self) -> None:
        """CRC-check the frames collected so far and hand the good ones to their receivers."""
        for fid, items in self.pending.items():
            if not items:
                continue
            frame = self.frames[fid]
            block = np.frombuffer(b"".join(d for d, _ in items), dtype=np.uint8).reshape(len(items), frame.length)
            self.pending[fid] = []
            good = e2e.check(block, frame.data_id)
            passed = int(good.sum())
            self.crc_failed += len(items) - passed
            counters = e2e.counters(block).tolist()
            if passed == len(items):
                self.receivers[fid].pending.extend((c, d, t) for c, (d, t) in zip(counters, items))
            else:
                self.receivers[fid].pending.extend((c, d, t) for c, (d, t), ok in zip(counters, items, good.tolist()) if ok)

    def _take(self, fid: int, placed: list) -> None:
        """Decode the frames a receiver placed and keep their values."""
        frame = self.frames[fid]
        inside = [p for p in placed if p[1] < self.samples_expected]
        self.beyond += len(placed) - len(inside)
        if self.log is not None:
            self.log.place({id(token): index for token, index, _ in placed if token is not None})
        if not inside:
            return
        block = np.frombuffer(b"".join(p[2] for p in inside), dtype=np.uint8).reshape(len(inside), frame.length)
        _, values = self.codec.decode_samples(frame, block)
        where = np.array([p[1] for p in inside], dtype=np.int64)
        for name, v in values.items():
            self.values[name][where] = v
        self.have[fid][where] = True

    def clock(self, arrival: float, samples_sent: int) -> None:
        """A RUNNING status of this run arrived at ``arrival`` [s]: the first one sets the log's sample clock."""
        if self.log is not None:
            self.log.set_clock(arrival, samples_sent)

    def resync(self, samples_sent: int) -> None:
        """The rig says it has sent ``samples_sent`` samples of this run (RigStatus.SampleIndex)."""
        self._check_crcs()
        if self.samples_sent is not None and samples_sent < self.samples_sent:
            return  # a status that contradicts an earlier one is not the rig's
        consumed = dict.fromkeys(self.receivers, 0)
        for split, positions in self._splits(samples_sent):  # boundaries a window too long for the counter needs
            for fid, receiver in self.receivers.items():
                self._take(fid, receiver.close(split, upto=positions[fid] - consumed[fid]))
                consumed[fid] = positions[fid]
            self.samples_sent = split
        self.samples_sent = samples_sent
        self._status_at = self.received
        for fid, receiver in self.receivers.items():
            self._take(fid, receiver.close(samples_sent))
        if self.log is not None:
            self.log.release()
        self.flush()

    def process(self) -> None:
        """Check the CRCs of every frame collected so far (placing waits for the rig's next status)."""
        self._check_crcs()

    def flush(self, upto: int | None = None, *, now: bool = False) -> None:
        """Write every final sample: those before ``upto`` (default: before every message's placed window).

        Final samples are written in batches of :data:`WRITE_BATCH`, or once :data:`WRITE_AFTER_S` has passed
        since the last write (every window, in real time), or ``now``: one pyarrow write per 128-sample
        window was an eighth of a FAST session's time.
        """
        if upto is None:
            upto = min(r.base for r in self.receivers.values())
        upto = min(upto, self.samples_expected)
        lo = self._written_upto
        if upto <= lo:
            return
        if not now and upto - lo < WRITE_BATCH and time.monotonic() - self._written_at < WRITE_AFTER_S:
            return
        self._written_at = time.monotonic()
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

    def finish(self, samples_sent: int | None = None, *, done: bool = False) -> None:
        """End of the run: ``done`` with ``samples_sent`` from the rig's DONE; a stop or a trip with the rig's
        last count; a cut (None). Write every sample placed."""
        if done:
            self.samples_done = samples_sent
        if samples_sent is not None:
            self.resync(samples_sent)
        else:
            self._check_crcs()
            for fid, receiver in self.receivers.items():
                self._take(fid, receiver.close_cut())
        if self.log is not None:
            self.log.release()
        self.flush(max(r.base for r in self.receivers.values()), now=True)

    def summary(self) -> dict:
        """The counts (see the module notes), plain types."""
        sent = self.samples_done
        r = self.receivers.values()
        return {
            "samples_expected": self.samples_expected,
            "samples_sent": sent,
            "samples_written": self.writer.samples,
            "samples_incomplete": self.samples_incomplete,
            "frames_expected": None if sent is None else sent * len(self.frames),
            "frames_received": self.received,
            "frames_lost": sum(x.lost for x in r),
            "frames_duplicated": sum(x.duplicated for x in r),
            "frames_crc_failed": self.crc_failed,
            "frames_malformed": self.malformed,
            "frames_out_of_sequence": sum(x.out_of_sequence for x in r),
            "frames_conflicting": sum(x.conflicting for x in r),
            "frames_unplaceable": sum(x.unplaceable for x in r),
            "frames_beyond_run": self.beyond,
            "statuses_ignored": self.statuses_ignored,
        }
