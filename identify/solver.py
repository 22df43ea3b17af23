"""A bounded, scaled Levenberg-Marquardt on normal equations (casadi's J^T J and J^T r).

The residuals stay inside casadi (:mod:`identify.problem`); the solver sees only the
normal equations of the parameters, a few dozen numbers. Each iteration solves

    (H_ff + lambda diag(H_ff)) delta_f = -g_f

over the free parameters f (those that vary and are not held at a bound by a gradient
pointing outwards), clips the step to the bounds, and accepts it when the cost falls as
the quadratic model predicts (Nielsen's update of lambda). Marquardt's diagonal makes the
step independent of the parameters' units, so no manual scaling is needed for the step;
the parameters' typical scales serve the convergence test.

It stops when the relative fall of the cost and its prediction are both below ``ftol``,
the scaled step is below ``xtol``, or the largest cosine between the residual and a free
Jacobian column (MINPACK's gtol) is below ``gtol``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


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

    def to_dict(self) -> dict:
        return {
            "method": self.method, "iterations": self.iterations, "evaluations": self.evaluations,
            "converged": self.converged, "message": self.message, "cost": self.cost,
            "gradient_cosine": self.gradient_cosine,
        }


def free_set(x, g, lower, upper, vary):
    """Parameters the next step may move: varying, and not pushed against a bound they sit on."""
    at_lower = (x <= lower) & (g > 0)
    at_upper = (x >= upper) & (g < 0)
    return vary & ~at_lower & ~at_upper


def levenberg_marquardt(evaluate, x0, *, lower, upper, vary, scale, max_iterations=200, ftol=1e-12, xtol=1e-12,
                        gtol=1e-12, lam0=1e-3):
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

    Returns
    -------
    (numpy.ndarray, tuple, SolverReport)
        The solution, ``(cost, g, H)`` there, and the report.
    """
    lower, upper = np.asarray(lower, float), np.asarray(upper, float)
    vary, scale = np.asarray(vary, bool), np.asarray(scale, float)
    x = np.clip(np.asarray(x0, dtype=float), lower, upper)
    cost, g, H = evaluate(x)
    evaluations, lam, nu = 1, lam0, 2.0
    message, converged = "the largest number of iterations was reached", False
    iteration = 0
    cosine = _cosine(g, H, cost, free_set(x, g, lower, upper, vary))
    for iteration in range(1, max_iterations + 1):
        free = free_set(x, g, lower, upper, vary)
        if not free.any():
            message, converged = "every parameter is fixed or held at a bound", True
            break
        cosine = _cosine(g, H, cost, free)
        if cosine <= gtol or cost == 0.0:
            message, converged = "the residual is orthogonal to the Jacobian (gtol)", True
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
            x_new = np.clip(x + step, lower, upper)
            delta = x_new - x
            predicted = -(g @ delta + 0.5 * delta @ H @ delta)
            cost_new, g_new, H_new = evaluate(x_new)
            evaluations += 1
            actual = cost - cost_new
            rho = actual / predicted if predicted > 0 else -1.0
            if rho > 1e-4 and np.isfinite(cost_new):
                small_step = np.max(np.abs(delta) / scale) <= xtol * (1.0 + np.max(np.abs(x) / scale))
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
            if lam > 1e16:
                small_step, small_fall = None, None
                break
        if small_fall is None:
            message, converged = "no step lowers the cost any further (machine precision)", True
            break
        if small_fall:
            message, converged = "the cost stopped falling (ftol)", True
            break
        if small_step:
            message, converged = "the step became negligible (xtol)", True
            break
    cosine = _cosine(g, H, cost, free_set(x, g, lower, upper, vary))
    report = SolverReport(
        method="Levenberg-Marquardt on casadi normal equations (bounded, Marquardt-scaled)",
        iterations=iteration, evaluations=evaluations, converged=converged, message=message, cost=float(cost),
        gradient_cosine=float(cosine),
    )
    return x, (cost, g, H), report


def _cosine(g, H, cost, free) -> float:
    if not free.any() or cost <= 0:
        return 0.0
    denom = np.sqrt(np.maximum(np.diag(H)[free], 1e-300) * 2.0 * cost)
    return float(np.max(np.abs(g[free]) / denom))
