"""The DBC: loads strictly, scales every sample signal as rig.sensors.CHANNELS, fits the bus."""

import math

import cantools
import numpy as np
import pytest

from rig.can.codec import CSV_COLUMNS, DBC_PATH, SETUP_A, SETUP_B, Codec
from rig.runspec import RunSpec
from rig.sensors import CHANNELS

# The unit each column's name spells, written out here independently of the DBC.
UNITS = {"stroke_mm": "mm", "force_kN": "kN", "velocity_mm_s": "mm/s", "temperature_C": "C", "current_A": "A",
         "p_main_MPa": "MPa", "p_sub_MPa": "MPa", "opening_mm": "mm", "dp_MPa": "MPa", "flow_l_min": "l/min"}


def test_loads_in_strict_mode():
    db = cantools.database.load_file(DBC_PATH, strict=True)
    assert {m.name for m in db.messages} >= {"RigFault", "HostCommand", "HostSetupA", "HostSetupB", "HostHeartbeat",
                                             "RigStatus", "MotionA", "MotionB", "ValveA", "ValveB"}
    assert all(not m.is_extended_frame and not m.is_fd and m.length <= 8 for m in db.messages)


def test_sample_signal_scaling_equals_channels():
    codec = Codec()
    for program, frames in codec.sample_frames.items():
        carried = []
        for frame in frames:
            for name in frame.signals:
                signal = frame.message.get_signal_by_name(name)
                channel = CHANNELS[name]
                assert signal.scale == 10.0 ** -channel.decimals, (frame.message.name, name)
                # the offset must be a whole number of steps, or decoded values would not be decimals
                assert round(signal.offset / signal.scale) * signal.scale == pytest.approx(signal.offset, abs=1e-12)
                assert signal.unit == UNITS[name]
                carried.append(name)
        assert sorted(carried) == sorted(c for c in CSV_COLUMNS[program] if c != "time_s")


def test_e2e_layout_and_unique_data_ids():
    codec = Codec()
    ids = []
    for frames in codec.sample_frames.values():
        for frame in frames:
            crc = frame.message.get_signal_by_name("E2E_Crc")
            counter = frame.message.get_signal_by_name("E2E_Counter")
            assert (crc.start, crc.length, counter.start, counter.length) == (0, 8, 8, 8)
            ids.append(frame.data_id)
    assert len(set(ids)) == 4


def test_command_signals_are_runspec_fields():
    db = cantools.database.load_file(DBC_PATH, strict=True)
    names = {s.name for m in ("HostSetupA", "HostSetupB") for s in db.get_message_by_name(m).signals}
    assert set(SETUP_A) | set(SETUP_B) <= names
    assert set(SETUP_A) | set(SETUP_B) <= set(RunSpec.__dataclass_fields__)


@pytest.mark.parametrize("program", ["damping", "valve"])
def test_every_raw_value_round_trips_to_its_decimal(program):
    """Over each sample signal's whole raw range: decimal -> frame -> decimal is the identity."""
    codec = Codec()
    frames = codec.sample_frames[program]
    ranges = {}
    for frame in frames:
        for name in frame.signals:
            s = frame.message.get_signal_by_name(name)
            lo, hi = (-(2 ** (s.length - 1)), 2 ** (s.length - 1) - 1) if s.is_signed else (0, 2 ** s.length - 1)
            ranges[name] = np.round(np.arange(lo, hi + 1) * s.scale + s.offset, CHANNELS[name].decimals)
    n = max(len(v) for v in ranges.values())
    columns = {name: np.resize(v, n) for name, v in ranges.items()}  # cycles the shorter ranges
    blocks = codec.encode_samples(program, columns, start=0)
    for frame, block in zip(frames, blocks):
        counters, values = codec.decode_samples(frame, block)
        assert counters == [k % 256 for k in range(n)]
        for name in frame.signals:
            assert np.array_equal(values[name], columns[name]), name


def test_one_sample_at_1_kHz_fits_a_500_kbit_bus():
    """Worst-case bit stuffing, classic CAN, 11-bit ID: 47 + 8 n + floor((34 + 8 n - 1) / 4) bits."""
    codec = Codec()
    db = cantools.database.load_file(DBC_PATH, strict=True)
    bitrate = db.dbc.attributes["Baudrate"].value
    for frames in codec.sample_frames.values():
        bits = sum(47 + 8 * f.length + math.floor((34 + 8 * f.length - 1) / 4) for f in frames)
        load = bits * 1000 / bitrate
        assert load <= 0.55  # practical ceilings are 50-70 %; two 8-byte frames are 54 %
