"""A run's table: its columns, their units and the Arrow schema every run-table format is written from.

Each column is a channel of :data:`isu_bench.rig.sensors.CHANNELS`, stored as float64; the
unit its name spells is also kept in the schema (each field's ``unit`` metadata, and the
schema's ``isu-bench`` key), which the Parquet format writes into the file.
"""

from __future__ import annotations

import json

import numpy as np
import pyarrow as pa

from isu_bench.rig.errors import RunFileError
from isu_bench.rig.programs import registry as programs
from isu_bench.rig.sensors import CHANNELS

FORMAT = "isu-bench-run"
FORMAT_VERSION = 2  # 2: data_format (csv or parquet), unit_name, unit_file relative to the folder or null
METADATA_KEY = b"isu-bench"
REQUIRED_COLUMNS = {name: programs.get(name).required for name in programs.names()}
# the unit each channel's name spells (rig.quantities' spelling), kept in the schema
COLUMN_UNITS = {
    "time_s": "s", "stroke_mm": "mm", "force_kN": "kN", "velocity_mm_s": "mm/s", "temperature_C": "C",
    "current_A": "A", "p_main_MPa": "MPa", "p_sub_MPa": "MPa", "opening_mm": "mm", "dp_MPa": "MPa",
    "flow_l_min": "l/min",
}


def run_schema(columns) -> pa.Schema:
    """The run's Arrow schema: float64 columns, each with its unit; the units also in the schema's metadata."""
    fields = [pa.field(c, pa.float64(), metadata={b"unit": COLUMN_UNITS[c].encode()}) for c in columns]
    meta = {"format": FORMAT, "format_version": FORMAT_VERSION, "units": {c: COLUMN_UNITS[c] for c in columns}}
    return pa.schema(fields, metadata={METADATA_KEY: json.dumps(meta).encode()})


def check_columns(stem: str, columns) -> tuple[str, ...]:
    """The column names, each a known channel, else a one-line error naming the run."""
    names = tuple(columns)
    for name in names:
        if name not in CHANNELS:
            raise RunFileError(f"{stem}: unknown column {name!r}; valid: {', '.join(CHANNELS)}")
    return names


def run_table(block: dict, schema: pa.Schema) -> pa.Table:
    """A block of samples (column -> 1-D array, all of one length) as a table of ``schema``.

    Every value is float64 and a negative zero is written as zero: the twin's rounding makes
    ``-0.0`` where the CAN path's integers make ``0.0``, and the two must write the same bytes.
    """
    arrays = [np.asarray(block[name], dtype=np.float64) + 0.0 for name in schema.names]  # -0.0 + 0.0 is 0.0
    if any(len(a) != len(arrays[0]) for a in arrays):
        raise ValueError("all columns of a block must have the same length")
    return pa.Table.from_arrays(arrays, schema=schema)


def infer_program(columns) -> str:
    """The program a run's columns belong to when its sidecar does not say (:func:`isu_bench.rig.programs.registry.infer`)."""
    return programs.infer(columns)
