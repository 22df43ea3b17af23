"""The protocol: isu_bench.dbc, and every encoding and decoding of its frames (through cantools).

The DBC is the single description of the bench's CAN traffic. This module reads from it
the message IDs, the state, action and fault names (its value tables), the sample frames'
layout per program and their E2E data IDs, and does all encoding and decoding with
cantools. Other modules of :mod:`isu_bench.rig.can` never pack a bit themselves.

Signal names follow one convention, ``Message_Quantity`` (``MotionA_Force``,
``HostSetupA_Temperature``), unique in the database, without units (the unit is in each
signal's unit field). This module speaks short names to the rest of the package: a decoded
frame is a dict keyed by the part after ``Message_`` (``RigStatus_SampleIndex`` ->
``SampleIndex``), and :meth:`Codec.encode` takes the same. The run files' columns and
:class:`isu_bench.rig.runspec.RunSpec`'s fields are mapped to signals by two tables here,
:data:`SAMPLE_COLUMNS` and :data:`SETUP_FIELDS`, so the files do not depend on the names on
the bus. Sample signals are scaled to the resolution of :data:`isu_bench.rig.sensors.CHANNELS`
(factor ``10**-decimals``), so a decoded value rounded to ``decimals`` places is the number
the offline twin writes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import cantools
import numpy as np
from cantools.database.errors import DecodeError, EncodeError

from isu_bench.rig.can import e2e
from isu_bench.rig.can.errors import ProtocolError
from isu_bench.rig.programs import registry as programs
from isu_bench.rig.runspec import RunSpec
from isu_bench.rig.sensors import CHANNELS

DBC_PATH = Path(__file__).with_name("isu_bench.dbc")
PROTOCOL_VERSION = 2
SAMPLE_FRAMES = {name: programs.get(name).sample_frames for name in programs.names()}  # program -> its messages
CSV_COLUMNS = {name: programs.get(name).columns for name in programs.names()}  # the offline twin's column order
SAMPLE_COLUMNS = {  # sample signal -> the run-file column it fills
    "MotionA_Stroke": "stroke_mm", "MotionA_Force": "force_kN", "MotionA_Velocity": "velocity_mm_s",
    "MotionB_OilTemperature": "temperature_C", "MotionB_Current": "current_A",
    "MotionB_PressureMain": "p_main_MPa", "MotionB_PressureSub": "p_sub_MPa",
    "ValveA_Opening": "opening_mm", "ValveA_Dp": "dp_MPa", "ValveA_Flow": "flow_l_min",
    "ValveB_OilTemperature": "temperature_C",
}
SETUP_FIELDS = {  # setup signal (short name) -> the RunSpec field it carries
    "Program": "program", "Cycles": "cycles", "Temperature": "temperature_C", "Current": "current_A",
    "Amplitude": "amplitude_mm", "Frequency": "frequency_Hz",
    "PrechargeMain": "precharge_main_MPa", "PrechargeSub": "precharge_sub_MPa", "HoldTime": "hold_s",
}
E2E_SIGNALS = ("E2E_Crc", "E2E_Counter")  # short names, in every sample message
SETUP_A = ("program", "cycles", "temperature_C", "current_A", "amplitude_mm", "frequency_Hz")
SETUP_B = ("precharge_main_MPa", "precharge_sub_MPa", "hold_s")
MAX_VALVE_LEVELS = 15
NO_VALUE = "NO_VALUE"  # RigFault_Value's value-table entry for "no offending value" (NaN on our side)


def short_name(message, signal_name: str) -> str:
    """``Message_Quantity`` -> ``Quantity`` (ProtocolError for a name outside the convention)."""
    prefix = message.name + "_"
    if not signal_name.startswith(prefix):
        raise ProtocolError(f"{DBC_PATH.name}: signal {signal_name} of {message.name} is not named {prefix}...")
    return signal_name[len(prefix):]


@lru_cache(maxsize=None)
def load_database(path: str = str(DBC_PATH)) -> cantools.database.can.Database:
    """The bench's DBC, loaded in strict mode (overlapping signals are an error)."""
    return cantools.database.load_file(path, strict=True)


def decimals_of(signal) -> int:
    """Decimal places of a signal's resolution (its factor is a power of ten)."""
    return max(0, round(-math.log10(signal.scale)))


@dataclass(frozen=True)
class BitField:
    """Where one integer signal sits in a little-endian frame, read from its cantools signal (for numpy)."""

    start: int
    length: int
    signed: bool
    scale: float
    offset: float

    @classmethod
    def of(cls, signal) -> "BitField | None":
        """The field of ``signal``; None for one numpy cannot pack like cantools (big-endian, float)."""
        if signal.byte_order != "little_endian" or signal.is_float or signal.start + signal.length > 64:
            return None
        return cls(signal.start, signal.length, bool(signal.is_signed), signal.scale, signal.offset)

    def pack(self, physical: np.ndarray) -> np.ndarray:
        """Raw bits of each value in place (uint64), rounded as cantools rounds (half to even)."""
        raw = np.rint((np.asarray(physical, dtype=np.float64) - self.offset) / self.scale).astype(np.int64)
        return (raw.astype(np.uint64) & np.uint64((1 << self.length) - 1)) << np.uint64(self.start)

    def unpack(self, words: np.ndarray) -> np.ndarray:
        """Raw values of the field in each 64-bit word (int64, sign-extended)."""
        raw = ((words >> np.uint64(self.start)) & np.uint64((1 << self.length) - 1)).astype(np.int64)
        if self.signed:
            raw = np.where(raw >= 1 << (self.length - 1), raw - (1 << self.length), raw)
        return raw


@dataclass(frozen=True)
class SampleFrame:
    """One E2E-protected sample message: its cantools message, data ID and sensor signals."""

    message: object
    data_id: int
    signals: tuple  # the run-file columns it carries, DBC order
    signal_names: tuple  # their DBC signal names, same order
    fields: tuple | None = None  # BitField per signal name, then the counter's; None: cantools frame by frame

    @property
    def frame_id(self) -> int:
        return self.message.frame_id

    @property
    def length(self) -> int:
        return self.message.length


class Codec:
    """Encode and decode the bench's frames (see the module notes)."""

    def __init__(self, path: Path | str = DBC_PATH):
        self.db = load_database(str(path))
        names = [s.name for m in self.db.messages for s in m.signals]
        twice = sorted({n for n in names if names.count(n) > 1})
        if twice:
            raise ProtocolError(f"{DBC_PATH.name}: signal names must be unique in the database; {', '.join(twice)} repeat")
        for message in self.db.messages:
            for signal in message.signals:
                short_name(message, signal.name)
        m = self.db.get_message_by_name
        self.fault, self.command, self.heartbeat = m("RigFault"), m("HostCommand"), m("HostHeartbeat")
        self.setup_a, self.setup_b = m("HostSetupA"), m("HostSetupB")
        self.valve_opening, self.valve_dp = m("HostValveOpening"), m("HostValveDp")
        self.status, self.info, self.unit_info = m("RigStatus"), m("RigInfo"), m("RigUnit")
        self.states = _choices(self.status, "RigState")
        self.programs = _choices(self.setup_a, "Program")
        self.actions = _choices(self.command, "Action")
        self.pacings = _choices(self.command, "Pacing")
        self.faults = _choices(self.fault, "Code")
        self.thermal_models = {k.lower(): v for k, v in _choices(self.info, "ThermalModel").items()}
        self.sample_frames = {}
        for program, frame_names in SAMPLE_FRAMES.items():
            frames = tuple(self._sample_frame(m(name)) for name in frame_names)
            columns = {s for f in frames for s in f.signals}
            if columns != set(CSV_COLUMNS[program]) - {"time_s"}:
                raise ProtocolError(f"{DBC_PATH.name}: the {program} sample frames carry {sorted(columns)}, "
                                    f"the run files need {sorted(set(CSV_COLUMNS[program]) - {'time_s'})}")
            self.sample_frames[program] = frames
        self.by_id = {f.frame_id: f for frames in self.sample_frames.values() for f in frames}
        self.host_ids = {x.frame_id for x in (self.command, self.heartbeat, self.setup_a, self.setup_b,
                                               self.valve_opening, self.valve_dp)}
        self.lengths = {message.frame_id: message.length for message in self.db.messages}

    def _sample_frame(self, message) -> SampleFrame:
        attribute = message.dbc.attributes.get("E2EDataId") if message.dbc else None
        if attribute is None:
            raise ProtocolError(f"{DBC_PATH.name}: sample message {message.name} has no E2EDataId attribute")
        e2e_names = tuple(f"{message.name}_{s}" for s in E2E_SIGNALS)
        names = tuple(s.name for s in message.signals if s.name not in e2e_names)
        for name in names:
            if SAMPLE_COLUMNS.get(name) not in CHANNELS:
                raise ProtocolError(f"{DBC_PATH.name}: {name} fills no run-file column (isu_bench.rig.can.codec.SAMPLE_COLUMNS)")
        fields = tuple(BitField.of(message.get_signal_by_name(n)) for n in (*names, e2e_names[1]))
        return SampleFrame(message=message, data_id=int(attribute.value), signals=tuple(SAMPLE_COLUMNS[n] for n in names),
                           signal_names=names, fields=None if None in fields else fields)

    # --- sample frames --------------------------------------------------------------------
    def signal_ranges(self, program: str) -> dict[str, tuple[float, float]]:
        """Physical [min, max] each sample signal of a program can carry, by run-file column."""
        out = {}
        for frame in self.sample_frames[program]:
            for column, name in zip(frame.signals, frame.signal_names):
                s = frame.message.get_signal_by_name(name)
                out[column] = (float(s.minimum), float(s.maximum))
        return out

    def encode_samples(self, program: str, columns: dict, start: int) -> list[np.ndarray]:
        """Encode a block of samples into their frames, E2E-protected.

        Parameters
        ----------
        program : str
            The run's program (picks the sample messages).
        columns : dict
            Column name -> values in the column's unit; values must lie inside the
            signals' DBC ranges (checked once by the caller, so cantools runs non-strict here).
        start : int
            Sample index of the block's first sample (sets the E2E counters).

        Returns
        -------
        list of numpy.ndarray
            One uint8 array of shape (n, dlc) per sample message, in DBC order.
        """
        n = len(columns[self.sample_frames[program][0].signals[0]])
        counters = [(start + k) % e2e.COUNTER_MODULUS for k in range(n)]
        out = []
        for frame in self.sample_frames[program]:
            if frame.fields is not None:  # the DBC's layout, packed by numpy: what cantools packs, a block at once
                words = frame.fields[-1].pack(np.asarray(counters, dtype=np.float64))
                for column, field in zip(frame.signals, frame.fields):
                    words |= field.pack(columns[column])
                block = words.astype("<u8").view(np.uint8).reshape(n, 8)[:, :frame.length].copy()
                e2e.protect(block, frame.data_id)
                out.append(block)
                continue
            encode = frame.message.encode
            crc_name, counter_name = (f"{frame.message.name}_{s}" for s in E2E_SIGNALS)
            values = {crc_name: 0}
            names = frame.signal_names
            buf = bytearray()
            for counter, *row in zip(counters, *(columns[c].tolist() for c in frame.signals)):
                values[counter_name] = counter
                values.update(zip(names, row))
                buf += encode(values, scaling=True, padding=False, strict=False)
            block = np.frombuffer(bytes(buf), dtype=np.uint8).reshape(n, frame.length).copy()
            e2e.protect(block, frame.data_id)
            out.append(block)
        return out

    def decode_samples(self, frame: SampleFrame, block: np.ndarray) -> tuple[list, dict]:
        """Decode a block of one sample message's frames (already CRC-checked).

        Returns the E2E counters and, per run-file column, the physical values rounded to the
        channel's resolution (raw * factor in floating point is not exactly the decimal).
        """
        if frame.fields is not None:  # numpy over the DBC's layout, as cantools decodes it
            words = np.zeros((len(block), 8), dtype=np.uint8)
            words[:, :frame.length] = block
            words = words.view("<u8").reshape(-1)
            counters = frame.fields[-1].unpack(words).tolist()
            values = {column: np.round(field.unpack(words) * field.scale + field.offset, CHANNELS[column].decimals)
                      for column, field in zip(frame.signals, frame.fields)}
            return counters, values
        decode = frame.message.decode
        raw = block.tobytes()
        size = frame.length
        rows = [decode(raw[k:k + size], decode_choices=False) for k in range(0, len(raw), size)]
        counter_name = f"{frame.message.name}_E2E_Counter"
        counters = [int(r[counter_name]) for r in rows]
        values = {column: np.round(np.array([r[name] for r in rows], dtype=float), CHANNELS[column].decimals)
                  for column, name in zip(frame.signals, frame.signal_names)}
        return counters, values

    # --- commands -------------------------------------------------------------------------
    def encode_setup(self, spec: RunSpec) -> list[tuple[int, bytes]]:
        """The setup frames that command a run, in the order they are sent.

        Raises :class:`ProtocolError` naming the condition when it is outside what the DBC
        can carry or not a multiple of the signal's resolution.
        """
        if spec.program.upper() not in self.programs or spec.program.upper() == "NONE":
            valid = ", ".join(p.lower() for p in self.programs if p != "NONE")
            raise ProtocolError(f"program {spec.program!r} cannot be commanded over CAN; valid: {valid}")
        if len(spec.openings_mm) > MAX_VALVE_LEVELS or len(spec.dp_MPa) > MAX_VALVE_LEVELS:
            raise ProtocolError(f"a valve run can command at most {MAX_VALVE_LEVELS} openings and {MAX_VALVE_LEVELS} "
                                f"pressure differences over CAN; got {len(spec.openings_mm)} and {len(spec.dp_MPa)}")
        a = {short: getattr(spec, field) for short, field in SETUP_FIELDS.items() if field in SETUP_A}
        a["Program"] = self.programs[spec.program.upper()]
        b = {short: getattr(spec, field) for short, field in SETUP_FIELDS.items() if field in SETUP_B}
        b.update(OpeningCount=len(spec.openings_mm), DpCount=len(spec.dp_MPa))
        frames = [(self.setup_a.frame_id, _encode_exact(self.setup_a, a)),
                  (self.setup_b.frame_id, _encode_exact(self.setup_b, b))]
        frames += [(self.valve_opening.frame_id, _encode_exact(self.valve_opening, {"Index": i, "Opening": o},
                                                               shown={"Opening": "openings_mm"}))
                   for i, o in enumerate(spec.openings_mm)]
        frames += [(self.valve_dp.frame_id, _encode_exact(self.valve_dp, {"Index": i, "Dp": p}, shown={"Dp": "dp_MPa"}))
                   for i, p in enumerate(spec.dp_MPa)]
        return frames

    def decode_setup(self, a: bytes, b: bytes, openings: list, dps: list) -> RunSpec:
        """The run a complete set of setup frames commands (the rig's side of :meth:`encode_setup`)."""
        da, db_ = _decode_exact(self.setup_a, a), _decode_exact(self.setup_b, b)
        names = {v: k for k, v in self.programs.items()}
        program = names.get(int(da.pop("Program")), "NONE").lower()
        opening = [_decode_exact(self.valve_opening, f)["Opening"] for f in openings]
        dp = [_decode_exact(self.valve_dp, f)["Dp"] for f in dps]
        fields = {SETUP_FIELDS[k]: v for k, v in (da | db_).items() if k in SETUP_FIELDS}
        fields["cycles"] = int(fields["cycles"])
        return RunSpec(program=program, **fields, openings_mm=tuple(opening), dp_MPa=tuple(dp))

    def setup_counts(self, b: bytes) -> tuple[int, int]:
        d = _decode_exact(self.setup_b, b)
        return int(d["OpeningCount"]), int(d["DpCount"])

    def frame_index(self, message, data: bytes) -> int:
        """The Index signal of a valve level frame."""
        return int(_decode_exact(message, data)["Index"])

    def encode(self, message, **values) -> bytes:
        """Encode a control frame (status, fault, info, command, heartbeat) from short names; names may be
        value-table names. A fault's Value of NaN is sent as NO_VALUE, one beyond the signal's range at its limit."""
        if message is self.fault and "Value" in values:
            values["Value"] = _fault_value(message, values["Value"])
        try:
            return message.encode({f"{message.name}_{k}": v for k, v in values.items()}, strict=True)
        except (EncodeError, KeyError, ValueError) as exc:
            raise ProtocolError(f"{message.name}: {exc}") from None

    def decode(self, message, data: bytes) -> dict:
        """Decode a control frame to numbers (value-table codes, not names), keyed by short names.

        A frame of another length than the DBC's is a :class:`ProtocolError`; a fault's
        NO_VALUE decodes to NaN.
        """
        out = _decode_exact(message, data)
        if message is self.fault:
            signal = message.get_signal_by_name(f"{message.name}_Value")
            raw_none = next(k for k, v in signal.choices.items() if str(v) == NO_VALUE)
            if out["Value"] == round(raw_none * signal.scale + signal.offset, decimals_of(signal)):
                out["Value"] = math.nan
        return out


def setup_crc(frames) -> int:
    """The SetupCrc of a sequence of setup frames' data bytes, in the order they were sent."""
    return e2e.crc8(b"".join(bytes(f) for f in frames))


def _choices(message, short: str) -> dict[str, int]:
    signal = message.get_signal_by_name(f"{message.name}_{short}")
    return {str(name): int(value) for value, name in signal.choices.items()}


def _fault_value(message, value) -> object:
    if isinstance(value, str):
        return value
    value = float(value)
    if math.isnan(value):
        return NO_VALUE
    signal = message.get_signal_by_name(f"{message.name}_Value")
    step = signal.scale
    return min(max(value, signal.minimum + step), signal.maximum)  # the minimum itself is NO_VALUE


def _encode_exact(message, values: dict, shown: dict | None = None) -> bytes:
    """Encode a setup frame from short names; a value the signal cannot carry exactly is a ProtocolError
    naming the run condition (``shown`` maps short names to the names a user knows, default SETUP_FIELDS)."""
    shown = {**SETUP_FIELDS, **(shown or {})}
    full = {}
    for short, value in values.items():
        signal = message.get_signal_by_name(f"{message.name}_{short}")
        name = shown.get(short, short)
        unit = f" {signal.unit}" if signal.unit else ""
        if not signal.minimum <= value <= signal.maximum:
            raise ProtocolError(f"{name} = {value:g}{unit} cannot be commanded over CAN: {signal.name} carries "
                                f"{signal.minimum:g} to {signal.maximum:g}{unit}")
        full[signal.name] = value
    try:
        data = message.encode(full, strict=True)
    except EncodeError as exc:
        raise ProtocolError(f"{message.name}: {exc}") from None
    back = message.decode(data, decode_choices=False)
    for short, value in values.items():
        signal = message.get_signal_by_name(f"{message.name}_{short}")
        if round(back[signal.name], decimals_of(signal)) != value:
            unit = f" {signal.unit}" if signal.unit else ""
            raise ProtocolError(f"{shown.get(short, short)} = {value:g}{unit} cannot be commanded over CAN: "
                                f"{signal.name} has a resolution of {signal.scale:g}{unit}")
    return data


def _decode_exact(message, data: bytes) -> dict:
    """Decode to short names, every value rounded to its signal's resolution; a wrong length is a ProtocolError."""
    if len(data) != message.length:
        raise ProtocolError(f"{message.name} (0x{message.frame_id:03X}) has {len(data)} data bytes; the DBC says {message.length}")
    try:
        raw = message.decode(bytes(data), decode_choices=False)
    except DecodeError as exc:
        raise ProtocolError(f"{message.name} (0x{message.frame_id:03X}): {exc}") from None
    out = {}
    cut = len(message.name) + 1
    for name, value in raw.items():
        signal = message.get_signal_by_name(name)
        out[name[cut:]] = value if signal.is_float else round(value, decimals_of(signal)) if signal.scale != 1 else int(value)
    return out
