"""Identification of the vane damper, the valve and the gas spring from bench runs (issues 4 and 6).

Layout, in the order the data flow through it:

- :mod:`identify.columns`, :mod:`identify.data`: run files and third-party CSVs in,
  checked, in SI (column mapping, units, datetime stamps, conditions and their sources);
- :mod:`identify.binning`: temperature bins (drifting runs cut into pieces);
- :mod:`identify.separation`: the damping force separated from spring, stops (and how
  friction is handled), the wheel speed and its noise;
- :mod:`identify.problem`, :mod:`identify.solver`, :mod:`identify.stats`,
  :mod:`identify.estimate`: the casadi least-squares core (built once per model
  structure, data as inputs), the bounded Levenberg-Marquardt, uncertainty and statistics;
- :mod:`identify.valve`, :mod:`identify.damper`, :mod:`identify.spring`: the estimators
  (settings in ``__init__``, ``fit()`` returns a frozen result);
- :mod:`identify.summaries`, :mod:`identify.spring_summary`, :mod:`identify.campaign`,
  :mod:`identify.fitfile`: what a fit derives (the spring's law m(f) and the spring the
  damper fit then takes out), fit.json;
- :mod:`identify.tables`, :mod:`identify.spring_tables`, :mod:`identify.text`: Tables 3, 4
  and 9, the stiffness table, the terminal report;
- :mod:`identify.baseline`: the same damper fit in numpy for scipy (benchmark, checks);
- :mod:`identify.choices`: the settings' choices, light enough for the command line.

The names below are imported on first use (PEP 562), so that ``import identify.choices``
(the command line's ``--help``) loads neither numpy nor casadi.
"""

from importlib import import_module

_EXPORTS = {
    "FitSettings": "identify.campaign", "fit_runs": "identify.campaign", "ColumnMapping": "identify.columns",
    "DamperEstimator": "identify.damper", "DamperFit": "identify.damper", "ConditionFlags": "identify.data",
    "Record": "identify.data", "load_records": "identify.data", "SpringEstimator": "identify.spring",
    "SpringFit": "identify.spring", "ValveCharacteristic": "identify.valve", "ValveEstimator": "identify.valve",
    "ValveFit": "identify.valve",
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
