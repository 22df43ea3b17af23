"""Sessions across processes: a python-can logger on the bus, a killed server, a killed client, a rig node process."""

import json
import os
import signal
import subprocess
import sys
import time

import can
import cantools
import jsonschema
import numpy as np
from refusals import cli_refusal

from isu_bench.rig.can.codec import DBC_PATH, SAMPLE_COLUMNS
from isu_bench.rig.can.transport import quiet_python_can
from isu_bench.rig.programs.damping import damping_plan
from isu_bench.rig.programs import simulate
from isu_bench.rig.campaign import read_campaign
from isu_bench.rig.layout import load_schema
from isu_bench.rig.runfiles.reader import read_run

PLAN = ("--program", "damping", "--temperature-c", "50", "--current-a", "0", "--current-a", "1", "--frequency-hz", "2", "--cycles", "3")
STEMS = ("damping_T050C_I0.00A_F2.000Hz", "damping_T050C_I1.00A_F2.000Hz")
ENV = {**os.environ, "PYTHONUNBUFFERED": "1"}


def session_args(isu_cmd, port, out, *extra):
    return [*isu_cmd, "rig", "session", *PLAN, "--interface", "socketcand", "--port", str(port), "--out", str(out), *extra]


def run_session(isu_cmd, port, out, *extra, timeout=60):
    return subprocess.run(session_args(isu_cmd, port, out, *extra), capture_output=True, text=True, timeout=timeout)


def plan():
    return damping_plan(temperatures=[50], currents=[0.0, 1.0], frequencies=[2.0], cycles=3)


def csv_rows(path) -> int:
    try:
        return max(0, path.read_bytes().count(b"\n") - 1)
    except FileNotFoundError:
        return 0


def assert_equals_simulate(isu, csv, spec, n=None):
    data = read_run(csv).data
    expected = simulate(isu, spec).columns
    n = len(expected["time_s"]) if n is None else n
    assert len(data) == n
    for name, values in expected.items():
        assert np.array_equal(data[name].to_numpy(), values[:n]), name


def test_a_python_can_logger_records_the_session_frame_for_frame(serve, processes, isu_cmd, isu, tmp_path, wait):
    server = serve()
    log = tmp_path / "bus.asc"
    logger = processes([sys.executable, "-m", "can.logger", "-i", "socketcand", "-c", "isu0", "--bus-kwargs",
                        "host=127.0.0.1", f"port={server.port}", "-f", str(log)], env=ENV)
    wait(lambda: "Connected to" in logger.stdout.readline(), 20, "can.logger to connect")
    time.sleep(0.3)  # the server holds a new raw-mode client's frames for 0.1 s
    done = run_session(isu_cmd, server.port, tmp_path / "runs", "--fast")
    assert done.returncode == 0, done.stderr
    time.sleep(0.3)
    logger.send_signal(signal.SIGINT)
    logger.communicate(timeout=10)

    db = cantools.database.load_file(DBC_PATH, strict=True)
    motion = [db.get_message_by_name(n) for n in ("MotionA", "MotionB")]
    recorded = [m for m in can.LogReader(str(log)) if m.arbitration_id in (0x200, 0x201)]
    start = 0
    for stem, spec in zip(STEMS, plan()):
        data = read_run(tmp_path / "runs" / f"{stem}.csv").data
        n = len(data)
        frames = recorded[start:start + 2 * n]
        start += 2 * n
        assert [f.arbitration_id for f in frames] == [0x200, 0x201] * n
        for part, message in enumerate(motion):
            decoded = [message.decode(bytes(f.data), allow_truncated=False, allow_excess=False)
                       for f in frames[part::2]]
            for signal_ in message.signals:
                if "_E2E_" in signal_.name:
                    continue
                values = np.round([d[signal_.name] for d in decoded], 3)
                column = SAMPLE_COLUMNS[signal_.name]
                assert np.allclose(values, data[column].to_numpy(), rtol=0, atol=1e-9), signal_.name
        own = [m for m in can.LogReader(str(tmp_path / "runs" / f"{stem}.blf")) if m.arbitration_id in (0x200, 0x201)]
        assert [bytes(m.data) for m in own] == [bytes(f.data) for f in frames]  # the session's log: the same frames
        assert_equals_simulate(isu, tmp_path / "runs" / f"{stem}.csv", spec)
    assert start == len(recorded)


def test_a_killed_server_leaves_an_incomplete_run_and_the_next_session_resumes(serve, processes, isu_cmd, isu, tmp_path, wait):
    server = serve("--rate-hz", "1000")
    out = tmp_path / "runs"
    session = processes(session_args(isu_cmd, server.port, out))  # real time: 1.5 s per run
    wait(lambda: (out / f"{STEMS[0]}.json").exists() and csv_rows(out / f"{STEMS[1]}.csv.part") > 200, 30,
         "run 1 to finish and run 2 to be under way")
    server.proc.kill()
    _, err = session.communicate(timeout=15)
    cli_refusal(session.returncode, err, STEMS[1], "again to resume")
    cut = read_run(out / f"{STEMS[1]}.csv")
    assert not cut.complete and cut.meta["samples"] == len(cut.data) > 200
    interrupted = cut.meta["can"]["interrupted"]
    assert "\n" not in interrupted and "Traceback" not in interrupted  # one line, in words:
    assert "the server stopped or was killed" in interrupted or "no frame from the rig for" in interrupted
    assert_equals_simulate(isu, out / f"{STEMS[1]}.csv", plan()[1], n=len(cut.data))
    first_sha = json.loads((out / f"{STEMS[0]}.json").read_text())["csv_sha256"]

    again = serve()
    done = run_session(isu_cmd, again.port, out, "--fast")
    assert done.returncode == 0, done.stderr
    assert "1 run(s) recorded, 1 complete run(s) kept, 1 earlier attempt(s) set aside" in done.stdout
    assert json.loads((out / f"{STEMS[0]}.json").read_text())["csv_sha256"] == first_sha
    assert_equals_simulate(isu, out / f"{STEMS[1]}.csv", plan()[1])
    kept = read_run(out / f"{STEMS[1]}.incomplete-1.csv")
    assert len(kept.data) == cut.meta["samples"] and kept.meta["csv_sha256"] == cut.meta["csv_sha256"]
    assert all(r["complete"] for r in read_campaign(out)["runs"])


def test_a_killed_client_trips_the_rigs_watchdog_and_is_recovered(serve, processes, isu_cmd, isu, codec, tmp_path, wait):
    server = serve()
    out = tmp_path / "runs"
    quiet_python_can()
    with can.Bus(interface="socketcand", channel="isu0", host="127.0.0.1", port=server.port) as watcher:
        session = processes(session_args(isu_cmd, server.port, out))
        wait(lambda: csv_rows(out / f"{STEMS[0]}.csv.part") > 100, 30, "run 1 to be under way")
        session.kill()
        session.communicate()
        deadline, fault = time.monotonic() + 5, None
        while fault is None and time.monotonic() < deadline:
            msg = watcher.recv(0.1)
            if msg is not None and msg.arbitration_id == codec.fault.frame_id:
                fault = codec.decode(codec.fault, msg.data)
    assert fault is not None and fault["Code"] == codec.faults["HOST_HEARTBEAT_LOST"] and fault["Latched"] == 1
    assert 500 <= fault["Value"] < 1000  # tripped within half a second of the host's last beat

    done = run_session(isu_cmd, server.port, out, "--fast")  # resets the rig, recovers the .part, records both
    assert done.returncode == 0, done.stderr
    recovered = read_run(out / f"{STEMS[0]}.incomplete-1.csv")
    assert not recovered.complete and len(recovered.data) > 100
    link = recovered.meta["can"]  # the recovered run keeps the link to its raw log, renamed with it ...
    log = out / f"{STEMS[0]}.incomplete-1.blf"
    if log.exists():
        assert link["raw_log"] == log.name
    else:  # ... or says why there is none (python-can's BLF writer holds its first 128 KiB until it closes)
        assert link["raw_log"] is None and log.name in link["raw_log_note"]
    assert link["samples_written"] == len(recovered.data) and link["frames_received"] is None  # not counted: killed
    assert link["samples_sent"] is None and "killed" in link["interrupted"]
    assert_equals_simulate(isu, out / f"{STEMS[0]}.incomplete-1.csv", plan()[0], n=len(recovered.data))
    for stem, spec in zip(STEMS, plan()):
        assert_equals_simulate(isu, out / f"{stem}.csv", spec)


def test_a_killed_sessions_empty_mf4_log_is_removed_with_a_note(processes, isu_cmd, isu, tmp_path, wait):
    """python-can's MF4 writer writes its file only when the run ends: a killed session leaves 0 bytes of it."""
    from isu_bench.rig.can.client import RigClient
    from isu_bench.rig.can.node import RigNode
    from isu_bench.rig.can.session import run_session as record
    from isu_bench.rig.can.transport import in_process_rig

    out = tmp_path / "runs"
    session = processes([*isu_cmd, "rig", "session", *PLAN, "--out", str(out), "--log-format", "mf4"])  # real time
    wait(lambda: csv_rows(out / f"{STEMS[0]}.csv.part") > 100, 30, "run 1 to be under way")
    session.kill()
    session.communicate()
    assert (out / f"{STEMS[0]}.mf4").stat().st_size == 0
    with in_process_rig(RigNode(isu)) as bus:
        result = record(RigClient(bus), isu.unit, plan(), out, fast=True, progress=False, log_format="mf4")
    assert result.set_aside == [f"{STEMS[0]}.incomplete-1"] and all(r["complete"] for r in result.runs)
    assert not (out / f"{STEMS[0]}.incomplete-1.mf4").exists()
    link = read_run(out / f"{STEMS[0]}.incomplete-1.csv").meta["can"]
    assert link["raw_log"] is None and f"{STEMS[0]}.incomplete-1.mf4" in link["raw_log_note"]
    assert "empty" in link["raw_log_note"]
    schema = load_schema("run-sidecar")
    jsonschema.validate(json.loads((out / f"{STEMS[0]}.incomplete-1.json").read_text()), schema)


def test_a_rig_node_process_joins_a_bus_only_server(serve, processes, isu_cmd, isu, tmp_path):
    server = serve("--no-rig")
    node = processes([*isu_cmd, "rig", "node", "--interface", "socketcand", "--port", str(server.port), "--seed", "9"],
                     env=ENV)
    assert "isu rig node: on socketcand" in node.stdout.readline()
    done = run_session(isu_cmd, server.port, tmp_path, "--fast", "--seed", "9")
    assert done.returncode == 0, done.stderr
    offline = simulate(isu, plan()[0], seed=9).columns
    data = read_run(tmp_path / f"{STEMS[0]}.csv").data
    assert all(np.array_equal(data[k].to_numpy(), v) for k, v in offline.items())
    wrong = run_session(isu_cmd, server.port, tmp_path / "other", "--fast", "--seed", "8")
    cli_refusal(wrong.returncode, wrong.stderr, "seed = 9", "8")
    node.send_signal(signal.SIGINT)
    assert node.wait(timeout=10) == 0


def test_a_client_that_stops_reading_is_dropped_without_costing_the_session_a_frame(serve, isu_cmd, isu, tmp_path):
    import socket

    server = serve("--slow-client-timeout-s", "1")
    stuck = socket.socket()
    stuck.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    stuck.connect(("127.0.0.1", server.port))
    for line in (b"< open isu0 >", b"< rawmode >"):
        time.sleep(0.1)
        stuck.sendall(line)  # and never reads again
    big = ("--program", "damping", "--temperature-c", "50", "--current-a", "1", "--frequency-hz", "2", "--cycles", "100")
    done = subprocess.run([*isu_cmd, "rig", "session", *big, "--interface", "socketcand", "--port", str(server.port),
                           "--out", str(tmp_path), "--fast"], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr  # 100,002 frames (4.8 MB): more than any socket buffer holds
    spec = damping_plan(temperatures=[50], currents=[1.0], frequencies=[2.0], cycles=100)[0]
    assert_equals_simulate(isu, tmp_path / f"{spec.stem}.csv", spec)
    assert json.loads((tmp_path / f"{spec.stem}.json").read_text())["can"]["frames_lost"] == 0
    out, err = server.stop()
    stuck.close()
    assert "stopped reading for 1 s: disconnected" in err and "1 slow client(s) dropped" in out
