"""Identification of a damper, the valve and the gas spring from bench runs, with uncertainties.

Rooms, in the order the data flow through them:

- :mod:`isu_bench.identify.io`: run files and a bench's own CSVs in, checked, in SI (column mapping and
  units, conditions and where each came from), conditioned (signs, zero, steady window,
  frequency, speed, temperature per cycle), temperature bins; fit.json;
- :mod:`isu_bench.identify.models`: one module per model of the force, each an entry of the registry
  (:mod:`isu_bench.identify.models.registry`): the ISU's vane damper (``isu-vane``, Eq. (43)), the valve
  (``valve``, Eq. (38)), the gas spring (``gas-spring``, Eq. (10)-(19)), and generic damper
  laws for any damper (``piecewise``, ``digressive``);
- :mod:`isu_bench.identify.core`: the least-squares machinery, which knows no damper (casadi residuals
  and normal equations, the bounded Levenberg-Marquardt, covariance and statistics);
- :mod:`isu_bench.identify.fit`: the fit of a set of runs (``isu identify fit``), its model comparison,
  and :mod:`isu_bench.identify.result`: its frozen result with ``fit_report()``;
- :mod:`isu_bench.identify.adequacy`: whether a fit can be vouched for (worse than a constant, parameters
  run away, poor fits named);
- :mod:`isu_bench.identify.characterize`: the dyno sheet without a model (``isu identify characterize``);
- :mod:`isu_bench.identify.tables`: Tables 3, 4 and 9 beside the paper's, the stiffness table, the dyno
  sheet and a generic model's parameters;
- :mod:`isu_bench.identify.choices`, :mod:`isu_bench.identify.errors`: the settings' choices (light enough for the
  command line's ``--help``) and the errors a user can cause.

Dependencies point one way: ``io`` and ``core`` import nothing of the models; the models import
``core`` and ``io``; :mod:`isu_bench.identify.fit` composes them; the tables read fit.json only.

The names below are imported on first use (PEP 562), so that ``import identify.choices`` (the
command line's ``--help``) loads neither numpy nor casadi.
"""

from importlib import import_module

_EXPORTS = {
    "FitSettings": "isu_bench.identify.fit", "fit_runs": "isu_bench.identify.fit", "FitResult": "isu_bench.identify.result",
    "ColumnMapping": "isu_bench.identify.io.columns", "ConditionFlags": "isu_bench.identify.io.records", "Record": "isu_bench.identify.io.records",
    "load_records": "isu_bench.identify.io.records", "read_fit": "isu_bench.identify.io.fitfile",
    "DamperEstimator": "isu_bench.identify.models.vane", "DamperFit": "isu_bench.identify.models.vane",
    "SpringEstimator": "isu_bench.identify.models.spring", "SpringFit": "isu_bench.identify.models.spring",
    "ValveCharacteristic": "isu_bench.identify.models.valve", "ValveEstimator": "isu_bench.identify.models.valve",
    "ValveFit": "isu_bench.identify.models.valve", "build_tables": "isu_bench.identify.tables.build",
    "ConditioningSettings": "isu_bench.identify.io.conditioning", "characterisation": "isu_bench.identify.characterize",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name):
    if name in _EXPORTS:
        value = getattr(import_module(_EXPORTS[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'isu_bench.identify' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_EXPORTS))
