"""Units at the edges: any spelling of a unit the project reads, converted once to SI, through pint.

Inside the code everything is SI (temperatures in degrees Celsius, as the paper and the bench
state them). Files, headers, flags and unit descriptions spell their unit; this module turns a
spelling into one linear map to SI, ``si = value * factor + offset``, once per spelling, and
every column or value is converted by that one multiply and add: the unit file
(:mod:`isu_bench.rig.unit`), a bench's columns, gains and offsets
(:mod:`isu_bench.identify.io.columns`) and the command line's manifests read through it.

The spellings are pint's (https://pint.readthedocs.io): every unit of a dimension is taken,
``in``, ``ft``, ``lbf``, ``kip``, ``kgf``, ``in/s``, ``degF``, ``psi``, ``us``, ``min``, ``mV``,
``counts``, prefixes and products (``N s/m^2``, ``m^3/(s Pa^0.5)``). Three spellings read
otherwise than pint's table: ``C`` is degrees Celsius where a temperature is meant (pint's
``C`` is the coulomb, which no bench's column holds), ``lpm`` is litres per minute and ``-`` is a
pure number. :data:`DIMENSIONS` names each dimension's SI spelling, :data:`EXAMPLES` the
spellings a message offers (and :func:`isu_bench.identify.io.columns.unit_hint` tries).

Cost, measured (CPU time, this 2-core machine): importing pint after the identification's own
imports 0.10 s, building its registry 0.27 s (once per process, on the first spelling to
convert; pint's disk cache would save most of it, but it writes pickles non-atomically under
the user's cache folder, which parallel processes may read half-written), then about 0.5 ms per
new spelling; a column's conversion is then one numpy multiply-add. The spellings the project
writes itself (the run format's columns, the unit description's values) are in :data:`_SI_TABLE`,
whose maps are pint's (tests/rig/test_quantities_table.py checks each against pint), so that a
process reading the twin's or a session's files never builds the registry.
"""

from __future__ import annotations

import functools
import math
import re
import threading
from dataclasses import dataclass

from isu_bench.rig.errors import UnitSpellingError

# dimension -> its SI spelling (the unit the code holds values in)
DIMENSIONS: dict[str, str] = {
    "length": "m", "angle": "rad", "pressure": "Pa", "force": "N", "speed": "m/s", "kinematic_viscosity": "m^2/s",
    "flow": "m^3/s", "area": "m^2", "volume": "m^3", "laminar_coefficient": "m^3/(s Pa)",
    "orifice_coefficient": "m^3/(s Pa^0.5)", "temperature": "degC", "current": "A", "time": "s", "frequency": "Hz",
    "stiffness": "N/m", "linear_damping": "N s/m^2", "heat_capacity": "J/K", "conductance": "W/K",
    "dimensionless": "dimensionless", "voltage": "V",
}

# the spellings a message names for a dimension, the SI one first (any other of pint's is taken too)
EXAMPLES: dict[str, tuple[str, ...]] = {
    "length": ("m", "mm", "um", "cm", "in", "ft"),
    "force": ("N", "kN", "daN", "lbf", "kip", "kgf"),
    "speed": ("m/s", "mm/s", "cm/s", "in/s", "ft/s"),
    "temperature": ("C", "K", "degF"),
    "pressure": ("Pa", "kPa", "MPa", "bar", "psi"),
    "time": ("s", "ms", "us", "min"),
    "current": ("A", "mA"),
    "flow": ("m^3/s", "l/min", "l/s"),
    "voltage": ("V", "mV"),
    "angle": ("rad", "deg"),
    "frequency": ("Hz",),
    "kinematic_viscosity": ("m^2/s", "mm^2/s", "cSt"),
    "area": ("m^2", "mm^2"),
    "volume": ("m^3", "l"),
    "stiffness": ("N/m", "kN/m", "kN/mm"),
    "dimensionless": ("1",),
}

_ALIASES = {"1": "dimensionless", "lpm": "l/min", "LPM": "l/min", "-": "dimensionless", "": "dimensionless", "m3/s": "m^3/s"}
_CELSIUS = {"C": "degC", "deg C": "degC", "°C": "degC", "F": "degF", "°F": "degF", "deg F": "degF"}
_NUMBER = re.compile(r"^\s*(?P<value>[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*(?P<unit>.*?)\s*$")
_LOCK = threading.Lock()


# spelling -> (dimension, factor, offset) of the spellings the project writes itself, equal to pint's maps
_SI_TABLE: dict[tuple[str, str], tuple[float, float]] = {
    **{(u, "length"): (f, 0.0) for u, f in (("m", 1.0), ("mm", 1e-3), ("cm", 1e-2), ("um", 1e-6))},
    **{(u, "force"): (f, 0.0) for u, f in (("N", 1.0), ("kN", 1e3))},
    **{(u, "pressure"): (f, 0.0) for u, f in (("Pa", 1.0), ("kPa", 1e3), ("MPa", 1e6), ("bar", 1e5))},
    **{(u, "speed"): (f, 0.0) for u, f in (("m/s", 1.0), ("mm/s", 1e-3))},
    **{(u, "time"): (f, 0.0) for u, f in (("s", 1.0), ("ms", 1e-3))},
    **{(u, "area"): (f, 0.0) for u, f in (("m^2", 1.0), ("mm^2", 1e-6))},
    **{(u, "volume"): (f, 0.0) for u, f in (("m^3", 1.0), ("l", 1e-3))},
    **{(u, "flow"): (f, 0.0) for u, f in (("m^3/s", 1.0), ("l/min", 1e-3 / 60), ("l/s", 1e-3))},
    **{(u, "kinematic_viscosity"): (f, 0.0) for u, f in (("m^2/s", 1.0), ("mm^2/s", 1e-6))},
    **{(u, "stiffness"): (f, 0.0) for u, f in (("N/m", 1.0), ("kN/m", 1e3), ("N/mm", 1e3))},
    ("degC", "temperature"): (1.0, 0.0), ("K", "temperature"): (1.0, -273.15),
    ("A", "current"): (1.0, 0.0), ("mA", "current"): (1e-3, 0.0), ("Hz", "frequency"): (1.0, 0.0),
    ("rad", "angle"): (1.0, 0.0), ("deg", "angle"): (math.pi / 180, 0.0), ("V", "voltage"): (1.0, 0.0),
    ("dimensionless", "dimensionless"): (1.0, 0.0), ("N s/m^2", "linear_damping"): (1.0, 0.0),
    ("m^3/(s Pa)", "laminar_coefficient"): (1.0, 0.0), ("m^3/(s Pa^0.5)", "orifice_coefficient"): (1.0, 0.0),
    ("J/K", "heat_capacity"): (1.0, 0.0), ("kJ/K", "heat_capacity"): (1e3, 0.0),
    ("W/K", "conductance"): (1.0, 0.0), ("kW/K", "conductance"): (1e3, 0.0),
}


@dataclass(frozen=True)
class Conversion:
    """``si = value * factor + offset``: a spelling's linear map to its dimension's SI unit."""

    unit: str
    dimension: str
    factor: float
    offset: float = 0.0

    def to_si(self, value):
        return value * self.factor + self.offset if self.offset else value * self.factor

    def from_si(self, value):
        return (value - self.offset) / self.factor


@functools.lru_cache(maxsize=1)
def registry():
    """pint's unit registry, built once per process (see the module notes for its cost)."""
    import pint

    with _LOCK:
        return pint.UnitRegistry(cache_folder=None, autoconvert_offset_to_baseunit=True)


def _spelling(unit: str, dimension: str | None) -> str:
    text = str(unit).strip()
    if dimension == "temperature" and text in _CELSIUS:
        return _CELSIUS[text]
    return _ALIASES.get(text, text).replace("µ", "u").replace("μ", "u")


@functools.lru_cache(maxsize=4096)
def _units(text: str):
    """pint's units of a spelling, or None when pint knows no such unit."""
    import pint

    if not text or len(text) > 60 or text[0].isdigit():
        return None
    try:
        units = registry().parse_units(text)
    except (pint.errors.PintError, AttributeError, TypeError, ValueError, AssertionError, SyntaxError, KeyError,
            IndexError, ZeroDivisionError):
        return None
    return units


def dimension_of(unit: str, among=None) -> str | None:
    """Which of :data:`DIMENSIONS` (or of ``among``) the spelling ``unit`` is a unit of, None when none is."""
    for dimension in among or DIMENSIONS:
        if is_unit(unit, dimension):
            return dimension
    return None


def is_unit(unit: str, dimension: str) -> bool:
    """Whether ``unit`` spells a unit of ``dimension``."""
    try:
        conversion(unit, dimension)
    except UnitSpellingError:
        return False
    return True


@functools.lru_cache(maxsize=4096)
def conversion(unit: str, dimension: str) -> Conversion:
    """The linear map of ``unit`` to ``dimension``'s SI unit; :class:`UnitSpellingError` naming valid spellings if none."""
    if dimension not in DIMENSIONS:
        raise ValueError(f"not a dimension: {dimension}")
    text = _spelling(unit, dimension)
    if (text, dimension) in _SI_TABLE:
        factor, zero = _SI_TABLE[text, dimension]
        return Conversion(str(unit), dimension, _digits(factor), _digits(zero))
    units = _units(text)
    si = _units(DIMENSIONS[dimension])
    if units is None:
        raise UnitSpellingError(f"unit {unit!r} is not a unit{_what(dimension)} known to pint; valid: {valid(dimension)}")
    if units.dimensionality != si.dimensionality:
        raise UnitSpellingError(f"unit {unit!r} is not a {dimension.replace('_', ' ')} unit{_otherwise(units, dimension)}; "
                                f"valid: {valid(dimension)}")
    q = registry().Quantity
    zero = float(q(0.0, units).to(si).magnitude)
    factor = (float(q(100.0, units).to(si).magnitude) - zero) / 100.0  # 100: exact to the last digit for degF
    if not (math.isfinite(factor) and factor != 0 and math.isfinite(zero)):
        raise UnitSpellingError(f"unit {unit!r} has no finite conversion to {DIMENSIONS[dimension]}")
    # pint's factors are products of decimal definitions: 15 digits drop the float noise of the products (cSt)
    return Conversion(str(unit), dimension, _digits(factor), _digits(zero))


def _digits(x: float) -> float:
    return float(f"{x:.15g}")


def _what(dimension: str) -> str:
    return f" (of {dimension.replace('_', ' ')})"


def _otherwise(units, dimension: str) -> str:
    """What the unit is instead, when that explains the mistake (a pound is a mass: a force in pounds is lbf)."""
    mass = registry().Quantity(1.0, "kg").dimensionality
    if dimension == "force" and units.dimensionality == mass:
        return f" but a mass ({units}): a force in pounds is lbf, in kilograms kgf"
    other = next((d for d in EXAMPLES if d != dimension and units.dimensionality == _units(DIMENSIONS[d]).dimensionality),
                 None)
    return f" but a {other.replace('_', ' ')} unit" if other else ""


def valid(dimension: str) -> str:
    """The spellings a message offers for a dimension."""
    shown = EXAMPLES.get(dimension, (DIMENSIONS[dimension],))
    return ", ".join(shown) + " or any other unit of its dimension"


def to_si(value, unit: str, dimension: str):
    """Convert ``value`` (a number or an array) given in ``unit`` to SI; :class:`UnitSpellingError` when not a unit of it."""
    return conversion(unit, dimension).to_si(value)


def from_si(value, unit: str, dimension: str):
    """Convert an SI ``value`` (a number or an array) to ``unit``."""
    return conversion(unit, dimension).from_si(value)


def parse_quantity(text: str) -> tuple[float, str]:
    """``'980.665 N/V'`` as (980.665, 'N/V'); a bare number has the unit ``''``. ValueError when no number leads."""
    m = _NUMBER.match(str(text))
    if m is None:
        raise ValueError(f"{text!r} is not a number followed by a unit (e.g. '980.665 N/V')")
    return float(m.group("value")), m.group("unit")


def units_of(text: str):
    """pint's units of any spelling (None when none), for products of units (a gain times a signal's unit)."""
    return _units(_spelling(text, None))


def product_conversion(signal: str, gain_unit: str, dimension: str) -> float:
    """The factor from ``signal`` times ``gain_unit`` to ``dimension``'s SI unit (a DAQ's volts through a gain in N/V).

    :class:`UnitSpellingError` when the product is not of ``dimension``.
    """
    # a gain makes a temperature step (K per volt), not a temperature: its zero is the offset's
    a, b, si = units_of(signal), units_of(gain_unit), _units("K" if dimension == "temperature" else DIMENSIONS[dimension])
    if a is None:
        raise UnitSpellingError(f"unit {signal!r} is not a unit known to pint")
    if b is None:
        raise UnitSpellingError(f"unit {gain_unit!r} is not a unit known to pint")
    import pint

    try:
        q = registry().Quantity(1.0, a) * registry().Quantity(1.0, b)
        if q.dimensionality != si.dimensionality:
            raise UnitSpellingError(f"a signal in {signal} times a gain in {gain_unit or '1'} is in {q.units}, not a "
                                    f"{dimension.replace('_', ' ')}")
        return _digits(float(q.to(si).magnitude))
    except pint.errors.OffsetUnitCalculusError:
        raise UnitSpellingError(f"a gain in {gain_unit} multiplies a unit with an offset: give a temperature step per "
                                f"signal unit in K (e.g. 100 K/V) and the zero as --offset") from None
