"""Where the project's data live (no heavy imports: the CLI reads it at start-up).

The data the code needs at run time ship inside the ``rig`` package (``rig/data/``) and are
found with :mod:`importlib.resources`, wherever the package is installed: the paper's printed
tables, text claims and test conditions (``data/paper``), the shipped unit descriptions
(``data/units``, loaded by name: ``--unit yang2016``) and the JSON Schemas of the run files
(``data/schemas``). The repository's top-level ``datasets/`` folder holds examples and user
data only; nothing reads it.
"""

from __future__ import annotations

from importlib.resources import files

DATA = files("isu_bench.rig") / "data"
PAPER_DATA = DATA / "paper"
UNITS_DATA = DATA / "units"
SCHEMAS = DATA / "schemas"
DEFAULT_UNIT_NAME = "yang2016"
BASE_UNIT_NAME = "yang2016-base"
DEFAULT_UNIT = UNITS_DATA / f"{DEFAULT_UNIT_NAME}.toml"
BASE_UNIT = UNITS_DATA / f"{BASE_UNIT_NAME}.toml"
LOG_FORMATS = ("blf", "asc", "mf4")  # a CAN session's raw frame log per run (isu_bench.rig.can.rawlog)
THERMAL_MODELS = ("controlled", "ideal")  # the oil's temperature: held by the bench's control, or exactly
NOISE_MAX = 65.535  # the sensor noise scale's largest value: what RigUnit.Noise (16 bit, 0.001) carries

# the bench's bus over socketcand (isu_bench.rig.can.socketcand and the CLI's defaults; loopback only by default)
SOCKETCAND_HOST = "127.0.0.1"
SOCKETCAND_PORT = 29536
SOCKETCAND_CHANNEL = "isu0"
SOCKETCAND_MAX_LINE_BYTES = 256  # longest input element accepted; a valid send line has up to 43 bytes


def shipped_units() -> tuple[str, ...]:
    """The names of the unit descriptions shipped with the package (``--unit NAME``), sorted."""
    return tuple(sorted(p.name.removesuffix(".toml") for p in UNITS_DATA.iterdir() if p.name.endswith(".toml")))


def load_schema(name: str) -> dict:
    """A shipped JSON Schema (``rig/data/schemas/NAME.schema.json``): ``"run-sidecar"``, ``"campaign"``, ``"fit"``."""
    import json

    from isu_bench.rig.errors import RunFileError

    names = sorted(p.name.removesuffix(".schema.json") for p in SCHEMAS.iterdir() if p.name.endswith(".schema.json"))
    if name not in names:
        raise RunFileError(f"schema {name!r}: no such schema; shipped: {', '.join(names)}")
    return json.loads((SCHEMAS / f"{name}.schema.json").read_text(encoding="utf-8"))
