"""The least-squares machinery, which knows nothing of dampers, valves or springs.

- :mod:`isu_bench.identify.core.problem`: a model's residual written once (numpy- and casadi-compatible),
  built as a casadi graph over chunks of samples; the data bound to it; the normal equations.
- :mod:`isu_bench.identify.core.solver`: a bounded, scaled Levenberg-Marquardt on those normal equations.
- :mod:`isu_bench.identify.core.stats`: covariance (white or Newey-West), identifiability, fit statistics.
- :mod:`isu_bench.identify.core.parameters`: parameter records before (:class:`ParameterSpec`) and after
  (:class:`Estimate`) the fit.
- :mod:`isu_bench.identify.core.least_squares`: one call from specs and segments to a :class:`Solution`.
- :mod:`isu_bench.identify.core.numbers`: numbers rounded for fit.json.
- :mod:`isu_bench.identify.core.dynamic`: recurrences over samples (dynamic models), simulated by single
  shooting with forward sensitivities, accumulated over chunks, compiled; their normal equations.
- :mod:`isu_bench.identify.core.laws`: a parameter as a law of a numeric condition (a control current).

May import: numpy, scipy, casadi, the standard library. Nothing else of the project.
"""
