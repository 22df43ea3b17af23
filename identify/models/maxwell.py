"""``maxwell``: the backbone in series with a spring k_s (a Maxwell element), plus F_0, k x and friction.

Oil and gas compressibility, a rubber bush or the bench's load path put a spring in series
with the valves: the damper's own velocity v_d differs from the stroke rate v by the spring's
rate of deflection, ``v_d = v - (dF_d/dt) / k_s``, and its force is the backbone's at v_d::

    F_d = f(v_d),   dF_d/dt = k_s (v - v_d)
    F = F_0 + k x + F_c tanh(v / v_s) + F_d

so the force lags by ``f'(v_d) / k_s``: long where the backbone is steep (bleed, low speed),
short where it is flat (blow-off). A single time constant (``lag``) is the special case of a
linear backbone.

**Discretisation: implicit trapezoidal rule, smooth.** The state is v_d (F_d = f(v_d)). Over a
substep of length ``h_s`` the stroke moves ``dx = h_s (v_a + v_b) / 2`` (the speed linear in
time between samples) and the trapezoidal rule on the spring's deflection gives, for the next
v_d' ::

    f(v_d') + (k_s h_s / 2) v_d' = f(v_d) + k_s dx - (k_s h_s / 2) v_d

whose left side rises strictly with v_d' (f is monotone, k_s h_s > 0): one root, found by
:data:`NEWTON` Newton steps from v_d. No inverse of the backbone is taken (a piecewise law's
inverse has corners), the step is A-stable however stiff the spring, and the whole step is
differentiable, so casadi's forward sensitivities go through the Newton steps. Substeps keep
``h_s`` at most :data:`TARGET` times the shortest lag ``min f'(v) / k_s`` at the run's speeds.

Nothing trades off exactly; where the backbone is flat the spring barely shows, so k_s is read
from the low-speed part of the loop (its correlation with the low-speed slope is reported).

Start values: to first order in 1/k_s the element is a lag whose time constant ``f'(v)/k_s``
follows the speed; with the static fit's backbone in f', that is a linear filter (exact per
step) of the backbone's basis, so for each k_s of a grid linear least squares gives the
backbone's slopes, F_0, k and F_c, and the best k_s starts the fit (:func:`maxwell_start`).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from isu_bench.identify.models import dynamic_summary
from isu_bench.identify.models.dynamic import (
    DynamicEstimator,
    DynamicKind,
    backbone_basis,
    backbone_force,
    backbone_slope,
    linear_fit,
)
from isu_bench.identify.models.generic import COMMON
from isu_bench.identify.models.lag import TAUS
from isu_bench.identify.models.registry import Model, ParameterInfo

NEWTON = 4  # Newton steps per substep (warm-started: converged to rounding, checked against a root solver)
TARGET = 2.0  # substep / shortest lag


def make_step(backbone: str):
    def step(x, u0, u1, h, p, c):  # one substep: the trapezoidal rule solved by Newton's method
        ks = p["k_s"]
        u = ca.SX.sym("u")
        slope_at = ca.jacobian(backbone_force(backbone, u, p), u)
        vd = x[0]
        c_h = 0.5 * ks * h
        rhs = backbone_force(backbone, vd, p) + ks * h * 0.5 * (u0["speed"] + u1["speed"]) - c_h * vd
        z = vd
        for _ in range(NEWTON):
            g = backbone_force(backbone, z, p) + c_h * z - rhs
            z = z - g / (ca.substitute(slope_at, u, z) + c_h)
        return [z]
    return step


def make_output(backbone: str):
    def output(x, u, p, c):
        return p["F_0"] + p["k"] * u["stroke"] + p["F_c"] * u["friction"] + backbone_force(backbone, x[0], p)
    return output


def varying_lag(values, tau, h: float, settle: int) -> np.ndarray:
    """``values`` (samples x columns) through a first-order lag whose time constant ``tau`` (samples x candidates)
    changes from sample to sample, exact first-order hold per step (numpy): samples x candidates x columns."""
    X = np.asarray(values, dtype=float)
    front = np.r_[np.arange(settle), np.arange(X.shape[0])]
    X, T = X[front], np.asarray(tau, dtype=float)[front]
    a = np.exp(-h / T)
    q = -np.expm1(-h / T) * T / h
    out = np.empty((X.shape[0], T.shape[1], X.shape[1]))
    y = np.repeat(X[:1][None, :, :], T.shape[1], axis=0)[:, 0, :] * 0.0
    prev = X[0]
    for i in range(X.shape[0]):
        y = a[i][:, None] * y + (q[i] - a[i])[:, None] * prev[None, :] + (1.0 - q[i])[:, None] * X[i][None, :]
        out[i] = y
        prev = X[i]
    return out[settle:]


def maxwell_start(backbone: str, data, static: dict) -> dict:
    """Start values (see the module notes): for each k_s of a grid the Maxwell element to first order is a lag of
    time constant f'(v)/k_s, a linear filter of the backbone's basis; linear least squares in the backbone's slopes,
    F_0, k and F_c picks the best k_s and knee, in two passes (the slopes f' from the static fit, then from the
    first pass's backbone: a static curve fitted to a wide loop may put its knee at the top speed)."""
    u_max = max(float(np.max(np.abs(r.speed))) for r in data.runs)
    knees = [dict(data.nonlinear)]
    if backbone == "piecewise":
        knees += [{"v_knee_c": f * u_max, "v_knee_r": f * u_max} for f in (0.15, 0.3, 0.5)]
    start = dict(static)
    start.update(data.nonlinear)
    y = np.concatenate([r.force for r in data.runs])
    best = None
    for _ in range(2):
        slopes = start if best is None else best[4]
        v_all = np.concatenate([r.speed for r in data.runs])
        typical = max(float(np.mean(np.abs(backbone_slope(backbone, v_all, slopes)))), 1.0)
        grid = typical / TAUS
        for nonlinear in knees:
            cols = []
            for r in data.runs:
                B, names = backbone_basis(backbone, r.speed, nonlinear)
                f_slope = np.maximum(np.abs(backbone_slope(backbone, r.speed, slopes)), 0.05 * typical)
                FB = varying_lag(B, f_slope[:, None] / grid[None, :], r.step, r.settle)
                cols.append((FB, np.column_stack([np.ones(r.force.size), r.stroke, r.friction])))
            for j, ks in enumerate(grid):
                X = np.vstack([np.column_stack([FB[:, j, :], extra]) for FB, extra in cols])
                coef, sse = linear_fit(list(X.T), y, nonnegative=len(names))
                if best is None or sse < best[0]:
                    nb = len(names)
                    values = dict(start)
                    values.update(nonlinear)
                    values.update({name: max(float(c), 0.0) for name, c in zip(names, coef[:nb])})
                    values.update({"F_0": float(coef[nb]), "k": float(coef[nb + 1]),
                                   "F_c": max(float(coef[nb + 2]), 0.0), "k_s": float(ks)})
                    best = (sse, ks, coef, nonlinear, values)
    return best[4]


def stiffness(backbone: str, p: dict, run) -> float:
    """1 / the shortest lag f'(v)/k_s at the run's speeds."""
    slope = np.abs(backbone_slope(backbone, run.speed[:: max(1, run.speed.size // 2000)], p))
    return float(p["k_s"] / max(float(np.min(slope)), 1e-9))


KIND = DynamicKind(
    name="maxwell",
    states=1,
    inputs=("speed", "stroke", "friction"),
    own=(ParameterInfo("k_s", "N/m", "stiffness in series with the backbone (compressibility, bushes)", 1e2, 1e11),),
    uses_backbone=True,
    friction=True,
    step=make_step,
    output=make_output,
    start=maxwell_start,
    stiffness=stiffness,
    target=TARGET,
    scheme=f"implicit trapezoidal rule on the series spring, the damper's velocity the state, {NEWTON} Newton steps "
           f"per substep; the stroke rate linear in time between samples; substeps keep each at most {TARGET:g} "
           f"times the shortest lag f'(v)/k_s",
    fixed=("nothing trades off exactly; k_s shows where the backbone is steep (the lag is f'(v)/k_s)",
           "the Coulomb friction acts outside the series spring (at the seals)"),
)


class MaxwellEstimator(DynamicEstimator):
    """:class:`~isu_bench.identify.models.dynamic.DynamicEstimator` of the Maxwell model."""

    kind = KIND


MODEL = Model(
    name="maxwell",
    kind="damper",
    title="backbone in series with a spring k_s (Maxwell element), plus F_0, k x and Coulomb friction",
    description=('The backbone in series with a spring k_s (a Maxwell element): the valves see the stroke rate less '
                 "the spring's rate of deflection, so the force lags by f'(v)/k_s, long where the damper is steep and "
                 'short where it is flat; plus a gas force, a parallel stiffness and Coulomb friction. Assumes a '
                 'linear series spring.'),
    equation="F_d = f(v_d), dF_d/dt = k_s (v - v_d); F = F_0 + k x + F_c tanh(v/v_s) + F_d; f the backbone per "
             "direction",
    parameters=(*KIND.own, *COMMON),
    estimator=MaxwellEstimator,
    summary=dynamic_summary.summary,
    dynamic=True,
)
