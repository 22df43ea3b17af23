"""Units at the edges: the unit spellings the project reads, and their conversion to SI.

Inside the code everything is SI (temperatures in degrees Celsius, as the paper and the
bench state them). Files, headers and flags spell their unit; this table converts once, at
the edge: the unit file (:mod:`isu_bench.rig.unit`) and a bench's CSV columns (:mod:`isu_bench.identify.io.columns`)
read through it. The first spelling of each dimension is its SI unit.
"""

from __future__ import annotations

import math

# dimension -> {spelling: factor to SI}
UNITS: dict[str, dict[str, float]] = {
    "length": {"m": 1.0, "mm": 1e-3, "cm": 1e-2, "um": 1e-6, "µm": 1e-6},
    "angle": {"rad": 1.0, "deg": math.pi / 180.0},
    "pressure": {"Pa": 1.0, "kPa": 1e3, "MPa": 1e6, "bar": 1e5},
    "force": {"N": 1.0, "kN": 1e3, "daN": 10.0},
    "speed": {"m/s": 1.0, "mm/s": 1e-3, "cm/s": 1e-2},
    "kinematic_viscosity": {"m^2/s": 1.0, "mm^2/s": 1e-6, "cSt": 1e-6},
    "flow": {"m^3/s": 1.0, "l/min": 1e-3 / 60.0, "m3/s": 1.0, "l/s": 1e-3, "L/min": 1e-3 / 60.0, "lpm": 1e-3 / 60.0},
    "area": {"m^2": 1.0, "mm^2": 1e-6},
    "volume": {"m^3": 1.0, "l": 1e-3},
    "laminar_coefficient": {"m^3/(s Pa)": 1.0},
    "orifice_coefficient": {"m^3/(s Pa^0.5)": 1.0},
    "temperature": {"C": 1.0, "°C": 1.0, "degC": 1.0, "K": 1.0},
    "current": {"A": 1.0, "mA": 1e-3},
    "time": {"s": 1.0, "ms": 1e-3, "us": 1e-6, "sec": 1.0, "min": 60.0},
    "frequency": {"Hz": 1.0},
    "stiffness": {"N/m": 1.0, "kN/m": 1e3, "kN/mm": 1e6},
    "linear_damping": {"N s/m^2": 1.0},
    "heat_capacity": {"J/K": 1.0, "kJ/K": 1e3},
    "conductance": {"W/K": 1.0, "kW/K": 1e3},
    "dimensionless": {"1": 1.0, "-": 1.0},
}

# the spellings whose zero is not the SI unit's: si = value * factor + offset
OFFSETS: dict[str, dict[str, float]] = {
    "temperature": {"K": -273.15},
}


def to_si(value, unit: str, dimension: str):
    """Convert ``value`` (a number or an array) given in ``unit`` to SI; raises KeyError naming the valid spellings."""
    table = UNITS[dimension]
    if unit not in table:
        raise KeyError(f"unit {unit!r} is not a {dimension.replace('_', ' ')}; valid: {', '.join(table)}")
    return value * table[unit] + OFFSETS.get(dimension, {}).get(unit, 0.0)


def from_si(value, unit: str, dimension: str):
    """Convert an SI ``value`` (a number or an array) to ``unit``."""
    return (value - OFFSETS.get(dimension, {}).get(unit, 0.0)) / UNITS[dimension][unit]
