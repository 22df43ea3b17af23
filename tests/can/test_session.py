"""Sessions on the in-process virtual bus: files equal to the offline twin's, faults, resume."""

import json
import time
from pathlib import Path

import can
import cantools
import numpy as np
import pytest
from refusals import refuses

from isu_bench.rig.campaign import run_campaign
from isu_bench.rig.can.client import RigClient
from isu_bench.rig.can.codec import CSV_COLUMNS, DBC_PATH, setup_crc
from isu_bench.rig.can.errors import ProtocolError, RigFault, RigLost
from isu_bench.rig.can.node import Interlocks, RigNode
from isu_bench.rig.can.session import run_session, set_aside
from isu_bench.rig.can.transport import in_process_rig
from isu_bench.rig.programs.damping import damping_plan
from isu_bench.rig.programs.stiffness import stiffness_plan
from isu_bench.rig.programs.valve import valve_plan
from isu_bench.rig.programs import simulate
from isu_bench.rig.campaign import read_campaign
from isu_bench.rig.runfiles.reader import read_run
from isu_bench.rig.runfiles.sidecar import sidecar_for
from isu_bench.rig.runfiles.writer import RunWriter


def session(isu, plan, out, *, node_kwargs=None, wrap=None, client_kwargs=None, **kwargs):
    fast = kwargs.pop("fast", True)
    with in_process_rig(RigNode(isu, **(node_kwargs or {}))) as bus:
        host_bus = wrap(bus) if wrap else bus
        try:
            client = RigClient(host_bus, **({"rig_timeout_s": 0.5} | (client_kwargs or {})))
            return run_session(client, isu.unit, plan, out, fast=fast, progress=False, **kwargs)
        finally:
            host_bus.shutdown()


def small_damping():
    return damping_plan(temperatures=[50], currents=[0.0, 1.0], cycles=3, frequencies=[2.0])


def assert_same_run(csv_a: Path, csv_b: Path):
    """Same header line (columns in the same order) and the same numbers, sample for sample."""
    header = [p.read_text().splitlines()[0] for p in (csv_a, csv_b)]
    assert header[0] == header[1]
    a, b = read_run(csv_a).data, read_run(csv_b).data
    assert list(a.columns) == list(b.columns)
    for c in a.columns:
        assert np.array_equal(a[c].to_numpy(), b[c].to_numpy()), c


def test_session_csv_equals_the_offline_simulate_csv(isu, tmp_path):
    plan = small_damping()
    result = session(isu, plan, tmp_path / "can", node_kwargs={"seed": 3})
    offline = run_campaign(isu, plan, tmp_path / "offline", seed=3)
    assert len(offline.written) == len(result.runs) == 2
    for spec in plan:
        assert_same_run(tmp_path / "can" / f"{spec.stem}.csv", tmp_path / "offline" / f"{spec.stem}.csv")
        meta = json.loads((tmp_path / "can" / f"{spec.stem}.json").read_text())
        n = len(simulate(isu, spec, seed=3).columns["time_s"])
        assert meta["complete"] and meta["seed"] == 3 and meta["source"] == "can-session" and meta["samples"] == n
        assert meta["can"]["frames_received"] == meta["can"]["frames_expected"] == 2 * n
        assert meta["can"]["frames_lost"] == meta["can"]["frames_duplicated"] == meta["can"]["frames_crc_failed"] == 0
    camp = read_campaign(tmp_path / "can")
    assert [r["stem"] for r in camp["runs"]] == [s.stem for s in plan] and all(r["complete"] for r in camp["runs"])
    assert camp["can_sessions"][0]["frames_lost"] == 0


def test_raw_log_decodes_strictly_to_the_csv(isu, tmp_path):
    spec = small_damping()[1]
    session(isu, [spec], tmp_path)
    db = cantools.database.load_file(DBC_PATH, strict=True)
    rows = {}
    for msg in can.LogReader(str(tmp_path / f"{spec.stem}.blf")):
        if msg.arbitration_id in (0x200, 0x201):
            d = db.decode_message(msg.arbitration_id, msg.data)
            rows.setdefault(msg.arbitration_id, []).append(d)
    data = read_run(tmp_path / f"{spec.stem}.csv").data
    assert len(rows[0x200]) == len(rows[0x201]) == len(data)
    for mid, names in ((0x200, {"MotionA_Stroke": "stroke_mm", "MotionA_Force": "force_kN", "MotionA_Velocity": "velocity_mm_s"}),
                       (0x201, {"MotionB_OilTemperature": "temperature_C", "MotionB_Current": "current_A",
                                "MotionB_PressureMain": "p_main_MPa", "MotionB_PressureSub": "p_sub_MPa"})):
        for name, column in names.items():
            decoded = np.round([r[name] for r in rows[mid]], 3)
            assert np.allclose(decoded, data[column], atol=1e-9), name
        counter = "MotionA_E2E_Counter" if mid == 0x200 else "MotionB_E2E_Counter"
        assert [r[counter] for r in rows[mid]] == [k % 256 for k in range(len(data))]


@pytest.mark.parametrize("log_format", ["blf", "asc"])
def test_log_timestamps_are_the_rigs_sample_time_in_fast_mode(isu, tmp_path, log_format):
    """Frame k of a run at rate r is stamped t0 + k / r, though FAST pacing streams it in a fraction of that."""
    spec = small_damping()[0]
    session(isu, [spec], tmp_path, log_format=log_format, node_kwargs={"rate_hz": 2000})
    frames = list(can.LogReader(str(tmp_path / f"{spec.stem}.{log_format}")))
    motion = [m for m in frames if m.arbitration_id == 0x200]
    n = len(read_run(tmp_path / f"{spec.stem}.csv").data)
    assert len(motion) == n
    t = np.array([m.timestamp for m in motion])
    assert np.allclose(t - t[0], np.arange(n) / 2000, rtol=0, atol=2e-6)  # the formats keep microseconds
    stamps = [m.timestamp for m in frames]
    assert stamps == sorted(stamps)  # status, heartbeats and commands in between never go back
    arrival = json.loads((tmp_path / f"{spec.stem}.json").read_text())["can"]["arrival"]
    assert arrival["stream_wall_s"] < (n - 1) / 2000  # it did arrive faster than real time


@pytest.mark.filterwarnings("ignore:The inplace keyword:DeprecationWarning", "ignore:The inplace keyword")
def test_an_mf4_log_decodes_with_asammdf_to_uniquely_named_columns_equal_to_the_csv(isu, tmp_path):
    """asammdf's extract_bus_logging with the DBC: one column per signal, named once, the run file's numbers."""
    from asammdf import MDF

    spec = small_damping()[1]
    session(isu, [spec], tmp_path, log_format="mf4")
    decoded = MDF(tmp_path / f"{spec.stem}.mf4").extract_bus_logging({"CAN": [(str(DBC_PATH), 0)]})
    columns = list(decoded.to_dataframe().columns)
    assert len(columns) == len(set(columns))
    data = read_run(tmp_path / f"{spec.stem}.csv").data
    names = {"MotionA_Stroke": "stroke_mm", "MotionA_Force": "force_kN", "MotionA_Velocity": "velocity_mm_s",
             "MotionB_OilTemperature": "temperature_C", "MotionB_Current": "current_A",
             "MotionB_PressureMain": "p_main_MPa", "MotionB_PressureSub": "p_sub_MPa"}
    assert set(names) <= set(columns) and "RigStatus_SampleIndex" in columns
    for name, column in names.items():
        signal = decoded.get(name)  # one occurrence: no "Multiple occurrences" error
        assert np.array_equal(np.round(signal.samples.astype(float), 3), data[column].to_numpy()), name
        assert np.allclose(np.diff(signal.timestamps), 1e-3, rtol=0, atol=2e-6)  # sample time in the log


@pytest.mark.parametrize("plan", [
    stiffness_plan(precharges=[5.5], frequencies=[1.952], cycles=2),
    valve_plan(temperatures=[80], openings=[0.5, 4.0], dp_MPa=(3.0, 7.0), hold_s=0.05),
], ids=["stiffness", "valve"])
def test_stiffness_and_valve_sessions(isu, tmp_path, plan):
    session(isu, plan, tmp_path / "can", log_format="asc")
    run_campaign(isu, plan, tmp_path / "offline")
    spec = plan[0]
    assert_same_run(tmp_path / "can" / f"{spec.stem}.csv", tmp_path / "offline" / f"{spec.stem}.csv")
    header = (tmp_path / "can" / f"{spec.stem}.csv").read_text().splitlines()[0]
    assert header.split(",") == list(CSV_COLUMNS[spec.program])
    assert (tmp_path / "can" / f"{spec.stem}.asc").stat().st_size > 0


def test_dropped_corrupted_and_duplicated_frames_are_counted_exactly(isu, tmp_path, faulty_bus, codec):
    spec = small_damping()[0]
    n = len(simulate(isu, spec).columns["time_s"])
    drop, corrupt, duplicate = {5, 6, 101, 700, 701, 702}, {40, 333, 1000}, {0, 77, 1200, 2 * n - 1}
    result = session(isu, [spec], tmp_path,
                     wrap=lambda bus: faulty_bus(bus, codec.by_id, drop=drop, corrupt=corrupt, duplicate=duplicate))
    assert not result.runs[0]["complete"]  # a run with gaps is not complete: the next session redoes it
    meta = json.loads((tmp_path / f"{spec.stem}.json").read_text())
    missing = drop | corrupt  # frame j is part (j % 2) of sample j // 2
    kept = [k for k in range(n) if 2 * k not in missing and 2 * k + 1 not in missing]
    c = meta["can"]
    assert not meta["complete"] and "sample(s) missing" in c["interrupted"]
    assert c["frames_lost"] == len(missing) and c["frames_crc_failed"] == len(corrupt)
    assert c["frames_duplicated"] == len(duplicate) and c["frames_received"] == 2 * n - len(drop) + len(duplicate)
    assert c["samples_written"] == meta["samples"] == len(kept)
    half = [k for k in range(n) if (2 * k in missing) != (2 * k + 1 in missing)]  # one of its two frames lost
    assert c["samples_incomplete"] == len(half)
    data = read_run(tmp_path / f"{spec.stem}.csv").data
    expected = simulate(isu, spec).columns
    for name, values in expected.items():
        assert np.array_equal(data[name].to_numpy(), values[kept]), name


def test_malformed_frames_of_any_id_are_counted_and_dropped_never_fatal(isu, tmp_path, faulty_bus, codec):
    """A RigFault of 2 bytes where the DBC says 8 (as `< send 080 2 01 02 >` puts on the bus), and more of its kind."""
    spec = small_damping()[0]

    def frame(fid, data):
        return can.Message(arbitration_id=fid, data=data, is_extended_id=False)

    inject = {1000: [frame(0x080, b"\x01\x02")], 1001: [frame(0x120, b"\x02\x00\x01")], 1002: [frame(0x200, b"\x00\x01")],
              1003: [frame(0x121, b"\x02")], 1004: [frame(0x122, b"")], 1005: [frame(0x201, bytes(9)[:7])]}
    result = session(isu, [spec], tmp_path, wrap=lambda bus: faulty_bus(bus, codec.by_id, inject=inject))
    run = result.runs[0]
    assert run["complete"] and run["frames_malformed"] == 6 and run["frames_lost"] == 0
    run_campaign(isu, [spec], tmp_path / "offline")
    assert_same_run(tmp_path / f"{spec.stem}.csv", tmp_path / "offline" / f"{spec.stem}.csv")


def test_a_cut_connection_keeps_every_sample_and_the_next_session_resumes(isu, tmp_path, faulty_bus, codec):
    plan = small_damping()
    n = len(simulate(isu, plan[0]).columns["time_s"])
    cut = 2 * n + 1001  # run 2's frame 1001 (sample 500, part B) never arrives
    with refuses(RigLost, f"{plan[1].stem}", "incomplete", "500 sample"):
        session(isu, plan, tmp_path, wrap=lambda bus: faulty_bus(bus, codec.by_id, cut_after=cut))
    first, second = (s.stem for s in plan)

    def path(stem, suffix):
        return tmp_path / f"{stem}{suffix}"

    assert json.loads(path(first, ".json").read_text())["complete"]
    meta = json.loads(path(second, ".json").read_text())
    assert not meta["complete"] and meta["samples"] == 500 and "injected" in meta["can"]["interrupted"]
    expected = simulate(isu, plan[1]).columns
    cut_data = read_run(path(second, ".csv")).data
    for name, values in expected.items():
        assert np.array_equal(cut_data[name].to_numpy(), values[:500]), name
    first_sha = json.loads(path(first, ".json").read_text())["csv_sha256"]
    assert read_campaign(tmp_path)["runs"][1]["complete"] is False

    result = session(isu, plan, tmp_path)  # same folder, a healthy bus
    assert result.kept == [plan[0].stem] and [r["stem"] for r in result.runs] == [plan[1].stem]
    assert result.set_aside == [f"{plan[1].stem}.incomplete-1"]
    assert json.loads(path(first, ".json").read_text())["csv_sha256"] == first_sha
    aside = read_run(tmp_path / f"{plan[1].stem}.incomplete-1.csv")  # still a valid run file, with its 500 samples
    assert aside.meta["csv"] == aside.path.name and not aside.complete and len(aside.data) == 500
    assert (tmp_path / f"{plan[1].stem}.incomplete-1.blf").exists()
    assert aside.meta["can"]["raw_log"] == f"{plan[1].stem}.incomplete-1.blf"  # renamed with it, not the new attempt's
    camp = read_campaign(tmp_path)
    assert [r["stem"] for r in camp["runs"]] == [s.stem for s in plan] and all(r["complete"] for r in camp["runs"])
    assert camp["set_aside"][0]["of"] == plan[1].stem and camp["set_aside"][0]["samples"] == 500
    run_campaign(isu, plan, tmp_path / "offline")
    assert_same_run(path(second, ".csv"), tmp_path / "offline" / f"{second}.csv")


def test_an_mf4_log_of_a_cut_run_is_set_aside_not_overwritten(isu, tmp_path, faulty_bus, codec):
    spec = small_damping()[0]
    with pytest.raises(RigLost):
        session(isu, [spec], tmp_path, log_format="mf4", wrap=lambda bus: faulty_bus(bus, codec.by_id, cut_after=1001))
    first = (tmp_path / f"{spec.stem}.mf4").read_bytes()
    session(isu, [spec], tmp_path, log_format="mf4")
    assert (tmp_path / f"{spec.stem}.incomplete-1.mf4").read_bytes() == first
    assert (tmp_path / f"{spec.stem}.mf4").stat().st_size > len(first)


def test_an_interlock_stops_the_session_and_the_next_one_resets_the_rig(isu, tmp_path):
    plan = small_damping()
    with refuses(RigFault, "OVER_TRAVEL") as err:
        session(isu, plan, tmp_path, node_kwargs={"interlocks": Interlocks(-40.0, 40.0, 30.0)})
    assert err.value.latched
    meta = json.loads((tmp_path / f"{plan[0].stem}.json").read_text())
    stroke = simulate(isu, plan[0]).columns["stroke_mm"]
    first = int(np.flatnonzero(np.abs(stroke) > 40.0)[0])
    assert not meta["complete"] and meta["samples"] == first + 1
    assert meta["can"]["samples_sent"] is None and meta["can"]["frames_expected"] is None  # a trip: cut before DONE
    assert meta["can"]["fault"]["code"] == "OVER_TRAVEL" and meta["can"]["fault"]["value"] == pytest.approx(stroke[first])
    assert not (tmp_path / f"{plan[1].stem}.csv").exists()
    result = session(isu, plan, tmp_path)
    assert len(result.runs) == 2 and all(r["complete"] for r in result.runs)


def test_overwrite_keeps_the_replaced_run(isu, tmp_path):
    plan = small_damping()[:1]
    session(isu, plan, tmp_path)
    again = session(isu, plan, tmp_path)
    assert again.kept == [plan[0].stem] and again.runs == []
    redone = session(isu, plan, tmp_path, overwrite=True)
    assert redone.set_aside == [f"{plan[0].stem}.replaced-1"]
    assert_same_run(tmp_path / f"{plan[0].stem}.csv", tmp_path / f"{plan[0].stem}.replaced-1.csv")


def test_a_killed_sessions_part_file_is_recovered_as_an_incomplete_run(isu, tmp_path):
    spec = small_damping()[0]
    cols = simulate(isu, spec).columns
    sidecar = sidecar_for(spec.conditions(), unit=isu.unit, seed=0, rate_hz=1000, noise=1, source="can-session")
    writer = RunWriter(tmp_path, spec.stem, list(cols), sidecar)
    writer.append({k: v[:300] for k, v in cols.items()})
    writer.flush()
    writer._fh.write(b"0.3,12.")  # killed in the middle of a line; the writer is never closed
    writer._fh.flush()
    campaign = {"runs": []}
    assert set_aside(tmp_path, spec.stem, campaign, sidecar=sidecar) == f"{spec.stem}.incomplete-1"
    run = read_run(tmp_path / f"{spec.stem}.incomplete-1.csv")
    assert not run.complete and run.meta["samples"] == 300 == len(run.data)
    assert np.array_equal(run.data["force_kN"].to_numpy(), cols["force_kN"][:300])
    assert not (tmp_path / f"{spec.stem}.csv.part").exists()


def test_the_rig_must_run_the_sessions_unit_and_settings(isu, tmp_path):
    import dataclasses

    other = dataclasses.replace(isu.unit, sha256="0" * 64)
    with in_process_rig(RigNode(isu, seed=5)) as bus:
        client = RigClient(bus)
        with refuses(ProtocolError, "--unit"):
            run_session(client, other, small_damping(), tmp_path, progress=False)
        with refuses(ProtocolError, "seed = 5", "0"):
            run_session(client, isu.unit, small_damping(), tmp_path, expect={"seed": 0}, progress=False)
    assert not any(tmp_path.iterdir())


def test_a_second_host_does_not_take_over_a_run_in_progress(isu, tmp_path, wait):
    import threading

    node = RigNode(isu, conditioning_s=0.0)
    spec = damping_plan(temperatures=[50], currents=[1.0], frequencies=[1.0], cycles=3)[0]
    with in_process_rig(node) as bus, can.Bus(interface="virtual", channel=bus.channel_id) as other:
        first = RigClient(bus)
        first.connect()
        first.start(spec, fast=False)
        stop = threading.Event()

        def beat():  # the first host is alive: its receive loop runs
            while not stop.is_set():
                first.recv(0.05)

        beating = threading.Thread(target=beat)
        beating.start()
        try:
            wait(lambda: node.state == node.codec.states["RUNNING"], 2.0, "the first host's run")
            with refuses(ProtocolError, "run 1", "another host"):
                run_session(RigClient(other), isu.unit, [spec], tmp_path / "second", progress=False)
            assert node.state == node.codec.states["RUNNING"] and node.run_counter == 1
        finally:
            stop.set()
            beating.join()
            first.close()  # the first host goes away: its heartbeat stops
        wait(lambda: node.state == node.codec.states["FAULT"], 2.0, "the watchdog, once the first host is silent")
        assert run_session(RigClient(other), isu.unit, [spec], tmp_path / "third", fast=True, progress=False).runs[0]["complete"]


def test_the_in_process_rig_holds_its_stream_for_a_host_that_falls_behind(isu, codec, wait):
    from isu_bench.rig.can.runner import NodeRunner

    backlog = {"frames": 10**6}
    spec = small_damping()[0]
    frames = codec.encode_setup(spec)
    with can.Bus(interface="virtual", channel="backlog-test") as rig_bus, \
            can.Bus(interface="virtual", channel="backlog-test") as host_bus:
        node = RigNode(isu, conditioning_s=0.0)
        with NodeRunner(node, rig_bus, backlog=lambda: backlog["frames"]):
            client = RigClient(host_bus)

            def start():
                for fid, data in frames:
                    client.send(fid, data)
                client.command("START", fast=True, crc=setup_crc(d for _, d in frames))

            start()
            wait(lambda: node.state == codec.states["RUNNING"], 2.0, "the rig to take the START")
            deadline = time.monotonic() + 0.7
            while time.monotonic() < deadline:  # the host beats, but is "behind"
                client.recv(0.01)
            assert node.state == codec.states["RUNNING"] and node.samples_sent == 0
            backlog["frames"] = 0
            wait(lambda: node.state == codec.states["DONE"], 5.0, "the run, once the host caught up")
            backlog["frames"] = 10**6
            client.close()  # this time the host goes silent (its heartbeat stops) ...
            start()  # ... and the stream is held again: the watchdog still stops excitation
            wait(lambda: node.state == codec.states["FAULT"], 3.0, "the watchdog during a hold")
            assert node.fault[0] == "HOST_HEARTBEAT_LOST"


def test_a_bus_without_a_rig_is_one_clear_error(isu, tmp_path):
    with can.Bus(interface="virtual", channel="no-rig-here") as bus:
        with refuses(RigLost, "no-rig-here", "`isu rig node`"):
            run_session(RigClient(bus, rig_timeout_s=0.3), isu.unit, small_damping(), tmp_path, progress=False)
    assert not tmp_path.exists() or not any(tmp_path.iterdir())


def test_a_plan_the_protocol_cannot_command_is_refused_before_anything_is_written(isu, tmp_path):
    plan = damping_plan(temperatures=[50], currents=[0.0], frequencies=[0.9555], cycles=3)
    with refuses(ProtocolError, "frequency_Hz = 0.9555 Hz", "CAN"):
        session(isu, plan, tmp_path)
    assert not tmp_path.exists() or not any(tmp_path.iterdir())


def test_keyboard_interrupt_closes_the_run_incomplete_and_stops_the_rig(isu, tmp_path, faulty_bus, codec, wait):
    class Interrupting(faulty_bus):
        def _recv_internal(self, timeout):
            if self.samples_seen == 300:
                self.samples_seen += 1
                raise KeyboardInterrupt
            return super()._recv_internal(timeout)

    spec = small_damping()[0]
    node = RigNode(isu, conditioning_s=0.0)
    with in_process_rig(node) as bus, Interrupting(bus, codec.by_id) as host_bus:
        with pytest.raises(KeyboardInterrupt):
            run_session(RigClient(host_bus), isu.unit, [spec], tmp_path, fast=False, progress=False)
        meta = json.loads((tmp_path / f"{spec.stem}.json").read_text())
        assert not meta["complete"] and meta["can"]["interrupted"] == "interrupted by the user"
        assert meta["samples"] == 150
        assert meta["can"]["samples_sent"] is None and meta["can"]["frames_expected"] is None  # cut before DONE
        wait(lambda: node.state == node.codec.states["IDLE"], 2.0, "the rig to stop on STOP")


def test_a_gap_longer_than_the_counter_tells_is_counted_exactly(isu, tmp_path, faulty_bus, codec):
    """250 samples lost in a row, more than a counter alone could tell apart: RigStatus places every frame."""
    spec = small_damping()[0]
    lost = set(range(600, 1100))  # samples 300 to 549, both frames
    session(isu, [spec], tmp_path, wrap=lambda bus: faulty_bus(bus, codec.by_id, drop=lost))
    c = json.loads((tmp_path / f"{spec.stem}.json").read_text())["can"]
    assert c["frames_lost"] == 500 and c["frames_duplicated"] == 0 and c["samples_incomplete"] == 0
    expected = simulate(isu, spec).columns
    kept = np.r_[0:300, 550:len(expected["time_s"])]
    data = read_run(tmp_path / f"{spec.stem}.csv").data
    for name, values in expected.items():
        assert np.array_equal(data[name].to_numpy(), values[kept]), name
