"""The registry of force models: one entry per model, looked up by name, its module imported on first use.

The table :data:`MODULES` names each model's kind and the module that defines its entry (as
``MODEL``, a :class:`Model`); the module is imported only when the entry is asked for, as
python-can's interface registry does, so that listing the names (``--help``, the command
line's ``--model`` choices) loads neither numpy nor casadi, and a model module can import this
one without a cycle. A new model is a new module and one line here. This module is the one
place that knows the models by name; the fit (:mod:`isu_bench.identify.fit`) treats every
entry of a kind alike.

The contract of an entry (:class:`Model`)
-----------------------------------------
- ``name``, ``kind`` (``damper``, ``valve`` or ``spring``: what it describes, the same words as
  :data:`isu_bench.rig.programs.registry.MEASURES`), ``title`` (one line), ``description``
  (what the model is and assumes, in plain prose for an engineer: fit.json and the report print
  it), ``equation`` (plain text);
- ``parameters``: :class:`ParameterInfo` per symbol (SI unit, meaning, bounds, what it is
  estimated per, a declared start value where the data do not give one);
- ``applies_to``: the programs whose runs it describes; None (the default) is every program that
  measures what the model describes (``programs.measuring(kind)``, asked when the fit runs), so
  that a new program reaches every model of its kind unchanged; the fit gives the estimator
  exactly those runs (:meth:`Model.records_for`);
- ``dynamic``: it carries a state from sample to sample (its force draws loops, not a curve):
  ``--model auto`` fits the static models first and weighs the dynamic ones against the best of
  them (:func:`dynamic_wins`); it takes laws of the current (``--law``) and predicts other runs;
- ``needs_unit``: it needs the ISU's unit description (geometry, valve, spring), so it is not
  fitted to another damper's runs; ``friction_modes``: the ``--friction`` modes it honours (any
  other fits its own friction);
- ``estimator``: a class with ``from_context(context)`` (a :class:`FitContext`: the unit, the
  spring taken out, the valve fit, the settings, the models already fitted) whose ``fit(records)``
  returns the model's fit record, which offers ``solution`` (the core's
  :class:`~isu_bench.identify.core.least_squares.Solution`), ``pieces`` (per segment the record and
  the mask of its samples), ``measured(record)`` (the force the model was fitted to, whole
  record, N), ``notes``, ``warnings`` and ``method`` (what fit.json's method section adds for it);
- ``summary``: ``summary(fit, residual_points=N)`` (a damper's; the valve's and the spring's take
  their own options) gives fit.json's section for the fit, plain JSON types, in SI (forces in N,
  speeds in m/s, damping coefficients in N s/m), with a ``layout`` key naming the section's shape
  for the tables and the report (``vane``, ``generic``).

A model with its own shape of section (a dynamic model's loops and laws) names a new layout and
gives the report and :func:`isu_bench.identify.result.fit_report` a renderer for it; a model that
reuses a layout needs nothing else. docs/identification.md walks through adding one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from importlib import import_module
from typing import Any, Callable

from isu_bench.rig.programs import registry as programs

# name -> (kind, module defining MODEL); the order is auto's and the --model choices'
MODULES: dict[str, tuple[str, str]] = {
    "isu-vane": ("damper", "isu_bench.identify.models.vane"),
    "piecewise": ("damper", "isu_bench.identify.models.piecewise"),
    "digressive": ("damper", "isu_bench.identify.models.digressive"),
    "lag": ("damper", "isu_bench.identify.models.lag"),
    "maxwell": ("damper", "isu_bench.identify.models.maxwell"),
    "bouc-wen": ("damper", "isu_bench.identify.models.bouc_wen"),
    "spencer": ("damper", "isu_bench.identify.models.spencer"),
    "valve": ("valve", "isu_bench.identify.models.valve"),
    "gas-spring": ("spring", "isu_bench.identify.models.spring"),
}
KINDS = programs.MEASURES  # what a model describes is what a program's runs measure
AUTO = "auto"  # --model auto: every applicable damper model, the best by BIC
# --model auto keeps a dynamic model only where it improves the static choice's NRMSE by this many percentage points:
# a state that buys less than that is not worth its parameters' trade-offs and its simulation
DYNAMIC_MARGIN_PCT = 1.0
# ... and tries them only where the static choice's residual holds a loop worth this many NRMSE points
# (identify.models.dynamic.loop_gain: half the margin, as the screen's estimate is rough)
LOOP_SCREEN_PCT = 0.5
UNIT_DEFAULT = "isu-vane"  # the damper model of an ISU's runs when none is asked for (else auto)


@dataclass(frozen=True)
class ParameterInfo:
    """What a model's parameter is: symbol, SI unit, meaning, physical bounds, and how it is set up.

    Attributes
    ----------
    symbol : str
        The symbol fit.json's records carry (``c_w``, ``F_0``, ``C_LS_c``).
    unit : str
        SI unit, spelled out (``m^3/(s Pa)``).
    description : str
        One line, plain words.
    lower, upper : float
        Physical bounds the fit keeps the parameter inside.
    per : tuple of str
        The conditions the parameter is estimated per (``("temperature",)``, ``()`` for one
        value shared by every run).
    start : float or None
        A start value the model declares [SI]; None where the estimator finds one from the data.
    """

    symbol: str
    unit: str
    description: str
    lower: float = -math.inf
    upper: float = math.inf
    per: tuple = ()
    start: float | None = None

    def to_dict(self) -> dict:
        """fit.json's record of the parameter's definition (infinite bounds as null)."""
        return {"symbol": self.symbol, "unit": self.unit, "description": self.description,
                "lower": self.lower if math.isfinite(self.lower) else None,
                "upper": self.upper if math.isfinite(self.upper) else None,
                "per": list(self.per), "start": self.start}


@dataclass(frozen=True)
class FitContext:
    """What every estimator of a fit may use besides its runs (:meth:`Model.estimator`'s ``from_context``).

    Attributes
    ----------
    unit : isu_bench.rig.unit.Unit or None
        The ISU's description; None for another damper.
    spring : object or None
        The spring taken out of the damping runs (:mod:`isu_bench.identify.models.separation`);
        None without a unit.
    separated : dict or None
        Record path -> the record with the spring and stops taken out
        (:class:`~isu_bench.identify.models.separation.Separated`), computed once for every model.
    valve_fit : object or None
        The valve's fit when valve runs were given.
    cv_source, friction : str
        ``--cv-source`` and ``--friction``.
    temperature_bin : float
        Width of a temperature bin [K].
    smoothing_speed : float
        The friction's smoothing speed v_s [m/s].
    fitted : dict
        Name -> the fit record of each model already fitted to the same runs (a model that starts
        from another's fit finds it here).
    runner : isu_bench.rig.cluster.Runner or None
        Where an estimator runs fits that share nothing (a generic model's groups); None: here.
    laws : dict
        Symbol -> law of the current (``--law``) for the dynamic models' parameters; a model
        takes those of its own parameters.
    """

    unit: Any
    spring: Any
    separated: dict | None
    valve_fit: Any
    cv_source: str
    friction: str
    temperature_bin: float
    smoothing_speed: float
    fitted: dict = field(default_factory=dict)
    runner: Any = None  # where independent fits run (isu_bench.rig.cluster.Runner); None: in this process
    laws: dict = field(default_factory=dict)


@dataclass(frozen=True)
class Model:
    """A registry entry (see the module notes for what each field promises)."""

    name: str
    kind: str
    title: str
    description: str
    equation: str
    parameters: tuple
    estimator: type
    summary: Callable
    applies_to: tuple | None = None
    needs_unit: bool = False
    friction_modes: tuple = ("fit", "none")
    dynamic: bool = False

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"model {self.name!r}: kind {self.kind!r} is not one of {', '.join(KINDS)}")
        if self.applies_to is not None and not self.applies_to:
            raise ValueError(f"model {self.name!r} applies to no program")
        if not hasattr(self.estimator, "from_context"):
            raise ValueError(f"model {self.name!r}: its estimator has no from_context(context)")

    def friction_for(self, asked: str) -> str:
        """The friction mode it fits with when ``asked``: the mode itself where it honours it, else its own (``fit``)."""
        return asked if asked in self.friction_modes else "fit"

    def program_names(self) -> tuple[str, ...]:
        """The programs whose runs it describes: its ``applies_to``, or (None) every program measuring its kind."""
        return programs.measuring(self.kind) if self.applies_to is None else tuple(self.applies_to)

    def records_for(self, records) -> list:
        """The records it describes: those of the programs it applies to (:meth:`program_names`)."""
        return programs.runs_of(records, self.program_names())

    def definition(self) -> dict:
        """fit.json's record of what the model is (method section): name, title, description, equation, parameters."""
        return {"name": self.name, "title": self.title, "description": self.description, "equation": self.equation,
                "parameters": [p.to_dict() for p in self.parameters]}


def names(kind: str | None = None) -> tuple[str, ...]:
    """The registered model names (of one kind), without importing any model."""
    return tuple(n for n, (k, _) in MODULES.items() if kind is None or k == kind)


def model_choices() -> tuple[str, ...]:
    """What ``--model`` takes: :data:`AUTO` and every damper model."""
    return (AUTO, *names("damper"))


def get(name: str) -> Model:
    """The registry entry of ``name``; a ``ValueError`` names the valid names."""
    try:
        _, module = MODULES[name]
    except KeyError:
        raise ValueError(f"no model named {name!r}; the models are {', '.join(MODULES)}") from None
    model = import_module(module).MODEL
    if model.name != name:  # pragma: no cover - a mistake in the table above
        raise RuntimeError(f"{module} defines model {model.name!r}, not {name!r}")
    return model


def sole(kind: str) -> Model:
    """The one model of ``kind`` (the valve's, the spring's)."""
    found = names(kind)
    if len(found) != 1:  # pragma: no cover - a mistake in the table above
        raise RuntimeError(f"the registry holds {len(found)} {kind} models; the fit takes exactly one")
    return get(found[0])


def default_damper(unit_given: bool) -> str:
    """The damper model fitted when none is asked for: :data:`UNIT_DEFAULT` for an ISU's runs, else :data:`AUTO`."""
    return UNIT_DEFAULT if unit_given else AUTO


def dampers(asked: str | None, *, unit_given: bool) -> list[Model]:
    """The damper models to fit: the one asked for, or (:data:`AUTO`) every one the runs allow.

    ``--model auto`` asked for weighs the dynamic models too (each a simulation, ten to a hundred
    times a static fit's time); the default (nothing asked: auto for another damper than an
    ISU) compares the static ones, and the fit says when their residual holds a loop a dynamic
    model could take.

    Raises ``LookupError`` naming the models that can be fitted when the one asked for needs a
    unit and there is none.
    """
    default = asked is None
    asked = asked or default_damper(unit_given)
    if asked == AUTO:  # a dynamic model reads the force as measured, not with an ISU's spring taken out
        return [m for m in map(get, names("damper")) if (unit_given or not m.needs_unit)
                and not (m.dynamic and (unit_given or default))]
    model = get(asked)
    if model.needs_unit and not unit_given:
        others = [n for n in names("damper") if not get(n).needs_unit]
        raise LookupError(f"--model {asked} is the {model.title}: it needs the unit (--unit); for another damper use "
                          f"--model {', '.join(others)} or {AUTO}")
    return [model]


def dynamic_wins(static_nrmse_pct: float, dynamic_nrmse_pct: float) -> bool:
    """Whether a dynamic model's NRMSE [%] beats the static choice's by :data:`DYNAMIC_MARGIN_PCT` points or more."""
    return dynamic_nrmse_pct <= static_nrmse_pct - DYNAMIC_MARGIN_PCT
