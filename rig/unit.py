"""The unit description: a TOML file loaded into a frozen, validated record in SI units.

Every value in the file is a table ``{ value = ..., unit = "...", source = "..." }``: the
number, the unit it is spelled in (converted to SI on loading) and where it comes from (the
paper's table or equation, or "representative: the paper gives the symbol only"). Tables
(damper coefficients per temperature, the valve characteristic, the current-to-opening
map) are columns ``{ unit = "...", values = [...] }`` with one ``source`` per table, so that
a user can edit them.

:func:`load_unit` validates the file with pydantic and reports every problem with the key,
what was found and the valid range, as a :class:`~isu_bench.rig.errors.UnitFileError`.
"""

from __future__ import annotations

import hashlib
import math
import os
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any

import numpy as np
from pydantic import BaseModel, BeforeValidator, ConfigDict, ValidationError, model_validator

from isu_bench.rig.errors import UnitFileError, UnitSpellingError
from isu_bench.rig.layout import BASE_UNIT, DEFAULT_UNIT, DEFAULT_UNIT_NAME, UNITS_DATA, shipped_units  # noqa: F401 (re-exported)
from isu_bench.rig.physics import kinematics, oil, valve, vane_damper
from isu_bench.rig.quantities import from_si, to_si

SCHEMA_VERSION = 1

def _fmt(x: float) -> str:
    return f"{x:.6g}"


def _range_text(lo: float, hi: float, unit: str, dimension: str) -> str:
    return f"{_fmt(from_si(lo, unit, dimension))} to {_fmt(from_si(hi, unit, dimension))} {unit}"


def _number(raw: Any, what: str) -> float:
    if isinstance(raw, bool) or not isinstance(raw, (int, float)):
        raise ValueError(f"{what} must be a number, found {raw!r}")
    if not math.isfinite(raw):
        raise ValueError(f"{what} must be finite, found {raw!r}")
    return float(raw)


def _quantity(dimension: str, lo: float, hi: float):
    """A scalar ``{value, unit, source}`` converted to SI and checked against [lo, hi] (SI)."""

    def convert(raw: Any) -> float:
        if isinstance(raw, (int, float)) and not isinstance(raw, bool):
            raise ValueError(f"write {{ value = {raw}, unit = \"...\", source = \"...\" }}: a bare number has no unit")
        if not isinstance(raw, dict):
            raise ValueError('expected a table { value = ..., unit = "...", source = "..." }')
        missing = [k for k in ("value", "unit", "source") if k not in raw]
        if missing:
            raise ValueError(f"missing {', '.join(missing)} (each value needs value, unit and source)")
        extra = sorted(set(raw) - {"value", "unit", "source"})
        if extra:
            raise ValueError(f"unknown field(s) {', '.join(extra)}; valid: value, unit, source")
        value = _number(raw["value"], "value")
        unit = raw["unit"]
        try:
            si = to_si(value, unit, dimension)
        except UnitSpellingError as exc:
            raise ValueError(str(exc)) from None
        if not (lo <= si <= hi):
            raise ValueError(f"{_fmt(value)} {unit} is outside the valid range {_range_text(lo, hi, unit, dimension)}")
        return si

    return Annotated[float, BeforeValidator(convert)]


def _column(dimension: str, lo: float, hi: float):
    """A table column ``{unit, values}`` converted to SI, every value checked against [lo, hi]."""

    def convert(raw: Any) -> tuple[float, ...]:
        if not isinstance(raw, dict) or set(raw) != {"unit", "values"}:
            raise ValueError('expected a column { unit = "...", values = [...] }')
        unit = raw["unit"]
        if not isinstance(raw["values"], list) or not raw["values"]:
            raise ValueError("values must be a non-empty list of numbers")
        out = []
        for i, item in enumerate(raw["values"]):
            value = _number(item, f"values[{i}]")
            try:
                si = to_si(value, unit, dimension)
            except UnitSpellingError as exc:
                raise ValueError(str(exc)) from None
            if not (lo <= si <= hi):
                raise ValueError(
                    f"values[{i}] = {_fmt(value)} {unit} is outside the valid range {_range_text(lo, hi, unit, dimension)}"
                )
            out.append(si)
        return tuple(out)

    return Annotated[tuple[float, ...], BeforeValidator(convert)]


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Kinematics(_Section):
    """Geometry of Table 1 and Fig. 2 of [1] (see :mod:`isu_bench.rig.physics.kinematics`)."""

    r1: _quantity("length", 0.1, 2.0)
    alpha_i: _quantity("angle", -math.radians(60), math.radians(60))
    l_E: _quantity("length", 0.0, 0.5)
    theta_EO: _quantity("angle", math.radians(5), math.radians(355))
    l_OA: _quantity("length", 0.01, 1.0)
    theta_A: _quantity("angle", -2 * math.pi, 2 * math.pi)
    l_AD: _quantity("length", 0.01, 1.5)
    static_stroke: _quantity("length", 0.01, 0.5)
    dynamic_stroke: _quantity("length", 0.01, 0.5)


class GasSpring(_Section):
    """The two-chamber hydropneumatic spring (see :mod:`isu_bench.rig.physics.gas_spring`)."""

    d_m: _quantity("length", 0.01, 0.3)
    d_qz: _quantity("length", 0.01, 0.5)
    h_main: _quantity("length", 0.005, 2.0)
    d_qf: _quantity("length", 0.01, 0.5)
    h_f0: _quantity("length", 0.005, 2.0)
    gamma: _quantity("dimensionless", 1.0, 1.67)
    thermal_time_constant: _quantity("time", 0.01, 1000.0)
    precharge_main: _quantity("pressure", 0.5e6, 30e6)
    precharge_sub: _quantity("pressure", 0.5e6, 30e6)
    precharge_main_min: _quantity("pressure", 0.1e6, 30e6)
    precharge_main_max: _quantity("pressure", 0.1e6, 30e6)
    precharge_sub_min: _quantity("pressure", 0.1e6, 30e6)
    precharge_sub_max: _quantity("pressure", 0.1e6, 40e6)
    max_pressure: _quantity("pressure", 1e6, 100e6)


class Oil(_Section):
    """The damper oil's viscosity (see :mod:`isu_bench.rig.physics.oil`)."""

    nu40: _quantity("kinematic_viscosity", 1e-6, 1e-3)
    nu100: _quantity("kinematic_viscosity", 0.5e-6, 1e-4)
    min_temperature: _quantity("temperature", -40.0, 200.0)
    max_temperature: _quantity("temperature", -40.0, 250.0)

    @model_validator(mode="after")
    def _order(self):
        if not self.nu100 < self.nu40:
            raise ValueError("nu100 must be below nu40 (viscosity falls with temperature)")
        if not self.min_temperature < self.max_temperature:
            raise ValueError("min_temperature must be below max_temperature")
        return self


class DamperCoefficients(_Section):
    """c_w, K_w, c_h of Eq. (43) at a few temperatures: the table the temperature law is fitted to."""

    source: str
    temperature: _column("temperature", -40.0, 250.0)
    c_w: _column("laminar_coefficient", 1e-18, 1e-6)
    K_w: _column("area", 0.0, 1.0)
    c_h: _column("orifice_coefficient", 1e-15, 1e-2)

    @model_validator(mode="after")
    def _shape(self):
        n = len(self.temperature)
        if not (len(self.c_w) == len(self.K_w) == len(self.c_h) == n):
            raise ValueError("temperature, c_w, K_w and c_h must have the same number of values")
        if n < 1 or np.any(np.diff(self.temperature) <= 0):
            raise ValueError("temperature values must increase strictly")
        if any(k <= 0 for k in self.K_w):
            raise ValueError("K_w values must be positive (the temperature law is fitted in log space)")
        return self


class Damper(_Section):
    """The vane damper's geometry (Eq. (31), (42)) and coefficients (Eq. (43))."""

    vane_height: _quantity("length", 0.001, 1.0)
    outer_diameter: _quantity("length", 0.001, 2.0)
    inner_diameter: _quantity("length", 0.0, 2.0)
    arm_radius: _quantity("length", 0.001, 2.0)
    law_reference_temperature: _quantity("temperature", -40.0, 250.0)
    law_degree: _quantity("dimensionless", 0, 3)
    coefficients: DamperCoefficients

    @model_validator(mode="after")
    def _geometry(self):
        if not self.inner_diameter < self.outer_diameter:
            raise ValueError("inner_diameter must be below outer_diameter")
        if self.law_degree != int(self.law_degree):
            raise ValueError("law_degree must be a whole number 0 to 3")
        return self


class ValveTable(_Section):
    source: str
    opening: _column("length", 0.0, 0.05)
    c_v: _column("orifice_coefficient", 0.0, 1e-3)

    @model_validator(mode="after")
    def _shape(self):
        if len(self.opening) != len(self.c_v) or len(self.opening) < 2:
            raise ValueError("opening and c_v must have the same number of values (at least 2)")
        if np.any(np.diff(self.opening) <= 0):
            raise ValueError("opening values must increase strictly")
        if np.any(np.diff(self.c_v) < 0):
            raise ValueError("c_v must not fall as the valve opens")
        return self


class CurrentMap(_Section):
    source: str
    current: _column("current", 0.0, 10.0)
    opening: _column("length", 0.0, 0.05)

    @model_validator(mode="after")
    def _shape(self):
        if len(self.current) != len(self.opening) or len(self.current) < 2:
            raise ValueError("current and opening must have the same number of values (at least 2)")
        if np.any(np.diff(self.current) <= 0):
            raise ValueError("current values must increase strictly")
        if np.any(np.diff(self.opening) > 0):
            raise ValueError("opening must not grow with current (current closes the valve)")
        return self


class Valve(_Section):
    """The proportional valve: c_v against opening (Table 3) and opening against current."""

    max_current: _quantity("current", 0.01, 10.0)
    flow_table: ValveTable
    current_map: CurrentMap


class Friction(_Section):
    """Seal friction (see :mod:`isu_bench.rig.physics.friction`); the load-dependent part is optional (0 when absent)."""

    coulomb_force: _quantity("force", 0.0, 50e3)
    smoothing_speed: _quantity("speed", 1e-5, 0.5)
    pressure_coefficient: _quantity("dimensionless", 0.0, 1.0) = 0.0
    seal_area: _quantity("area", 0.0, 0.1) = 0.0
    side_load_coefficient: _quantity("dimensionless", 0.0, 1.0) = 0.0


class Stops(_Section):
    stiffness: _quantity("stiffness", 1e3, 1e10)
    reference_penetration: _quantity("length", 1e-4, 0.2)
    damping: _quantity("linear_damping", 0.0, 1e10)


class Thermal(_Section):
    heat_capacity: _quantity("heat_capacity", 100.0, 1e8)
    conductance: _quantity("conductance", 1.0, 1e7)


class UnitModel(_Section):
    schema_version: int
    name: str
    title: str
    reference: str
    kinematics: Kinematics
    gas_spring: GasSpring
    damper: Damper
    oil: Oil
    valve: Valve
    friction: Friction
    stops: Stops
    thermal: Thermal


@dataclass(frozen=True)
class Unit:
    """A validated unit description: every value in SI, plus where it came from.

    Attributes
    ----------
    model : UnitModel
        The validated values, sections as in the file.
    path : Path
        The file it was read from.
    sha256 : str
        SHA-256 of the file's bytes (recorded in every run's sidecar).
    sources : dict
        ``"section.key" -> (value, unit, source)`` as written in the file.
    shipped : str or None
        The name of the shipped unit it was loaded from (``"yang2016"``), None for a user's file.
    """

    model: UnitModel
    path: Path
    sha256: str
    sources: dict = field(repr=False)
    laws: dict = field(repr=False)
    shipped: str | None = None

    def __getattr__(self, name):
        # sections read as attributes: unit.kinematics.r1 (never for dunders, so copy and pickle work)
        if name.startswith("__") or name == "model":
            raise AttributeError(name)
        return getattr(self.model, name)

    @property
    def damper_area(self) -> float:
        """Effective area A_e of Eq. (31)/(42) [m^2]."""
        d = self.model.damper
        return float(
            vane_damper.effective_area(
                vane_height=d.vane_height,
                outer_diameter=d.outer_diameter,
                inner_diameter=d.inner_diameter,
                arm_radius=d.arm_radius,
            )
        )

    @property
    def piston_area(self) -> float:
        """Area of the main piston, pi d_m^2 / 4 [m^2]."""
        return math.pi * self.model.gas_spring.d_m**2 / 4.0

    @property
    def temperature_range(self) -> tuple[float, float]:
        return self.model.oil.min_temperature, self.model.oil.max_temperature

    @property
    def travel_range(self) -> tuple[float, float]:
        """Wheel travel from the static position: (full rebound, full bump) [m]."""
        k = self.model.kinematics
        return -k.static_stroke, k.dynamic_stroke


def _collect_sources(raw: dict, prefix: str = "") -> dict:
    out = {}
    for key, item in raw.items():
        name = f"{prefix}{key}"
        if isinstance(item, dict) and {"value", "unit", "source"} <= set(item):
            out[name] = (item["value"], item["unit"], item["source"])
        elif isinstance(item, dict):
            if "source" in item and isinstance(item["source"], str):
                out[name] = (None, None, item["source"])
            out.update(_collect_sources(item, name + "."))
    return out


def _format_errors(path: Path, exc: ValidationError) -> str:
    lines = []
    for err in exc.errors():
        loc = ".".join(str(p) for p in err["loc"])
        msg = err["msg"].removeprefix("Value error, ")
        if err["type"] == "missing":
            msg = "missing (required)"
        elif err["type"] == "extra_forbidden":
            msg = "unknown key (not part of the unit description)"
        lines.append(f"[{loc}] {msg}" if loc else msg)
    return f"{path}: " + "; ".join(lines)


def _cross_checks(path: Path, m: UnitModel) -> None:
    def fail(key, msg):
        raise UnitFileError(f"{path}: [{key}] {msg}")

    g = m.gas_spring
    if not g.precharge_main_min < g.precharge_main_max:
        fail("gas_spring.precharge_main_min", "must be below precharge_main_max")
    if not g.precharge_sub_min < g.precharge_sub_max:
        fail("gas_spring.precharge_sub_min", "must be below precharge_sub_max")
    if not g.precharge_main_max < g.precharge_sub_min:
        fail("gas_spring.precharge_main_max", "must be below precharge_sub_min (the sub chamber is charged higher)")
    for key in ("precharge_main", "precharge_sub"):
        lo, hi = getattr(g, key + "_min"), getattr(g, key + "_max")
        if not lo <= getattr(g, key) <= hi:
            fail(f"gas_spring.{key}", f"{getattr(g, key) / 1e6:.6g} MPa is outside {lo / 1e6:.6g} to {hi / 1e6:.6g} MPa")
    c = m.damper.coefficients
    t_lo, t_hi = m.oil.min_temperature, m.oil.max_temperature
    if c.temperature[0] < t_lo or c.temperature[-1] > t_hi:
        fail("damper.coefficients.temperature", f"must lie in the oil's range {t_lo:g} to {t_hi:g} C")
    area = vane_damper.effective_area(
        vane_height=m.damper.vane_height,
        outer_diameter=m.damper.outer_diameter,
        inner_diameter=m.damper.inner_diameter,
        arm_radius=m.damper.arm_radius,
    )
    if max(c.K_w) >= area:
        fail("damper.coefficients.K_w", f"must stay below the effective area A_e = {area:.6g} m^2")
    v = m.valve
    if v.current_map.current[0] != 0.0 or abs(v.current_map.current[-1] - v.max_current) > 1e-12:
        fail("valve.current_map.current", f"must run from 0 to max_current = {v.max_current:g} A")
    lo, hi = v.flow_table.opening[0], v.flow_table.opening[-1]
    if min(v.current_map.opening) < lo or max(v.current_map.opening) > hi:
        fail("valve.current_map.opening", f"must lie inside the valve table's openings {lo * 1e3:g} to {hi * 1e3:g} mm")
    k = m.kinematics
    f = np.linspace(-k.static_stroke, k.dynamic_stroke, 201)
    geometry = dict(l_E=k.l_E, theta_EO=k.theta_EO, l_OA=k.l_OA, theta_A=k.theta_A, l_AD=k.l_AD)
    with np.errstate(all="ignore"):
        sin_alpha = math.sin(k.alpha_i) + f / k.r1
        if np.any(np.abs(sin_alpha) >= 1):
            fail("kinematics.r1", "the elbow cannot reach the ends of the travel (|sin(alpha)| >= 1)")
        alpha = np.arcsin(sin_alpha)
        rate = kinematics.piston_position_derivative(alpha, r1=k.r1, **geometry)
    if not np.all(np.isfinite(rate)) or np.any(rate <= 0):
        fail("kinematics", "the rod must push the piston into the cylinder over the whole travel (check l_OA, theta_A, l_AD)")


def load_unit(unit: str | Path | None = None) -> Unit:
    """Read and validate a unit description, given by the name of a shipped unit or by a file.

    Parameters
    ----------
    unit : str or Path, optional
        A shipped unit's name (``"yang2016"``, ``"yang2016-base"``: see
        :func:`isu_bench.rig.layout.shipped_units`), or the path of a TOML file. A bare word (no folder,
        no suffix) is a name; anything else is a path. The default unit when omitted.

    Raises
    ------
    UnitFileError
        An unknown name (the message lists the shipped ones); the file is missing, is not
        TOML, or a key is missing, unknown or out of range.
    """
    name = DEFAULT_UNIT_NAME if unit is None else _unit_name(unit)
    if name is not None:
        names = shipped_units()
        if name not in names:
            raise UnitFileError(f"unit {name!r}: no shipped unit of that name; shipped: {', '.join(names)} "
                                "(or give the path of a unit file, e.g. ./my-unit.toml)")
        resource = UNITS_DATA / f"{name}.toml"
        return _with_shipped(unit_from_bytes(resource.read_bytes(), Path(str(resource))), name)
    path = Path(unit)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise UnitFileError(f"{path}: cannot read the unit file ({exc.strerror}); shipped units, by name: "
                            f"{', '.join(shipped_units())}") from None
    loaded = unit_from_bytes(data, path)
    shipped_dir = Path(str(UNITS_DATA)).resolve()
    if loaded.path.parent == shipped_dir and loaded.path.name.endswith(".toml"):  # a shipped file named by its path
        return _with_shipped(loaded, loaded.path.name.removesuffix(".toml"))
    return loaded


def unit_file(unit: str | Path) -> Path:
    """The file of a unit given by a shipped unit's name or by a path (what :func:`load_unit` reads)."""
    name = _unit_name(unit)
    if name is None:
        return Path(unit)
    if name not in shipped_units():
        raise UnitFileError(f"unit {name!r}: no shipped unit of that name; shipped: {', '.join(shipped_units())}")
    return Path(str(UNITS_DATA / f"{name}.toml"))


def _unit_name(unit) -> str | None:
    """The shipped unit's name when ``unit`` is a bare word, else None (a path)."""
    text = str(unit)
    if not text or "/" in text or os.sep in text or "." in text:
        return None
    return text


def _with_shipped(unit: Unit, name: str) -> Unit:
    from dataclasses import replace

    return replace(unit, shipped=name)


def unit_reference(unit: Unit, relative_to) -> dict:
    """How a written file names its unit: ``{"name", "sha256", "file"}``, never a machine's absolute path.

    Parameters
    ----------
    unit : Unit
    relative_to : str or Path
        The folder the record is written into (a campaign folder, a fit's folder).

    Returns
    -------
    dict
        ``name``: the shipped unit's name (what ``--unit`` takes), or the ``name`` key inside
        a user's file; ``sha256``: of the file's bytes; ``file``: None for a shipped unit,
        else the user's file as a path relative to ``relative_to`` (POSIX separators).
    """
    if unit.shipped is not None:
        return {"name": unit.shipped, "sha256": unit.sha256, "file": None}
    rel = os.path.relpath(Path(unit.path).resolve(), Path(relative_to).resolve())
    return {"name": unit.model.name, "sha256": unit.sha256, "file": Path(rel).as_posix()}


def unit_from_bytes(data: bytes, path: Path) -> Unit:
    """Validate a unit description given as the bytes of a TOML file (``path`` names it in errors)."""
    path = Path(path)
    try:
        raw = tomllib.loads(data.decode("utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise UnitFileError(f"{path}: not a valid TOML file ({exc})") from None
    if raw.get("schema_version") != SCHEMA_VERSION:
        raise UnitFileError(f"{path}: [schema_version] must be {SCHEMA_VERSION}, found {raw.get('schema_version')!r}")
    try:
        model = UnitModel.model_validate(raw)
    except ValidationError as exc:
        raise UnitFileError(_format_errors(path, exc)) from None
    _cross_checks(path, model)
    laws = _fit_laws(path, model)
    return Unit(
        model=model, path=path.resolve(), sha256=hashlib.sha256(data).hexdigest(), sources=_collect_sources(raw), laws=laws
    )


def _fit_laws(path: Path, m: UnitModel) -> dict:
    c = m.damper.coefficients
    out = {}
    for name in ("c_w", "K_w", "c_h"):
        try:
            out[name] = tuple(
                oil.fit_coefficient_law(
                    c.temperature,
                    getattr(c, name),
                    nu40=m.oil.nu40,
                    nu100=m.oil.nu100,
                    reference_temperature=m.damper.law_reference_temperature,
                    degree=int(m.damper.law_degree),
                )
            )
        except ValueError as exc:
            raise UnitFileError(f"{path}: [damper.coefficients.{name}] {exc}") from None
    return out


def valve_coefficient(unit: Unit, opening):
    """c_v of Eq. (38) at a valve opening, from the unit's table [m^3/(s Pa^0.5)]."""
    t = unit.model.valve.flow_table
    return valve.flow_coefficient(opening, openings=t.opening, coefficients=t.c_v)


def valve_opening(unit: Unit, current):
    """Valve opening at a control current, from the unit's map [m]."""
    cm = unit.model.valve.current_map
    return valve.opening_from_current(current, currents=cm.current, openings=cm.opening)


def damper_coefficients(unit: Unit, temperature):
    """c_w [m^3/(s Pa)], K_w [m^2] and c_h [m^3/(s Pa^0.5)] at any oil temperature [C], from the law."""
    m = unit.model
    kw = dict(nu40=m.oil.nu40, nu100=m.oil.nu100, reference_temperature=m.damper.law_reference_temperature)
    return oil.coefficients_at(temperature, [unit.laws[name] for name in ("c_w", "K_w", "c_h")], **kw)
