"""``lag``: the backbone's force through a first-order lag (compressibility seen as a time constant).

The force a damper's valves make reaches the load cell late when oil and gas compress: the
simplest description is a first-order lag with time constant tau on the backbone's force::

    tau dF_L/dt + F_L = f(v)
    F = F_0 + k x + F_c tanh(v / v_s) + F_L

with ``f`` the backbone (:mod:`isu_bench.identify.models.dynamic`: piecewise, digressive or
linear per direction), x the stroke, v its rate, F_0, k and the Coulomb friction F_c as for the
static models (the friction acts at the seals, outside the lag).

**Discretisation: exact between samples.** With ``f(v)`` taken linear in time between two
samples (first-order hold), the lag's solution over a step h is exact::

    F_L' = a F_L + (q - a) f(v_k) + (1 - q) f(v_k+1),   a = exp(-h/tau),   q = tau (1 - a) / h

(``1 - a`` as ``-expm1(-h/tau)``, so a tau far longer than h loses no digits). It is stable for
any tau and h, so there are no substeps. Nothing trades off exactly; the lag tau and the
backbone's low-speed slope are the parameters the loop's width tells apart from the curve.

Start values: the static fit gives the backbone's knee (or exponent), F_0, k and F_c; then for
each tau of a grid from 0.1 ms to 0.3 s the force is linear in the backbone's slopes, F_0, k and
F_c (the lag is a linear filter of the backbone's basis), so linear least squares over the grid
gives the start (the best tau, and the coefficients at it).
"""

from __future__ import annotations

import numpy as np
from scipy.signal import lfilter

from isu_bench.identify.models import dynamic_summary
from isu_bench.identify.models.dynamic import (
    DynamicEstimator,
    DynamicKind,
    backbone_basis,
    backbone_force,
    linear_fit,
)
from isu_bench.identify.models.generic import COMMON
from isu_bench.identify.models.registry import Model, ParameterInfo

TAUS = np.geomspace(1e-4, 0.3, 28)  # s: the start's grid
START_SAMPLES = 40_000  # samples the start's least squares uses at most


def make_step(backbone: str):
    def step(x, u0, u1, h, p, c):
        tau = p["tau"]
        a = np.exp(-h / tau)
        q = -np.expm1(-h / tau) * tau / h
        return [a * x[0] + (q - a) * backbone_force(backbone, u0["speed"], p)
                + (1.0 - q) * backbone_force(backbone, u1["speed"], p)]
    return step


def make_output(backbone: str):
    def output(x, u, p, c):
        return p["F_0"] + p["k"] * u["stroke"] + p["F_c"] * u["friction"] + x[0]
    return output


def lag_filter(values, tau: float, h: float, settle: int) -> np.ndarray:
    """``values`` (samples x columns) through the lag's exact first-order-hold recursion, from the state its first
    ``settle`` samples (the first cycle) leave when run once before (numpy, for the start values)."""
    a = np.exp(-h / tau)
    q = -np.expm1(-h / tau) * tau / h
    X = np.asarray(values, dtype=float)
    if X.ndim == 1:
        X = X[:, None]
    front = np.vstack([X[:settle], X]) if settle else X
    Y = lfilter([1.0 - q, q - a], [1.0, -a], front, axis=0)
    return Y[settle:]


def lag_start(backbone: str, data, static: dict, *, friction: bool = True) -> dict:
    """Start values of the lag model (see the module notes): the best tau of the grid and the coefficients at it,
    with the static fit's knee and a few others (a static curve fitted to a wide loop may put its knee at the top
    speed), the backbone's slopes kept non-negative."""
    u_max = max(float(np.max(np.abs(r.speed))) for r in data.runs)
    knees = [dict(data.nonlinear)]
    if backbone == "piecewise":
        knees += [{"v_knee_c": f * u_max, "v_knee_r": f * u_max} for f in (0.15, 0.3, 0.5)]
    total = sum(r.force.size for r in data.runs)
    step = max(1, total // START_SAMPLES)
    y = np.concatenate([r.force[::step] for r in data.runs])
    best = None
    for nonlinear in knees:
        pieces = [(r, *backbone_basis(backbone, r.speed, nonlinear)) for r in data.runs]
        names = pieces[0][2]
        for tau in TAUS:
            cols = []
            for r, B, _ in pieces:
                FB = lag_filter(B, tau, r.step, r.settle)
                extra = [np.ones(r.force.size), r.stroke] + ([r.friction] if friction else [])
                cols.append(np.column_stack([FB, *extra])[::step])
            coef, sse = linear_fit(list(np.vstack(cols).T), y, nonnegative=len(names))
            if best is None or sse < best[0]:
                best = (sse, tau, coef, nonlinear, names)
    _, tau, coef, nonlinear, names = best
    nb = len(names)
    start = dict(static)
    start.update(nonlinear)
    start.update({name: max(float(c), 0.0) for name, c in zip(names, coef[:nb])})
    start["F_0"], start["k"] = float(coef[nb]), float(coef[nb + 1])
    if friction:
        start["F_c"] = max(float(coef[nb + 2]), 0.0)
    start["tau"] = float(tau)
    return start


def stiffness(backbone: str, p: dict, run) -> float:
    return 0.0  # the exact discretisation needs no substeps


KIND = DynamicKind(
    name="lag",
    states=1,
    inputs=("speed", "stroke", "friction"),
    own=(ParameterInfo("tau", "s", "time constant of the force's first-order lag", 1e-5, 2.0),),
    uses_backbone=True,
    friction=True,
    step=make_step,
    output=make_output,
    start=lag_start,
    stiffness=stiffness,
    target=1.0,
    scheme="exact discretisation of the lag between samples, the backbone's force linear in time between them "
           "(first-order hold); no substeps",
    fixed=("nothing trades off exactly; the Coulomb friction acts outside the lag (at the seals)",),
)


class LagEstimator(DynamicEstimator):
    """:class:`~isu_bench.identify.models.dynamic.DynamicEstimator` of the lag model."""

    kind = KIND


MODEL = Model(
    name="lag",
    kind="damper",
    title="backbone through a first-order lag tau, plus F_0, k x and Coulomb friction",
    description=("The damper's static force-velocity law (its backbone) reaches the load cell through a first-order "
                 'lag of time constant tau, as oil and gas compressibility delay it; plus a gas force, a parallel '
                 'stiffness and Coulomb friction at the seals, outside the lag. Assumes one time constant at every '
                 'speed.'),
    equation="tau dF_L/dt + F_L = f(v); F = F_0 + k x + F_c tanh(v/v_s) + F_L; f the backbone per direction",
    parameters=(*KIND.own, *COMMON),
    estimator=LagEstimator,
    summary=dynamic_summary.summary,
    dynamic=True,
)
