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
- :mod:`identify.baseline`: the same damper fit in numpy for scipy (benchmark, checks).
"""

from identify.campaign import FitSettings, fit_runs
from identify.columns import ColumnMapping
from identify.damper import DamperEstimator, DamperFit
from identify.data import ConditionFlags, Record, load_records
from identify.spring import SpringEstimator, SpringFit
from identify.valve import ValveCharacteristic, ValveEstimator, ValveFit

__all__ = [
    "ColumnMapping", "ConditionFlags", "DamperEstimator", "DamperFit", "FitSettings", "Record", "SpringEstimator",
    "SpringFit", "ValveCharacteristic", "ValveEstimator", "ValveFit", "fit_runs", "load_records",
]
