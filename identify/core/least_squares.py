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
from scipy import special as _special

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


def joined(solutions) -> Solution:
    """Solutions of independent problems (no parameter shared, no sample shared) as one block-diagonal solution.

    What one least-squares run over all the problems at once would report, but for the
    solver's path: parameters, estimates and residuals laid end to end, the covariance
    block-diagonal (zero between problems, NaN where a parameter has no uncertainty), the
    residual variance pooled over the degrees of freedom, the solver's iterations the largest
    and its evaluations and cost summed, converged only when every one did. Each block keeps
    its own identifiability (the smallest of the blocks' singular-value ratios is the
    whole's): a weak group is not hidden by a strong one. Used to fit a generic damper's groups
    as separate tasks and report them as one fit.
    """
    solutions = list(solutions)
    if len(solutions) == 1:
        return solutions[0]
    sizes = [len(s.specs) for s in solutions]
    offsets = np.concatenate([[0], np.cumsum(sizes)])
    n = int(offsets[-1])
    cov = np.full((n, n), np.nan)
    finite = np.zeros(n, dtype=bool)
    for s, a in zip(solutions, offsets):
        c = s.uncertainty.covariance
        cov[a : a + c.shape[0], a : a + c.shape[0]] = c
        finite[a : a + c.shape[0]] = np.isfinite(np.diag(c))
    for (a, b), (c, d) in ((p, q) for p in zip(offsets[:-1], offsets[1:]) for q in zip(offsets[:-1], offsets[1:])
                           if p != q):
        block = np.zeros((b - a, d - c))
        block[~finite[a:b], :] = np.nan
        block[:, ~finite[c:d]] = np.nan
        cov[a:b, c:d] = block
    units = [s.uncertainty for s in solutions]
    dof = max(sum(s.n_observations for s in solutions) - sum(s.n_estimated for s in solutions), 1)
    sigma2 = sum(u.sigma2 * u.dof for u in units) / dof
    unc = Uncertainty(
        covariance=cov, sigma2=float(sigma2), dof=dof, t95=float(_special.stdtrit(dof, 0.975)),
        singular_ratio=float(min(u.singular_ratio for u in units)),
        singular_values=np.sort(np.concatenate([np.asarray(u.singular_values, float) for u in units]))[::-1],
        unidentifiable=tuple(int(i + a) for u, a in zip(units, offsets) for i in u.unidentifiable),
        iid_stderr=np.concatenate([np.asarray(u.iid_stderr, float) for u in units]),
        method=units[0].method if len({u.method for u in units}) == 1 else "mixed",
    )
    reports = [s.report for s in solutions]
    unconverged = [r.message for r in reports if not r.converged]
    report = SolverReport(
        method=reports[0].method, iterations=max(r.iterations for r in reports),
        evaluations=sum(r.evaluations for r in reports), converged=not unconverged,
        message="; ".join(dict.fromkeys(unconverged)) if unconverged else reports[0].message,
        cost=float(sum(r.cost for r in reports)), gradient_cosine=_largest(r.gradient_cosine for r in reports), newton_step=_largest(r.newton_step for r in reports),
    )
    return Solution(
        specs=tuple(p for s in solutions for p in s.specs), x=np.concatenate([s.x for s in solutions]),
        estimates=tuple(e for s in solutions for e in s.estimates), uncertainty=unc, report=report,
        residuals=tuple(r for s in solutions for r in s.residuals),
        n_observations=sum(s.n_observations for s in solutions), n_estimated=sum(s.n_estimated for s in solutions),
        hac_lags=max(s.hac_lags for s in solutions),
    )


def _largest(values) -> float:
    finite = [float(v) for v in values if v is not None and np.isfinite(v)]
    return max(finite) if finite else float("nan")


__all__ = ["ParameterSpec", "Segment", "Solution", "joined", "least_squares"]
