"""The registry of force models: one entry per model, looked up by name, its module imported on first use.

An entry (:class:`Model`) says what a model is and how the fit uses it: its name (what
``--model`` and fit.json call it), the kind of data it describes (``damper``, ``valve``,
``spring``), the equation it implements, its parameters with units and bounds
(:class:`ParameterInfo`), its casadi residual (a :class:`~isu_bench.identify.core.problem.Structure`
factory), how it finds start values, its estimator and its summary for fit.json.

The table :data:`MODULES` names the module that defines each entry (as ``MODEL``); the module
is imported only when the entry is asked for, as python-can's interface registry does, so that
listing the names (``--help``) loads neither numpy nor casadi, and a model module can import
this one without a cycle. A new model is a new module and one line here.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass, field
from importlib import import_module
from typing import Callable

MODULES: dict[str, str] = {
    "isu-vane": "isu_bench.identify.models.vane",
    "valve": "isu_bench.identify.models.valve",
    "gas-spring": "isu_bench.identify.models.spring",
    "piecewise": "isu_bench.identify.models.piecewise",
    "digressive": "isu_bench.identify.models.digressive",
    "lag": "isu_bench.identify.models.lag",
    "maxwell": "isu_bench.identify.models.maxwell",
    "bouc-wen": "isu_bench.identify.models.bouc_wen",
    "spencer": "isu_bench.identify.models.spencer",
}

KINDS = ("damper", "valve", "spring", "dynamic")  # dynamic: a damper model with a state (loops)


@dataclass(frozen=True)
class ParameterInfo:
    """What a model's parameter is: symbol, SI unit, meaning and physical bounds.

    Attributes
    ----------
    symbol : str
        The symbol fit.json's records carry (``c_w``, ``F_0``, ``C_LS_c``).
    unit : str
        SI unit, spelled out (``m^3/(s Pa)``).
    description : str
        One line.
    lower, upper : float
        Physical bounds the fit keeps the parameter inside.
    per : tuple of str
        The conditions the parameter is estimated per (``("temperature",)``, ``()`` for one
        value shared by every run).
    """

    symbol: str
    unit: str
    description: str
    lower: float = -math.inf
    upper: float = math.inf
    per: tuple = ()


@dataclass(frozen=True)
class Model:
    """A registry entry (see the module notes).

    Attributes
    ----------
    name : str
    kind : str
        One of :data:`KINDS`.
    title : str
    equation : str
        The equation it implements and where it comes from.
    parameters : tuple of ParameterInfo
    structure : callable
        ``structure(**constants) -> Structure``: the casadi residual, built once per structure.
    start : callable
        How the estimator finds its start values (a function of the data).
    estimator : type
        Settings in ``__init__``, ``fit(...)`` returns the model's fit record.
    summary : callable
        ``summary(fit, **options) -> dict``: fit.json's section for a fit of this model.
    applies_to : tuple of str
        Programs whose runs it describes.
    """

    name: str
    kind: str
    title: str
    equation: str
    parameters: tuple
    structure: Callable
    start: Callable
    estimator: type
    summary: Callable
    applies_to: tuple = field(default=())

    def parameter(self, symbol: str) -> ParameterInfo:
        return next(p for p in self.parameters if p.symbol == symbol)

    @property
    def notes(self) -> str:
        """The model module's notes (its docstring) as one paragraph, for fit.json's method section."""
        return " ".join((sys.modules[self.estimator.__module__].__doc__ or "").split())


def names(kind: str | None = None) -> tuple[str, ...]:
    """The registered model names (of one kind: imports the modules to learn their kinds)."""
    if kind is None:
        return tuple(MODULES)
    return tuple(n for n in MODULES if get(n).kind == kind)


def get(name: str) -> Model:
    """The registry entry of ``name``; a ``ValueError`` names the valid names."""
    try:
        module = MODULES[name]
    except KeyError:
        raise ValueError(f"no model named {name!r}; the models are {', '.join(MODULES)}") from None
    model = import_module(module).MODEL
    if model.name != name:  # pragma: no cover - a mistake in the table above
        raise RuntimeError(f"{module} defines model {model.name!r}, not {name!r}")
    return model
