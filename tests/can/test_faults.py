"""Sessions over socketcand under faults: a reset connection, strays, drops and a server restart."""

import json
import logging
import random

import can
import numpy as np
import pytest
from refusals import assert_names
from refusals import refuses

from isu_bench.rig.can import e2e
from isu_bench.rig.can.client import RigClient, bus_failure
from isu_bench.rig.can.errors import RigLost
from isu_bench.rig.can.node import RigNode
from isu_bench.rig.can.session import run_session
from isu_bench.rig.can.transport import open_bus
from isu_bench.rig.campaign import read_campaign
from isu_bench.rig.runfiles.reader import read_run
from isu_bench.rig.programs.damping import damping_plan


def plan(currents=(0.0, 1.0), cycles=3):
    return damping_plan(temperatures=[50], currents=list(currents), frequencies=[2.0], cycles=cycles)


def test_python_cans_traceback_becomes_one_line_in_words():
    try:
        try:
            raise ConnectionResetError(104, "Connection reset by peer")
        except OSError as exc:
            import traceback

            raise can.CanError(f"Failed to receive: {exc}  {traceback.format_exc()}") from exc  # as python-can does
    except can.CanError as exc:
        error = exc
    assert "Traceback" in str(error) and str(error).count("\n") > 3
    words = bus_failure(error)
    assert words == "the connection was reset: the server stopped or was killed (ConnectionResetError)"
    assert bus_failure(can.CanError("Failed to receive: bad  Traceback (most recent call last):\n  File x")) == \
        "Failed to receive: bad"


def test_a_killed_server_is_one_line_in_words_and_so_is_the_sidecars_interrupted(isu, tmp_path, in_process_server,
                                                                                  faulty_bus, codec, caplog):
    """The server goes away mid-run with data in flight (a reset): python-can's error carries a traceback, and
    python-can logs it too (a user saw six lines of it before the one-line error)."""
    server = in_process_server(RigNode(isu))

    class ResetAt(faulty_bus):
        def _recv_internal(self, timeout):
            if self.samples_seen == 600:
                server.reset_clients()
            return super()._recv_internal(timeout)

    spec = plan()[0]
    with ResetAt(open_bus("socketcand", channel="isu0", port=server.port), codec.by_id) as bus:
        with pytest.raises(RigLost) as err:
            run_session(RigClient(bus), isu.unit, [spec], tmp_path, fast=False, progress=False)
    message = str(err.value)
    assert "\n" not in message and "Traceback" not in message and "File " not in message
    assert_names(message, spec.stem, "the server stopped or was killed", "again to resume")
    interrupted = json.loads((tmp_path / f"{spec.stem}.json").read_text())["can"]["interrupted"]
    assert "\n" not in interrupted and "Traceback" not in interrupted and "the server stopped or was killed" in interrupted
    shown = [r for r in caplog.records if r.name.startswith("can") and r.levelno >= logging.WARNING]
    assert not shown, shown[0].getMessage()  # python-can's own log line would reach the terminal before ours


class Hostile(can.BusABC):
    """A host's bus on which other clients misbehave (seeded): after each sample frame the rig sends, with
    probability ``stray`` a frame of a sample message with a valid CRC and a random counter; each sample
    frame is lost with probability ``drop`` while ``dropping`` is true."""

    def __init__(self, inner, codec, *, seed: int, stray: float, drop: float = 0.0):
        self.inner, self.codec, self.rng = inner, codec, random.Random(seed)
        self.stray, self.drop, self.dropping = stray, drop, False
        self.samples = self.strays = self.drops = 0
        self._queue: list = []
        super().__init__(channel="hostile")
        self.channel_info = f"hostile({inner.channel_info})"

    def _recv_internal(self, timeout):
        if self._queue:
            return self._queue.pop(0), True
        msg = self.inner.recv(timeout)
        if msg is None or msg.arbitration_id not in self.codec.by_id:
            return msg, True
        self.samples += 1
        if self.rng.random() < self.stray:
            frame = self.codec.by_id[self.rng.choice(sorted(self.codec.by_id))]
            data = bytearray(self.rng.randbytes(frame.length))
            data[0] = e2e.frame_crc(bytes(data), frame.data_id)
            self.strays += 1
            self._queue.append(can.Message(arbitration_id=frame.frame_id, data=bytes(data), is_extended_id=False,
                                           timestamp=msg.timestamp))
        if self.dropping and self.rng.random() < self.drop:
            self.drops += 1
            return None, True
        return msg, True

    def send(self, msg, timeout=None):
        self.inner.send(msg, timeout)

    def shutdown(self):
        super().shutdown()
        self.inner.shutdown()


def test_strays_drops_and_a_server_restart_then_resume_give_the_clean_campaign_byte_for_byte(
        isu, codec, tmp_path, in_process_server):
    """1 % stray frames with valid CRCs all along, drops in the second run, the server restarted in the third;
    the session resumed (again, as a user would, while a run ends incomplete): the clean campaign's files."""
    from isu_bench.rig.can.transport import in_process_rig

    # runs long enough (6,001 samples) that a loaded machine's client still reads the third one while the
    # server goes away at its 600th sample: in fast mode the rig may run a window ahead of its reader
    runs = plan(currents=(0.0, 0.5, 1.0), cycles=12)
    with in_process_rig(RigNode(isu)) as bus:  # the clean campaign
        run_session(RigClient(bus), isu.unit, runs, tmp_path / "clean", fast=True, progress=False)

    out = tmp_path / "hostile"
    first = in_process_server(RigNode(isu))
    raw = socket_client(first.port)  # another client on the bus, sending a malformed RigFault mid-session
    with Hostile(open_bus("socketcand", channel="isu0", port=first.port), codec, seed=12, stray=0.01, drop=0.002) as bus:
        client = RigClient(bus)

        def restart_in_run_3(n):
            bus.dropping = client.status["RunCounter"] == 2
            if client.status["RunCounter"] == 3 and n > 600 and not first.loop.is_closed():
                first.reset_clients()
                first.close()  # the server goes away mid-run

        with refuses(RigLost, "again to resume"):
            _run_with_progress(client, isu, runs, out, restart_in_run_3, raw)
        assert bus.strays > 20 and bus.drops > 0
    after_first = {r["stem"]: r["complete"] for r in read_campaign(out)["runs"]}
    assert after_first == {runs[0].stem: True, runs[1].stem: False, runs[2].stem: False}

    second = in_process_server(RigNode(isu))  # the restarted server: a fresh rig
    for attempt in range(3):  # strays go on; a run they leave incomplete is redone by the next attempt
        with Hostile(open_bus("socketcand", channel="isu0", port=second.port), codec, seed=100 + attempt,
                     stray=0.01) as bus:
            run_session(RigClient(bus), isu.unit, runs, out, fast=True, progress=False, transport="socketcand")
        if all(r["complete"] for r in read_campaign(out)["runs"]):
            break
    for spec in runs:
        assert (out / f"{spec.stem}.csv").read_bytes() == (tmp_path / "clean" / f"{spec.stem}.csv").read_bytes()
        got, want = (json.loads((d / f"{spec.stem}.json").read_text()) for d in (out, tmp_path / "clean"))
        assert got["complete"] and got["csv_sha256"] == want["csv_sha256"] and got["samples"] == want["samples"]
    sidecars = [json.loads(p.read_text())["can"] for p in out.glob("damping_*.json")]
    assert sum(c["frames_out_of_sequence"] for c in sidecars) > 0  # they were there, and were dropped
    assert sum(c["frames_malformed"] for c in sidecars) == 1  # the 2-byte RigFault: counted, not fatal


def socket_client(port: int):
    import socket

    sock = socket.create_connection(("127.0.0.1", port), timeout=2)
    for line in (None, b"< open isu0 >", b"< rawmode >"):
        if line:
            sock.sendall(line)
        sock.recv(64)
    return sock


def _run_with_progress(client, isu, runs, out, hook, raw):
    """run_session, with ``hook(samples)`` called on each RigStatus and the malformed frame sent once."""
    sent = {"fault": False}
    track = client._track_status

    def watched(msg):
        status = track(msg)
        if status is not None and status["RigState"] == client.codec.states["RUNNING"]:
            if not sent["fault"] and status["SampleIndex"] > 300:
                raw.sendall(b"< send 080 2 01 02 >")  # 2 bytes where the DBC says 8
                sent["fault"] = True
            hook(status["SampleIndex"])
        return status

    client._track_status = watched
    try:
        run_session(client, isu.unit, runs, out, fast=True, progress=False, transport="socketcand")
    finally:
        raw.close()


def test_a_writer_stalled_past_the_watchdogs_limit_does_not_cut_the_run(isu, tmp_path, monkeypatch):
    """The host's thread held 0.6 s (a slow disk, a log writer's burst, a loaded machine) while the rig streams:
    the rig's watchdog trips at 0.5 s without a heartbeat, so the heartbeat must not wait for that thread."""
    import time

    from isu_bench.rig.can import session as session_module
    from isu_bench.rig.can.transport import in_process_rig
    from isu_bench.rig.programs import simulate

    class StallingWriter(session_module.RunWriter):
        stalled = False

        def append(self, block):
            if not StallingWriter.stalled and self.samples >= 500:
                StallingWriter.stalled = True
                end = time.perf_counter() + 0.6
                while time.perf_counter() < end:  # busy, holding the GIL as a CPU-bound writer does
                    pass
            super().append(block)

    monkeypatch.setattr(session_module, "RunWriter", StallingWriter)
    spec = plan(currents=(1.0,), cycles=12)[0]  # 6,001 samples: the rig still streams at the stall
    with in_process_rig(RigNode(isu)) as bus, RigClient(bus) as client:
        result = run_session(client, isu.unit, [spec], tmp_path, fast=True, progress=False)
    assert StallingWriter.stalled and result.runs[0]["complete"]
    data = read_run(tmp_path / f"{spec.stem}.csv").data
    assert np.array_equal(data["force_kN"].to_numpy(), simulate(isu, spec).columns["force_kN"])


def test_spoofed_rig_status_and_done_are_counted_and_ignored(isu, tmp_path, faulty_bus, codec):
    """Another client sends RigStatus frames of the run in progress (the right RunCounter): a SampleIndex 5,000
    ahead, one that goes back to the window's start, a DONE at sample 920 and a DONE of the right length early.
    The E2E-protected sample stream contradicts each: the run completes, equal to the offline twin's."""
    from isu_bench.rig.can.transport import in_process_rig
    from isu_bench.rig.programs import simulate

    spec = plan(currents=(1.0,))[0]
    n = len(simulate(isu, spec).columns["time_s"])

    def status(state, index):
        data = codec.encode(codec.status, RigState=codec.states[state], Program=codec.programs["DAMPING"], Pacing=1,
                            AliveCounter=7, RunCounter=1, CycleCounter=0, SampleIndex=index)
        return [can.Message(arbitration_id=codec.status.frame_id, data=data, is_extended_id=False)]

    # frame k of the run is part k % 2 of sample k // 2; the rig's status comes every 128 samples
    inject = {2 * 300 + 1: status("RUNNING", 301 + 5000), 2 * 700 + 1: status("RUNNING", 640),
              2 * 900 + 1: status("DONE", 920), 2 * 1000: status("DONE", n)}
    with in_process_rig(RigNode(isu)) as bus, faulty_bus(bus, codec.by_id, inject=inject) as host_bus:
        result = run_session(RigClient(host_bus), isu.unit, [spec], tmp_path, fast=True, progress=False)
    run = result.runs[0]
    assert run["complete"] and run["frames_lost"] == 0 and run["samples_written"] == n
    assert run["statuses_ignored"] == 4
    data = read_run(tmp_path / f"{spec.stem}.csv").data
    for name, values in simulate(isu, spec).columns.items():
        assert np.array_equal(data[name].to_numpy(), values), name
