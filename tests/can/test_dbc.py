"""The DBC: loads strictly, one naming convention, documented, tool-clean, scaled as isu_bench.rig.sensors.CHANNELS."""

import math
import re

import cantools
import numpy as np
import pytest

from isu_bench.rig.can.codec import CSV_COLUMNS, DBC_PATH, PROTOCOL_VERSION, SETUP_A, SETUP_B, SETUP_FIELDS, Codec
from isu_bench.rig.runspec import RunSpec
from isu_bench.rig.sensors import CHANNELS

# The unit each column's or condition's name spells, written out here independently of the DBC.
UNITS = {"stroke_mm": "mm", "force_kN": "kN", "velocity_mm_s": "mm/s", "temperature_C": "C", "current_A": "A",
         "p_main_MPa": "MPa", "p_sub_MPa": "MPa", "opening_mm": "mm", "dp_MPa": "MPa", "flow_l_min": "l/min",
         "amplitude_mm": "mm", "frequency_Hz": "Hz", "precharge_main_MPa": "MPa", "precharge_sub_MPa": "MPa",
         "hold_s": "s", "openings_mm": "mm"}
UNIT_SUFFIX = re.compile(r"_(mm|kN|mm_s|C|A|MPa|l_min|Hz|s|ms)$")


def database():
    return cantools.database.load_file(DBC_PATH, strict=True)


def test_loads_in_strict_mode():
    db = database()
    assert {m.name for m in db.messages} >= {"RigFault", "HostCommand", "HostSetupA", "HostSetupB", "HostHeartbeat",
                                             "RigStatus", "MotionA", "MotionB", "ValveA", "ValveB"}
    assert all(not m.is_extended_frame and not m.is_fd and m.length <= 8 for m in db.messages)


def test_every_signal_name_is_unique_message_prefixed_and_without_a_unit():
    db = database()
    names = [s.name for m in db.messages for s in m.signals]
    assert len(names) == len(set(names))
    for message in db.messages:
        for signal in message.signals:
            assert signal.name.startswith(message.name + "_"), signal.name
            assert not UNIT_SUFFIX.search(signal.name), signal.name  # units live in the unit field only


def test_every_message_and_signal_is_commented_and_every_message_has_send_type_and_cycle_time():
    db = database()
    assert db.dbc.attributes["BusType"].value == "CAN" and db.dbc.attributes["DBName"].value == "isu_bench"
    for message in db.messages:
        assert message.comment, message.name
        assert {"GenMsgSendType", "GenMsgCycleTime"} <= set(message.dbc.attributes), message.name
        for signal in message.signals:
            assert signal.comment, signal.name
    cyclic = {m.name: m.cycle_time for m in db.messages if m.send_type == "Cyclic"}
    assert cyclic == {"HostHeartbeat": 100, "MotionA": 1, "MotionB": 1, "ValveA": 1, "ValveB": 1}
    assert db.get_message_by_name("RigStatus").send_type == "CyclicAndSpontaneous"


def test_the_e2e_data_ids_are_explained_where_they_are_used():
    db = database()
    assert "E2EDataId" in db.dbc.attribute_definitions and "E2EDataId" in _database_comment()
    for name in ("MotionA", "MotionB", "ValveA", "ValveB"):
        message = db.get_message_by_name(name)
        data_id = message.dbc.attributes["E2EDataId"].value
        crc = message.get_signal_by_name(f"{name}_E2E_Crc")
        assert f"0x{data_id:04X}" in crc.comment and f"{data_id & 0xFF:02x} {data_id >> 8:02x}" in crc.comment


def _database_comment() -> str:
    text = DBC_PATH.read_text()
    return re.search(r'^CM_ "(.*?)";', text, re.M | re.S).group(1)


def test_protocol_version_is_bumped_with_the_names():
    assert PROTOCOL_VERSION == 2
    assert "protocol version 2" in _database_comment()
    assert 'VERSION "isu-bench 2"' in DBC_PATH.read_text()


def test_sample_signal_scaling_and_units_equal_the_run_file_columns():
    codec = Codec()
    for program, frames in codec.sample_frames.items():
        carried = []
        for frame in frames:
            for column, name in zip(frame.signals, frame.signal_names):
                signal = frame.message.get_signal_by_name(name)
                channel = CHANNELS[column]
                assert signal.scale == 10.0 ** -channel.decimals, (frame.message.name, name)
                # the offset must be a whole number of steps, or decoded values would not be decimals
                assert round(signal.offset / signal.scale) * signal.scale == pytest.approx(signal.offset, abs=1e-12)
                assert signal.unit == UNITS[column]
                carried.append(column)
        assert sorted(carried) == sorted(c for c in CSV_COLUMNS[program] if c != "time_s")


def test_setup_signals_carry_runspec_fields_in_their_units():
    db = database()
    setup = [s for m in ("HostSetupA", "HostSetupB") for s in db.get_message_by_name(m).signals]
    assert set(SETUP_FIELDS.values()) == set(SETUP_A) | set(SETUP_B) <= set(RunSpec.__dataclass_fields__)
    for signal in setup:
        short = signal.name.split("_", 1)[1]
        if short in SETUP_FIELDS:
            assert (signal.unit or "") == UNITS.get(SETUP_FIELDS[short], ""), signal.name
    for name, field in (("HostValveOpening_Opening", "openings_mm"), ("HostValveDp_Dp", "dp_MPa")):
        message = db.get_message_by_name(name.split("_")[0])
        assert message.get_signal_by_name(name).unit == UNITS[field]


def test_e2e_layout_and_unique_data_ids():
    codec = Codec()
    ids = []
    for frames in codec.sample_frames.values():
        for frame in frames:
            crc = frame.message.get_signal_by_name(f"{frame.message.name}_E2E_Crc")
            counter = frame.message.get_signal_by_name(f"{frame.message.name}_E2E_Counter")
            assert (crc.start, crc.length, counter.start, counter.length) == (0, 8, 8, 8)
            ids.append(frame.data_id)
    assert len(set(ids)) == 4


@pytest.mark.parametrize("program", ["damping", "valve"])
def test_every_raw_value_round_trips_to_its_decimal(program):
    """Over each sample signal's whole raw range: decimal -> frame -> decimal is the identity."""
    codec = Codec()
    frames = codec.sample_frames[program]
    ranges = {}
    for frame in frames:
        for column, name in zip(frame.signals, frame.signal_names):
            s = frame.message.get_signal_by_name(name)
            lo, hi = (-(2 ** (s.length - 1)), 2 ** (s.length - 1) - 1) if s.is_signed else (0, 2 ** s.length - 1)
            ranges[column] = np.round(np.arange(lo, hi + 1) * s.scale + s.offset, CHANNELS[column].decimals)
    n = max(len(v) for v in ranges.values())
    columns = {name: np.resize(v, n) for name, v in ranges.items()}  # cycles the shorter ranges
    blocks = codec.encode_samples(program, columns, start=0)
    for frame, block in zip(frames, blocks):
        counters, values = codec.decode_samples(frame, block)
        assert counters == [k % 256 for k in range(n)]
        for name in frame.signals:
            assert np.array_equal(values[name], columns[name]), name


@pytest.mark.parametrize("program", ["damping", "valve"])
def test_the_block_codec_packs_and_reads_every_frame_as_cantools_does(program):
    """The codec packs sample blocks with numpy from the DBC's layout: byte for byte what cantools encodes, and
    what cantools decodes, over random values across each signal's whole range (and its rounding halves)."""
    from isu_bench.rig.can import e2e

    codec = Codec()
    rng = np.random.default_rng(7)
    n = 3000
    columns = {}
    for frame in codec.sample_frames[program]:
        assert frame.fields is not None  # every sample signal is an Intel integer: the numpy path is taken
        for column, name in zip(frame.signals, frame.signal_names):
            s = frame.message.get_signal_by_name(name)
            x = rng.uniform(s.minimum, s.maximum, n)
            x[::7] = np.round(x[::7] / s.scale - 0.5) * s.scale + s.scale / 2  # exact halves of a step
            columns[column] = np.clip(x, s.minimum, s.maximum)
    blocks = codec.encode_samples(program, columns, start=250)
    for frame, block in zip(codec.sample_frames[program], blocks):
        m = frame.message
        want = np.array([list(m.encode({f"{m.name}_E2E_Crc": 0, f"{m.name}_E2E_Counter": (250 + k) % 256,
                                        **{name: columns[c][k] for c, name in zip(frame.signals, frame.signal_names)}},
                                       strict=False, padding=False)) for k in range(n)], dtype=np.uint8)
        e2e.protect(want, frame.data_id)
        assert np.array_equal(block, want), m.name
        counters, values = codec.decode_samples(frame, block)
        decoded = [m.decode(bytes(row), decode_choices=False) for row in want]
        assert counters == [int(d[f"{m.name}_E2E_Counter"]) for d in decoded]
        for c, name in zip(frame.signals, frame.signal_names):
            assert np.array_equal(values[c], np.round([d[name] for d in decoded], CHANNELS[c].decimals)), name


def test_a_fault_value_round_trips_and_none_is_nan(codec):
    for value, back in ((507.3, 507.3), (-163.84, -163.84), (float("nan"), None), (1e12, 2147483.647)):
        data = codec.encode(codec.fault, Code=17, Latched=1, RigState=4, RunCounter=3, Value=value)
        got = codec.decode(codec.fault, data)["Value"]
        assert math.isnan(got) if back is None else got == pytest.approx(back, abs=1e-9)


def test_one_sample_at_1_kHz_fits_a_500_kbit_bus():
    """Worst-case bit stuffing, classic CAN, 11-bit ID: 47 + 8 n + floor((34 + 8 n - 1) / 4) bits."""
    codec = Codec()
    bitrate = database().dbc.attributes["Baudrate"].value
    for frames in codec.sample_frames.values():
        bits = sum(47 + 8 * f.length + math.floor((34 + 8 * f.length - 1) / 4) for f in frames)
        load = bits * 1000 / bitrate
        assert load <= 0.55  # practical ceilings are 50-70 %; two 8-byte frames are 54 %


# --- the ecosystem's tools ------------------------------------------------------------------------
def encoding(signal) -> tuple:
    """What a tool must keep of a signal: where it sits, how it is coded, what it means."""
    return (signal.start, signal.length, signal.byte_order, signal.is_signed, signal.is_float, float(signal.scale),
            float(signal.offset), float(signal.minimum), float(signal.maximum), signal.unit or "")


def assert_same_signals(db, other, tool):
    for message in db.messages:
        back = other.get_message_by_frame_id(message.frame_id)
        assert back.name.removeprefix("FRAME_") == message.name and back.length == message.length, tool  # ARXML: FRAME_x
        assert {s.name for s in back.signals} == {s.name for s in message.signals}, (tool, message.name)
        for signal in message.signals:
            assert encoding(back.get_signal_by_name(signal.name)) == encoding(signal), (tool, signal.name)


@pytest.mark.parametrize("fmt", ["arxml", "kcd"])
def test_canmatrix_round_trip_keeps_every_signal(tmp_path, fmt):
    """DBC -> ARXML (or KCD) -> DBC with canmatrix, reloaded strictly by cantools: every signal as it was.

    canmatrix's ARXML writer has no timing section, so cycle times are compared on the KCD trip only."""
    from canmatrix import formats

    matrix = formats.loadp_flat(str(DBC_PATH))
    formats.dumpp({"": matrix}, str(tmp_path / f"bench.{fmt}"))
    formats.dumpp({"": formats.loadp_flat(str(tmp_path / f"bench.{fmt}"))}, str(tmp_path / "back.dbc"))
    db, back = database(), cantools.database.load_file(tmp_path / "back.dbc", strict=True)
    assert_same_signals(db, back, fmt)
    if fmt == "kcd":
        assert [m.cycle_time or 0 for m in back.messages] == [m.cycle_time or 0 for m in db.messages]


def test_cantools_sym_output_loads_back_with_every_signal(tmp_path):
    db = database()
    (tmp_path / "bench.sym").write_text(db.as_sym_string())
    assert_same_signals(db, cantools.database.load_file(tmp_path / "bench.sym", strict=True), "sym")


# --- PROTOCOL.md's worked examples are what the code sends ----------------------------------------
def bitwise_crc8_sae_j1850(data: bytes) -> int:
    """CRC-8 SAE J1850 bit by bit, independent of isu_bench.rig.can.e2e's table."""
    crc = 0xFF
    for byte in data:
        crc ^= byte
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1D) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
    return crc ^ 0xFF


def test_protocol_md_worked_example_is_what_the_client_sends(codec):
    from isu_bench.rig.programs.damping import damping_plan

    text = (DBC_PATH.parent / "PROTOCOL.md").read_text()
    shown = {int(m.group(1), 16): bytes.fromhex(m.group(2)) for m in re.finditer(
        r"^    (0x10[0-2])  ((?:[0-9A-F]{2} )+)", text, re.M)}
    spec = damping_plan(temperatures=[50], currents=[1.0], frequencies=[2.0], cycles=3)[0]
    assert (spec.amplitude_mm, spec.precharge_main_MPa, spec.precharge_sub_MPa) == (80.0, 7.1, 11.0)
    frames = dict(codec.encode_setup(spec))
    assert shown[0x101] == frames[0x101] and shown[0x102] == frames[0x102]
    crc = bitwise_crc8_sae_j1850(frames[0x101] + frames[0x102])
    assert crc == 0x6E and bitwise_crc8_sae_j1850(b"123456789") == 0x4B
    assert shown[0x100] == codec.encode(codec.command, Action="START", Pacing="FAST", SetupCrc=crc)
    value = 1 | 3 << 4 | 900 << 12 | 1000 << 24 | 800 << 36 | 2000 << 48  # the packing the text spells out
    assert value.to_bytes(8, "little") == frames[0x101]


def test_protocol_md_e2e_example_checks():
    text = (DBC_PATH.parent / "PROTOCOL.md").read_text()
    frame = bytes.fromhex(re.search(r"velocity -672.6 mm/s\): `([0-9A-F ]+)`", text).group(1))
    data_id = 0x1200
    assert frame[0] == bitwise_crc8_sae_j1850(bytes([data_id & 0xFF, data_id >> 8]) + frame[1:]) == 0x0C
    assert frame[1] == 300 % 256
    decoded = database().get_message_by_name("MotionA").decode(frame)
    assert (round(decoded["MotionA_Stroke"], 2), round(decoded["MotionA_Force"], 2),
            round(decoded["MotionA_Velocity"], 1)) == (-30.83, -7.3, -672.6)
