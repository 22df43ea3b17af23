"""Identification of a damper, the valve and the gas spring from bench runs, with uncertainties.

Rooms, in the order the data flow through them:

- :mod:`identify.io`: run files and a bench's own CSVs in, checked, in SI (column mapping and
  units, conditions and where each came from), conditioned (signs, zero, steady window,
  frequency, speed, temperature per cycle), temperature bins; fit.json;
- :mod:`identify.models`: one module per model of the force, each an entry of the registry
  (:mod:`identify.models.registry`): the ISU's vane damper (``isu-vane``, Eq. (43)), the valve
  (``valve``, Eq. (38)), the gas spring (``gas-spring``, Eq. (10)-(19)), and generic damper
  laws for any damper (``piecewise``, ``digressive``);
- :mod:`identify.core`: the least-squares machinery, which knows no damper (casadi residuals
  and normal equations, the bounded Levenberg-Marquardt, covariance and statistics);
- :mod:`identify.fit`: the fit of a set of runs (``isu identify fit``), its model comparison,
  and :mod:`identify.result`: its frozen result with ``fit_report()``;
- :mod:`identify.adequacy`: whether a fit can be vouched for (worse than a constant, parameters
  run away, poor fits named);
- :mod:`identify.characterize`: the dyno sheet without a model (``isu identify characterize``);
- :mod:`identify.tables`: Tables 3, 4 and 9 beside the paper's, the stiffness table, the dyno
  sheet and a generic model's parameters;
- :mod:`identify.choices`, :mod:`identify.errors`: the settings' choices (light enough for the
  command line's ``--help``) and the errors a user can cause.

Dependencies point one way: ``io`` and ``core`` import nothing of the models; the models import
``core`` and ``io``; :mod:`identify.fit` composes them; the tables read fit.json only.

The names below are imported on first use (PEP 562), so that ``import identify.choices`` (the
command line's ``--help``) loads neither numpy nor casadi.
"""

from importlib import import_module

_EXPORTS = {
    "FitSettings": "identify.fit", "fit_runs": "identify.fit", "FitResult": "identify.result",
    "ColumnMapping": "identify.io.columns", "ConditionFlags": "identify.io.records", "Record": "identify.io.records",
    "load_records": "identify.io.records", "read_fit": "identify.io.fitfile",
    "DamperEstimator": "identify.models.vane", "DamperFit": "identify.models.vane",
    "SpringEstimator": "identify.models.spring", "SpringFit": "identify.models.spring",
    "ValveCharacteristic": "identify.models.valve", "ValveEstimator": "identify.models.valve",
    "ValveFit": "identify.models.valve", "build_tables": "identify.tables.build",
    "ConditioningSettings": "identify.io.conditioning", "characterisation": "identify.characterize",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name):
    if name in _EXPORTS:
        value = getattr(import_module(_EXPORTS[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'identify' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_EXPORTS))
