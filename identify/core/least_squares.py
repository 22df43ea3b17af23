"""The generic least-squares run every estimator shares: problem, solver, uncertainty.

An estimator (valve, damper, gas spring, a generic damper model) supplies a
:class:`~isu_bench.identify.core.problem.Structure` (its residual, written once), its data as
:class:`~isu_bench.identify.core.problem.Segment` s, and :class:`~isu_bench.identify.core.parameters.ParameterSpec` s
(start values, bounds, which vary, which are fixed with a known covariance).
:func:`least_squares` returns a :class:`Solution` with the estimates, their covariance and
correlation, the identifiability check and the residuals.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from isu_bench.identify.core.parameters import Estimate, ParameterSpec, at_bounds, estimates
from isu_bench.identify.core.problem import CHUNK, Problem, Segment, Structure
from isu_bench.identify.core.solver import SolverReport, levenberg_marquardt
from isu_bench.identify.core.stats import RANK_RATIO, Uncertainty, flagged_correlations, long_run_scores, uncertainty


@dataclass(frozen=True, eq=False)
class Solution:
    """A least-squares solution.

    Attributes
    ----------
    x : numpy.ndarray
        Parameter vector (SI).
    estimates : list of Estimate
    uncertainty : Uncertainty
    report : SolverReport
    residuals : list of numpy.ndarray
        Per segment, in the order given.
    n_observations : int
    n_estimated : int
    hac_lags : int
        Newey-West lags (the largest, when they differ per segment; 0: white residuals).
    """

    specs: tuple
    x: np.ndarray
    estimates: tuple
    uncertainty: Uncertainty
    report: SolverReport
    residuals: tuple
    n_observations: int
    n_estimated: int
    hac_lags: int = 0

    @property
    def names(self) -> list[str]:
        return [s.name for s in self.specs]

    def estimate(self, name: str) -> Estimate:
        return next(e for e in self.estimates if e.name == name)

    def correlation_dict(self) -> dict:
        """The correlation matrix over the estimated parameters, and the flagged pairs."""
        est = [i for i, e in enumerate(self.estimates) if e.vary and e.stderr is not None]
        rho = self.uncertainty.correlation()[np.ix_(est, est)]
        names = [self.specs[i].name for i in est]
        return {
            "parameters": names,
            "matrix": [[None if not np.isfinite(v) else round(float(v), 6) for v in row] for row in rho],
            "flagged": flagged_correlations(rho, names),
        }

    def identifiability_dict(self) -> dict:
        u = self.uncertainty
        weak = [self.specs[i].name for i in u.unidentifiable]
        return {
            "singular_value_ratio": float(u.singular_ratio),
            "rank_deficient": bool(weak),
            "unidentifiable": weak,
            "threshold": RANK_RATIO,
        }


def least_squares(structure: Structure, segments, specs, *, fixed_covariance=None, chunk: int = CHUNK,
                  max_iterations: int = 200, problem: Problem | None = None, hac_lags: int = 0,
                  tolerances: dict | None = None) -> Solution:
    """Fit ``specs`` to the segments' data (see the module notes).

    Parameters
    ----------
    structure : Structure
    segments : list of Segment
        Each segment's ``index`` refers to positions in ``specs``.
    specs : list of ParameterSpec
    fixed_covariance : numpy.ndarray, optional
        Covariance of the fixed parameters, passed on to the estimated ones.
    problem : Problem, optional
        A problem already bound to these segments (reused across calls).
    hac_lags : int or sequence of int
        Newey-West lags for the covariance (0: white residuals, ``s^2 H^-1``); one per
        segment when the segments' residuals are correlated over different lengths.
    tolerances : dict, optional
        The solver's options where they differ from its defaults: ``ftol``, ``xtol``, ``gtol``,
        ``lam0`` (a start near the minimum takes a smaller first damping), ``statistical`` (True:
        stop when the Gauss-Newton step left is below a thousandth of every standard error, for a
        problem whose every evaluation is a simulation).
    """
    specs = tuple(specs)
    problem = problem or Problem(structure, segments, len(specs), chunk=chunk)
    x0 = np.array([s.initial for s in specs])
    lower = np.array([s.lower for s in specs])
    upper = np.array([s.upper for s in specs])
    vary = np.array([s.vary for s in specs])
    scale = np.array([s.scale for s in specs])
    options = dict(tolerances or {})
    if options.pop("statistical", False):
        options["observations"] = problem.n_observations
    x, (cost, g, H), report = levenberg_marquardt(
        problem.normal_equations, x0, lower=lower, upper=upper, vary=vary, scale=scale, max_iterations=max_iterations,
        **options
    )
    bound = at_bounds(specs, x)
    estimated = vary & ~bound
    pieces = problem.residuals_and_jacobians(x)
    meat = None
    if np.max(hac_lags) > 0:
        meat = long_run_scores([(r, J, idx) for (r, J), idx in zip(pieces, problem.local_index())], len(specs), hac_lags)
    unc = uncertainty(H, cost, problem.n_observations, estimated, fixed_covariance=fixed_covariance, meat=meat)
    return Solution(
        specs=specs, x=x, estimates=tuple(estimates(specs, x, unc, bound)), uncertainty=unc, report=report,
        residuals=tuple(r for r, _ in pieces), n_observations=problem.n_observations, n_estimated=int(estimated.sum()),
        hac_lags=int(np.max(hac_lags)),
    )


__all__ = ["ParameterSpec", "Segment", "Solution", "least_squares"]
