"""The rig node's state machine, driven frame by frame with a hand-held clock."""

import dataclasses
import math

import can
import numpy as np
import pytest

from isu_bench.rig.can.codec import CSV_COLUMNS, setup_crc
from isu_bench.rig.can.node import Interlocks, RigNode
from isu_bench.rig.programs.damping import damping_plan
from isu_bench.rig.programs.valve import valve_plan
from isu_bench.rig.runspec import RunSpec
from isu_bench.rig.programs import simulate


def msg(fid, data):
    return can.Message(arbitration_id=fid, data=data, is_extended_id=False)


class Bench:
    """A node and the host's side of its frames, with time advanced by hand."""

    def __init__(self, isu, codec, **kwargs):
        self.codec, self.now = codec, 0.0
        self.node = RigNode(isu, codec=codec, **kwargs)
        self.out: list[can.Message] = []

    def send(self, fid, data):
        self.node.handle(msg(fid, data), self.now)

    def command(self, action, *, fast=True, crc=0):
        c = self.codec
        self.send(c.command.frame_id, c.encode(c.command, Action=action, Pacing="FAST" if fast else "REALTIME", SetupCrc=crc))

    def start(self, spec, *, fast=True):
        frames = self.codec.encode_setup(spec)
        for fid, data in frames:
            self.send(fid, data)
        self.command("START", fast=fast, crc=setup_crc(d for _, d in frames))

    def step(self, dt=0.01, *, heartbeat=True):
        self.now += dt
        if heartbeat:
            self.send(self.codec.heartbeat.frame_id, b"\x01")
        self.out += self.node.poll(self.now)

    def run(self, seconds, **kw):
        for _ in range(int(round(seconds / 0.01))):
            self.step(**kw)

    def decoded(self, name):
        m = self.codec.db.get_message_by_name(name)
        return [self.codec.decode(m, x.data) for x in self.out if x.arbitration_id == m.frame_id]

    def faults(self):
        names = {v: k for k, v in self.codec.faults.items()}
        return [(names[f["Code"]], f["Value"], f["Latched"]) for f in self.decoded("RigFault")]

    def samples(self, program):
        """Decoded sample columns, by sample index, of every sample frame sent."""
        cols = {}
        for frame in self.codec.sample_frames[program]:
            rows = [x for x in self.out if x.arbitration_id == frame.frame_id]
            block = np.frombuffer(b"".join(bytes(r.data) for r in rows), dtype=np.uint8).reshape(len(rows), frame.length)
            counters, values = self.codec.decode_samples(frame, block)
            cols.update(values)
            cols["counter"] = counters
        return cols


@pytest.fixture
def bench(isu, codec):
    return lambda **kw: Bench(isu, codec, **kw)


def short_damping(**changes):
    return dataclasses.replace(damping_plan(temperatures=[50], currents=[1.0], cycles=2, frequencies=[5.0])[0], **changes)


def test_a_run_streams_exactly_the_twins_samples(bench, isu):
    b = bench(seed=7)
    spec = short_damping()
    b.start(spec)
    b.run(0.2)
    states = [s["RigState"] for s in b.decoded("RigStatus")]
    c = b.codec.states
    assert states[0] == c["CONDITIONING"] and c["RUNNING"] in states and states[-1] == c["DONE"]
    assert b.decoded("RigStatus")[-1]["SampleIndex"] == 401 == b.node.samples_sent
    expected = simulate(isu, spec, seed=7).columns
    got = b.samples("damping")
    for name in CSV_COLUMNS["damping"][1:]:
        assert np.array_equal(got[name], expected[name]), name
    assert got["counter"] == [k % 256 for k in range(401)]
    assert b.faults() == []


def test_real_time_pacing_sends_what_is_due(bench):
    b = bench(conditioning_s=0.0)
    b.start(short_damping(), fast=False)
    b.step(0.0)  # CONDITIONING -> RUNNING at t = 0
    t_running = b.now
    for _ in range(13):
        b.step(0.0137)
        # sample k is due k / rate after RUNNING began: floor(elapsed * 1000) + 1 of them
        assert b.node.samples_sent == min(401, math.floor((b.now - t_running) * 1000 + 1e-9) + 1)


@pytest.mark.parametrize("change, code, value", [
    ({"amplitude_mm": 120.0}, "AMPLITUDE_OUT_OF_RANGE", 120.0),
    ({"current_A": 1.6}, "CURRENT_OUT_OF_RANGE", 1.6),
    ({"temperature_C": 160.0}, "TEMPERATURE_OUT_OF_RANGE", 160.0),
    ({"temperature_C": 10.0}, "TEMPERATURE_OUT_OF_RANGE", 10.0),
    ({"precharge_main_MPa": 12.0}, "PRECHARGE_MAIN_OUT_OF_RANGE", 12.0),
    ({"precharge_sub_MPa": 16.0}, "PRECHARGE_SUB_OUT_OF_RANGE", 16.0),
    ({"frequency_Hz": 12.0}, "FREQUENCY_OUT_OF_RANGE", 12.0),
    ({"cycles": 1}, "CYCLES_OUT_OF_RANGE", 1.0),
])
def test_out_of_range_commands_are_refused_naming_the_cause(bench, change, code, value):
    b = bench()
    b.start(short_damping(**change))
    b.run(0.05)
    assert b.faults()[0][0] == code
    assert b.faults()[0][1] == pytest.approx(value, rel=1e-6) and b.faults()[0][2] == 0  # not latched
    assert b.node.state == b.codec.states["IDLE"] and b.node.samples_sent == 0
    assert not any(x.arbitration_id in b.codec.by_id for x in b.out)
    b.start(short_damping())  # the rig takes the next, valid, command
    b.run(0.2)
    assert b.node.state == b.codec.states["DONE"]


def test_valve_refusals(bench):
    b = bench()
    spec = valve_plan(temperatures=[50], openings=[1.0, 4.5], dp_MPa=(2.0,), hold_s=0.01)[0]
    b.start(spec)
    b.start(dataclasses.replace(spec, openings_mm=(1.0,), dp_MPa=(31.0,)))
    b.start(dataclasses.replace(spec, openings_mm=(), dp_MPa=(2.0,)))
    b.run(0.02)
    assert [f[0] for f in b.faults()] == ["VALVE_OPENING_OUT_OF_RANGE", "VALVE_DP_OUT_OF_RANGE", "VALVE_LEVELS_MISSING"]


def test_setup_mismatch_malformed_and_unknown_frames(bench):
    b = bench()
    c = b.codec
    frames = c.encode_setup(short_damping())
    for fid, data in frames:
        b.send(fid, data)
    b.command("START", crc=(setup_crc(d for _, d in frames) + 1) % 256)  # a setup frame was lost on the way
    b.send(c.command.frame_id, b"\x01")  # one byte short
    b.send(c.setup_a.frame_id, bytes(9)[:8][:5])
    b.send(0x7FF, b"\x00")  # other traffic
    b.node.handle(can.Message(arbitration_id=0x100, data=b"\x01\x00", is_extended_id=True), b.now)
    b.send(c.command.frame_id, c.encode(c.command, Action=9, Pacing=0, SetupCrc=0))  # no such action
    b.run(0.02)
    assert b.faults() == [("SETUP_INCOMPLETE", pytest.approx(float((setup_crc(d for _, d in frames) + 1) % 256)), 0),
                          ("MALFORMED_FRAME", 256.0, 0), ("MALFORMED_FRAME", 257.0, 0), ("MALFORMED_FRAME", 256.0, 0)]
    assert b.node.stats["ignored"] == 2 and b.node.state == c.states["IDLE"]


def test_start_while_running_is_refused_and_the_run_goes_on(bench):
    b = bench(conditioning_s=0.0)
    b.start(short_damping(), fast=False)
    b.run(0.1)
    b.start(short_damping(current_A=0.5), fast=False)
    b.run(0.1)
    assert b.faults() == [("COMMAND_NOT_ALLOWED", float(b.codec.states["RUNNING"]), 0)]
    b.run(0.3)
    assert b.node.state == b.codec.states["DONE"] and b.node.samples_sent == 401
    assert b.decoded("RigStatus")[-1]["RunCounter"] == 1


def test_heartbeat_watchdog_stops_excitation(bench):
    b = bench(conditioning_s=0.0)
    b.start(short_damping(cycles=10), fast=False)  # 2 s long
    b.run(0.1)
    sent = b.node.samples_sent
    assert 0 < sent < 2001
    b.run(0.49, heartbeat=False)  # 490 ms of silence: not yet
    assert b.node.state == b.codec.states["RUNNING"]
    b.run(0.02, heartbeat=False)  # 510 ms
    assert b.node.state == b.codec.states["FAULT"]
    assert b.faults()[0][0] == "HOST_HEARTBEAT_LOST" and 500 <= b.faults()[0][1] <= 510 and b.faults()[0][2] == 1
    stopped_at = b.node.samples_sent
    b.run(0.5)
    assert b.node.samples_sent == stopped_at  # excitation stayed off
    b.start(short_damping())  # refused until RESET
    b.run(0.02)
    assert ("COMMAND_NOT_ALLOWED", float(b.codec.states["FAULT"]), 0) in b.faults()
    b.command("RESET")
    b.run(0.02)
    assert b.node.state == b.codec.states["IDLE"] and b.node.fault is None


def test_the_watchdog_counts_from_the_first_poll_after_start(bench):
    b = bench(conditioning_s=0.0)
    b.start(short_damping(cycles=10), fast=False)
    b.step(0.6, heartbeat=False)  # the driver polls 0.6 s after START (simulate() of a long run takes time)
    assert b.node.state == b.codec.states["RUNNING"]
    b.run(0.49, heartbeat=False)
    assert b.node.state == b.codec.states["RUNNING"]
    b.run(0.02, heartbeat=False)
    assert b.node.state == b.codec.states["FAULT"] and b.faults()[0][0] == "HOST_HEARTBEAT_LOST"


def test_over_travel_interlock_stops_at_the_first_offending_sample(bench, isu):
    b = bench(interlocks=Interlocks(-50.0, 50.0, 30.0))
    spec = short_damping()
    b.start(spec)
    b.run(0.1)
    stroke = simulate(isu, spec).columns["stroke_mm"]
    first = int(np.flatnonzero(np.abs(stroke) > 50.0)[0])
    assert b.node.samples_sent == first + 1  # the offending sample is measured and sent, then excitation stops
    assert b.faults()[0] == ("OVER_TRAVEL", pytest.approx(stroke[first]), 1)
    assert b.node.state == b.codec.states["FAULT"]
    assert np.array_equal(b.samples("damping")["stroke_mm"], stroke[:first + 1])


def test_over_pressure_interlock(bench, isu):
    spec = short_damping()
    cols = simulate(isu, spec).columns
    p_main, p_sub = cols["p_main_MPa"], cols["p_sub_MPa"]
    limit = float(np.quantile(np.maximum(p_main, p_sub), 0.9))
    b = bench(interlocks=Interlocks(-101.0, 101.0, limit))
    b.start(spec)
    b.run(0.1)
    first = int(np.flatnonzero((p_main > limit) | (p_sub > limit))[0])
    value = p_main[first] if p_main[first] > limit else p_sub[first]
    assert b.faults()[0] == ("OVER_PRESSURE", pytest.approx(value), 1) and b.node.samples_sent == first + 1


def test_a_value_beyond_the_sensor_range_stops_the_run_before_it(bench, isu):
    spec = RunSpec("damping", temperature_C=30.0, current_A=1.5, amplitude_mm=100.0, frequency_Hz=10.0, cycles=3)
    force = simulate(isu, spec).columns["force_kN"]
    first = int(np.flatnonzero(np.abs(force) > 327.67)[0])  # MotionA.force_kN is a 16-bit signal of 0.01 kN
    b = bench()
    b.start(spec)
    b.run(0.1)
    assert b.faults()[0] == ("FORCE_SENSOR_RANGE", pytest.approx(force[first], rel=1e-6), 1)
    assert b.node.samples_sent == first  # a value the DBC cannot carry is never sent


def test_an_interlock_and_a_sensor_range_on_one_sample(bench, isu, monkeypatch):
    """Stroke k mm at sample k: sample 164 is past both the trip (163.9) and MotionA's range (163.83)."""
    import isu_bench.rig.can.node as node_module

    spec = short_damping()
    real = simulate(isu, spec)
    columns = dict(real.columns, stroke_mm=np.arange(len(real.columns["time_s"]), dtype=float))
    monkeypatch.setattr(node_module, "simulate", lambda *a, **k: dataclasses.replace(real, columns=columns))
    b = bench(interlocks=Interlocks(-163.9, 163.9, 30.0))
    b.start(spec)
    b.run(0.1)
    assert b.faults()[0] == ("OVER_TRAVEL", 164.0, 1)  # the interlock is what tripped ...
    assert b.node.samples_sent == 164  # ... but a stroke the DBC cannot carry is never sent
    assert np.array_equal(b.samples("damping")["stroke_mm"], np.arange(164.0))


def test_info_reports_the_configuration(bench, isu):
    b = bench(seed=12345, noise=0.25, rate_hz=2000, thermal_model="ideal")
    b.command("INFO")
    b.step()
    info, unit = b.decoded("RigInfo")[0], b.decoded("RigUnit")[0]
    assert (info["Seed"], info["SampleRate"], info["ThermalModel"]) == (12345, 2000, b.codec.thermal_models["ideal"])
    assert unit["Noise"] == 0.25 and f"{unit['UnitSha']:012x}" == isu.unit.sha256[:12]


def test_rig_settings_the_protocol_cannot_carry_are_refused(isu, codec):
    from isu_bench.rig.errors import ProgramError

    for kwargs in ({"rate_hz": 999.5}, {"noise": 0.0005}, {"seed": 2**32}, {"thermal_model": "hot"}):
        with pytest.raises(ProgramError):
            RigNode(isu, codec=codec, **kwargs)
