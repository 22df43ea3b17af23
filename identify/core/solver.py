"""A bounded, scaled Levenberg-Marquardt on normal equations (casadi's J^T J and J^T r).

The residuals stay inside casadi (:mod:`isu_bench.identify.core.problem`); the solver sees only the
normal equations of the parameters, a few dozen numbers. Each iteration solves

    (H_ff + lambda diag(H_ff)) delta_f = -g_f

over the free parameters f (those that vary and are not held at a bound by a gradient
pointing outwards), shortens it to a trust region on each parameter's relative change (at
first no parameter moves by more than its own size; the region doubles when the cost fell as
predicted over a shortened step, halves when a shortened step failed), clips it to the
bounds, and accepts it when the cost falls as the quadratic model predicts (Nielsen's update
of lambda). Without the region a parameter along a nearly flat direction can run off to
1e47 in one step and leave the fit on a plateau (NIST's BoxBOD from its first start). Marquardt's diagonal makes the
step independent of the parameters' units, so no manual scaling is needed for the step;
the parameters' typical scales serve the convergence test.

It stops when the relative fall of the cost and its prediction are both below ``ftol``,
the scaled step is below ``xtol``, or the largest cosine between the residual and a free
Jacobian column (MINPACK's gtol) is below ``gtol``.

Stopping is not converging. A step whose cost or normal equations are not finite is
rejected like one that raises the cost; when none lowers the cost (lambda grows until the
step vanishes) or the steps become negligible, the point is reported as a minimum only if

- the gradient cosine is at most :data:`CONVERGED_COSINE` (1e-6), or
- the Gauss-Newton step from it, ``-H_ff^-1 g_f``, moves no parameter by more than
  :data:`ROUNDING_STEP` (1e-10) of its size (its magnitude, or its scale where that is
  larger), relative per parameter as ``xtol`` is: the residual is then at its rounding floor,
  where the cosine means nothing (noise-free data).

Given the number of observations (``observations``: a fit whose every evaluation is a
simulation asks for it), the solver also stops, converged, when the Gauss-Newton step left is
below :data:`STATISTICAL_STEP` (1e-2) of every free parameter's standard error
(``sigma^2 = 2 cost / (n - p)`` times the diagonal of ``H_ff^-1``, the white-noise error, which
a correlated residual's Newey-West error exceeds several times): further iterations cannot move
an estimate by a hundredth of its uncertainty; and when the sum of squares fell by less than :data:`STATISTICAL_FALL` (1e-2) of the residual variance sigma^2
in :data:`FLAT_EVALUATIONS` (3) evaluations in a row from an accepted step on (a rejected trial counts
only once an accepted step found the plateau: before, it is a step too long, not a minimum) (a change of the
log-likelihood of 0.005 each: all a damped step along a valley gains on a model that leaves a
structured residual, where the Gauss-Newton step stays long because its linearisation is poor;
a fit to the MR campaign's 280,000 samples spent 19 of its 29 evaluations there). The first
is Bates and Watts' relative-offset test (1981; R's ``nls`` stops on it) per parameter. On a model that leaves a large, structured
residual (a Bouc-Wen loop fitted to a Spencer damper's) Gauss-Newton converges only linearly,
and the cosine test alone took 20 evaluations of a 280,000-sample simulation past the point
where the cost had stopped changing in its eighth digit.

Otherwise the report says the solver stalled (``converged`` false), and the fit warns. On
the paper's campaigns with the bench's noise the fits end at cosines of 1e-13 to 1e-9 (valve,
damper, gas spring, law m(f)); on ideal sensors the residual is rounding, the cosine up to
0.35, and the Gauss-Newton step 1e-17 to 3e-15: three and five orders inside the thresholds.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from isu_bench.identify.core.numbers import finite_or_none

START_RADIUS = 1.0  # the first step changes no parameter by more than its size (or its scale, if larger)
MIN_RADIUS, MAX_RADIUS = 1e-12, 1e6  # the trust region's relative radius stays within these
CONVERGED_COSINE = 1e-6  # gradient cosine below which a stop for a vanishing step or fall is a minimum
ROUNDING_STEP = 1e-10  # relative Gauss-Newton step below which the residual is at its rounding floor
STATISTICAL_STEP = 1e-2  # Gauss-Newton step left, in standard errors, below which more iterations change nothing
STATISTICAL_FALL = 1e-2  # a fall of the sum of squares, in residual variances, below which a step changed nothing
FLAT_EVALUATIONS = 3  # evaluations in a row on a plateau (from its first accepted step) that fell less than that


@dataclass(frozen=True)
class SolverReport:
    """How the solver ended."""

    method: str
    iterations: int
    evaluations: int
    converged: bool
    message: str
    cost: float
    gradient_cosine: float
    newton_step: float = 0.0  # the Gauss-Newton step at the end, relative to the parameters' scales
    step_in_standard_errors: float | None = None  # that step over the parameters' standard errors (when n is known)

    def to_dict(self) -> dict:
        out = {
            "method": self.method, "iterations": self.iterations, "evaluations": self.evaluations,
            "converged": self.converged, "message": self.message, "cost": finite_or_none(self.cost),
            "gradient_cosine": finite_or_none(self.gradient_cosine), "newton_step": finite_or_none(self.newton_step),
        }
        if self.step_in_standard_errors is not None:
            out["step_in_standard_errors"] = finite_or_none(self.step_in_standard_errors)
        return out


def free_set(x, g, lower, upper, vary):
    """Parameters the next step may move: varying, and not pushed against a bound they sit on."""
    at_lower = (x <= lower) & (g > 0)
    at_upper = (x >= upper) & (g < 0)
    return vary & ~at_lower & ~at_upper


def levenberg_marquardt(evaluate, x0, *, lower, upper, vary, scale, max_iterations=200, ftol=1e-12, xtol=1e-12,
                        gtol=1e-12, lam0=1e-3, observations: int | None = None,
                        statistical_tolerance: float = STATISTICAL_STEP):
    """Minimise ``1/2 |r(x)|^2`` given ``evaluate(x) -> (cost, J^T r, J^T J)``.

    Parameters
    ----------
    evaluate : callable
    x0 : array_like
        Start, inside the bounds.
    lower, upper : array_like
        Bounds (-inf/inf for none).
    vary : array_like of bool
        False holds a parameter at its start.
    scale : array_like
        Typical magnitude of each parameter (for the step-size test).
    observations : int, optional
        The number of residuals: enables the statistical stop (below ``statistical_tolerance``
        standard errors, :data:`STATISTICAL_STEP` by default).

    Returns
    -------
    (numpy.ndarray, tuple, SolverReport)
        The solution, ``(cost, g, H)`` there, and the report.
    """
    lower, upper = np.asarray(lower, float), np.asarray(upper, float)
    vary, scale = np.asarray(vary, bool), np.asarray(scale, float)
    x = np.clip(np.asarray(x0, dtype=float), lower, upper)
    cost, g, H = evaluate(x)
    evaluations, lam, nu, radius = 1, lam0, 2.0, START_RADIUS
    message, converged = "the largest number of iterations was reached", False
    iteration = 0
    if not _finite(cost, g, H):
        return x, (cost, g, H), _report(0, evaluations, False, "the cost or its normal equations are not finite at the "
                                        "start values", cost, np.nan, np.nan)
    stop = None  # a stop for a vanishing step or fall: a minimum only by the tests of the module notes
    flat = 0  # evaluations in a row on a plateau whose fall was below STATISTICAL_FALL residual variances
    for iteration in range(1, max_iterations + 1):
        free = free_set(x, g, lower, upper, vary)
        if not free.any():
            message, converged = "every parameter is fixed or held at a bound", True
            break
        cosine = gradient_cosine(g, H, cost, free)
        if cosine <= gtol or cost == 0.0:
            message, converged = "the residual is orthogonal to the Jacobian (gtol)", True
            break
        if observations is not None and iteration > 1 and \
                statistical_step(x, g, H, cost, free, lower, upper, observations) <= statistical_tolerance:
            message, converged = (f"the Gauss-Newton step left is below {statistical_tolerance:g} of every parameter's "
                                  f"standard error"), True
            break
        # in the units of the Jacobian's column norms, where Marquardt's diagonal is the identity
        norm = 1.0 / np.sqrt(np.maximum(np.diag(H)[free], 1e-300))
        Hn = H[np.ix_(free, free)] * norm[:, None] * norm[None, :]
        gn = g[free] * norm
        eye = np.eye(len(gn))
        while True:
            try:
                step_f = norm * np.linalg.solve(Hn + lam * eye, -gn)
            except np.linalg.LinAlgError:
                lam *= nu
                nu *= 2
                continue
            step = np.zeros_like(x)
            step[free] = step_f
            reach = float(np.max(_relative(step, x, scale)))
            if reach > radius:  # a trust region on the relative change: no parameter runs off in one step
                step *= radius / reach
            x_new = np.clip(x + step, lower, upper)
            delta = x_new - x
            predicted = -(g @ delta + 0.5 * delta @ H @ delta)
            cost_new, g_new, H_new = evaluate(x_new)
            evaluations += 1
            finite = _finite(cost_new, g_new, H_new)
            actual = cost - cost_new if finite else np.nan
            rho = actual / predicted if predicted > 0 and finite else -1.0
            if observations is not None and finite:  # did the sum of squares 2 cost fall by 1e-2 sigma^2 or more?
                dof = max(int(observations) - int(np.count_nonzero(free)), 1)
                if rho > 1e-4:  # an accepted step
                    flat = flat + 1 if actual <= STATISTICAL_FALL * cost / dof else 0
                elif flat > 0:  # a rejected trial on a plateau already reached
                    flat += 1
                if flat >= FLAT_EVALUATIONS:
                    if rho > 1e-4:
                        x, cost, g, H = x_new, cost_new, g_new, H_new
                    small_step, small_fall = False, "statistical"
                    break
            if rho > 1e-4:
                small_step = bool(np.max(_relative(delta, x, scale)) <= xtol)
                if rho > 0.75 and reach > radius:  # the model held over the whole clipped step: widen the region
                    radius = min(2.0 * radius, MAX_RADIUS)
                small_fall = abs(actual) <= ftol * cost and predicted <= ftol * cost
                x, cost, g, H = x_new, cost_new, g_new, H_new
                lam *= max(1.0 / 3.0, 1.0 - (2.0 * rho - 1.0) ** 3)
                nu = 2.0
                break
            if predicted <= ftol * cost and abs(actual) <= 10 * ftol * cost:
                small_step, small_fall = False, True  # at the floor of the cost's rounding
                break
            lam *= nu
            nu *= 2
            if reach > radius:  # the clipped step failed too: the region shrinks with the damping
                radius = max(0.5 * radius, MIN_RADIUS)
            if lam > 1e16:
                small_step, small_fall = None, None
                break
        if small_fall is None:
            stop = "no step lowers the cost any further (machine precision)"
            break
        if small_fall == "statistical":
            message, converged = (f"the sum of squares fell by less than {STATISTICAL_FALL:g} of the residual variance "
                                  f"in {FLAT_EVALUATIONS} evaluations in a row (a change of likelihood that decides "
                                  f"nothing)"), True
            break
        if small_fall:
            stop = "the cost stopped falling (ftol)"
            break
        if small_step:
            stop = "the step became negligible (xtol)"
            break
    free = free_set(x, g, lower, upper, vary)
    cosine = gradient_cosine(g, H, cost, free)
    newton = _newton_step(x, g, H, free, lower, upper, scale)
    in_se = None if observations is None else statistical_step(x, g, H, cost, free, lower, upper, observations)
    if stop is not None:
        converged = cosine <= CONVERGED_COSINE or newton <= ROUNDING_STEP or (in_se is not None and
                                                                              in_se <= statistical_tolerance)
        message = stop if converged else (
            f"stalled: {stop}, but the gradient is not zero (cosine {cosine:.2g} > {CONVERGED_COSINE:g}) and the "
            f"Gauss-Newton step would move the parameters by {newton:.2g} of their scale (> {ROUNDING_STEP:g})"
        )
    return x, (cost, g, H), _report(iteration, evaluations, converged, message, cost, cosine, newton, in_se)


def _report(iterations, evaluations, converged, message, cost, cosine, newton, in_se=None) -> SolverReport:
    return SolverReport(
        method="Levenberg-Marquardt on casadi normal equations (bounded, Marquardt-scaled)",
        iterations=iterations, evaluations=evaluations, converged=bool(converged), message=message, cost=float(cost),
        gradient_cosine=float(cosine), newton_step=float(newton),
        step_in_standard_errors=None if in_se is None else float(in_se),
    )


def statistical_step(x, g, H, cost, free, lower, upper, observations: int) -> float:
    """The Gauss-Newton step from x (clipped to the bounds) in units of each free parameter's (white-noise) standard
    error, the largest."""
    p = int(np.count_nonzero(free))
    dof = int(observations) - p
    if p == 0:
        return 0.0
    if dof <= 0 or not cost > 0:
        return float("inf")
    norm = 1.0 / np.sqrt(np.maximum(np.diag(H)[free], 1e-300))
    Hn = H[np.ix_(free, free)] * norm[:, None] * norm[None, :]
    inverse = np.linalg.pinv(Hn)
    step = np.zeros_like(x)
    step[free] = norm * (inverse @ (-g[free] * norm))
    delta = (np.clip(x + step, lower, upper) - x)[free]
    se = norm * np.sqrt(np.maximum(2.0 * cost / dof * np.diag(inverse), 1e-300))
    return float(np.max(np.abs(delta) / se))


def _finite(cost, g, H) -> bool:
    return bool(np.isfinite(cost) and np.all(np.isfinite(g)) and np.all(np.isfinite(H)))


def _relative(step, x, scale) -> np.ndarray:
    """Each parameter's step relative to its size: its magnitude, or its typical scale where it is smaller.

    Per parameter, so that one parameter grown large (or running off along a flat direction)
    cannot make another's step look negligible.
    """
    return np.abs(step) / (np.abs(x) + scale)


def _newton_step(x, g, H, free, lower, upper, scale) -> float:
    """The Gauss-Newton step from x (inside the bounds), relative to each parameter as the xtol test is."""
    if not free.any():
        return 0.0
    norm = 1.0 / np.sqrt(np.maximum(np.diag(H)[free], 1e-300))
    Hn = H[np.ix_(free, free)] * norm[:, None] * norm[None, :]
    step = np.zeros_like(x)
    step[free] = norm * np.linalg.lstsq(Hn, -g[free] * norm, rcond=None)[0]  # least norm where H is singular
    delta = np.clip(x + step, lower, upper) - x
    return float(np.max(_relative(delta, x, scale)))


def gradient_cosine(g, H, cost, free) -> float:
    """The largest cosine between the residual and a free Jacobian column (MINPACK's gtol test)."""
    if not free.any() or cost <= 0:
        return 0.0
    denom = np.sqrt(np.maximum(np.diag(H)[free], 1e-300) * 2.0 * cost)
    return float(np.max(np.abs(g[free]) / denom))
