"""Identification of the vane damper and the valve from bench runs (issue 4).

Layout, in the order the data flow through it:

- :mod:`identify.columns`, :mod:`identify.data`: run files and third-party CSVs in,
  checked, in SI (column mapping, units, datetime stamps, conditions and their sources);
- :mod:`identify.binning`: temperature bins (drifting runs cut into pieces);
- :mod:`identify.separation`: the damping force separated from spring, stops (and how
  friction is handled), the wheel speed and its noise;
- :mod:`identify.problem`, :mod:`identify.solver`, :mod:`identify.stats`,
  :mod:`identify.estimate`: the casadi least-squares core (built once per model
  structure, data as inputs), the bounded Levenberg-Marquardt, uncertainty and statistics;
- :mod:`identify.valve`, :mod:`identify.damper`: the estimators (settings in ``__init__``,
  ``fit()`` returns a frozen result);
- :mod:`identify.summaries`, :mod:`identify.campaign`, :mod:`identify.fitfile`: what a fit
  derives, fit.json;
- :mod:`identify.tables`, :mod:`identify.text`: Tables 3, 4 and 9, the terminal report;
- :mod:`identify.baseline`: the same damper fit in numpy for scipy (benchmark, checks).

A later estimator (the gas spring of issue 6) plugs into the same core: a
:class:`~identify.problem.Structure` with its residual, segments per pre-charge and
frequency, parameter specs; its result can then replace the unit's spring in
:mod:`identify.separation`.
"""

from identify.campaign import FitSettings, fit_runs
from identify.columns import ColumnMapping
from identify.damper import DamperEstimator, DamperFit
from identify.data import ConditionFlags, Record, load_records
from identify.valve import ValveCharacteristic, ValveEstimator, ValveFit

__all__ = [
    "ColumnMapping", "ConditionFlags", "DamperEstimator", "DamperFit", "FitSettings", "Record", "ValveCharacteristic",
    "ValveEstimator", "ValveFit", "fit_runs", "load_records",
]
